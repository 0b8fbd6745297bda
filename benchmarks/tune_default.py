"""Which learner settings reach the default's stop (greedy return 150, paths within 1.05x the
shortest) in the least wall time: the sweep behind the default preset.

    python benchmarks/tune_default.py [--seeds 5] [--cap 60000] [--arms NAME ...] [--save FILE]
    python benchmarks/tune_default.py --from-json FILE [FILE ...]   # the table of saved runs

Each arm changes the default preset's learner values (never the network or the env's rules)
and trains ``--seeds`` seeds, one fresh process each, one after another so that timings do not
compete, into runs/tune_default/<arm>/seed<k>. An unsolved run counts as its cap. Prints, per
arm, the seeds that stopped at the target, the median env steps and train seconds to stop, and
the median final greedy steps per trial.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from _runs import print_table, run_training, save_rows

RUNS = Path(__file__).resolve().parents[1] / "runs" / "tune_default"

ARMS: dict[str, dict] = {
    "0.1.0 default": {"lr": 1e-3, "eps_decay": 0.98, "batch_size": 64, "target_sync_steps": 100},
    "lr 2e-3": {"lr": 2e-3},
    "lr 3e-3": {"lr": 3e-3},
    "eps x0.95": {"eps_decay": 0.95},
    "batch 32": {"batch_size": 32},
    "sync 50": {"target_sync_steps": 50},
    "lr 2e-3, eps x0.95": {"lr": 2e-3, "eps_decay": 0.95},
    "lr 2e-3, batch 32": {"lr": 2e-3, "batch_size": 32},
    "update every 2": {"update_every": 2},
    "lr 3e-3, update every 2": {"lr": 3e-3, "update_every": 2},
    "lr 3e-3, sync 50": {"lr": 3e-3, "target_sync_steps": 50},
    "lr 3e-3, eps x0.95": {"lr": 3e-3, "eps_decay": 0.95},
    "lr 2e-3, eps x0.95, update every 2": {"lr": 2e-3, "eps_decay": 0.95, "update_every": 2},
}


def steps_text(steps: float | None) -> str:
    """Greedy steps per trial; None (JSON's null) or infinite while a trial loops."""
    return "loops" if steps is None or steps == float("inf") else f"{steps:.2f}"


def slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name).strip("-")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--cap", type=int, default=60_000)
    p.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS), metavar="ARM")
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the rows as JSON to FILE")
    p.add_argument("--from-json", type=Path, nargs="+", default=None, metavar="FILE",
                   help="print the table of rows saved by earlier --save runs instead of training")  # fmt: skip
    args = p.parse_args()
    rows = [row for path in args.from_json or [] for row in json.loads(path.read_text())]
    if args.from_json:
        args.arms = [arm for arm in ARMS if any(r["arm"] == arm for r in rows)]
    for arm in [] if args.from_json else args.arms:
        for seed in range(args.seeds):
            folder = RUNS / slug(arm) / f"seed{seed}"
            row = run_training(folder, "default", seed=seed, episodes=100_000, max_env_steps=args.cap, **ARMS[arm])
            row.update(arm=arm, seed=seed)
            rows.append(row)
            print(
                f"{arm:22} seed {seed}: {row['stopped_by']:13} after {row['env_steps']:6} env steps, "
                f"{row['train_seconds']:5.1f} s, {steps_text(row['greedy_steps'])} steps a trial",
                flush=True,
            )
    table = []
    for arm in args.arms:
        rs = [r for r in rows if r["arm"] == arm]
        table.append([
            arm,
            f"{sum(r['stopped_by'] == 'target' for r in rs)}/{len(rs)}",
            f"{statistics.median(r['env_steps'] for r in rs):.0f}",
            f"{statistics.median(r['train_seconds'] for r in rs):.1f}",
            steps_text(statistics.median(r["greedy_steps"] or float("inf") for r in rs)),
        ])  # fmt: skip
    print_table(["arm", "stopped at target", "median env steps", "median train s", "median steps a trial"], table)
    save_rows(args.save, rows)


if __name__ == "__main__":
    main()
