"""The README's first command, whole, against shapesort 0.1.0's, on the same machine and seeds.

    python benchmarks/command_speed.py [--seeds 11,12,13] [--repeats 3] [--save FILE]
    python benchmarks/command_speed.py --from-json FILE      # table saved rows

Times ``shapesort-train --seed S`` from launch to exit (imports, training to its stop, the closing
plot and the interpreter's exit), each run in a fresh process and a fresh working folder, as a
user runs it. 0.1.0 is commit d6d4dc0: its ``src/`` is exported with ``git archive`` and run
through the same interpreter (the same torch), so the two differ only in shapesort's code. The
runs alternate, today's first on even repeats and 0.1.0's first on odd ones, so that a machine
that drifts within minutes weighs on both alike; each seed's ratio is the median of its paired
ratios, and the figure is the median over seeds. The target: at most 0.30x. Each version runs
at its own default torch threads, as typed: 0.1.0's 1, today's ``auto`` (2 on a two-core
machine; the speed issue allows both cores where runs stay repeatable). Each run's last line
says where it stopped, as the command printed it, and each row names its sitting and the last
commit that changed the ``src/`` that the sitting's "now" runs ran (with ``+`` where that tree
had uncommitted changes).
``--save`` onto a file that holds rows adds this run to them as another sitting, its repeats
numbered on from theirs.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _runs import (  # noqa: E402  (run as a script folder)
    add_rows_arguments,
    export_src,
    imported_from,
    print_table,
    save_rows,
    saved_so_far,
    seed_list,
    sgemm_gflops,
    sgemm_line,
    source_env,
)

ROOT = Path(__file__).resolve().parents[1]
RELEASE = "d6d4dc0"  # shapesort 0.1.0
TARGET = 0.30
#: 0.1.0's console script, ``shapesort-train = "shapesort.train:main"``, as its pyproject names it
OLD_ENTRY = "import sys; from shapesort.train import main; sys.argv[0] = 'shapesort-train'; sys.exit(main())"


def commands(old_src: Path, seed: int, extra: tuple[str, ...] = ()) -> dict[str, tuple[list[str], dict[str, str]]]:
    """Each version's command for ``seed`` (and ``extra`` flags) and its environment: today's
    console script, and 0.1.0's entry point with its ``src/`` first on the import path."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    script = shutil.which("shapesort-train", path=str(Path(sys.executable).parent)) or "shapesort-train"
    old_env = source_env(old_src)
    assert old_env is not None  # None stands for no source, and old_src is one
    return {
        "now": ([script, "--seed", str(seed), *extra], env),
        "0.1.0": ([sys.executable, "-c", OLD_ENTRY, "--seed", str(seed), *extra], old_env),
    }


def src_commit(env: dict[str, str]) -> str:
    """The last commit that changed the ``src/`` that ``import shapesort`` finds under ``env``
    (the "now" runs'), ``+`` where that tree differs from it: what the "now" rows measured."""
    src = Path(imported_from(env)).resolve().parent
    git = ["git", "-C", str(src)]
    commit = subprocess.run([*git, "log", "-1", "--format=%h", "--", "."], capture_output=True, text=True)
    if commit.returncode != 0 or not commit.stdout.strip():
        return "unknown (not a git checkout)"
    dirty = subprocess.run([*git, "status", "--porcelain", "--", "."], capture_output=True, text=True).stdout.strip()
    return commit.stdout.strip() + ("+" if dirty else "")


