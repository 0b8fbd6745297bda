"""Start-up: how soon ``shapesort-train`` answers --help, and how soon its first episode starts.

    python benchmarks/startup.py [--repeats 5]

Each repeat launches a fresh process. The first episode starts right after the episode-0
checkpoint is written, so its appearance on disk marks the moment (polled every millisecond).
Prints the medians and each repeat.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _runs import print_sgemm  # noqa: E402  (run as a script folder)


def help_seconds() -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "shapesort", "train", "--help"], capture_output=True, check=True)
    return time.perf_counter() - start


def first_episode_seconds() -> float:
    with tempfile.TemporaryDirectory() as folder:
        argv = [sys.executable, "-m", "shapesort", "train", "--episodes", "1", "--checkpoint-dir", folder,
                "--no-progress", "--device", "cpu"]  # fmt: skip
        start = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        marker = Path(folder) / "checkpoint.pt"
        while not marker.exists():
            if proc.poll() is not None and not marker.exists():
                raise SystemExit("training exited before its first episode")
            time.sleep(0.001)
        seconds = time.perf_counter() - start
        proc.wait()
        return seconds


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    helps = [help_seconds() for _ in range(args.repeats)]
    firsts = [first_episode_seconds() for _ in range(args.repeats)]
    print("| launch to | median s | runs |")
    print("|---|---|---|")
    for label, values in (("`shapesort-train --help` answered", helps), ("the first episode starts", firsts)):
        print(f"| {label} | {statistics.median(values):.2f} | {', '.join(f'{v:.2f}' for v in values)} |")


if __name__ == "__main__":
    main()
    print_sgemm()
