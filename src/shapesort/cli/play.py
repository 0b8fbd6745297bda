"""``shapesort-play``: sort objects yourself with the keyboard (the seed game's human mode)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from shapesort.cli import parser, print_json, run
from shapesort.settings import add_options, at_least, check_fields, options, parse_options, setting
from shapesort.spec import DEFAULT_TRIALS, best_return

PROG = "shapesort-play"


@options
class PlayOptions:
    """The options of shapesort-play; the docstring under each is its --help."""

    trials: int = setting(DEFAULT_TRIALS, int, at_least(1))
    """trials per episode"""
    seed: int | None = setting(None, int, optional=True)
    """seed of the object stream (none: random)"""
    json: bool = setting(False, bool)
    """print exactly one JSON object (the scores) on stdout when the game ends"""

    def __post_init__(self) -> None:
        check_fields(self)


def _play(opts: PlayOptions) -> int:
    import io

    from shapesort.play import play

    try:
        returns = play(trials=opts.trials, seed=opts.seed, out=io.StringIO() if opts.json else None)
    except KeyboardInterrupt:
        returns = []
    mean = sum(returns) / len(returns) if returns else None
    if opts.json:
        print_json(
            {"episodes": len(returns), "returns": returns, "mean_return": mean, "best_return": best_return(opts.trials)}
        )
    elif mean is not None:
        print(f"played {len(returns)} episode(s), mean score {mean:+.1f} of {best_return(opts.trials):g}")
    else:
        print("no episode finished")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = parser(
        PROG,
        "Sort objects yourself: Left/Right (or A/D) move, Space (or Down) drops, "
        "R starts a new episode, Esc or Q quits with a summary.",
    )
    add_options(p, PlayOptions)
    opts, _ = parse_options(PlayOptions, p, argv)
    return run(PROG, lambda: _play(opts))


if __name__ == "__main__":
    sys.exit(main())
