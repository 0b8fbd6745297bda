"""Steps per second of the native vector env, beside Gymnasium's CartPoleVectorEnv and SyncVectorEnv.

    python benchmarks/native_vector.py [--repeats 5] [--seconds 1.0]

Random actions (a fixed stream), autoresets included, in one process, one after another, each
measurement repeated and the median kept: the native env, as ``gym.make_vec(id, n)`` builds it, against
``gym.make_vec(..., vectorization_mode="sync")`` of the same id, against as many single envs
stepped in a Python loop (as ``shapesort-train --num-envs`` steps its envs), and against
``CartPole-v1``'s native vector env at the same number of envs; and the pixel id's native vector env against one
pixel env stepped alone (``gym.make``), in frames per second. Ratios are within this run, and
the machine's single-thread sgemm is printed beside them.

At 4,096 envs it also times what surrounds the target: the arrays a step hands back, copied
fresh from a real step's without the rules that compute them (what any env with this info dict
pays), and a policy's forward over the 4,096 observations, as CleanRL's ``ppo.py`` makes one a
step (its agent's two 64x64 tanh networks, a categorical sample, log-probabilities and
entropy, at one torch thread): the env step's share of a rollout step.

The cases above share one process, whose C heap earlier cases have grown. So v0 at 4,096 envs is
timed once more in fresh processes, each with nothing else in it, beside ``CartPoleVectorEnv``
in the same way: the step time and the page faults a step, with the native env as it is and with
its heap keeping (``keep_freed_heap``) turned off, which is what a loop that only steps paid
before it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
from _runs import print_table, sgemm_gflops

import shapesort  # noqa: F401  (registers the ids)
from shapesort.vector import ShapeSortVectorEnv

V0, PIXELS = "shapesort/ShapeSort-v0", "shapesort/ShapeSortPixels-v0"
#: The envs of the target, and of the table of what bounds a step there.
TARGET_ENVS = 4096


def built_by_make_vec(env_id: str, n: int) -> ShapeSortVectorEnv:
    """``gym.make_vec``'s default for a shapesort id: the native env (its ``vector_entry_point``)."""
    envs = gym.make_vec(env_id, n)
    assert isinstance(envs, ShapeSortVectorEnv), f"gym.make_vec({env_id!r}) built {type(envs).__name__}"
    return envs


def vector_rate(envs: gym.vector.VectorEnv, seconds: float) -> float:
    """Sub-env steps per second over about ``seconds`` of stepping (after a reset)."""
    envs.reset(seed=0)
    actions = [envs.action_space.sample() for _ in range(64)]
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        for a in actions[:8]:
            envs.step(a)
        steps += 8
        actions.append(actions.pop(0))
    return steps * envs.num_envs / elapsed


def single_rate(env: gym.Env, seconds: float) -> float:
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 3, size=4096).tolist()
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        for a in actions[:256]:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += 256
        actions.append(actions.pop(0))
    return steps / elapsed


class SingleEnvLoop:
    """n single envs (``gym.make``, no env checker) stepped one by one in a Python loop, each reset
    when it ends: what ``shapesort-train --num-envs n`` does with its envs."""

    def __init__(self, env_id: str, n: int) -> None:
        self.envs = [gym.make(env_id, disable_env_checker=True) for _ in range(n)]
        self.num_envs = n
        self.action_space = gym.vector.utils.batch_space(self.envs[0].action_space, n)

    def reset(self, seed: int) -> None:
        for i, env in enumerate(self.envs):
            env.reset(seed=seed + i)

    def step(self, actions: np.ndarray) -> None:
        for env, action in zip(self.envs, actions.tolist()):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    def close(self) -> None:
        for env in self.envs:
            env.close()


class ReturnedArraysOnly:
    """A step that only hands back fresh copies of what a real step of the native env returned
    (its observations, rewards, flags, and every info array and ``_key`` mask): the cost of the
    step's contract, with none of the rules that fill it."""

    def __init__(self, env_id: str, n: int) -> None:
        envs = built_by_make_vec(env_id, n)
        envs.reset(seed=0)
        self.returned = envs.step(envs.action_space.sample())
        self.num_envs, self.action_space = n, envs.action_space
        envs.close()

    def reset(self, seed: int) -> None:
        pass

    def step(self, actions: np.ndarray) -> tuple:
        obs, rewards, terminated, truncated, infos = self.returned
        return obs.copy(), rewards.copy(), terminated.copy(), truncated.copy(), {k: v.copy() for k, v in infos.items()}

    def close(self) -> None:
        pass


