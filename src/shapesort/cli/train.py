"""``shapesort-train``: train a Double DQN (SAC for continuous actions), or resume one, from flags and a config file."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from shlex import quote
from typing import Any

from shapesort.cli import collector_paused, parser, print_json, run
from shapesort.errors import ConfigError
from shapesort.training.config import PRESETS, TrainConfig, with_fields_before
from shapesort.training.options import add_options, check_value, json_object

PROG = "shapesort-train"


def build_parser() -> argparse.ArgumentParser:
    p = parser(
        PROG,
        "Train a Double DQN (SAC where the actions are continuous) to sort objects by shape, then "
        "color, and more. Resumes from CHECKPOINT_DIR/checkpoint.pt unless --fresh; writes model.pt at the end.",
    )
    paper = {name: f"paper preset: {value}" for name, value in PRESETS["paper"].items()}
    add_options(p, TrainConfig, notes=paper)
    p.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        default=argparse.SUPPRESS,
        help="take fields from FILE (JSON or TOML, e.g. a run's config.json); flags override it",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print exactly one JSON object (what the run did) on stdout and nothing else",
    )
    return p


def config_from_args(argv: Sequence[str] | None = None) -> tuple[TrainConfig, set[str]]:
    """The config that ``argv`` asks for: the preset, then ``--config FILE``, then flags.

    Also returns the names of the fields that the user set, in the file or by a flag.
    """
    return _parse(argv)[:2]


def _parse(argv: Sequence[str] | None) -> tuple[TrainConfig, set[str], bool]:
    p = build_parser()
    args = vars(p.parse_args(argv))
    as_json = args.pop("json")
    try:
        from_file = load_config_file(args.pop("config")) if "config" in args else {}
        values = {**from_file, **args}
        values = {**_resumed_env(values), **values}
        config = TrainConfig.from_preset(values.pop("preset", "default"), **values)
    except ConfigError as err:
        p.error(str(err))
    return config, set(from_file) | set(args), as_json


def load_config_file(path: Path) -> dict[str, Any]:
    """Checked fields from a JSON (or TOML) config, such as the ``config.json`` every run writes."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) else "not a text file"
        raise ConfigError(f"--config {path}: cannot read it ({reason or err})") from None
    toml = path.suffix.lower() == ".toml"
    try:
        data = _read_toml(text) if toml else json_object(text)
    except (ValueError, ImportError) as err:
        kind = "TOML" if toml else "JSON (a config is JSON, or TOML in a .toml file)"
        raise ConfigError(f"--config {path}: not valid {kind}: {err}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--config {path}: expected an object of config fields")
    if data.pop("shapesort_version", None) is not None:  # a run's own config.json holds every field,
        data = with_fields_before(data)  # so one it lacks predates that field
    by_name = {f.name: f for f in fields(TrainConfig)}
    unknown = sorted(set(data) - set(by_name))
    if unknown:
        raise ConfigError(f"--config {path}: unknown field(s) {', '.join(unknown)}")
    # TOML has no null, and JSON users write what the flag takes: the string "none" is None where
    # the flag accepts none
    data = {k: None if _is_none_word(v) and by_name[k].metadata["optional"] else v for k, v in data.items()}
    try:
        return {name: check_value(by_name[name], value) for name, value in data.items()}
    except ConfigError as err:
        hint = ' (in a file, none is the string "none")' if "or none" in str(err) else ""
        raise ConfigError(f"--config {path}: {err}{hint}") from None


def _is_none_word(value: Any) -> bool:
    return isinstance(value, str) and value.strip().lower() == "none"


def _read_toml(text: str) -> Any:
    if sys.version_info >= (3, 11):
        import tomllib

        return tomllib.loads(text)
    raise ImportError("reading TOML needs Python 3.11 or later; use a JSON file")


def _resumed_env(values: dict[str, Any]) -> dict[str, Any]:
    """The env (and its kwargs) of the run that these values resume, where they name none: the
    flags are checked against the env they will train on (``--algo sac`` on a continuous run's
    folder), not v0's. Not counted as set by the user; the resume itself reads the checkpoint."""
    from shapesort.files.names import CHECKPOINT_NAME, CONFIG_NAME  # names alone: no torch before the checks

    folder = Path(values.get("checkpoint_dir", TrainConfig.checkpoint_dir))
    if values.get("fresh") or not (folder / CHECKPOINT_NAME).is_file():
        return {}
    try:
        saved = load_config_file(folder / CONFIG_NAME)
    except ConfigError:
        return {}  # the resume says what is wrong with the folder
    return {name: saved[name] for name in ("env", "env_kwargs") if name in saved and name not in values}


