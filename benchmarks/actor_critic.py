"""Actor-critic baselines (the seed paper's third Future Work item), scored by shapesort's evaluator.

    python benchmarks/actor_critic.py [--seed 0] [--learners NAME ...] [--save FILE]

Stable-Baselines3's PPO trains on ShapeSort-v0 and ShapeSortSize-v0, and its SAC on
ShapeSortContinuous-v0, each for a fixed budget of env steps; shapesort's Double DQN gets the
same budget on the discrete variants (it stops earlier once solved). Every final policy then
plays 100 held-out greedy (deterministic) episodes through ``shapesort.evaluate``. Not
hand-written: these are SB3's own algorithms, with the paper's 256x256 network and gamma 0.9
(v0's under the default's ``--gamma auto``; SB3's 0.99 lets move loops outvalue drops, as in the
paper's runs). The DQN takes ``--gamma auto``, which is 0.95 on Size.
Needs ``pip install -e ".[sb3]"``. With ``--learners``, only those learners' arms run, and
``--save FILE`` keeps FILE's rows of the others (the DQN's rows again take a minute or two,
SB3's about half an hour).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from _runs import at_root, print_table, run_training, save_rows, sgemm_gflops, sgemm_line  # noqa: E402  (run as a script folder)

#: (env id, learner, env steps)
ARMS = [
    ("shapesort/ShapeSort-v0", "PPO", 60_000),
    ("shapesort/ShapeSort-v0", "DQN (shapesort)", 60_000),
    ("shapesort/ShapeSortSize-v0", "PPO", 60_000),
    ("shapesort/ShapeSortSize-v0", "DQN (shapesort)", 60_000),
    ("shapesort/ShapeSortContinuous-v0", "SAC", 20_000),
]
NET = {"net_arch": [256, 256]}
LEARNERS = tuple(dict.fromkeys(learner for _, learner, _ in ARMS))


def sb3_model(learner: str, env, seed: int):
    from stable_baselines3 import PPO, SAC

    if learner == "PPO":
        return PPO("MlpPolicy", env, gamma=0.9, ent_coef=0.01, policy_kwargs=NET, seed=seed, device="cpu", verbose=0)
    return SAC(
        "MlpPolicy", env, gamma=0.9, learning_starts=1_000, policy_kwargs=NET, seed=seed, device="cpu", verbose=0
    )


def deterministic(model):
    """An SB3 model as the evaluator's policy: a batch of observations -> a batch of actions."""

    def policy(obs: np.ndarray) -> np.ndarray:
        actions = np.asarray(model.predict(obs, deterministic=True)[0])
        return actions if actions.ndim == 2 else actions.reshape(len(obs))  # (B, 2) for SAC, (B,) for PPO

    return policy


def measure(env_id: str, learner: str, steps: int, seed: int) -> dict:
    import shapesort
    from shapesort.evaluate import evaluate, load_policy

    start = time.perf_counter()
    if learner.startswith("DQN"):
        folder = Path(tempfile.mkdtemp(prefix="actor_critic_dqn_"))
        run = run_training(folder, env=env_id, seed=seed, episodes=100_000, max_env_steps=steps)
        policy, _ = load_policy(at_root(run["model_path"]))
        used, seconds, pace = run["env_steps"], run["train_seconds"], run.get("sgemm_gflops")
    else:
        model = sb3_model(learner, shapesort.make_env(env_id), seed)
        model.learn(total_timesteps=steps)
        policy, used, seconds = deterministic(model), steps, time.perf_counter() - start
        pace = sgemm_gflops()  # the machine's pace as the run ended, as run_training records it
    metrics = evaluate(policy, env_id=env_id, episodes=100)
    return {
        "env": env_id,
        "learner": learner,
        "seed": seed,
        "env_steps": used,
        "train_seconds": seconds,
        "mean_return": metrics.mean_return,
        "best_return": metrics.best_return,
        "all_correct_rate": metrics.all_correct_rate,
        "steps_per_trial": metrics.mean_steps_per_trial,
        "truncated_episodes": metrics.truncated_episodes,
        "sgemm_gflops": pace,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scale", type=float, default=1.0, help="multiply every arm's env-step budget")
    p.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=LEARNERS, metavar="NAME",
                   help="run only these learners' arms (names as in the table)")  # fmt: skip
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the rows as JSON to FILE")
    p.add_argument("--from-json", type=Path, default=None, help="table the rows of an earlier --save instead")
    args = p.parse_args()
    rows = json.loads(args.from_json.read_text()) if args.from_json else []
    if args.save is not None and args.save.exists() and not args.from_json:
        # the saved rows of the learners not run now stay, in the arms' order
        rows = [r for r in json.loads(args.save.read_text()) if r["learner"] not in args.learners]
    measured: dict[tuple[str, str], dict] = {}
    for env_id, learner, steps in [] if args.from_json else ARMS:
        if learner not in args.learners:
            continue
        row = measured[env_id, learner] = measure(env_id, learner, int(steps * args.scale), args.seed)
        print(
            f"{env_id.split('/')[1]:24} {learner:16} {row['env_steps']:>7} env steps, {row['train_seconds']:6.0f} s: "
            f"held-out return {row['mean_return']:.1f} of {row['best_return']:g}",
            flush=True,
        )
    if measured:
        order = {(env_id, learner): i for i, (env_id, learner, _) in enumerate(ARMS)}
        rows = sorted([*rows, *measured.values()], key=lambda r: order.get((r["env"], r["learner"]), len(order)))
    table = [
        [
            r["env"].split("/")[1],
            r["learner"],
            f"{r['env_steps']:,}",
            f"{r['train_seconds']:.0f}",
            f"{r['mean_return']:.1f} of {r['best_return']:g}",
            f"{r['all_correct_rate']:.2f}",
            f"{r['steps_per_trial']:.1f}",
            r["truncated_episodes"],
        ]
        for r in rows
    ]
    headers = ["env", "learner", "env steps", "train s", "held-out return (100 episodes)", "all-correct rate",
               "steps per trial", "truncated episodes"]  # fmt: skip
    print_table(headers, table)
    print(sgemm_line(rows))
    save_rows(args.save, rows)


if __name__ == "__main__":
    main()
