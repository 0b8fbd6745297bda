"""Why SB3's PPO ran at about 170 env steps/s on ShapeSort-v0: its env steps/s under each setting.

    python benchmarks/ppo_speed.py [--steps 4096] [--repeats 3]

Each setting trains SB3's PPO for ``--steps`` env steps (two rollouts of 2,048) in this
process, the settings interleaved and repeated, and the median kept: the setting that
benchmarks/actor_critic.py used (the paper's 256x256 networks, one env, torch's default
threads), then one change at a time: one torch thread, SB3's default 64x64 networks, 8 envs
(``make_vec_env``, rl-zoo3's CartPole layout: 8 x 256 steps a rollout), no update epochs but
one (what the rollouts alone cost), and CartPole-v1 under the same settings as the env's
reference. Needs ``pip install -e ".[sb3]"``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from _runs import print_sgemm, print_table

import shapesort  # noqa: F401  (registers the ids)

V0 = "shapesort/ShapeSort-v0"
BIG = {"net_arch": [256, 256]}
#: name -> (env id, n_envs, PPO kwargs, torch threads or None for torch's default)
SETTINGS = {
    "as actor_critic.py ran it": (V0, 1, {"policy_kwargs": BIG}, None),
    "one torch thread": (V0, 1, {"policy_kwargs": BIG}, 1),
    "one thread, SB3's 64x64 nets": (V0, 1, {}, 1),
    "one thread, 64x64, 8 envs x 256 steps": (V0, 8, {"n_steps": 256}, 1),
    "one thread, 256x256, 1 epoch": (V0, 1, {"policy_kwargs": BIG, "n_epochs": 1}, 1),
    "CartPole-v1, one thread, 256x256": ("CartPole-v1", 1, {"policy_kwargs": BIG}, 1),
    "CartPole-v1, one thread, 64x64": ("CartPole-v1", 1, {}, 1),
}


def rate(env_id: str, n_envs: int, kwargs: dict, threads: int | None, steps: int) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    default_threads = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        env = make_vec_env(env_id, n_envs=n_envs, seed=0)
        model = PPO("MlpPolicy", env, gamma=0.9, ent_coef=0.01, seed=0, device="cpu", verbose=0, **kwargs)
        start = time.perf_counter()
        model.learn(total_timesteps=steps)
        return steps / (time.perf_counter() - start)
    finally:
        torch.set_num_threads(default_threads)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=4096)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    rates: dict[str, list[float]] = {name: [] for name in SETTINGS}
    for _ in range(args.repeats):
        for name, setting in SETTINGS.items():
            rates[name].append(rate(*setting, args.steps))
    median = {name: statistics.median(r) for name, r in rates.items()}
    base = median["as actor_critic.py ran it"]
    rows = [[name, f"{m:,.0f}", f"{m / base:.1f}x"] for name, m in median.items()]
    print(f"\nSB3 PPO, {args.steps:,} env steps a run, medians of {args.repeats} (torch's default: "
          f"{torch.get_num_threads()} threads)")  # fmt: skip
    print_table(["setting", "env steps/s", "ratio to as run"], rows, blank=False)
    print_sgemm()


if __name__ == "__main__":
    main()
