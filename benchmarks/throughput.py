"""Training throughput: env steps per second at one batch-64 update per env step.

    python benchmarks/throughput.py [--steps 6000] [--repeats 3]

Measured in one process, alternating, with one torch thread each:
- ceiling: one update alone of the default's network (a batch-64 sample from a full 50k buffer
  of real transitions, plus the Double DQN gradient step with the hand-derived backward pass),
  the most steps per second any loop with that update can reach; beside it, the same network
  through autograd, as shapesort 0.1.0 updated (0.1.0's network had no Fourier features);
- shapesort: the real training loop (``train()``): acting, env step, replay, the update, the
  target sync, a greedy evaluation after every round and an atomic checkpoint every 10 s;
- SB3: Stable-Baselines3's DQN with the same hidden layers (256-256) on the raw observation,
  batch, buffer, update ratio and target sync (needs ``pip install stable-baselines3``; skipped with a note otherwise).
Both learners run with a fixed epsilon of 0.05, so both pay for a forward pass on 95% of the
steps. Each repeat times the ceiling just before and just after the loop and keeps their mean.
Prints medians over the repeats, and the medians of the per-repeat ratios.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _runs import print_sgemm  # noqa: E402  (run as a script folder)

import shapesort
from shapesort.agent import DoubleDQNAgent
from shapesort.common.replay import ReplayBuffer
from shapesort.rules.task import task_of
from shapesort.train import train
from shapesort.training.config import TrainConfig


def filled_buffer() -> ReplayBuffer:
    """A full 50k buffer of real transitions, from random play: real rewards and trial ends.

    (An earlier version filled it with zero rewards, which drove the network's values and
    Adam's moments into subnormal floats and timed the CPU's slow path for them.)
    """
    buf = ReplayBuffer(capacity=50_000, seed=0)
    env = shapesort.make_env()
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    while len(buf) < buf.capacity:
        action = int(rng.integers(3))
        next_obs, reward, terminated, truncated, info = env.step(action)
        buf.add(obs, action, float(reward), next_obs, terminated or info["trial_end"], truncated, 0.9)
        obs = env.reset()[0] if terminated or truncated else next_obs
    return buf


def update_rate(buf: ReplayBuffer, n: int, *, autograd: bool) -> float:
    """Updates per second, sampling included: the most env steps per second at one update a step."""
    torch.manual_seed(0)
    default = TrainConfig()  # the default's network: the paper's MLP on Fourier features of the stage and x
    scalars = task_of(default.env).scalar_inputs
    agent = DoubleDQNAgent(
        seed=0, gamma=0.9, autograd=autograd, fourier=default.fourier_frequencies, fourier_inputs=scalars
    )
    for _ in range(200):
        agent.update(buf.sample(64))
    start = time.perf_counter()
    for _ in range(n):
        agent.update(buf.sample(64))
    return n / (time.perf_counter() - start)


def loop_config(n: int, folder: str) -> TrainConfig:
    """The default preset for ``n`` env steps at a fixed epsilon of 0.05, with no stop target,
    and an update every env step: the settings of SB3's DQN beside it, and of the update alone."""
    return TrainConfig(
        update_every=1,
        episodes=10**9,
        max_env_steps=n,
        stop_at_return=None,
        eps_start=0.05,
        eps_min=0.05,
        checkpoint_dir=folder,
        progress=False,
        device="cpu",
        threads=1,  # as SB3 beside it, and the update alone, run
        seed=0,
    )


def shapesort_loop(n: int) -> float:
    with tempfile.TemporaryDirectory() as folder:
        result = train(loop_config(n, folder))
        return result.env_steps / result.wall_seconds


def sb3_loop(n: int) -> float:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    from sb3_dqn import sb3_dqn  # the same settings as the example, at a fixed epsilon

    model = sb3_dqn(shapesort.make_env(), exploration_initial_eps=0.05, exploration_final_eps=0.05)
    start = time.perf_counter()
    model.learn(total_timesteps=n)
    return n / (time.perf_counter() - start)


def timing_args(doc: str, steps_help: str) -> argparse.Namespace:
    """``--steps`` and ``--repeats`` of a timing script, parsed, with torch on one thread."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--steps", type=int, default=6000, help=steps_help)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    return args


def main() -> None:
    args = timing_args(__doc__, "env steps per measured run")
    try:
        import stable_baselines3  # noqa: F401

        have_sb3 = True
    except ImportError:
        have_sb3 = False
        print("stable-baselines3 is not installed: pip install stable-baselines3 (SB3 column skipped)")
    torch.set_flush_denormal(True)  # as train() runs
    buf = filled_buffer()
    shapesort_loop(500)  # warm-up: imports and first-call costs
    results: dict[str, list[float]] = {"ceiling": [], "autograd": [], "shapesort": [], "sb3": []}
    for _ in range(args.repeats):
        # the ceiling on both sides of the loop, averaged: this machine's speed drifts by several
        # percent within a repeat, and a drift that is linear in time cancels
        before = update_rate(buf, args.steps // 2, autograd=False)
        results["shapesort"].append(shapesort_loop(args.steps))
        results["ceiling"].append((before + update_rate(buf, args.steps // 2, autograd=False)) / 2)
        results["autograd"].append(update_rate(buf, args.steps // 2, autograd=True))
        if have_sb3:
            results["sb3"].append(sb3_loop(args.steps))
    med = {k: statistics.median(v) for k, v in results.items() if v}
    print(f"torch {torch.__version__}, 1 thread, {args.steps} env steps per run, {args.repeats} runs each")
    rows = [
        ("update alone, hand-derived backward (the ceiling)", "ceiling"),
        ("update alone, autograd (as 0.1.0 updated)", "autograd"),
        ("shapesort train()", "shapesort"),
    ] + ([("SB3 DQN", "sb3")] if have_sb3 else [])
    print("| loop | steps/s (median) | runs |")
    print("|---|---|---|")
    for label, key in rows:
        print(f"| {label} | {med[key]:.0f} | {', '.join(f'{v:.0f}' for v in results[key])} |")
    # ratios of runs made next to each other, so that the machine's drift cancels
    ratio = lambda a, b: statistics.median(x / y for x, y in zip(results[a], results[b]))  # noqa: E731
    print(f"hand-derived / autograd update: {ratio('ceiling', 'autograd'):.2f}x (median of per-repeat ratios)")
    print(f"shapesort / ceiling: {ratio('shapesort', 'ceiling'):.1%} (median of per-repeat ratios)")
    if have_sb3:
        print(f"shapesort / SB3: {ratio('shapesort', 'sb3'):.2f}x (median of per-repeat ratios)")


if __name__ == "__main__":
    main()
    print_sgemm()
