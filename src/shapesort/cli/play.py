"""``shapesort-play``: sort objects yourself with the keyboard (the seed game's human mode)."""

from __future__ import annotations

import signal
from collections.abc import Sequence
from typing import Any

from shapesort.cli import collector_paused, parser, print_json, run
from shapesort.rules.spec import DEFAULT_TRIALS, ENV_ID, LATEST_IDS, MAX_TRIALS, VARIANTS
from shapesort.rules.task import task_of
from shapesort.training.options import SEED_BOUNDS, add_options, between, options, parse_options, setting

#: The ids a keyboard plays: every variant but the continuous one, in its newest version (a
#: superseded -v0 draws the same scene: the bit it lacks is an input, never drawn).
DISCRETE_IDS = tuple(i for i in LATEST_IDS if not VARIANTS[i].get("continuous"))

PROG = "shapesort-play"


@options
class PlayOptions:
    """The options of shapesort-play; the docstring under each is its --help."""

    trials: int = setting(DEFAULT_TRIALS, int, between(1, MAX_TRIALS))
    """trials per episode"""
    env: str = setting(ENV_ID, str, choices=DISCRETE_IDS)
    """the env to play (every variant with Left/Right/Drop actions)"""
    env_kwargs: dict = setting({}, dict)
    """env keyword arguments as a JSON object, over the id's own"""
    seed: int | None = setting(None, int, SEED_BOUNDS, optional=True)
    """seed of the object stream (none: random)"""
    json: bool = setting(False, bool)
    """print exactly one JSON object (the scores) on stdout when the game ends"""


def _play(opts: PlayOptions) -> int:
    import io

    with collector_paused():
        from shapesort.registration import KEYBOARD_OWN_ENV_KWARGS, check_env_kwargs
        from shapesort.tools.play import play

    check_env_kwargs(opts.env, opts.env_kwargs, KEYBOARD_OWN_ENV_KWARGS)  # as shapesort-train checks them
    best = task_of(opts.env, opts.env_kwargs).best_return(opts.trials)
    code, terms = 0, []

    def terminated(signum: int, frame: Any) -> None:  # SIGTERM stops the game as Ctrl-C does
        terms.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        out = io.StringIO() if opts.json else None
        returns = play(trials=opts.trials, seed=opts.seed, out=out, env_id=opts.env, env_kwargs=opts.env_kwargs)
    except KeyboardInterrupt:  # the summary, then the exit code that the signal means
        returns, code = [], 143 if terms else 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    mean = sum(returns) / len(returns) if returns else None
    if opts.json:
        print_json(
            {"episodes": len(returns), "returns": returns, "mean_return": mean, "best_return": best, "env": opts.env}
        )
    elif mean is not None:
        print(f"played {len(returns)} episode(s), mean score {mean:+.1f} of {best:g}")
    else:
        print("no episode finished")
    return code


def main(argv: Sequence[str] | None = None) -> int:
    p = parser(
        PROG,
        "Sort objects yourself: Left/Right (or A/D) move, Space (or Down) drops, "
        "R starts a new episode, Esc or Q quits with a summary.",
    )
    add_options(p, PlayOptions)
    opts, _ = parse_options(PlayOptions, p, argv)
    return run(PROG, lambda: _play(opts))
