"""Stable-Baselines3's actor-critics run to convergence, over seeds, scored by shapesort's evaluator.

    python benchmarks/sb3_baselines.py [--seeds 0,1,2,3,4] [--arms NAME ...] [--scale X] [--save FILE]
                                       [--from-json FILE]

The seed paper's third Future Work item, as baselines beside the in-package learners (the
ladder's rows): SB3's PPO on ShapeSort-v0 and ShapeSortSize-v0 for 1M env steps each, and SB3's
SAC on ShapeSortContinuous-v0 for 300k, the in-package SAC's budget. Not hand-written: these are
SB3's own algorithms, with values that suit the task.

- PPO takes rl-zoo3's layout for small discrete tasks: 8 envs (``make_vec_env``) of 256 steps a
  rollout, minibatches of 256, 10 epochs, SB3's 64x64 networks and one torch thread
  (benchmarks/ppo_speed.py measured each of these against the setting of actor_critic.py), with
  an entropy bonus of 0.01 and the task's ``--gamma auto`` (0.9 on v0, 0.95 on Size: the shortest
  horizon whose optimum sorts every object right, the DQN's default). The ``gamma 0.99`` arms
  take SB3's own discount instead: PPO's greedy policy at the task's discount never finishes a
  held-out episode, and the longer horizon is the probe of why. The ``tuned`` arms take the
  values that scored best in benchmarks/ppo_tune.py's Ray Tune grid on v0 (``PPO_TUNED``), on
  v0 and on Size.
- SAC takes SB3's defaults but the discount (0.9, v0's) and 20,000 env steps of uniform random
  actions before it learns (``learning_starts``; SB3 holds none), the in-package SAC's warm-up
  when its seed ran (it is 40,000 now).

Every ``--eval-every`` env steps, 20 greedy (deterministic) episodes give the curve; the final
policy plays 100 held-out episodes through ``shapesort.evaluate``, greedy, then again with its
actions sampled from its distribution (the rows since that was measured). The table gives, per
arm, the seeds whose final policy sorts every held-out object right, the IQM of the final
held-out return over seeds with a 95% bootstrap interval, and the IQM env steps at which the
curve first reached the best return. Each seed's row is saved as it ends (``--save``), and the
seeds already saved are not run again. Needs ``pip install -e ".[sb3]"``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from _runs import (  # noqa: E402  (run as a script folder)
    add_rows_arguments,
    print_sgemm,
    print_table,
    save_rows,
    saved_so_far,
    seed_list,
    sgemm_gflops,
    sgemm_line,
)

#: name -> (env id, SB3 algorithm, env steps, env steps between curve points)
ARMS = {
    "PPO on v0": ("shapesort/ShapeSort-v0", "PPO", 1_000_000, 50_000),
    "PPO on Size": ("shapesort/ShapeSortSize-v0", "PPO", 1_000_000, 50_000),
    "SAC on Continuous": ("shapesort/ShapeSortContinuous-v0", "SAC", 300_000, 20_000),
    "PPO on v0, gamma 0.99": ("shapesort/ShapeSort-v0", "PPO", 1_000_000, 50_000),
    "PPO on Size, gamma 0.99": ("shapesort/ShapeSortSize-v0", "PPO", 1_000_000, 50_000),
    "PPO on v0, tuned": ("shapesort/ShapeSort-v0", "PPO", 1_000_000, 50_000),
    "PPO on Size, tuned": ("shapesort/ShapeSortSize-v0", "PPO", 1_000_000, 50_000),
}
#: PPO's values that scored best in benchmarks/ppo_tune.py's grid on v0 (docs/data/ppo_tune.json)
PPO_TUNED = {"gamma": 0.99, "gae_lambda": 1.0, "ent_coef": 0.03}
#: An arm's values over its algorithm's: SB3's default discount, where the others take the task's,
#: and the grid's best
ARM_VALUES = {
    "PPO on v0, gamma 0.99": {"gamma": 0.99},
    "PPO on Size, gamma 0.99": {"gamma": 0.99},
    "PPO on v0, tuned": PPO_TUNED,
    "PPO on Size, tuned": PPO_TUNED,
}
PPO_ENVS = 8
PPO_VALUES = {"n_steps": 256, "batch_size": 256, "n_epochs": 10, "ent_coef": 0.01}
SAC_RANDOM_STEPS = 20_000
CURVE_EPISODES, HELDOUT_EPISODES = 20, 100
CURVE_SEED = 1_000_003  # the curve's episodes: others than the held-out evaluation's


def sb3_model(algorithm: str, env_id: str, seed: int, values: dict | None = None):
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env

    import shapesort
    from shapesort.rules.discounting import sorting_gamma
    from shapesort.rules.task import task_of

    values = {"gamma": sorting_gamma(task_of(env_id)), **(values or {})}
    if algorithm == "PPO":
        envs = make_vec_env(env_id, n_envs=PPO_ENVS, seed=seed)
        return PPO("MlpPolicy", envs, seed=seed, device="cpu", verbose=0, **{**PPO_VALUES, **values})
    env = shapesort.make_env(env_id)
    return SAC("MlpPolicy", env, learning_starts=SAC_RANDOM_STEPS, seed=seed, device="cpu", verbose=0, **values)


def sb3_policy(model, deterministic: bool = True):
    """An SB3 model as the evaluator's policy: a batch of observations -> a batch of actions, the
    most likely (``deterministic``, the greedy policy) or drawn from the model's distribution."""

    def policy(obs: np.ndarray) -> np.ndarray:
        actions = np.asarray(model.predict(obs, deterministic=deterministic)[0])
        return actions if actions.ndim == 2 else actions.reshape(len(obs))  # (B, 2) for SAC, (B,) for PPO

    return policy


