"""Raw env step rate, next to Gymnasium's CartPole-v1 in the same run; rgb_array frames/s.

    python benchmarks/env_speed.py [--steps 200000] [--repeats 5]

Both envs are stepped unwrapped (the class itself, no checker wrappers; shapesort's applies its
own time limit, CartPole's none) with the same pre-drawn random actions, resetting when an
episode ends; and then once more through ``gym.make`` with its default wrappers (CartPole's
``TimeLimit`` among them). The two envs alternate in short blocks, and the ratio
is the median of the per-block ratios, so the machine's drift between blocks cancels. Prints
medians over the repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
from _runs import print_sgemm  # noqa: E402  (run as a script folder)

import shapesort
from shapesort import ShapeSortEnv


def steps_per_second(env, actions) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def frames_per_second(n: int) -> float:
    env = ShapeSortEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.render()  # first frame builds the static background
    start = time.perf_counter()
    for i in range(n):
        env.step(i % 2)
        env.render()
    return n / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=50_000, help="steps per block")
    p.add_argument("--repeats", type=int, default=15, help="blocks of each env")
    p.add_argument("--frames", type=int, default=300)
    args = p.parse_args()
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    rng = np.random.default_rng(0)
    actions3 = rng.integers(0, 3, size=args.steps)
    actions2 = actions3 % 2
    rows = {"shapesort": [], "cartpole": [], "shapesort (gym.make)": [], "cartpole (gym.make)": [], "fps": []}
    for _ in range(args.repeats):
        rows["shapesort"].append(steps_per_second(ShapeSortEnv(), actions3))
        rows["cartpole"].append(steps_per_second(CartPoleEnv(), actions2))
        rows["shapesort (gym.make)"].append(steps_per_second(gym.make(shapesort.ENV_ID), actions3))
        rows["cartpole (gym.make)"].append(steps_per_second(gym.make("CartPole-v1"), actions2))
        rows["fps"].append(frames_per_second(args.frames))
    med = {k: statistics.median(v) for k, v in rows.items()}
    ratio = lambda a, b: statistics.median(x / y for x, y in zip(rows[a], rows[b]))  # noqa: E731
    print(f"{args.steps} random steps per block, {args.repeats} blocks of each, alternating; medians")
    print("| env | steps/s | ratio to CartPole-v1 (median of per-block ratios) |")
    print("|---|---|---|")
    print(f"| ShapeSortEnv (unwrapped) | {med['shapesort']:,.0f} | {ratio('shapesort', 'cartpole'):.2f}x |")
    print(f"| CartPoleEnv (unwrapped) | {med['cartpole']:,.0f} | 1.00x |")
    print(
        f"| ShapeSort-v0 (gym.make) | {med['shapesort (gym.make)']:,.0f} | "
        f"{ratio('shapesort (gym.make)', 'cartpole (gym.make)'):.2f}x |"
    )
    print(f"| CartPole-v1 (gym.make) | {med['cartpole (gym.make)']:,.0f} | 1.00x |")
    print(f"rgb_array: {med['fps']:,.0f} frames/s (step + render, {args.frames} frames per run)")


if __name__ == "__main__":
    main()
    print_sgemm()