def timed(command: list[str], env: dict[str, str]) -> tuple[float, int, str]:
    """(wall seconds, exit code, last line of output) of one run in a fresh working folder."""
    with tempfile.TemporaryDirectory(prefix="command_speed_") as folder:
        start = time.perf_counter()
        done = subprocess.run(command, cwd=folder, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - start
    lines = (done.stdout + done.stderr).strip().splitlines()
    return seconds, done.returncode, lines[-1][-160:] if lines else ""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seed_list, default=[11, 12, 13], metavar="LIST")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument(
        "--episodes", type=int, default=None, help="a budget for both (a quick look; not the README's command)"
    )
    add_rows_arguments(p)
    args = p.parse_args()
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
        print_table(*ratio_table(rows, list(dict.fromkeys(r["seed"] for r in rows))))
        print(sittings_line(rows))
        print(sgemm_line(rows))
        return
    extra = () if args.episodes is None else ("--episodes", str(args.episodes))
    if args.repeats < 1:
        p.error("--repeats must be at least 1")
    earlier = saved_so_far(args.save)  # another sitting, where the file holds one already
    first = max((r["repeat"] for r in earlier), default=-1) + 1  # repeats stay distinct: ratio_table pairs by them
    sitting = max((r.get("sitting", 0) for r in earlier), default=-1) + 1
    rows = []
    with tempfile.TemporaryDirectory(prefix="shapesort_0.1.0_") as folder:
        old_src = export_src(RELEASE, Path(folder))
        src = src_commit(commands(old_src, args.seeds[0])["now"][1])
        for repeat in range(first, first + args.repeats):
            for seed in args.seeds:
                order = ["now", "0.1.0"] if repeat % 2 == 0 else ["0.1.0", "now"]
                versions = commands(old_src, seed, extra)
                for version in order:
                    seconds, code, last = timed(*versions[version])
                    rows.append({"version": version, "seed": seed, "repeat": repeat, "seconds": seconds,
                                 "exit_code": code, "last_line": last, "sgemm_gflops": sgemm_gflops(),
                                 "sitting": sitting, "src_commit": src})  # fmt: skip
                    print(f"{version:6} seed {seed} repeat {repeat}: {seconds:.1f} s, exit {code}: {last}", flush=True)
    rows = earlier + rows
    save_rows(args.save, rows)
    print_table(*ratio_table(rows, list(dict.fromkeys(r["seed"] for r in rows))))
    print(sittings_line(rows))
    print(sgemm_line(rows))


def sittings_line(rows: list[dict]) -> str:
    """How many sittings the rows come from, and which ``src/`` each measured."""
    sittings: dict[int, set[str]] = {}
    for r in rows:  # rows from before the fields were recorded: the first sitting, its src unknown
        sittings.setdefault(r.get("sitting", 0), set()).add(r.get("src_commit", ""))

    def named(commits: set[str]) -> str:
        known = sorted(c for c in commits if c)
        parts = [f"src at {', '.join(known)}"] if known else []
        return ", ".join(parts + (["src not recorded"] if "" in commits else []))

    each = "; ".join(f"{n}: {named(commits)}" for n, commits in sorted(sittings.items()))
    return f"{len(sittings)} sitting{'s' if len(sittings) > 1 else ''} of alternating pairs ({each})"


def ratio_table(rows: list[dict], seeds: list[int]) -> tuple[list[str], list[list]]:
    """Per seed: each version's median seconds and the median of the paired ratios; then the
    median ratio over seeds against the target."""
    table, ratios = [], []
    for seed in seeds:
        runs = {v: {r["repeat"]: r["seconds"] for r in rows if r["seed"] == seed and r["version"] == v}
                for v in ("now", "0.1.0")}  # fmt: skip
        paired = [runs["now"][k] / runs["0.1.0"][k] for k in sorted(set(runs["now"]) & set(runs["0.1.0"]))]
        if not paired:
            continue
        ratios.append(statistics.median(paired))
        old, now = runs["0.1.0"].values(), runs["now"].values()
        table.append([seed, f"{statistics.median(old):.1f}", f"{statistics.median(now):.1f}", f"{ratios[-1]:.2f}x",
                      len(paired), f"{min(old):.1f}-{max(old):.1f}", f"{min(now):.1f}-{max(now):.1f}"])  # fmt: skip
    if ratios:
        median = statistics.median(ratios)
        verdict = "met" if median <= TARGET else "missed"
        table.append(["median", "", "", f"{median:.2f}x (target <= {TARGET:.2f}x: {verdict})", "", "", ""])
    headers = ["seed", "0.1.0 s (median)", "now s (median)", "now / 0.1.0 (median of paired)", "pairs",
               "0.1.0 s (range)", "now s (range)"]  # fmt: skip
    return headers, table


if __name__ == "__main__":
    main()