def measure(arm: str, seed: int, scale: float) -> dict:
    env_id, algorithm, steps, every = ARMS[arm]
    row = train_and_score(env_id, algorithm, int(steps * scale), max(int(every * scale), 1), seed, ARM_VALUES.get(arm))
    return {"arm": arm, **row}


def train_and_score(
    env_id: str, algorithm: str, steps: int, every: int, seed: int, values: dict | None = None, report=None
) -> dict:
    """One SB3 run of ``steps`` env steps with ``values`` over the algorithm's (as ``sb3_model``),
    its curve every ``every`` env steps and its final held-out scores, as a row. ``report``, if
    given, is called with each curve point (``env_steps``, ``greedy_return``): Ray Tune's."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from shapesort.evaluate import evaluate

    torch.set_num_threads(1)
    model = sb3_model(algorithm, env_id, seed, values)
    curve: list[list[float]] = []
    scoring = {"seconds": 0.0}

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= (len(curve) + 1) * every:
                start = time.perf_counter()
                score = evaluate(sb3_policy(self.model), env_id=env_id, episodes=CURVE_EPISODES, seed=CURVE_SEED)
                curve.append([self.num_timesteps, score.mean_return])
                scoring["seconds"] += time.perf_counter() - start
                if report is not None:
                    report({"env_steps": self.num_timesteps, "greedy_return": score.mean_return})
            return True

    start = time.perf_counter()
    model.learn(total_timesteps=steps, callback=Curve())
    seconds = time.perf_counter() - start - scoring["seconds"]
    final = evaluate(sb3_policy(model), env_id=env_id, episodes=HELDOUT_EPISODES)
    # the same episodes with the actions drawn from the policy, as PPO acts while it learns: a
    # greedy policy can loop where the distribution it came from does not
    sampled = evaluate(sb3_policy(model, deterministic=False), env_id=env_id, episodes=HELDOUT_EPISODES)
    reached = next((s for s, r in curve if r >= final.best_return), None)
    return {
        "env": env_id,
        "algorithm": algorithm,
        "seed": seed,
        "env_steps": int(model.num_timesteps),
        "train_seconds": seconds,
        "curve": curve,
        "first_best_env_steps": reached,
        "mean_return": final.mean_return,
        "best_return": final.best_return,
        "all_correct_rate": final.all_correct_rate,
        "steps_per_trial": final.mean_steps_per_trial,
        "truncated_episodes": final.truncated_episodes,
        "sampled_return": sampled.mean_return,
        "sampled_all_correct_rate": sampled.all_correct_rate,
        "sampled_truncated_episodes": sampled.truncated_episodes,
        "sgemm_gflops": sgemm_gflops(),  # the machine's pace as the run ended
    }


def held_out(runs: list[dict]) -> dict:
    """What the final policies of ``runs`` scored on their held-out episodes, over seeds: the
    seeds sorting every object right, the IQM of the return with its 95% bootstrap interval, the
    median all-correct rate and the median count of truncated episodes."""
    from shapesort.sweep.summary import iqm, iqm_interval

    finals = [r["mean_return"] for r in runs]
    low, high = iqm_interval(finals)
    return {
        "solved": sum(r["all_correct_rate"] == 1.0 for r in runs),
        "iqm": iqm(finals),
        "interval": f"{iqm(finals):.1f} [{low:.1f}, {high:.1f}] of {runs[0]['best_return']:g}",
        "rate": statistics.median(r["all_correct_rate"] for r in runs),
        "truncated": statistics.median(r["truncated_episodes"] for r in runs),
    }


def table(rows: list[dict]) -> list[list]:
    from shapesort.sweep.summary import iqm

    out = []
    for arm in ARMS:
        runs = [r for r in rows if r["arm"] == arm]
        if not runs:
            continue
        scores = held_out(runs)
        reached = [r["first_best_env_steps"] for r in runs if r["first_best_env_steps"] is not None]
        out.append(
            [
                arm,
                len(runs),
                f"{runs[0]['env_steps']:,}",
                f"{scores['solved']}/{len(runs)}",
                scores["interval"],
                f"{scores['rate']:.2f}",
                f"{iqm(reached):,.0f} ({len(reached)} seeds)" if reached else "-",
                f"{scores['truncated']:.0f} of {HELDOUT_EPISODES}",
            ]
        )
    return out


def figures(rows: list[dict]) -> dict[str, str]:
    """The table's cells by name, for prose that quotes them: ``"<arm> solved"`` (seeds whose
    final policy sorts every held-out object right, "k of n") and ``"<arm> iqm"`` (the IQM of
    the final held-out return)."""
    out = {}
    for arm in ARMS:
        runs = [r for r in rows if r["arm"] == arm]
        if runs:
            scores = held_out(runs)
            out[f"{arm} solved"] = f"{scores['solved']} of {len(runs)}"
            out[f"{arm} iqm"] = f"{scores['iqm']:.1f}"
    return out


def curve_line(arm: str, runs: list[dict]) -> str | None:
    """Where an arm's curves went: the highest greedy mean any seed's curve reached, and on how
    many seeds the curve ends at its highest, above where it began (still rising at the budget)."""
    curves = [(r["seed"], r["curve"]) for r in runs if r.get("curve")]
    if not curves:
        return None
    seed, (steps, top) = max(((seed, point) for seed, curve in curves for point in curve), key=lambda p: p[1][1])
    rising = sum(curve[-1][1] >= max(v for _, v in curve) and curve[-1][1] > curve[0][1] for _, curve in curves)
    return (
        f"{arm}, the curves (greedy mean return): at most {top:.1f} of {runs[0]['best_return']:g} (seed {seed}, "
        f"at {steps:,} env steps); on {rising} of {len(curves)} seeds the curve ends at its highest, above its start"
    )


def sampled_line(arm: str, runs: list[dict]) -> str | None:
    """Each seed's final policy on the held-out episodes with its actions drawn from the policy
    rather than its most likely ones, where the rows hold it (runs since it was measured)."""
    runs = [r for r in runs if "sampled_return" in r]
    if not runs:
        return None
    finals = ", ".join(f"{r['sampled_return']:.1f}" for r in runs)
    rates = ", ".join(f"{r['sampled_all_correct_rate']:.2f}" for r in runs)
    cut = ", ".join(f"{r['sampled_truncated_episodes']}" for r in runs)
    return (
        f"{arm}, the same policies with their actions sampled: held-out returns {finals}; all-correct rates "
        f"{rates}; episodes cut by the time limit {cut} of {HELDOUT_EPISODES}"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seed_list, default=[0, 1, 2, 3, 4], metavar="LIST")
    p.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS), metavar="NAME")
    p.add_argument("--scale", type=float, default=1.0, help="multiply every arm's env steps (a quick look)")
    add_rows_arguments(p)
    args = p.parse_args()
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
    else:
        print_sgemm()
        rows = saved_so_far(args.save)
        for arm in args.arms:
            for seed in args.seeds:
                if any((r["arm"], r["seed"]) == (arm, seed) for r in rows):
                    continue
                row = measure(arm, seed, args.scale)
                rows.append(row)
                save_rows(args.save, rows)
                print(
                    f"{arm:18} seed {seed}: {row['env_steps']:,} env steps, {row['train_seconds']:.0f} s, held-out "
                    f"return {row['mean_return']:.1f} of {row['best_return']:g}, "
                    f"all-correct {row['all_correct_rate']:.2f}",
                    flush=True,
                )
    headers = ["arm", "seeds", "env steps", "seeds sorting all right", "IQM final held-out return [95%]",
               "median all-correct rate", "IQM env steps to the best", "median truncated episodes"]  # fmt: skip
    print_table(headers, table(rows))
    for arm in ARMS:  # seed by seed: an IQM over 5 seeds can hide two kinds of run
        runs = sorted((r for r in rows if r["arm"] == arm), key=lambda r: r["seed"])
        if runs:
            finals = ", ".join(f"{r['mean_return']:.1f}" for r in runs)
            rates = ", ".join(f"{r['all_correct_rate']:.2f}" for r in runs)
            paths = ", ".join(f"{r['steps_per_trial']:.1f}" for r in runs)
            print(f"{arm}, seeds {runs[0]['seed']}-{runs[-1]['seed']}: final held-out returns {finals}; "
                  f"all-correct rates {rates}; env steps a trial {paths}")  # fmt: skip
            line = sampled_line(arm, runs)
            if line:
                print(line)
    for arm in ARMS:
        line = curve_line(arm, [r for r in rows if r["arm"] == arm])
        if line:
            print(line)
    print(sgemm_line(rows))


if __name__ == "__main__":
    main()
