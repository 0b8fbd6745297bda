"""The pixel twin of long_run.py: what a 300k-step pixel run writes to disk, and its peak memory.

    python benchmarks/pixel_long_run.py [--env-steps 300000] [--save FILE]

A pixel run that learns takes hours here, so the twin runs in two parts, each a child process
training ``shapesort/ShapeSortPixels-v0`` with the default preset:

1. **Pace.** The real learner for ``--pace-steps`` env steps: its env steps per second of
   training, once it updates (from metrics.csv), give how many env steps a run plays between
   two of the default's checkpoints (``checkpoint_seconds``, 10 s).
2. **Disk.** ``--env-steps`` env steps with the same buffer, envs and checkpoints, but no
   gradient updates (``learning_starts`` past the end), checkpointing every that many env
   steps instead of every 10 s: the checkpoints and the buffer rows it writes are those of the
   learning run, which plays far slower. It reads what the child wrote from /proc/PID/io
   (every checkpoint, segment, metrics row and model) and samples its resident memory.

It prints those beside the targets: at most 3x the final buffer's bytes written in all, and a
peak RSS of at most the buffer's bytes + 500 MB. For scale it also prints what the same run
would have written had every checkpoint held the buffer's filled rows, as checkpoints did
before the rows moved into append-only segments.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

from _runs import print_table, rss_mb, sgemm_gflops

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "pixel_long_run"
ENV = "shapesort/ShapeSortPixels-v0"
TARGET_WRITES = 3.0
TARGET_OVER_BUFFER_MB = 500

_PACE = r"""
import json, sys
from shapesort.training.config import TrainConfig
from shapesort.train import train
train(TrainConfig.from_preset("default", **json.loads(sys.argv[1])))
"""

_DISK = r"""
import json, sys
import shapesort.training.run as run_mod
from shapesort.training.config import TrainConfig
from shapesort.train import train
every = int(sys.argv[2])
seen = {"checkpoints": 0, "inline_bytes": 0, "last": 0, "run": None}
real_finish, real_checkpoint = run_mod.TrainingRun.finish_round, run_mod.TrainingRun.checkpoint

def finish_round(self, played, *, checkpoint=False):
    seen["run"] = self
    real_finish(self, played, checkpoint=checkpoint)

def checkpoint(self):
    seen["checkpoints"] += 1
    seen["last"] = self.env_steps
    buffer = self.buffer  # what a checkpoint that held the filled rows would have written of them
    seen["inline_bytes"] += sum(getattr(buffer, name)[: buffer.size].nbytes for name in buffer._fields)
    real_checkpoint(self)

run_mod.TrainingRun.finish_round, run_mod.TrainingRun.checkpoint = finish_round, checkpoint
# every `every` env steps, as the learning run's 10 s come round, instead of every 10 s
run_mod.checkpoint_due = lambda since, write, interval: seen["run"].env_steps - seen["last"] >= every
r = train(TrainConfig.from_preset("default", **json.loads(sys.argv[1])))
buffer = seen["run"].buffer
io = dict(line.split(": ") for line in open("/proc/self/io").read().splitlines())
print(json.dumps({"env_steps": r.env_steps, "seconds": r.wall_seconds, "checkpoints": seen["checkpoints"],
                  "inline_bytes": seen["inline_bytes"], "write_bytes": int(io["write_bytes"]),
                  "buffer_bytes": sum(getattr(buffer, name).nbytes for name in buffer._fields),
                  "capacity": buffer.capacity, "added": buffer.added}))
