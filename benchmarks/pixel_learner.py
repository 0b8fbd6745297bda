"""The DQN on pixels: what one update costs, what a frame buffer weighs, and the ladder's pixel seeds.

    python benchmarks/pixel_learner.py [--ladder FILE] [--save FILE]

Measures, on ShapeSortPixels-v0's 64x64 RGB frames: the CNN's Double DQN update at batch 64
(median of 5 repeats of 30 updates) against the MLP's on vector observations, in the same
process; the bytes a transition takes in the buffer; and the size and write time of the first
checkpoint of a buffer that holds 10k and 50k frame transitions (random bytes: the worst case).
Then it tables the difficulty ladder's pixel rows against the learner issue's target, at least
3 of 5 seeds at 90% of the best return within 300k env steps: the default learner, trained by
``benchmarks/ladder.py`` into ``runs/ladder/ShapeSortPixels-v0/default`` (``--ladder``: the
ladder's saved rows, docs/data/ladder.json by default).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _runs import print_table, save_rows, sgemm_gflops  # noqa: E402  (run as a script folder)
from ladder import NEAR_BEST, PIXELS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FRAME = (64, 64, 3)
TARGET_STEPS = 300_000
TARGET_SEEDS = 3  # of 5


def update_ms(obs_shape: tuple[int, ...], repeats: int = 5, updates: int = 30) -> float:
    from shapesort.agent import DoubleDQNAgent
    from shapesort.common.replay import ReplayBuffer

    torch.set_num_threads(1)
    agent = DoubleDQNAgent(obs_shape=obs_shape, seed=0)
    buffer = ReplayBuffer(capacity=1_000, obs_shape=obs_shape, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(1_000):
        obs = rng.integers(0, 256, obs_shape, dtype=np.uint8) if len(obs_shape) == 3 else rng.random(obs_shape)
        buffer.add(obs, int(rng.integers(3)), float(rng.normal()), obs, False, False, 0.9)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(updates):
            agent.update(buffer.sample(64))
        times.append((time.perf_counter() - start) / updates * 1e3)
    return statistics.median(times)


def checkpoint_cost(transitions: int) -> tuple[float, float]:
    """(MB, seconds) of the first checkpoint of a full frame buffer, which writes every row as
    replay segments, fsynced; the frames are random bytes, so nothing compresses (the worst
    case: a run's later checkpoints write only the rows added since the one before)."""
    from shapesort.common.replay import ReplayBuffer
    from shapesort.files.checkpoint import atomic_save
    from shapesort.files.segments import ReplaySegments

    buffer = ReplayBuffer(capacity=transitions, obs_shape=FRAME, seed=0)
    rng = np.random.default_rng(0)
    for rows in (buffer.obs, buffer.next_obs):
        for start in range(0, transitions, 1000):
            rows[start : start + 1000] = rng.integers(0, 256, rows[start : start + 1000].shape, dtype=np.uint8)
    buffer.size = buffer.added = transitions
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        atomic_save({"buffer": ReplaySegments(Path(folder)).save(buffer)}, Path(folder) / "checkpoint.pt")
        seconds = time.perf_counter() - start
        return sum(f.stat().st_size for f in Path(folder).rglob("*") if f.is_file()) / 1e6, seconds


def seed_rows(rows: list[dict]) -> tuple[list[list], int]:
    """The ladder's pixel runs, a row per seed, and how many reached 90% of the best return
    within the target's env steps."""
    out, reached = [], 0
    for r in sorted(rows, key=lambda r: r["seed"]):
        near = r.get("env_steps_to_near_best")
        reached += near is not None and near <= TARGET_STEPS
        out.append([
            r["seed"], f"{near:,}" if near is not None else "-",
            f"{r['solved_env_steps']:,}" if r.get("solved_env_steps") is not None else "-",
            f"{r['env_steps']:,}", f"{r['train_seconds']:.0f}", f"{r['greedy_return']:.1f} of {r['best_possible']:g}",
            f"{r['heldout_all_correct']:.2f}", f"{r['peak_rss_mb']:,.0f}",
        ])  # fmt: skip
    return out, reached


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ladder", type=Path, default=ROOT / "docs" / "data" / "ladder.json", metavar="FILE",
                   help="the ladder's saved rows, whose pixel runs are tabled")  # fmt: skip
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the figures as JSON to FILE")
    args = p.parse_args()
    cnn, mlp = update_ms(FRAME), update_ms((10,))
    per_transition = 2 * int(np.prod(FRAME)) + 8 + 4 * 4  # obs and next_obs uint8, then the scalars
    costs = {n: checkpoint_cost(n) for n in (10_000, 50_000)}
    print(f"CNN update: {cnn:.1f} ms; MLP update: {mlp:.2f} ms ({cnn / mlp:.0f}x), same process, batch 64")
    rows = [
        ["CNN update, batch 64 (median of 5)", f"{cnn:.1f} ms"],
        ["MLP update on vectors, same process", f"{mlp:.2f} ms"],
        ["bytes a frame transition takes", f"{per_transition:,}"],
        *([f"first checkpoint of {n:,} random frame transitions", f"{mb:,.0f} MB, written in {s:.1f} s"]
          for n, (mb, s) in costs.items()),
        ["this machine's single-thread sgemm", f"{sgemm_gflops():.0f} GFLOP/s"],
        ["300k env steps at the default's update every 2: updates alone",
         f"{TARGET_STEPS / 2 * cnn / 1e3 / 60:.0f} min a seed"],
    ]  # fmt: skip
    print_table(["figure", "measured"], rows)
    ladder = [r for r in json.loads(args.ladder.read_text()) if r["variant"] == PIXELS and r["learner"] == "default"]
    runs, reached = seed_rows(ladder)
    headers = ["seed", f"env steps to {NEAR_BEST:.0%} of the best", "env steps to solve", "env steps to the stop",
               "seconds", "final greedy return", "held-out all-correct rate", "peak RSS (MB)"]  # fmt: skip
    print("The ladder's pixel runs (the default learner), seed by seed:")
    print_table(headers, runs, blank=False)
    print(
        f"{reached} of {len(ladder)} seeds reached {NEAR_BEST:.0%} of the best greedy return within "
        f"{TARGET_STEPS:,} env steps (the target: {TARGET_SEEDS} of 5)."
    )
    figures = {"cnn_update_ms": cnn, "mlp_update_ms": mlp, "bytes_per_transition": per_transition,
               "checkpoints": {str(n): c for n, c in costs.items()}, "seeds_near_best": reached}  # fmt: skip
    save_rows(args.save, [figures])


if __name__ == "__main__":
    main()
