"""The DQN on pixels: what one update costs, what a frame buffer weighs, and a short run.

    python benchmarks/pixel_learner.py [--steps 20000] [--save FILE]

Measures, on ShapeSortPixels-v0's 64x64 RGB frames: the CNN's Double DQN update at batch 64
(median of 5 repeats of 30 updates) against the MLP's on vector observations, in the same
process; the bytes a transition takes in the buffer; the size and write time of a checkpoint
whose buffer holds 10k and 50k frame transitions; and, from those, the hours that the learner
issue's target budget (300k env steps, one update a step) would take here. Then one seed
trains ``--steps`` env steps with an update every 4 steps (SB3's DQN default for Atari), and
its greedy curve is kept in ``runs/pixel_learner``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _runs import print_table, run_training, save_rows  # noqa: E402  (run as a script folder)

ROOT = Path(__file__).resolve().parents[1]
FRAME = (64, 64, 3)
TARGET_STEPS = 300_000


def update_ms(obs_shape: tuple[int, ...], repeats: int = 5, updates: int = 30) -> float:
    from shapesort.agent import DoubleDQNAgent
    from shapesort.replay import ReplayBuffer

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
    """(MB, seconds) of an atomic, fsynced checkpoint-style write of a full frame buffer."""
    from shapesort.checkpoint import atomic_save
    from shapesort.replay import ReplayBuffer

    buffer = ReplayBuffer(capacity=transitions, obs_shape=FRAME, seed=0)
    buffer.obs[:] = 7
    buffer.next_obs[:] = 9
    buffer.size = transitions
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "checkpoint.pt"
        start = time.perf_counter()
        atomic_save({"buffer": buffer.state_dict()}, path)
        seconds = time.perf_counter() - start
        return path.stat().st_size / 1e6, seconds


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20_000, help="env steps of the short pixel run")
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the figures as JSON to FILE")
    args = p.parse_args()
    cnn, mlp = update_ms(FRAME), update_ms((10,))
    per_transition = 2 * int(np.prod(FRAME)) + 8 + 4 * 4  # obs and next_obs uint8, then the scalars
    costs = {n: checkpoint_cost(n) for n in (10_000, 50_000)}
    print(f"CNN update: {cnn:.1f} ms; MLP update: {mlp:.2f} ms ({cnn / mlp:.0f}x), same process, batch 64")
    full = 50_000 * per_transition / 1e9
    print(f"a frame transition in the buffer: {per_transition:,} bytes; 50k transitions: {full:.2f} GB")
    hours = TARGET_STEPS * cnn / 1e3 / 3600
    print(f"300k env steps with an update each: {hours:.1f} h of updates alone, per seed")
    run = run_training(
        ROOT / "runs" / "pixel_learner" / "seed0",
        env="shapesort/ShapeSortPixels-v0",
        seed=0,
        episodes=100_000,
        max_env_steps=args.steps,
        update_every=4,
        buffer_size=20_000,
    )
    writes = [
        [f"checkpoint with {n:,} frame transitions", f"{mb:,.0f} MB, written in {s:.1f} s"]
        for n, (mb, s) in costs.items()
    ]
    short = f"{run['train_seconds']:.0f} s, greedy return {run['greedy_return']:.1f} of 150"
    rows = [
        ["CNN update, batch 64 (median of 5)", f"{cnn:.1f} ms"],
        ["MLP update on vectors, same process", f"{mlp:.2f} ms"],
        ["bytes a frame transition takes", f"{per_transition:,}"],
        *writes,
        ["300k env steps, one update a step: updates alone", f"{hours:.1f} h a seed"],
        [f"short run: {run['env_steps']:,} env steps, update every 4", short],
        ["its peak RSS (buffer of 20k frames)", f"{run['peak_rss_mb']:.0f} MB"],
    ]  # fmt: skip
    print_table(["figure", "measured"], rows)
    save_rows(args.save, [{"cnn_update_ms": cnn, "mlp_update_ms": mlp, "bytes_per_transition": per_transition,
                           "checkpoints": {str(n): c for n, c in costs.items()}, "short_run": run}])  # fmt: skip


if __name__ == "__main__":
    main()
