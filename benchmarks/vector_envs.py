"""How --num-envs K changes wall time (and env steps) to a greedy return of 150.

    python benchmarks/vector_envs.py [--ks 1 2 4 8] [--seeds 3] [--cap 60000]

With K envs, each batched step feeds K transitions and makes one update (updates_per_step
counts vector steps, as in SB3, and every run here updates at every step it can,
``--update-every 1``), so K trades updates per transition for wall time. Each (K, seed) trains
in a fresh process into runs/vector_envs/k<K>/seed<s>.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from _runs import print_table, run_training, save_rows, sgemm_line

RUNS = Path(__file__).resolve().parents[1] / "runs" / "vector_envs"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ks", type=int, nargs="+", default=[1, 2, 4, 8])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--cap", type=int, default=60_000)
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the rows as JSON to FILE")
    args = p.parse_args()
    rows = []
    for k in args.ks:
        for seed in range(args.seeds):
            settings = dict(
                seed=seed, num_envs=k, update_every=1, episodes=100_000, stop_at_return=150.0, max_env_steps=args.cap
            )
            row = {**run_training(RUNS / f"k{k}" / f"seed{seed}", "default", **settings), "k": k}
            rows.append(row)
            solved = "solved" if row["solved_env_steps"] else "NOT solved"
            print(f"K={k} seed {seed}: {solved} after {row['env_steps']} env steps, {row['train_seconds']:.1f} s")
    table = []
    for k in args.ks:
        rs = [r for r in rows if r["k"] == k]
        steps = statistics.median(r["env_steps"] for r in rs)
        table.append(
            [
                k,
                sum(r["solved_env_steps"] is not None for r in rs),
                f"{statistics.median(r['train_seconds'] for r in rs):.1f}",
                f"{steps:.0f}",
                f"~{steps / k:.0f}",
            ]
        )
    print_table(
        ["--num-envs", f"solved (of {args.seeds})", "median s to 150", "median env steps", "median updates"], table
    )
    print(sgemm_line(rows))  # the pace each run recorded as it ended
    save_rows(args.save, rows)


if __name__ == "__main__":
    main()
