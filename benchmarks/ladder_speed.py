"""The ladder's time to solve against the learner as the speed round began, in one run on one machine.

    python benchmarks/ladder_speed.py [--seeds 5] [--jobs 2] [--save FILE]
    python benchmarks/ladder_speed.py --from-json FILE      # table saved rows

Trains the plain command's learner (``shapesort-train --env ID`` with no other flag) on v0, 6,
Size, Texture and Pixels, seed by seed, with two versions of shapesort: this checkout's and the one
before the speed round's first change (commit 83db354; its ``src/`` is exported with ``git
archive`` and run through the same interpreter, so the two differ only in shapesort's code). Each
version runs the id a user of it would pick: 83db354 the -v0 ids, this checkout the -v1 of 6, Size
and Texture, which superseded them with the bit of the trial's drops so far in the observation.
The same task, rewards and dynamics; what the -v1 buys shows in the env steps' ratio. Rows saved
before the -v1 ids, both versions on the -v0 ids, table the same way. A run
stops at the rung's best greedy return with paths within 1.05x the shortest, or at the rung's cap.
The two versions' runs of one (rung, seed) start side by side, ``--jobs`` processes at a time with
one torch thread each, so that a machine whose pace drifts weighs on both alike.

Per rung it gives each version's seeds solved, median env steps and median train seconds to the
stop, and splits the seconds' ratio into what sample efficiency bought (the env steps' ratio) and
what speed bought (the seconds per env step's ratio). The figure is the sum over rungs of the
median seconds, today's over the earlier version's; the target is at most 0.5x. The queue and
continuous actions join no ratio: the earlier version solved neither (its ladder rows), so there
is no time of its to divide by; ``benchmarks/whole_ladder.py`` tables today's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from _runs import add_rows_arguments, export_src, print_table, save_rows, saved_so_far, sgemm_line  # noqa: E402  (run as a script folder)
from ladder import run_seed  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "ladder_speed"
#: the last commit before the speed round's first change (the native vector env)
BEFORE = "83db354"
VERSIONS = ("before", "now")
#: (the id before, the id now, cap in env steps): the ladder's caps for these rungs
RUNGS = [
    ("ShapeSort-v0", "ShapeSort-v0", 150_000),
    ("ShapeSort6-v0", "ShapeSort6-v1", 150_000),
    ("ShapeSortSize-v0", "ShapeSortSize-v1", 150_000),
    ("ShapeSortTexture-v0", "ShapeSortTexture-v1", 400_000),
    ("ShapeSortPixels-v0", "ShapeSortPixels-v0", 300_000),
]
TARGET = 0.5


def train(variant: str, cap: int, seed: int, version: str, source: Path | None) -> dict:
    """One run of ``version`` (``source`` its exported ``src/``, None for this checkout's), as the
    ladder keeps its default's rows."""
    folder = RUNS / version / variant / f"seed{seed}"
    row = run_seed(variant, "default", {}, seed, cap, folder, (source, BEFORE) if source else None)
    row["version"] = version
    return row


def measure(seeds: int, jobs: int, save: Path | None) -> list[dict]:
    """Every (rung, seed, version) not yet in ``save``'s file, both versions of a (rung, seed) in
    turn; returns all the rows, saved after every run."""
    rows = saved_so_far(save)  # an interrupted comparison continues
    done = {(r["variant"], r["seed"], r["version"]) for r in rows}
    todo = [(variant, cap, s, version) for s in range(seeds) for before, now, cap in RUNGS
            for version, variant in zip(VERSIONS, (before, now)) if (variant, s, version) not in done]  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="shapesort_before_") as folder:
        sources = {"before": export_src(BEFORE, Path(folder)), "now": None}
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(train, v, cap, s, version, sources[version]) for v, cap, s, version in todo]
            for future in futures:
                rows.append(future.result())
                save_rows(save, rows)
    return rows


def table(rows: list[dict]) -> tuple[list[str], list[list], list[str]]:
    """Per rung: each version's seeds solved, median env steps and seconds to the stop, and the
    ratios; then the sums of the medians against the target."""
    out, sums, short = [], dict.fromkeys(VERSIONS, 0.0), []
    solved_sums = dict.fromkeys(VERSIONS, 0.0)  # over the rungs that both solved on every seed
    for before, now, _ in RUNGS:
        # the now rows of a comparison saved before the -v1 ids ran on the -v0 ids
        arm = {v: [r for r in rows if r["variant"] in (before, now) and r["version"] == v] for v in VERSIONS}
        ids = {r["variant"] for r in arm["now"]}
        if len(ids) > 1:  # a file of rows from before the -v1 ids, resumed after them
            raise SystemExit(f"the rows of this checkout on the {before} rung ran {' and '.join(sorted(ids))}")
        ran = ids.pop() if ids else before
        variant = before if ran == before else f"{before} / {ran.removeprefix('ShapeSort')}"
        if not all(arm.values()):
            continue
        steps = {v: statistics.median(r["env_steps"] for r in arm[v]) for v in VERSIONS}
        seconds = {v: statistics.median(r["train_seconds"] for r in arm[v]) for v in VERSIONS}
        solved = {v: f"{sum(r['stopped_by'] == 'target' for r in arm[v])}/{len(arm[v])}" for v in VERSIONS}
        unsolved = any(r["stopped_by"] != "target" for v in VERSIONS for r in arm[v])
        if unsolved:
            short.append(variant)
        for v in VERSIONS:
            sums[v] += seconds[v]
            solved_sums[v] += 0.0 if unsolved else seconds[v]
        steps_ratio = steps["now"] / steps["before"]
        seconds_ratio = seconds["now"] / seconds["before"]
        out.append([variant, solved["before"], f"{steps['before']:,.0f}", f"{seconds['before']:.1f}", solved["now"],
                    f"{steps['now']:,.0f}", f"{seconds['now']:.1f}", f"{steps_ratio:.2f}x",
                    f"{seconds_ratio / steps_ratio:.2f}x", f"{seconds_ratio:.2f}x"])  # fmt: skip
    headers = ["rung", "before: solved", "before: median env steps", "before: median s", "now: solved",
               "now: median env steps", "now: median s", "env steps now/before", "s per env step now/before",
               "s now/before"]  # fmt: skip
    lines = []
    if out:
        ratio = sums["now"] / sums["before"]
        verdict = "met" if ratio <= TARGET else "missed"
        lines.append(f"sum of the rungs' median seconds to the stop: now {sums['now']:.0f} s, before "
                     f"{sums['before']:.0f} s ({BEFORE}): {ratio:.2f}x "
                     f"(target <= {TARGET:.2f}x: {verdict})")  # fmt: skip
    if short and solved_sums["before"]:
        lines.append(f"a seed short of the stop counts at its cap, on {', '.join(short)}; over the rungs that both "
                     f"versions solved on every seed: now {solved_sums['now']:.0f} s, before "
                     f"{solved_sums['before']:.0f} s: {solved_sums['now'] / solved_sums['before']:.2f}x")  # fmt: skip
    return headers, out, lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--jobs", type=int, default=2, help="runs at a time, one torch thread each")
    add_rows_arguments(p)
    args = p.parse_args()
    if args.seeds < 1 or args.jobs < 1:
        p.error("--seeds and --jobs must be at least 1")
    rows = json.loads(args.from_json.read_text()) if args.from_json else measure(args.seeds, args.jobs, args.save)
    headers, out, lines = table(rows)
    print_table(headers, out)
    for line in [*lines, sgemm_line(rows)]:
        print(line)


if __name__ == "__main__":
    main()