"""


def child(code: str, *args: str) -> tuple[str, float]:
    """Run ``code`` in a fresh process; its stdout and its peak RSS, sampled every half second."""
    proc = subprocess.Popen([sys.executable, "-c", code, *args], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    peak = [0.0]

    def sample() -> None:
        while proc.poll() is None:
            peak[0] = max(peak[0], rss_mb(proc.pid) or 0.0)
            time.sleep(0.5)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    out, _ = proc.communicate()
    sampler.join()
    if proc.returncode != 0:
        raise SystemExit(f"the child run failed ({proc.returncode})")
    return out, peak[0]


def pace(steps: int, interval: float) -> tuple[float, int]:
    """The learner's env steps per training second once it updates, and the steps per checkpoint."""
    folder = RUNS / "pace"
    shutil.rmtree(folder, ignore_errors=True)
    config = {"env": ENV, "seed": 0, "checkpoint_dir": str(folder), "progress": False, "episodes": 10**6,
              "max_env_steps": steps, "stop_at_return": None}  # fmt: skip
    child(_PACE, json.dumps(config))
    with open(folder / "metrics.csv", newline="") as fh:
        rows = [(int(r["env_steps"]), float(r["time"])) for r in csv.DictReader(fh)]
    start = next(row for row in rows if row[0] >= steps // 4)  # well past the first update
    rate = (rows[-1][0] - start[0]) / (rows[-1][1] - start[1])
    return rate, max(1, round(rate * interval))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-steps", type=int, default=300_000)
    p.add_argument("--pace-steps", type=int, default=4_000)
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the figures as JSON")
    args = p.parse_args()
    from shapesort.training.config import TrainConfig

    interval = TrainConfig().checkpoint_seconds
    rate, every = pace(args.pace_steps, interval)
    folder = RUNS / "disk"
    shutil.rmtree(folder, ignore_errors=True)
    config = {"env": ENV, "seed": 0, "checkpoint_dir": str(folder), "progress": False, "episodes": 10**7,
              "max_env_steps": args.env_steps, "stop_at_return": None, "learning_starts": 10**12}  # fmt: skip
    out, peak = child(_DISK, json.dumps(config), str(every))
    m = json.loads(out.strip().splitlines()[-1])
    segments = sum(f.stat().st_size for f in (folder / "buffer").glob("*"))
    m.update(rate=rate, every=every, interval=interval, peak_rss_mb=peak, segments_bytes=segments,
             checkpoint_bytes=(folder / "checkpoint.pt").stat().st_size)  # fmt: skip
    mb, buffer_mb = 2**20, m["buffer_bytes"] / 2**20
    written, inline = m["write_bytes"] / m["buffer_bytes"], m["inline_bytes"] / m["buffer_bytes"]
    over = peak - buffer_mb
    rows = [
        [f"the learner's pace (updating, {args.pace_steps:,}-step run)", f"{rate:,.0f} env steps/s"],
        [f"env steps between checkpoints (its {interval:g} s)", f"{every:,}"],
        ["env steps, checkpoints", f"{m['env_steps']:,}, {m['checkpoints']:,}"],
        [f"the final buffer ({m['capacity']:,} transitions)", f"{buffer_mb:,.0f} MB"],
        ["bytes written, whole run",
         f"{m['write_bytes'] / mb:,.0f} MB: {written:.2f}x the buffer (target <= {TARGET_WRITES:g}x)"],
        ["had each checkpoint held the filled rows", f"{m['inline_bytes'] / mb:,.0f} MB: {inline:.1f}x"],
        ["replay segments on disk at the end", f"{segments / mb:,.0f} MB"],
        ["checkpoint.pt at the end", f"{m['checkpoint_bytes'] / mb:.1f} MB"],
        ["peak RSS", f"{peak:,.0f} MB: {over:,.0f} MB over the buffer (target <= {TARGET_OVER_BUFFER_MB})"],
        ["this machine's single-thread sgemm", f"{sgemm_gflops():.0f} GFLOP/s"],
    ]  # fmt: skip
    print(f"python benchmarks/pixel_long_run.py --env-steps {args.env_steps}: {ENV}, the default preset")
    print_table(["figure", "value"], rows)
    if args.save is not None:
        args.save.write_text(json.dumps(m, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