def _train(config: TrainConfig, explicit: set[str], as_json: bool) -> int:
    with collector_paused():
        from shapesort.files.checkpoint import BEST_NAME, CHECKPOINT_NAME
        from shapesort.files.names import CURVE_NAME, METRICS_NAME
        from shapesort.tools.plot import plot_runs
        from shapesort.train import CONFIG_NAME, train

    result = train(config, explicit=explicit)
    folder = result.checkpoint_dir
    if not result.finished:
        how = {"interrupt": "interrupted", "sigterm": "terminated", "window": "window closed"}[result.stopped_by]
        print(
            f"{how} at episode {result.episodes}: the checkpoint {folder / CHECKPOINT_NAME} holds every finished "
            f"episode; resume with: {PROG} --episodes {result.episode_budget} --checkpoint-dir {quote(str(folder))}",
            file=sys.stderr,
        )
        if as_json:  # what the run did, as --json promises, with no curve drawn
            print_json(_summary(result, None))
        return {"interrupt": 130, "sigterm": 143, "window": 0}[result.stopped_by]
    with collector_paused():  # matplotlib's import, and a figure that the process outlives by moments
        curve = plot_runs([folder], folder / CURVE_NAME, title=f"{PROG}, seed {config.seed}")
    if as_json:
        print_json(_summary(result, curve))
        return 0
    solved = (
        (f"; reached {result.stop_target:g} at episode {result.solved_episode} ({result.solved_env_steps} env steps)")
        if result.solved_episode
        else ""
    )
    # best.pt holds the best policy on the whole task: a curriculum run below its top level has none
    best = f"  best: {folder / BEST_NAME}" if (folder / BEST_NAME).exists() else ""
    print(
        f"trained {result.episodes} episodes, {result.env_steps} env steps, "
        f"{result.wall_seconds:.1f} s; greedy return {result.greedy_return:.1f} "
        f"(best {_best(result.best_return)}), {_steps(result.greedy_steps)} (shortest "
        f"{result.shortest_steps_per_trial:.3f}){solved}\n"
        f"model: {result.model_path}{best}\n"
        f"metrics: {folder / METRICS_NAME}  curve: {curve}  config: {folder / CONFIG_NAME}\n"
        f"watch it: shapesort-eval --model {quote(str(result.model_path))} --render human"
    )
    if result.stop_target is not None and result.stopped_by != "target":
        print(_not_solved(result, folder))
    return 0


def _best(best_return: float) -> str:
    # -inf: no greedy evaluation on the whole task yet (a curriculum below its top level)
    return f"{best_return:.1f}" if math.isfinite(best_return) else "none yet on the whole task"


def _steps(steps: float) -> str:
    if math.isfinite(steps):
        return f"{steps:.2f} steps a trial"
    return "trials that never end" if steps == math.inf else "no greedy trial yet"  # it loops; no evaluation


def _not_solved(result: Any, folder: Path) -> str:
    """The last line of a run that ended before its stop: what it reached, and how to go on (twice
    as far as it got: a run resumed past a smaller budget has got further than the budget)."""
    if result.stopped_by == "max_env_steps":
        budget, more = f"--max-env-steps {result.max_env_steps}", f"--max-env-steps {2 * result.env_steps}"
    else:
        budget, more = f"episode budget ({result.episode_budget})", f"--episodes {2 * result.episodes}"
    ratio = result.stop_steps_ratio
    paths = "" if ratio is None else f" with paths within {ratio:g}x the shortest"
    return (f"not solved: the stop is a greedy return of {result.stop_target:g}{paths}, and this "
            f"run ended at its {budget}; go on with {PROG} {more} --checkpoint-dir {quote(str(folder))}")  # fmt: skip


def _summary(result: Any, curve: Path | None) -> dict[str, Any]:
    data = {f.name: getattr(result, f.name) for f in fields(result)}
    data = {k: str(v) if isinstance(v, Path) else v for k, v in data.items()}
    return {**data, "curve": None if curve is None else str(curve)}


def main(argv: Sequence[str] | None = None) -> int:
    config, explicit, as_json = _parse(argv)
    return run(PROG, lambda: _train(config, explicit, as_json))
