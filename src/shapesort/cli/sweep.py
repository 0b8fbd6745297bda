"""``shapesort-sweep``: a grid of training settings times seeds, run on Ray Tune, with multi-seed
statistics (results.csv, summary.md, sensitivity.png)."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from shapesort.cli import parser, print_json, run
from shapesort.errors import ConfigError

PROG = "shapesort-sweep"


def build_parser() -> argparse.ArgumentParser:
    p = parser(
        PROG,
        "Train every (setting, seed) of a grid, each an ordinary shapesort-train run in OUT/trials/, on Ray "
        "Tune: locally on this machine's cores by default, or on a cluster by --address. A rerun reuses "
        "finished trials and resumes killed ones.",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the sweep's folder")
    p.add_argument("--seeds", default="0-4", help="seeds: a range and/or a list, e.g. 0-4 or 0,3,7 [default: 0-4]")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=V1,V2",
        help="a training setting and its values (repeatable; any shapesort-train field, and env=ID)",
    )
    p.add_argument("--max-env-steps", type=int, default=None, metavar="N", help="each trial's env-step budget")
    p.add_argument("--preset", default="default", choices=("default", "paper"), help="the preset under the grid")
    p.add_argument("--env", default=None, metavar="ID", help="the env of every trial (unless --param env=...)")
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="a Ray head to join (HOST:PORT, e.g. from ray start --head; auto: RAY_ADDRESS) [default: a local Ray]",
    )
    p.add_argument(
        "--cpus-per-trial", type=float, default=1.0, metavar="N", help="CPUs each trial reserves [default: 1]"
    )
    p.add_argument("--scheduler", choices=("none", "asha"), default="none", help="asha stops weak trials early")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    return p


def _sweep(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from shapesort.sweep import check_address, finished_row, parse_param, parse_seeds, plan_sweep, write_results_csv

    start = time.perf_counter()
    seeds = parse_seeds(args.seeds)
    params = dict(parse_param(text) for text in args.param)
    if len(params) != len(args.param):
        raise ConfigError("--param: a setting is given twice")
    if args.max_env_steps is not None and args.max_env_steps < 1:
        raise ConfigError(f"--max-env-steps: expected a positive integer, got {args.max_env_steps}")
    if args.cpus_per_trial <= 0:
        raise ConfigError(f"--cpus-per-trial: expected a positive number, got {args.cpus_per_trial:g}")
    base = {"preset": args.preset, "episodes": 100_000}
    if args.env is not None:
        base["env"] = args.env
    if args.max_env_steps is not None:
        base["max_env_steps"] = args.max_env_steps
    plan = plan_sweep(args.out, base, params, seeds)  # checks every trial's config: nothing written yet
    address = check_address(args.address)
    rows = {t: row for t in plan.trials if (row := finished_row(plan, t)) is not None}
    left = [t for t in plan.trials if t not in rows]
    print(f"sweep: {len(plan.trials)} trials, {len(rows)} finished before, {len(left)} to run", file=sys.stderr)
    plan.out.mkdir(parents=True, exist_ok=True)
    if left:
        from shapesort.sweep_runner import run_trials

        ran = run_trials(plan, left, address=address, cpus_per_trial=args.cpus_per_trial, scheduler=args.scheduler,
                         done=len(rows))  # fmt: skip
        for trial, row in ran.items():
            rows[trial] = finished_row(plan, trial) or row
    results = write_results_csv(plan, rows)
    from shapesort.sweep_summary import write_summary

    budget = float(args.max_env_steps or 100_000 * 500)
    command = " ".join(["shapesort-sweep", *map(shlex.quote, argv)])
    summary, figure = write_summary(plan.out, list(params), budget, command)
    done = sum(r.get("status") == "finished" for r in rows.values())
    report = {"out": str(plan.out), "trials": len(plan.trials), "finished": done, "ran": len(left),
              "results": str(results), "summary": str(summary), "figure": str(figure),
              "seconds": round(time.perf_counter() - start, 2)}  # fmt: skip
    if args.json:
        print_json(report)
    else:
        print(f"{done}/{len(plan.trials)} trials finished ({len(left)} run now); {results}, {summary}, {figure}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    return run(PROG, lambda: _sweep(args, argv))


if __name__ == "__main__":
    sys.exit(main())
