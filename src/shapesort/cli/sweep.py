"""``shapesort-sweep``: a grid of training settings times seeds, run on Ray Tune, with multi-seed
statistics (results.csv, summary.md, sensitivity.png)."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

from shapesort.cli import parser, print_json, run
from shapesort.errors import ConfigError, SweepError, one_line
from shapesort.training.options import (
    ENV_CHOICES,
    above,
    add_options,
    at_least,
    flag_parser,
    options,
    parse_options,
    setting,
)

PROG = "shapesort-sweep"


@options
class SweepOptions:
    """The options of shapesort-sweep; the docstring under each is its --help."""

    out: Path = setting(None, Path, required=True, metavar="DIR")
    """the sweep's folder"""
    seeds: str = setting("0-4", str)
    """seeds: a range and/or a list, e.g. 0-4 or 0,3,7"""
    param: list[str] = setting([], str, repeatable=True, metavar="NAME=V1,V2")
    """a training setting and its values (any shapesort-train field, and env=ID)"""
    max_env_steps: int | None = setting(None, int, at_least(1), optional=True, metavar="N")
    """each trial's env-step budget (none: 100,000 episodes' worth)"""
    preset: str = setting("default", str, choices=("default", "paper"))
    """the preset under the grid"""
    env: str | None = setting(None, str, optional=True, metavar="ID", choices=ENV_CHOICES)
    """the env of every trial (unless --param env=...; none: the preset's)"""
    address: str | None = setting(None, str, optional=True, metavar="ADDR")
    """a Ray head to join (HOST:PORT, e.g. from ray start --head; auto: RAY_ADDRESS; none: a local Ray)"""
    cpus_per_trial: float = setting(1.0, float, above(0), metavar="N")
    """CPUs each trial reserves: under 2, a trial runs one torch thread, else train's 'auto' count"""
    scheduler: str = setting("none", str, choices=("none", "asha"))
    """asha stops weak trials early"""
    json: bool = setting(False, bool)
    """print exactly one JSON object on stdout"""


def build_parser() -> argparse.ArgumentParser:
    p = parser(
        PROG,
        "Train every (setting, seed) of a grid, each an ordinary shapesort-train run in OUT/trials/, on Ray "
        "Tune: locally on this machine's cores by default, or on a cluster by --address. A rerun reuses "
        "finished trials and resumes killed ones.",
    )
    add_options(p, SweepOptions)
    return p


#: The most seeds one sweep takes: each is a training run of every setting.
MAX_SEEDS = 10_000


def parse_seeds(text: str) -> list[int]:
    """``0-4`` and ``0,3,7`` and ``0-2,9``: the seeds, in order, each once; each a seed that
    training takes (0 .. 2**64 - 1), at most MAX_SEEDS of them."""
    seeds: dict[int, None] = {}  # in order, each once
    for part in text.split(","):
        low, _, high = part.strip().partition("-")
        try:
            span = range(int(low), int(high or low) + 1)
        except ValueError:
            raise ConfigError(f"--seeds: expected seeds like 0-4 or 0,3,7, got {text!r}") from None
        if len(span) + len(seeds) > MAX_SEEDS or (span and not 0 <= span[0] <= span[-1] < 2**64):
            raise ConfigError(f"--seeds: expected at most {MAX_SEEDS:,} seeds in [0, 2**64 - 1], got {text!r}")
        seeds.update(dict.fromkeys(span))
    if not seeds:
        raise ConfigError(f"--seeds: no seed in {text!r}")
    return list(seeds)


