"""Soak: a million random steps through ShapeSort-v0, with memory at the start and the end.

    python benchmarks/soak.py [--steps 1000000] [--render-every 0]

Prints the resident memory (RSS) and the Python heap (tracemalloc) before and after, and the
step rate. A leak shows as growth between the checkpoints.
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np
from _runs import print_sgemm  # noqa: E402  (run as a script folder)

import shapesort


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--render-every", type=int, default=0, help="draw an rgb_array frame every N steps (0: never)")
    args = p.parse_args()
    env = shapesort.make_env(render_mode="rgb_array" if args.render_every else None)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 3, size=args.steps)
    env.reset(seed=0)
    tracemalloc.start()
    checkpoints = []
    start = time.perf_counter()
    episodes = 0
    for i, action in enumerate(actions):
        if i % (args.steps // 4) == 0:
            checkpoints.append((i, rss_mb(), tracemalloc.get_traced_memory()[0] / 2**20))
        _, _, terminated, truncated, _ = env.step(int(action))
        if args.render_every and i % args.render_every == 0:
            env.render()
        if terminated or truncated:
            env.reset()
            episodes += 1
    elapsed = time.perf_counter() - start
    checkpoints.append((args.steps, rss_mb(), tracemalloc.get_traced_memory()[0] / 2**20))
    env.close()
    print(
        f"{args.steps} steps, {episodes} episodes, {elapsed:.1f} s "
        f"({args.steps / elapsed:,.0f} steps/s with tracemalloc on)"
    )
    print("step        RSS MB   Python heap MB")
    for step, rss, heap in checkpoints:
        print(f"{step:>9}  {rss:8.1f}  {heap:14.2f}")
    growth = checkpoints[-1][1] - checkpoints[1][1]
    print(f"RSS growth after warm-up: {growth:+.1f} MB")


if __name__ == "__main__":
    main()
    print_sgemm()
