"""Time to solve: wall seconds and env steps until the preset's stop (the default: a greedy
return of 150 and paths within 1.05x the shortest).

    python benchmarks/time_to_solve.py [--seeds 10] [--presets default paper] [--paper-cap 50000]

Each (preset, seed) trains in a fresh process, one after another (at the command's own torch
threads: ``--threads auto``, so 2 on a machine with two cores), into
``runs/time_to_solve/<preset>/seed<k>``, and stops at a greedy return of 150 (and, for the
default, greedy paths within ``--stop-at-steps-ratio`` of the shortest) or at the cap
(``--paper-cap`` env steps for the paper preset, ``--default-cap`` for the default). Prints
one row per run and the medians; unsolved runs count as the cap (so a median is a lower
bound when half or more are unsolved). The metrics.csv files are the learning curves that
``benchmarks/results.py`` plots. ``--save FILE`` saves the rows.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from _runs import print_table, run_training, save_rows, sgemm_line  # noqa: E402  (run as a script folder)

RUNS = Path(__file__).resolve().parents[1] / "runs" / "time_to_solve"


def measure(preset: str, seeds: list[int], cap: int) -> list[dict]:
    rows = []
    for seed in seeds:
        row = run_training(
            RUNS / preset / f"seed{seed}",
            preset,
            threads=None,
            seed=seed,
            episodes=100_000,
            stop_at_return=150.0,
            max_env_steps=cap,
        )  # threads=None: the command's own count, as a user's run has it
        row.update(preset=preset, seed=seed, cap=cap)
        rows.append(row)
        solved = row["stopped_by"] == "target"
        print(
            f"{preset:8} seed {seed}: {'solved' if solved else 'NOT solved'} at "
            f"{row['env_steps']} env steps, {row['train_seconds']:.1f} s, greedy {row['greedy_return']:.1f}, "
            f"peak RSS {row['peak_rss_mb']:.0f} MB",
            flush=True,
        )
    return rows


def summarize(rows: list[dict]) -> dict:
    solved = [r for r in rows if r["stopped_by"] == "target"]
    return {
        "runs": len(rows),
        "solved": len(solved),
        "median_seconds": statistics.median(r["train_seconds"] for r in rows),
        "median_command_seconds": statistics.median(r["process_seconds"] for r in rows),
        "median_greedy_steps": statistics.median(r.get("greedy_steps") or float("inf") for r in rows),
        "median_env_steps": statistics.median(r["env_steps"] for r in rows),
        "median_final_greedy": statistics.median(r["greedy_return"] for r in rows),
        "max_peak_rss_mb": max(r["peak_rss_mb"] for r in rows),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--presets", nargs="+", default=["default", "paper"])
    p.add_argument("--default-cap", type=int, default=100_000)
    p.add_argument("--paper-cap", type=int, default=50_000)
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the rows as JSON to FILE")
    p.add_argument(
        "--from-json",
        type=Path,
        nargs="+",
        default=None,
        help="print the table of rows saved by earlier --save runs instead of training",
    )
    args = p.parse_args()
    all_rows = []
    if args.from_json:
        for path in args.from_json:
            all_rows += json.loads(path.read_text())
        args.presets = list(dict.fromkeys(r["preset"] for r in all_rows))
        for r in all_rows:
            print(
                f"{r['preset']:8} seed {r['seed']}: {'solved' if r['solved_env_steps'] else 'NOT solved'} at "
                f"{r['env_steps']} env steps, {r['train_seconds']:.1f} s, greedy {r['greedy_return']:.1f}"
            )
    for preset in [] if args.from_json else args.presets:
        cap = args.paper_cap if preset == "paper" else args.default_cap
        all_rows += measure(preset, list(range(args.seeds)), cap)
    table = []
    for preset in args.presets:
        s = summarize([r for r in all_rows if r["preset"] == preset])
        # with half or more unsolved, the median is a run stopped at its cap: a lower bound
        bound = "> " if 2 * s["solved"] <= s["runs"] else ""
        table.append(
            [
                preset,
                f"{s['solved']}/{s['runs']}",
                f"{bound}{s['median_seconds']:.1f}",
                f"{bound}{s['median_command_seconds']:.1f}",
                f"{bound}{s['median_env_steps']:.0f}",
                f"{s['median_final_greedy']:.1f}",
                f"{s['median_greedy_steps']:.2f}" if s["median_greedy_steps"] < float("inf") else "-",
                f"{s['max_peak_rss_mb']:.0f} MB",
            ]
        )
    headers = ["preset", "stopped at target", "median train s", "median command s", "median env steps",
               "median final greedy", "median greedy steps a trial", "peak RSS"]  # fmt: skip
    print_table(headers, table)
    print(sgemm_line(all_rows))  # the pace each run recorded as it ended
    save_rows(args.save, all_rows)


if __name__ == "__main__":
    main()
