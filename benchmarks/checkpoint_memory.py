"""Peak memory of checkpointing a full frame replay buffer, against the buffer's own bytes.

    python benchmarks/checkpoint_memory.py [--frames 50000] [--save FILE]

Fills a ``ReplayBuffer`` of 64x64x3 frames (the pixel default's 50k) with random bytes, so that
every page is resident and nothing compresses, then writes it as a run's first checkpoint does
(every row as replay segments, then ``checkpoint.pt`` with the rest of the buffer's state), in
a fresh process. It prints the buffer's bytes, the process's peak RSS before and after the
write, and what the write added, beside the target: peak RSS at most the buffer's bytes +
500 MB. A state_dict that copied the filled rows added a second buffer.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from shapesort.common.replay import ReplayBuffer
from shapesort.files.checkpoint import atomic_save
from shapesort.files.segments import ReplaySegments

TARGET_OVER_BUFFER_MB = 500


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def measure(frames: int) -> dict[str, float]:
    buffer = ReplayBuffer(capacity=frames, obs_shape=(64, 64, 3), seed=0)
    rng = np.random.default_rng(0)
    for field in (buffer.obs, buffer.next_obs):
        for start in range(0, frames, 1000):  # in slices: no second buffer-sized array
            field[start : start + 1000] = rng.integers(0, 256, field[start : start + 1000].shape, dtype=np.uint8)
    buffer.size, buffer.pos, buffer.added = frames, 0, frames
    buffer_mb = sum(getattr(buffer, name).nbytes for name in buffer._fields) / 2**20
    before = peak_rss_mb()
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        atomic_save({"buffer": ReplaySegments(Path(folder)).save(buffer)}, Path(folder) / "checkpoint.pt")
        seconds = time.perf_counter() - start
        file_mb = sum(f.stat().st_size for f in Path(folder).rglob("*") if f.is_file()) / 2**20
    after = peak_rss_mb()
    return {"frames": frames, "buffer_mb": buffer_mb, "peak_rss_before_mb": before, "peak_rss_after_mb": after,
            "write_added_mb": after - before, "file_mb": file_mb, "write_seconds": seconds}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=50_000)
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the figures as JSON")
    args = p.parse_args()
    m = measure(args.frames)
    over = m["peak_rss_after_mb"] - m["buffer_mb"]
    print(f"| {args.frames:,} frames of 64x64x3 | MB |")
    print("|---|---|")
    print(f"| the buffer's arrays | {m['buffer_mb']:,.0f} |")
    print(f"| peak RSS before the checkpoint | {m['peak_rss_before_mb']:,.0f} |")
    print(f"| peak RSS after it | {m['peak_rss_after_mb']:,.0f} |")
    print(f"| added by the write | {m['write_added_mb']:,.0f} |")
    print(f"| peak RSS over the buffer | {over:,.0f} (target <= {TARGET_OVER_BUFFER_MB}) |")
    print(f"| checkpoint.pt and its segments | {m['file_mb']:,.0f} ({m['write_seconds']:.1f} s to write) |")
    if args.save is not None:
        args.save.write_text(json.dumps(m, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
