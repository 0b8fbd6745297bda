"""Run one training in a fresh Python process and return what it did, with its peak memory.

A fresh process per run keeps runs independent (no warm caches, one torch thread) and lets
the peak resident memory of the whole run be read from the OS.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

_CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from shapesort.config import TrainConfig
from shapesort.trainer import train
cfg = TrainConfig.from_preset(**json.loads(sys.argv[1]))
r = train(cfg)
print(json.dumps({
    "episodes": r.episodes, "env_steps": r.env_steps, "greedy_return": r.greedy_return,
    "best_return": r.best_return, "greedy_steps": r.greedy_steps, "solved_episode": r.solved_episode,
    "solved_env_steps": r.solved_env_steps, "train_seconds": r.wall_seconds,
    "process_seconds": time.perf_counter() - t0, "stopped_by": r.stopped_by,
    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
}))
"""


def run_training(folder: Path, preset: str = "default", **overrides) -> dict:
    """Train with ``preset`` and ``overrides`` into ``folder`` (fresh); returns the result dict."""
    args = {
        "preset": preset,
        "checkpoint_dir": str(folder),
        "fresh": True,
        "progress": False,
        "device": "cpu",
        **overrides,
    }
    out = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(args)], capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"training failed ({args}):\n{out.stderr[-2000:]}")
    return {**json.loads(out.stdout.strip().splitlines()[-1]), "folder": str(folder), **overrides}


def print_table(headers: list[str], rows: list[list]) -> None:
    """A markdown table after a blank line (the per-run log above it stays separate)."""
    print("\n| " + " | ".join(headers) + " |")
    print("|" + "---|" * len(headers))
    for row in rows:
        print("| " + " | ".join(str(cell) for cell in row) + " |")


def save_rows(path: Path | None, rows: list[dict]) -> None:
    """Keep the per-run rows as JSON, for tables and plots made later without rerunning."""
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(rows, indent=1))
