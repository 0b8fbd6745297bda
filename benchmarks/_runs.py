"""Run one ``shapesort-train`` in a fresh Python process and return what it did, with its peak memory.

A fresh process per run keeps runs independent (no warm caches, one torch thread unless asked), times the
whole command as a user runs it, and lets the peak resident memory be read from the OS.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

_CHILD = r"""
import json, resource, sys
from shapesort.cli.train import main
code = main(sys.argv[1:])
print(json.dumps({"exit_code": code, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def to_flags(settings: dict) -> list[str]:
    """shapesort-train flags for TrainConfig fields: ``{"lr": 0.002, "fresh": True}`` -> flags."""
    flags = []
    for name, value in settings.items():
        flag = "--" + name.replace("_", "-")
        if isinstance(value, bool):
            flags.append(flag if value else "--no-" + name.replace("_", "-"))
        else:
            flags += [flag, "none" if value is None else json.dumps(value) if isinstance(value, dict) else str(value)]
    return flags


#: The repository this benchmark runs from: a frozen clone's own, whose runs/ may link to another's.
ROOT = Path(__file__).resolve().parents[1]
_NUMBER = r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?"
#: a list of numbers as ``json.dumps(indent=...)`` lays it out, one a line: the line breaks keep
#: it from matching text inside a string, where JSON writes a newline as ``\n``
_NUMBER_LIST = re.compile(rf"\[\n\s*{_NUMBER}(?:,\n\s*{_NUMBER})*\n\s*\]")
#: The fields of a run's row that name its files.
PATH_FIELDS = ("checkpoint_dir", "model_path", "curve", "folder")


def from_root(path: str) -> str:
    """``path`` relative to the repository, where it lies under it (as written, links not
    followed): a row saved from a frozen clone whose runs/ links here then reads the same here."""
    try:
        return str(Path(os.path.abspath(path)).relative_to(ROOT))
    except ValueError:
        return path


def at_root(path: str) -> Path:
    """A row's path as a file to open: a relative one is under the repository (from_root)."""
    return Path(path) if Path(path).is_absolute() else ROOT / path


def run_training(
    folder: Path, preset: str = "default", source: Path | None = None, threads: int | None = 1, **overrides
) -> dict:
    """``shapesort-train --json`` with ``preset`` and ``overrides`` into ``folder`` (fresh), in a fresh
    process: the whole command, start-up and the final plot included. Returns its JSON summary
    with ``process_seconds`` (launch to exit) and ``peak_rss_mb``, its file paths relative to the
    repository where they lie under it (``at_root`` opens them). With ``source`` (an exported
    ``src/``, see export_src) that version of shapesort runs instead of the installed one.
    ``threads``: torch's, one by default, so that runs side by side do not share a core and
    every version runs as many (None: the command's own default, as a user runs it)."""
    settings = {"preset": preset, "checkpoint_dir": str(folder), "fresh": True, "progress": False, "device": "cpu",
                **({} if threads is None else {"threads": threads}), **overrides}  # fmt: skip
    start = time.perf_counter()
    command = [sys.executable, "-c", _CHILD, *to_flags(settings), "--json"]
    out = subprocess.run(command, capture_output=True, text=True, env=source_env(source))
    seconds = time.perf_counter() - start
    lines = out.stdout.strip().splitlines()
    if out.returncode != 0 or len(lines) < 2 or json.loads(lines[-1])["exit_code"] != 0:
        raise RuntimeError(f"training failed ({settings}):\n{out.stderr[-2000:]}")
    result = json.loads(lines[-2])
    result["train_seconds"] = result.pop("wall_seconds")
    row = {**result, **json.loads(lines[-1]), "process_seconds": seconds, "folder": str(folder), **overrides}
    row.update((key, from_root(row[key])) for key in PATH_FIELDS if isinstance(row.get(key), str))
    return {**row, "sgemm_gflops": sgemm_gflops()}  # the machine's pace as the run ended: see sgemm_line


def export_src(commit: str, into: Path) -> Path:
    """``commit``'s ``src/`` under ``into``, from this repository's history: its import path. Exits
    where a child given it (source_env) would import shapesort from anywhere else."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "src"], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    source = into / "src"
    where = imported_from(source_env(source))
    if not where.startswith(str(source)):
        sys.exit(f"{commit}'s runs would import shapesort from {where}, not from {source}")
    return source


def source_env(source: Path | None) -> dict[str, str] | None:
    """The environment in which a child imports shapesort from ``source`` first (None: this one's).
    The same interpreter and torch run it, so two versions differ only in shapesort's code."""
    if source is None:
        return None
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return {**env, "PYTHONPATH": str(source)}


def imported_from(env: dict[str, str] | None) -> str:
    """Where ``import shapesort`` resolves under ``env``: the check that an exported version runs as itself."""
    probe = [sys.executable, "-c", "import shapesort; print(shapesort.__file__)"]
    return subprocess.run(probe, env=env, capture_output=True, text=True, check=True).stdout.strip()


def sgemm_gflops() -> float:
    """This machine's single-thread float32 matrix-multiply speed, in GFLOP/s (the median of 5 runs of
    20 products of 1024x1024 matrices): timings from machines that differ are compared through it."""
    import statistics

    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
        a @ b
        rates = []
        for _ in range(5):
            start = time.perf_counter()
            for _ in range(20):
                a @ b
            rates.append(2 * 1024**3 * 20 / (time.perf_counter() - start) / 1e9)
        return statistics.median(rates)
    finally:
        torch.set_num_threads(threads)


def sgemm_line(rows: list[dict]) -> str:
    """The machine's pace beside a table of saved runs: the median single-thread sgemm that the
    rows recorded as they ran. Rows from before it was recorded are counted apart."""
    import statistics

    paces = [r["sgemm_gflops"] for r in rows if r.get("sgemm_gflops")]
    if not paces:
        return "single-thread sgemm as these runs ran: not recorded (they ran before it was)"
    older = len(rows) - len(paces)
    rest = f"; the other {older} of {len(rows)} ran before it was recorded" if older else ""
    median = statistics.median(paces)
    return f"single-thread sgemm as these runs ran: median {median:.0f} GFLOP/s over {len(paces)} runs{rest}"


def print_sgemm() -> None:
    """The machine's pace, as the last line of a timing benchmark's output (the block that
    docs/results.md shows): its timings compare with another machine's through it."""
    print(f"this machine's single-thread sgemm: {sgemm_gflops():.0f} GFLOP/s")


def rss_mb(pid: int) -> float | None:
    """The resident memory of process ``pid`` now, in MiB (None once it has exited)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def print_table(headers: list[str], rows: list[list], *, blank: bool = True) -> None:
    """A markdown table after a blank line (the per-run log above it stays separate); with
    ``blank=False`` it goes on the block above, whose tables docs/results.md shows."""
    print(("\n" if blank else "") + "| " + " | ".join(headers) + " |")
    print("|" + "---|" * len(headers))
    for row in rows:
        print("| " + " | ".join(str(cell) for cell in row) + " |")


def seed_list(text: str) -> list[int]:
    """``--only-seeds``' value: comma-separated seeds, in order ("9,8,7")."""
    return [int(x) for x in text.split(",")]


def steps_to_stop(row: dict) -> int:
    """The env steps a ladder run took to its stop, or its cap where it did not reach it."""
    return int(row["env_steps"]) if row["stopped_by"] == "target" else int(row["cap"])


def add_rows_arguments(p: argparse.ArgumentParser) -> None:
    """``--save FILE`` and ``--from-json FILE``, as every benchmark that keeps its runs takes them."""
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the rows as JSON to FILE")
    p.add_argument("--from-json", type=Path, default=None, help="table the rows of an earlier --save instead")


def saved_so_far(save: Path | None) -> list[dict]:
    """The rows already in ``--save``'s file (none where it does not exist): an interrupted run
    goes on from them, and runs none of them again."""
    return json.loads(save.read_text()) if save is not None and save.exists() else []


def save_rows(path: Path | None, rows: list[dict]) -> None:
    """Keep the per-run rows as JSON, for tables and plots made later without rerunning."""
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(rows, indent=1)
        # a list of numbers (a run's curve) on one line: one number a line would triple the file
        path.write_text(_NUMBER_LIST.sub(lambda m: re.sub(r"\s+", "", m[0]).replace(",", ", "), text))
