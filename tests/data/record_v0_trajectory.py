"""Record the digests that pin ShapeSort-v0's behaviour (tests/data/v0_trajectory.json).

Run once, on the code before the env family landed: ``python tests/data/record_v0_trajectory.py
> tests/data/v0_trajectory.json``. test_env_family replays the same actions and compares.
"""

from __future__ import annotations

import hashlib
import json
import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym
import numpy as np

import shapesort  # noqa: F401  (registers the ids)

STEPS = 600
FRAME_EVERY = 20


def actions(seed: int) -> list[int]:
    rng = np.random.default_rng(1234 + seed)
    return [int(a) for a in rng.choice(3, size=STEPS, p=[0.4, 0.4, 0.2])]


def trajectory(seed: int) -> dict:
    env = gym.make("shapesort/ShapeSort-v0", render_mode="rgb_array")
    obs_hash, info_hash, frame_hash = hashlib.sha256(), hashlib.sha256(), hashlib.sha256()

    def seen(obs: np.ndarray, info: dict) -> None:
        obs_hash.update(obs.tobytes())
        info_hash.update(json.dumps(info, sort_keys=True).encode())

    rewards: list[float] = []
    ends: list[list] = []
    seen(*env.reset(seed=seed))
    frame_hash.update(env.render().tobytes())
    for t, action in enumerate(actions(seed)):
        obs, reward, terminated, truncated, info = env.step(action)
        seen(obs, info)
        rewards.append(float(reward))
        if t % FRAME_EVERY == 0:
            frame_hash.update(env.render().tobytes())
        if terminated or truncated:
            ends.append([t, bool(terminated), bool(truncated)])
            seen(*env.reset())
    env.close()
    return {
        "seed": seed,
        "obs_sha256": obs_hash.hexdigest(),
        "info_sha256": info_hash.hexdigest(),
        "frame_sha256": frame_hash.hexdigest(),
        "rewards": rewards,
        "episode_ends": ends,
    }


if __name__ == "__main__":
    print(json.dumps({"trajectories": [trajectory(seed) for seed in (0, 1, 2)]}))