def policy_seconds(n: int, seconds: float, repeats: int) -> float:
    """Seconds per rollout forward of CleanRL ``ppo.py``'s agent over ``n`` v0 observations, at one
    torch thread (the median of ``repeats``): its actor and critic, each two 64-unit tanh layers
    (their orthogonal initialisation left out: it does not change the cost), then
    ``get_action_and_value``'s categorical sample, log-probabilities and entropy. Measured after
    every env case, not among them: the envs' steps are sensitive to the allocator's state (the
    notes under the table in docs/results.md), which torch's large allocations could change."""
    import torch

    envs = built_by_make_vec(V0, n)
    obs, _ = envs.reset(seed=0)
    obs_dim, actions = obs.shape[1], int(envs.single_action_space.n)
    envs.close()

    def net(out: int) -> torch.nn.Sequential:
        return torch.nn.Sequential(torch.nn.Linear(obs_dim, 64), torch.nn.Tanh(), torch.nn.Linear(64, 64),
                                   torch.nn.Tanh(), torch.nn.Linear(64, out))  # fmt: skip

    actor, critic = net(actions), net(1)
    torch.set_num_threads(1)
    rates = []
    with torch.no_grad():
        for _ in range(repeats):
            calls, start = 0, time.perf_counter()
            while (elapsed := time.perf_counter() - start) < seconds:
                x = torch.from_numpy(obs)
                dist = torch.distributions.Categorical(logits=actor(x))
                action = dist.sample()
                dist.log_prob(action), dist.entropy(), critic(x)
                calls += 1
            rates.append(elapsed / calls)
    return statistics.median(rates)


#: A fresh process: builds one vector env, steps it a while, then times 1,000 steps and counts
#: their minor page faults; prints {"us": ..., "faults": ...} per step.
FRESH_PROCESS = """
import json, resource, sys, time
import gymnasium as gym, numpy as np
import shapesort, shapesort.vector.env
if sys.argv[2] == "off":
    shapesort.vector.env.keep_freed_heap = lambda *args: None
envs = gym.make_vec(sys.argv[1], 4096, vectorization_mode="vector_entry_point")
envs.reset(seed=0)
actions = [envs.action_space.sample() for _ in range(16)]
for i in range(100):
    envs.step(actions[i % 16])
faults, start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt, time.perf_counter()
for i in range(1000):
    envs.step(actions[i % 16])
seconds = time.perf_counter() - start
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
print(json.dumps({"us": seconds * 1e3, "faults": faults / 1000}))
"""


def fresh_processes(repeats: int) -> None:
    """Microseconds and page faults a step at 4,096 envs, each the median of ``repeats`` fresh
    processes, the cases interleaved."""
    cases = {"shapesort native (v0)": (V0, "on"), "the same, its heap keeping off": (V0, "off"),
             "CartPoleVectorEnv": ("CartPole-v1", "on")}  # fmt: skip
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, argv in cases.items():
            out = subprocess.run([sys.executable, "-c", FRESH_PROCESS, *argv], capture_output=True, text=True,
                                 check=True)  # fmt: skip
            runs[name].append(json.loads(out.stdout))
    print(f"at 4,096 envs, each case alone in a fresh process (medians of {repeats}):")
    median = {name: {key: statistics.median(r[key] for r in rs) for key in ("us", "faults")}
              for name, rs in runs.items()}  # fmt: skip
    cart = median["CartPoleVectorEnv"]["us"]
    rows = [[name, f"{m['us']:,.0f}", f"{m['faults']:,.1f}", f"{cart / m['us']:.2f}x"] for name, m in median.items()]
    print_table(["step", "us", "page faults a step", "rate / CartPoleVectorEnv"], rows, blank=False)


