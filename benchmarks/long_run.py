"""A long-run soak: the paper preset's full 2,000 episodes (about 300k env steps), run once.

    python benchmarks/long_run.py [--episodes 2000]

Trains ``--preset paper`` into runs/long_run in a child process and records what must stay
bounded: the child's resident memory at the start and at the end (sampled every half second;
only the replay buffer may grow, until it is full), the bytes it wrote to disk (from
/proc/PID/io, so every checkpoint, metrics row and model write counts), and at the end the size
of checkpoint.pt and of the replay segments beside it, the time to write checkpoint.pt (the
median of five writes of the final state; the buffer's rows are in the segments, each written
once), and the size of metrics.csv.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _runs import rss_mb, sgemm_gflops

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "long_run"

_CHILD = r"""
import json, sys
from shapesort.training.config import TrainConfig
from shapesort.train import train
r = train(TrainConfig.from_preset("paper", **json.loads(sys.argv[1])))
io = dict(line.split(": ") for line in open("/proc/self/io").read().splitlines())
print(json.dumps({"episodes": r.episodes, "env_steps": r.env_steps, "seconds": r.wall_seconds,
                  "greedy_return": r.greedy_return, "write_bytes": int(io["write_bytes"])}))
"""


def checkpoint_write_seconds(folder: Path) -> float:
    from shapesort.files.checkpoint import read_checkpoint, write_checkpoint

    state = read_checkpoint(folder / "checkpoint.pt")
    times = []
    with tempfile.TemporaryDirectory(dir=folder) as scratch:
        for _ in range(5):
            start = time.perf_counter()
            write_checkpoint(Path(scratch), state)
            times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=2000)
    args = p.parse_args()
    shutil.rmtree(RUNS, ignore_errors=True)  # a fresh folder: its metrics.csv marks the start of training
    config = {"episodes": args.episodes, "checkpoint_dir": str(RUNS), "fresh": True, "progress": False, "threads": 1}
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, json.dumps(config)], stdout=subprocess.PIPE, text=True)
    samples: list[tuple[float, float]] = []  # (seconds since launch, RSS MB) once training runs
    launched = time.monotonic()
    while proc.poll() is None:
        rss = rss_mb(proc.pid)
        if rss is not None and (RUNS / "metrics.csv").exists():
            samples.append((time.monotonic() - launched, rss))
        time.sleep(0.5)
    out, _ = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"training failed with exit code {proc.returncode}")
    result = json.loads(out.strip().splitlines()[-1])
    ckpt = RUNS / "checkpoint.pt"
    segments = sum(f.stat().st_size for f in (RUNS / "buffer").glob("*"))
    rows = [
        ("episodes, env steps", f"{result['episodes']:,}, {result['env_steps']:,}"),
        ("training seconds", f"{result['seconds']:.0f}"),
        ("final greedy return (best 150)", f"{result['greedy_return']:.1f}"),
        ("RSS at the start (first sample)", f"{samples[0][1]:.0f} MB"),
        ("RSS at the end (last sample)", f"{samples[-1][1]:.0f} MB"),
        ("RSS peak", f"{max(s[1] for s in samples):.0f} MB"),
        ("bytes written to disk, whole run", f"{result['write_bytes'] / 2**20:,.0f} MB"),
        ("checkpoint.pt at the end", f"{ckpt.stat().st_size / 2**20:.1f} MB"),
        ("replay segments at the end (buffer/)", f"{segments / 2**20:.1f} MB"),
        ("one checkpoint.pt write at the end (median of 5)", f"{checkpoint_write_seconds(RUNS) * 1000:.0f} ms"),
        ("metrics.csv at the end", f"{(RUNS / 'metrics.csv').stat().st_size / 2**10:.0f} KB"),
        ("this machine's single-thread sgemm", f"{sgemm_gflops():.0f} GFLOP/s"),
    ]
    print(f"python benchmarks/long_run.py --episodes {args.episodes}: --preset paper, one run\n")
    print("| figure | value |")
    print("|---|---|")
    for name, value in rows:
        print(f"| {name} | {value} |")
    # memory over the run, in tenths: the buffer fills for the first 50k steps, then nothing grows
    step = max(1, len(samples) // 10)
    print("RSS over the run, from launch:")
    print("| seconds | RSS MB |\n|---|---|")
    for t, rss in samples[::step]:
        print(f"| {t:.0f} | {rss:.0f} |")


if __name__ == "__main__":
    main()
