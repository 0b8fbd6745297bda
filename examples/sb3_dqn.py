"""Train Stable-Baselines3's DQN on shapesort/ShapeSort-v0, unchanged, and score it with
shapesort's evaluator.

    pip install 'shapesort[sb3]'
    python examples/sb3_dqn.py [--timesteps 100000] [--seed 0]

SB3's DQN is plain DQN (not Double); it gets the paper's network and the values of
shapesort's default preset that apply to it. Its own `learn()` bootstraps across trial ends,
since SB3 knows nothing of them, so expect it to learn more slowly than shapesort-train.
"""

from __future__ import annotations

import argparse

import numpy as np

import shapesort
from shapesort.cli.eval import format_report
from shapesort.evaluate import evaluate

#: shapesort's default-preset values that apply to SB3's DQN, with the paper's network.
SB3_DQN_SETTINGS = dict(
    learning_rate=2e-3,
    buffer_size=50_000,
    learning_starts=64,
    batch_size=64,
    gamma=0.9,
    train_freq=1,
    gradient_steps=1,
    target_update_interval=100,
    exploration_fraction=0.3,
    exploration_final_eps=0.05,
    policy_kwargs={"net_arch": [256, 256]},
)


def sb3_dqn(env, seed: int = 0, **overrides):
    """SB3's DQN on ``env`` with SB3_DQN_SETTINGS (``overrides`` on top), on the CPU."""
    from stable_baselines3 import DQN

    return DQN("MlpPolicy", env, **{**SB3_DQN_SETTINGS, **overrides}, seed=seed, device="cpu", verbose=0)


def train_sb3(timesteps: int, seed: int = 0):
    model = sb3_dqn(shapesort.make_env(), seed=seed)
    model.learn(total_timesteps=timesteps)
    return model


def sb3_policy(model):
    """Adapt an SB3 model to the evaluator's interface: a batch of observations -> actions."""

    def policy(obs: np.ndarray) -> np.ndarray:
        actions, _ = model.predict(obs, deterministic=True)
        return np.asarray(actions).reshape(-1)

    return policy


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=100, help="greedy evaluation episodes")
    args = p.parse_args()
    model = train_sb3(args.timesteps, args.seed)
    metrics = evaluate(sb3_policy(model), episodes=args.episodes)
    print(format_report(metrics, model=f"SB3 DQN, {args.timesteps} steps"))


if __name__ == "__main__":
    main()
