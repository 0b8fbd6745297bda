"""``shapesort-eval``: run a trained policy greedily and report how it sorts."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from shapesort.cli import collector_paused, parser, print_json, run
from shapesort.errors import RecordingError
from shapesort.training.options import (
    ENV_CHOICES,
    SEED_BOUNDS,
    add_options,
    at_least,
    between,
    options,
    parse_options,
    setting,
)

if TYPE_CHECKING:
    from shapesort.evaluate import EvalMetrics

from shapesort.rules.spec import ATTRIBUTE_VALUES, DEFAULT_EVAL_SEED, ENV_ID, MAX_TRIALS

PROG = "shapesort-eval"


@options
class EvalOptions:
    """The options of shapesort-eval; the docstring under each is its --help."""

    model: Path | None = setting(None, Path, optional=True, metavar="PATH")
    """a model or checkpoint file, or a run folder: its model.pt, else best.pt, else checkpoint.pt
    (none: the folder checkpoints)"""
    episodes: int = setting(100, int, at_least(1))
    """episodes to run"""
    render: str = setting("none", str, choices=("none", "human", "rgb_array"))
    """none (fastest), human (a window), rgb_array (off-screen frames)"""
    seed: int = setting(DEFAULT_EVAL_SEED, int, SEED_BOUNDS)
    """seed of the held-out evaluation stream"""
    trials: int | None = setting(None, int, between(1, MAX_TRIALS), optional=True)
    """trials per episode (none: those of the env the model was trained on)"""
    env: str | None = setting(None, str, choices=ENV_CHOICES, optional=True)
    """the env to evaluate on (none: the one the model was trained on, with its kwargs)"""
    env_kwargs: dict | None = setting(None, dict, optional=True)
    """env keyword arguments as a JSON object (none: the model's own when --env is not given)"""
    json: bool = setting(False, bool)
    """print exactly one JSON object on stdout and nothing else"""
    record: Path | None = setting(None, Path, optional=True, metavar="OUT")
    """record the first --record-episodes greedy episodes to OUT.gif (or .mp4 with imageio-ffmpeg);
    needs pip install imageio"""
    record_episodes: int | None = setting(None, int, at_least(1), optional=True)
    """episodes to record with --record (none: 1)"""


def build_parser() -> argparse.ArgumentParser:
    p = parser(PROG, "Run a trained shapesort policy greedily (no learning, no exploration) and report how it sorts.")
    add_options(p, EvalOptions)
    return p


def format_report(metrics: EvalMetrics, model: Path | str, env_id: str = ENV_ID) -> str:
    lines = [
        f"model: {model}",
        f"env: {env_id}",
        f"episodes: {metrics.episodes}" + ("  (window closed early)" if metrics.window_closed else ""),
        f"return: {metrics.mean_return:.1f} +/- {metrics.std_return:.1f} (best possible {metrics.best_return:g})",
        *(f"{name} accuracy: {100 * value:.1f}%" for name, value in metrics.accuracy.items()),
        f"all correct: {100 * metrics.all_correct_rate:.1f}% of trials",
        f"steps per trial: {metrics.mean_steps_per_trial:.2f} (shortest possible "
        f"{metrics.optimal_steps_per_trial:.2f}; path efficiency {100 * metrics.path_efficiency:.1f}%)",
        f"truncated episodes: {metrics.truncated_episodes}",
    ]
    for title, conf in metrics.confusion.items():
        names = ATTRIBUTE_VALUES[title][: len(conf)]
        lines.append("")
        lines.append(f"{title} -> bin".ljust(12) + "".join(f"{n:>10}" for n in names))
        for name, row in zip(names, conf):
            lines.append(f"{name:<12}" + "".join(f"{v:>10}" for v in row))
    return "\n".join(lines)


def _evaluate(opts: EvalOptions) -> int:
    if opts.record is None and opts.record_episodes is not None:
        raise RecordingError("--record-episodes says how many episodes --record records: give --record OUT.gif too")
    record_episodes = 1 if opts.record_episodes is None else opts.record_episodes
    with collector_paused():
        from shapesort.evaluate import evaluate, find_model, load_policy, model_env, model_values
        from shapesort.tools.recording import check_recording, shrunk, write_video

    render = None if opts.render == "none" else opts.render
    frames: list[np.ndarray] = []
    on_frame = None
    if opts.record is not None:  # checked before the model is looked for: a mistake is the one line
        check_recording(opts.record)
        if render == "human":
            raise RecordingError("--record draws rgb_array frames: use it with --render none or rgb_array")
        render = "rgb_array"

        def on_frame(frame: np.ndarray) -> None:  # kept at the recording's size, not the window's
            frames.append(shrunk(frame))

    elif render == "rgb_array":
        on_frame = lambda frame: None  # noqa: E731  (draw every frame, as asked; keep none)
    model, note = find_model(opts.model if opts.model is not None else Path("checkpoints"))
    if note is not None:
        print(note, file=sys.stderr)
    policy, model_file = load_policy(model, env_id=opts.env, env_kwargs=opts.env_kwargs)
    own_id, own_kwargs, own_trials = model_env(model_file)
    env_id = own_id if opts.env is None else opts.env
    env_kwargs = (own_kwargs if opts.env is None else {}) if opts.env_kwargs is None else opts.env_kwargs
    trials = opts.trials if opts.trials is not None else own_trials
    if env_id != own_id:
        print(f"note: evaluating a model trained on {own_id} on {env_id}", file=sys.stderr)
    metrics = evaluate(
        policy,
        env_id=env_id,
        env_kwargs=env_kwargs,
        episodes=opts.episodes,
        seed=opts.seed,
        max_trials=trials,
        render_mode=render,
        on_frame=on_frame,
        frame_episodes=record_episodes if opts.record is not None else None,
    )
    if opts.record is not None:
        write_video(frames, opts.record, scale=1)
        if not opts.json:
            print(f"recorded {min(record_episodes, metrics.episodes)} episode(s), {len(frames)} frames: {opts.record}")
    if opts.json:
        values = model_values(policy.q_values, model_file, env_id, env_kwargs)
        print_json(
            {
                **metrics.summary(),
                **({} if values is None else values._asdict()),
                "model": str(model),
                "seed": opts.seed,
                "env": env_id,
                "env_kwargs": env_kwargs,
                "trials": trials,
            }
        )
    else:
        print(format_report(metrics, model, env_id))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    opts, _ = parse_options(EvalOptions, build_parser(), argv)
    return run(PROG, lambda: _evaluate(opts))