def measured(env, rate, seconds: float) -> float:  # noqa: ANN001  (an env or a vector env)
    try:
        return rate(env, seconds)
    finally:
        env.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seconds", type=float, default=1.0, help="stepping time of each measurement")
    args = p.parse_args()
    cases = {
        (n, "CartPoleVectorEnv"): lambda n=n: gym.make_vec("CartPole-v1", n, vectorization_mode="vector_entry_point")
        for n in (16, 256, TARGET_ENVS)
    }
    for n in (16, 256, TARGET_ENVS):
        cases[(n, "shapesort native")] = lambda n=n: built_by_make_vec(V0, n)
        cases[(n, "shapesort sync")] = lambda n=n: gym.make_vec(V0, n, vectorization_mode="sync")
        cases[(n, "single envs")] = lambda n=n: SingleEnvLoop(V0, n)
    cases[(TARGET_ENVS, "returned arrays only")] = lambda: ReturnedArraysOnly(V0, TARGET_ENVS)
    rates: dict[tuple, list[float]] = {key: [] for key in cases}
    pixel: dict[str, list[float]] = {"native, 256 envs": [], "one env": []}
    for _ in range(args.repeats):  # interleaved: a slow spell of the machine touches every case alike
        for key, make in cases.items():
            rates[key].append(measured(make(), vector_rate, args.seconds))
        pixel["native, 256 envs"].append(measured(built_by_make_vec(PIXELS, 256), vector_rate, args.seconds))
        pixel["one env"].append(measured(gym.make(PIXELS), single_rate, args.seconds))
    median = {key: statistics.median(r) for key, r in rates.items()}
    table = []
    for n in (16, 256, TARGET_ENVS):
        names = ("CartPoleVectorEnv", "shapesort native", "shapesort sync", "single envs")
        cart, native, sync, loop = (median[(n, name)] for name in names)
        table.append([n, f"{native:,.0f}", f"{sync:,.0f}", f"{loop:,.0f}", f"{cart:,.0f}", f"{native / sync:.1f}x",
                      f"{native / loop:.2f}x", f"{native / cart:.2f}x"])  # fmt: skip
    print(
        f"\nsgemm (1 thread): {sgemm_gflops():.0f} GFLOP/s; medians of {args.repeats} runs of {args.seconds:g} s each"
    )
    print("v0 (shapesort/ShapeSort-v0), sub-env steps/s, random actions:")
    headers = ["envs", "native", "sync", "single envs in a loop", "CartPoleVectorEnv", "native / sync",
               "native / loop", "native / CartPole"]  # fmt: skip
    print_table(headers, table, blank=False)
    px = {name: statistics.median(r) for name, r in pixel.items()}
    print(f"pixels ({PIXELS}), frames/s:")
    rows = [[name, f"{rate:,.0f}", f"{rate / px['one env']:.1f}x"] for name, rate in px.items()]
    print_table(["env", "frames/s", "ratio to one env"], rows, blank=False)
    print_rollout(median, policy_seconds(TARGET_ENVS, args.seconds, args.repeats))
    fresh_processes(args.repeats)
    cart = median[(TARGET_ENVS, "shapesort native")] / median[(TARGET_ENVS, "CartPoleVectorEnv")]
    frames = px["native, 256 envs"] / px["one env"]
    print(f"target: v0 at 4,096 envs >= 1.50x CartPoleVectorEnv: {cart:.2f}x ({'met' if cart >= 1.5 else 'missed'}); "
          f"pixels at 256 envs >= 10x one env: {frames:.1f}x ({'met' if frames >= 10 else 'missed'})")  # fmt: skip


def print_rollout(median: dict[tuple, float], policy: float) -> None:
    """At 4,096 envs: microseconds a vector step, and the env's share of a rollout step."""
    names = ("shapesort native", "returned arrays only", "CartPoleVectorEnv")
    us = {name: TARGET_ENVS / median[(TARGET_ENVS, name)] * 1e6 for name in names}
    us["policy"] = policy * 1e6
    step = us["shapesort native"]
    print("at 4,096 envs, microseconds a vector step:")
    rows = [
        ["shapesort native (v0)", f"{step:,.0f}"],
        ["its returned arrays alone, copied (no rules)", f"{us['returned arrays only']:,.0f}"],
        ["CartPoleVectorEnv", f"{us['CartPoleVectorEnv']:,.0f}"],
        ["1.5x CartPoleVectorEnv's rate (the target)", f"{us['CartPoleVectorEnv'] / 1.5:,.0f}"],
        ["a PPO policy's forward (CleanRL ppo.py's agent, 1 thread)", f"{us['policy']:,.0f}"],
    ]
    print_table(["step", "us"], rows, blank=False)
    target, rollout = us["CartPoleVectorEnv"] / 1.5, step + us["policy"]
    share, saved = step / rollout, (step - target) / rollout
    print(f"the returned arrays alone take {us['returned arrays only'] / target:.0%} of the target's step time; "
          f"the env step is {share:.0%} of a rollout step (env step and policy forward, before PPO's update "
          f"epochs), and at the target it would save {saved:.0%} of it")  # fmt: skip


if __name__ == "__main__":
    main()
