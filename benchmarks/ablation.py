"""Ablation: which change from the paper's values breaks the move loops, and by how much.

    python benchmarks/ablation.py [--seeds 3] [--cap 30000] [--jobs 2]

Starts from ``--preset paper`` and adds the default preset's three changes alone and in
combination: gamma 0.9, no bootstrapping across trial ends, and a target sync every 100 env
steps instead of every 10 episodes. Each arm trains ``--seeds`` seeds up to ``--cap`` env
steps, stopping at a greedy return of 150, into ``runs/ablation/<arm>/seed<k>``. Prints, per
arm, how many seeds solved, the median env steps, and the median greedy return at the end
(the best possible is 150).
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from _runs import print_sgemm, print_table, run_training, save_rows

RUNS = Path(__file__).resolve().parents[1] / "runs" / "ablation"

GAMMA = {"gamma": 0.9}
CUT = {"trial_end_terminal": True}
SYNC = {"target_sync_steps": 100, "target_sync_episodes": 0}
ARMS = {
    "paper": {},
    "+ gamma 0.9": GAMMA,
    "+ trial-end cut": CUT,
    "+ sync every 100 steps": SYNC,
    "+ gamma 0.9 + cut": {**GAMMA, **CUT},
    "+ gamma 0.9 + sync": {**GAMMA, **SYNC},
    "+ cut + sync": {**CUT, **SYNC},
    "+ all three (= default)": {**GAMMA, **CUT, **SYNC},
}


def slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name).strip("-").replace("--", "-")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--cap", type=int, default=30_000)
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (steps, not seconds, are compared)")
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the rows as JSON to FILE")
    args = p.parse_args()
    jobs = [(arm, seed) for arm in ARMS for seed in range(args.seeds)]

    def one(job):
        arm, seed = job
        row = run_training(
            RUNS / slug(arm) / f"seed{seed}",
            "paper",
            seed=seed,
            episodes=100_000,
            stop_at_return=150.0,
            stop_at_steps_ratio=None,  # the question here is whether it sorts at all
            max_env_steps=args.cap,
            **ARMS[arm],
        )
        print(f"{arm:26} seed {seed}: greedy {row['greedy_return']:6.1f} after {row['env_steps']} steps", flush=True)
        return {**row, "arm": arm, "seed": seed}

    with ThreadPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(one, jobs))
    table = []
    for arm in ARMS:
        rs = [r for r in rows if r["arm"] == arm]
        table.append(
            [
                arm,
                sum(r["solved_env_steps"] is not None for r in rs),
                f"{statistics.median(r['env_steps'] for r in rs):.0f}",
                f"{statistics.median(r['greedy_return'] for r in rs):.1f}",
            ]
        )
    print_table(
        ["arm (from the paper preset)", f"solved (of {args.seeds})", "median env steps", "median final greedy return"],
        table,
    )
    save_rows(args.save, rows)


if __name__ == "__main__":
    main()
    print_sgemm()
