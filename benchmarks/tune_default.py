"""Which learner settings reach the default's stop (greedy return 150, paths within 1.05x the
shortest) in the least wall time: the sweep behind the default preset.

    python benchmarks/tune_default.py [--seeds 5] [--cap 60000] [--arms NAME ...] [--save FILE]
    python benchmarks/tune_default.py --from-json FILE [FILE ...]   # the table of saved runs

Each arm changes BASE's learner values (never the network or the env's rules)
and trains ``--seeds`` seeds, one fresh process each, one after another so that timings do not
compete, into runs/tune_default/<arm>/seed<k>. An unsolved run counts as its cap. Prints, per
arm, the seeds that stopped at the target, the median env steps and train seconds to stop (and
the seconds over the seeds that every arm ran), the slowest seed's seconds, and the
median final greedy steps per trial.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from _runs import print_table, run_training, save_rows, sgemm_line

RUNS = Path(__file__).resolve().parents[1] / "runs" / "tune_default"

#: The values the arms change: the default preset as it was when this sweep ran (lr 2e-3 annealed
#: tenfold over 150k env steps, epsilon x0.95 per episode, batch 64, a target sync every 100 env
#: steps) with an update every env step. The sweep chose ``update every 2``, the default now.
BASE = {"update_every": 1}
ARMS: dict[str, dict] = {
    "update every step": {},
    "0.1.0's lr and eps": {"lr": 1e-3, "eps_decay": 0.98},
    "lr 1e-3": {"lr": 1e-3},
    "lr 3e-3": {"lr": 3e-3},
    "eps x0.98": {"eps_decay": 0.98},
    "eps x0.9": {"eps_decay": 0.9},
    "batch 32": {"batch_size": 32},
    "batch 128": {"batch_size": 128},
    "sync 50": {"target_sync_steps": 50},
    "sync 200": {"target_sync_steps": 200},
    "update every 2": {"update_every": 2},
    "lr 3e-3, update every 2": {"lr": 3e-3, "update_every": 2},
    "eps x0.9, update every 2": {"eps_decay": 0.9, "update_every": 2},
    # a second round, from the default with an update every 2: fewer updates still, and the
    # fastest sync of the first round beside it
    "update every 4": {"update_every": 4},
    "sync 50, update every 2": {"target_sync_steps": 50, "update_every": 2},
    "sync 50, update every 4": {"target_sync_steps": 50, "update_every": 4},
}
BASE_ARM = "update every step"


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
            settings = {**BASE, **ARMS[arm]}
            row = run_training(folder, "default", seed=seed, episodes=100_000, max_env_steps=args.cap, **settings)
            row.update(arm=arm, seed=seed)
            rows.append(row)
            print(
                f"{arm:22} seed {seed}: {row['stopped_by']:13} after {row['env_steps']:6} env steps, "
                f"{row['train_seconds']:5.1f} s, {steps_text(row['greedy_steps'])} steps a trial",
                flush=True,
            )
    # the seeds every arm ran, whose medians compare arms of different seed counts fairly
    common = set.intersection(*({r["seed"] for r in rows if r["arm"] == arm} for arm in args.arms))
    table = []
    for arm in args.arms:
        rs = [r for r in rows if r["arm"] == arm]
        table.append([
            arm,
            f"{sum(r['stopped_by'] == 'target' for r in rs)}/{len(rs)}",
            f"{statistics.median(r['env_steps'] for r in rs):.0f}",
            f"{statistics.median(r['train_seconds'] for r in rs):.1f}",
            f"{statistics.median(r['train_seconds'] for r in rs if r['seed'] in common):.1f}",
            f"{max(r['train_seconds'] for r in rs):.1f}",
            steps_text(statistics.median(r["greedy_steps"] or float("inf") for r in rs)),
        ])  # fmt: skip
    seeds = f"seeds {min(common)}-{max(common)}" if len(common) > 1 else f"seed {min(common)}"
    headers = ["arm", "stopped at target", "median env steps", "median train s", f"median train s, {seeds}",
               "slowest seed's train s", "median steps a trial"]  # fmt: skip
    print_table(headers, table)
    print(fastest(rows))
    print(sgemm_line(rows))
    save_rows(args.save, rows)


def fastest(rows: list[dict]) -> str:
    """A line naming the arm, of those whose every seed stopped at the target, that took the
    least median train seconds, beside BASE_ARM's."""
    seconds = {}
    for arm in dict.fromkeys(r["arm"] for r in rows):
        rs = [r for r in rows if r["arm"] == arm]
        if all(r["stopped_by"] == "target" for r in rs):
            seconds[arm] = statistics.median(r["train_seconds"] for r in rs)
    if not seconds:
        return "No arm stopped at the target on every seed."
    best = min(seconds, key=seconds.__getitem__)
    line = f"Of the arms that stopped at the target on every seed, {best!r} took the least median train time, "
    if BASE_ARM in seconds:
        return line + f"{seconds[best]:.1f} s; {BASE_ARM!r} took {seconds[BASE_ARM]:.1f} s."
    ran = any(r["arm"] == BASE_ARM for r in rows)
    return line + f"{seconds[best]:.1f} s; {BASE_ARM!r} {'missed the target on a seed' if ran else 'did not run'}."


if __name__ == "__main__":
    main()