def parse_param(text: str) -> tuple[str, list[Any]]:
    """``NAME=V1,V2,...`` with NAME a training-config field (or ``env``), each value checked."""
    from shapesort.sweep.plan import NOT_SWEPT
    from shapesort.training.config import TrainConfig

    name, sep, values = text.partition("=")
    name = name.strip().replace("-", "_")
    by_name = {f.name: f for f in fields(TrainConfig)}
    if not sep or not name:
        raise ConfigError(f"--param: expected NAME=V1,V2,..., got {text!r}")
    if name not in by_name or name in NOT_SWEPT or name == "seed":
        why = "use --seeds" if name == "seed" else "not a training setting that a sweep can vary"
        raise ConfigError(f"--param {name}: {why}")
    items = (
        [v.strip() for v in values.split(",") if v.strip()] if by_name[name].metadata["type"] is not dict else [values]
    )
    if not items:
        raise ConfigError(f"--param {name}: no values (an empty grid)")
    parse = flag_parser(by_name[name])
    out = []
    for item in items:
        try:
            out.append(parse(item))
        except argparse.ArgumentTypeError as err:  # in the field's own words
            shown = item if len(item) <= 40 else item[:20] + "..."
            raise ConfigError(f"--param {name}={shown}: {one_line(err)}") from None
    for i, value in enumerate(out):  # two equal values would be two trials in one folder, under one lock
        if value in out[:i]:
            raise ConfigError(f"--param {name}: {items[i]} is {items[out.index(value)]} again; give each value once")
    return name, out


def _sweep(opts: SweepOptions, argv: Sequence[str]) -> int:
    from shapesort.sweep.plan import check_address, finished_row, plan_sweep, write_results_csv

    start = time.perf_counter()
    seeds = parse_seeds(opts.seeds)
    params = dict(parse_param(text) for text in opts.param)
    if len(params) != len(opts.param):
        raise ConfigError("--param: a setting is given twice")
    # a trial's torch threads fit the CPUs it reserves, as Ray's OMP_NUM_THREADS does (a grid may vary them)
    threads = 1 if opts.cpus_per_trial < 2 else "auto"
    base: dict[str, Any] = {"preset": opts.preset, "episodes": 100_000, "threads": threads}
    if opts.env is not None:
        base["env"] = opts.env
    if opts.max_env_steps is not None:
        base["max_env_steps"] = opts.max_env_steps
    existing = next(p for p in (opts.out, *opts.out.parents) if p.exists())  # the root, at worst
    if not existing.is_dir():
        raise SweepError(f"--out {opts.out}: {existing} is a file, not a folder")
    plan = plan_sweep(opts.out, base, params, seeds)  # checks every trial's config: nothing written yet
    address = check_address(opts.address)
    rows = {t: row for t in plan.trials if (row := finished_row(plan, t)) is not None}
    left = [t for t in plan.trials if t not in rows]
    print(f"sweep: {len(plan.trials)} trials, {len(rows)} finished before, {len(left)} to run", file=sys.stderr)
    plan.out.mkdir(parents=True, exist_ok=True)
    if left:
        from shapesort.sweep.runner import run_trials

        ran = run_trials(plan, left, address=address, cpus_per_trial=opts.cpus_per_trial, scheduler=opts.scheduler,
                         done=len(rows))  # fmt: skip
        for trial, row in ran.items():
            rows[trial] = finished_row(plan, trial) or row
    results = write_results_csv(plan, rows)
    from shapesort.sweep.summary import write_summary

    budget = float(opts.max_env_steps or 100_000 * 500)
    command = " ".join(["shapesort-sweep", *map(shlex.quote, argv)])
    summary, figure = write_summary(plan.out, list(params), budget, command)
    done = sum(r.get("status") == "finished" for r in rows.values())
    report = {"out": str(plan.out), "trials": len(plan.trials), "finished": done, "ran": len(left),
              "results": str(results), "summary": str(summary), "figure": str(figure),
              "seconds": round(time.perf_counter() - start, 2)}  # fmt: skip
    if opts.json:
        print_json(report)
    else:
        print(f"{done}/{len(plan.trials)} trials finished ({len(left)} run now); {results}, {summary}, {figure}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    opts, _ = parse_options(SweepOptions, build_parser(), argv)
    return run(PROG, lambda: _sweep(opts, argv))
