"""Sweeps: a grid of training settings times seeds, each trial an ordinary training run, on Ray Tune.

A trial is one :func:`shapesort.train.train` call with its own checkpoint folder,
``OUT/trials/<setting>/seed<k>``. A finished trial leaves ``result.json`` there and is reused by
a later sweep over the same folder; a trial that was killed left a checkpoint, and its rerun
resumes from it. Ray Tune runs the trials that are left, locally by default or on a cluster
given by address, and ASHA (Li et al., 2020, "A System for Massively Parallel Hyperparameter
Tuning") can stop the weakest early on the greedy return that each trial reports every round.
``summary.py`` then turns the rows into the sweep's tables and figure.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import socket
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from shapesort.errors import ConfigError, SweepError, one_line
from shapesort.training.config import TrainConfig, with_fields_before
from shapesort.training.options import field_default

RESULT_NAME = "result.json"
_FIELD_DEFAULTS = {f.name: field_default(f) for f in fields(TrainConfig)}
REPORT_SECONDS = 1.0
RESULTS_COLUMNS = (
    "solved",
    "env_steps_to_solve",
    "wall_seconds",
    "final_greedy_return",
    "best_greedy_return",
    "env_steps",
    "status",
)
#: Fields a grid may not sweep: where a trial's files go, and what a sweep sets itself.
NOT_SWEPT = {"checkpoint_dir", "fresh", "progress", "render", "tensorboard"}
NOT_COMPARED = ("checkpoint_dir", "threads")


@dataclass(frozen=True)
class Trial:
    setting: tuple[tuple[str, Any], ...]  # (name, value) pairs, in the grid's order
    seed: int
    folder: Path

    @property
    def name(self) -> str:
        return f"{setting_name(self.setting)}/seed{self.seed}"


@dataclass
class SweepPlan:
    out: Path
    base: dict[str, Any]  # the fields every trial shares (preset, env, max_env_steps, ...)
    params: dict[str, list[Any]]
    seeds: list[int]
    trials: list[Trial] = field(default_factory=list)

    def config(self, trial: Trial) -> TrainConfig:
        settings = {**self.base, **dict(trial.setting), "seed": trial.seed}
        preset = settings.pop("preset", "default")
        return TrainConfig.from_preset(preset, **settings, checkpoint_dir=str(trial.folder), progress=False)


# ---------------------------------------------------------------- the grid
def setting_name(setting: Sequence[tuple[str, Any]]) -> str:
    """A folder name for a setting: ``lr-0.001_batch_size-32`` (``default`` for an empty grid)."""
    if not setting:
        return "default"
    parts = [f"{name}-{json.dumps(value) if isinstance(value, dict) else value}" for name, value in setting]
    text = "_".join(parts)
    return "".join(c if c.isalnum() or c in "-_.=+" else "~" for c in text)


def plan_sweep(out: Path, base: dict[str, Any], params: dict[str, list[Any]], seeds: list[int]) -> SweepPlan:
    """Every (setting, seed) trial of the grid, each config checked before anything is written."""
    plan = SweepPlan(Path(out).resolve(), base, params, seeds)
    names = list(params)
    for values in itertools.product(*(params[n] for n in names)):
        setting = tuple(zip(names, values))
        for seed in seeds:
            trial = Trial(setting, seed, plan.out / "trials" / setting_name(setting) / f"seed{seed}")
            try:
                plan.config(trial)
            except (ConfigError, TypeError) as err:
                raise ConfigError(f"--param {setting_name(setting)}: {one_line(err)}") from None
            plan.trials.append(trial)
    return plan


def finished_row(plan: SweepPlan, trial: Trial) -> dict[str, Any] | None:
    """The trial's row if it finished (or was stopped by the scheduler) with this very config."""
    try:
        saved = json.loads((trial.folder / RESULT_NAME).read_text())
    except (OSError, ValueError):
        return None
    # where its files went, and how many threads ran it, make no other trial of the setting
    wanted = {k: v for k, v in plan.config(trial).to_dict().items() if k not in NOT_COMPARED}
    # a field added to TrainConfig after the trial ran counts as checkpoints count it: at the
    # value runs had before it (with_fields_before), else at its default
    had = {**_FIELD_DEFAULTS, **with_fields_before(saved.get("config", {}))}
    if {k: v for k, v in had.items() if k not in NOT_COMPARED} != wanted:
        return None
    return dict(saved["row"])


# ---------------------------------------------------------------- one trial
def run_trial(plan_data: dict[str, Any], trial_data: dict[str, Any], report: Callable[[dict], None]) -> dict:
    """Train one trial to its end (resuming a killed one) and write its result.json."""
    from shapesort.train import train

    plan = SweepPlan(Path(plan_data["out"]), plan_data["base"], plan_data["params"], plan_data["seeds"])
    trial = Trial(tuple((k, v) for k, v in trial_data["setting"]), int(trial_data["seed"]), Path(trial_data["folder"]))
    config = plan.config(trial)
    best, last = -float("inf"), 0.0

    def each_round(metrics: dict[str, float]) -> None:
        # at most one report a second: a Tune report costs milliseconds, a round can cost less
        nonlocal best, last
        if metrics["greedy_return"] == metrics["greedy_return"]:  # not NaN
            best = max(best, metrics["greedy_return"])
        if time.perf_counter() - last >= REPORT_SECONDS:
            last = time.perf_counter()
            report(metrics)

    result = train(config, log=lambda line: print(f"[{trial.name}] {line}", file=sys.stderr), report=each_round)
    report({"episode": result.episodes, "env_steps": result.env_steps, "greedy_return": result.greedy_return})
    row = {
        "solved": int(result.stopped_by == "target"),
        "env_steps_to_solve": result.solved_env_steps if result.stopped_by == "target" else None,
        "wall_seconds": round(result.wall_seconds, 3),
        "final_greedy_return": result.greedy_return,
        "best_greedy_return": max(best, result.best_return),
        "env_steps": result.env_steps,
        "status": "finished" if result.finished else result.stopped_by,
    }
    if result.finished:
        write_result(trial, config, row)
    return row


def write_result(trial: Trial, config: TrainConfig, row: dict[str, Any]) -> None:
    path = trial.folder / RESULT_NAME
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"config": config.to_dict(), "row": row}, indent=1))
    os.replace(tmp, path)


# ---------------------------------------------------------------- the results
def write_results_csv(plan: SweepPlan, rows: dict[Trial, dict[str, Any]]) -> Path:
    path = plan.out / "results.csv"
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow([*plan.params, "seed", *RESULTS_COLUMNS])
        for trial in plan.trials:
            row = rows.get(trial, {"status": "not run"})
            values = dict(trial.setting)
            writer.writerow(
                [*(_cell(values[n]) for n in plan.params), trial.seed, *(_cell(row.get(c)) for c in RESULTS_COLUMNS)]
            )
    return path


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    return json.dumps(value) if isinstance(value, dict) else value


def check_address(address: str | None) -> str:
    """The Ray address to join: ``local`` (start one here), ``auto`` (RAY_ADDRESS), or HOST:PORT,
    checked to accept a connection first, so that a wrong address fails in seconds, not minutes."""
    if address is None:
        return "local"
    target = os.environ.get("RAY_ADDRESS", "") if address == "auto" else address
    if address == "auto" and not target:
        raise SweepError("--address auto: RAY_ADDRESS is not set")
    host, _, port = target.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=5):
            pass
    except (OSError, ValueError) as err:
        raise SweepError(f"--address {target}: no Ray head answers there ({one_line(err)})") from None
    return target
