"""The trials a greedy model gets wrong, object by object, and whether its observation hid the bonus.

    python benchmarks/missed_trials.py --model runs/.../model.pt [--model ...] [--save FILE]
    python benchmarks/missed_trials.py --from-json FILE      # table saved rows

Plays each model's greedy trial of every object of its env (a trial starts at x = 400 in every
id without a queue, so these trials decide every greedy episode: the trial table's premise) and
keeps the trials that earn less than a perfect one. For each it names the first wrong drop: its
stage, the bin it went into and the right one, and whether the observation right after it is one
that the oracle's perfect trial of the same object also sees, with every drop so far right and so
the bonus still open. Without ``show_trial_right`` (the -v0 ids) such an observation is the same
input in both states, and a bootstrapped value of the wrong drop counts a bonus already lost.
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections import Counter
from pathlib import Path

import numpy as np
from _runs import add_rows_arguments, at_root, from_root, print_table, save_rows  # noqa: E402  (a script folder)

from shapesort.env import ShapeSortEnv
from shapesort.evaluate import load_policy
from shapesort.rules.baselines import oracle_for
from shapesort.rules.spec import VARIANTS


def play_trial(env: ShapeSortEnv, policy, values: tuple[int, ...]) -> list[tuple[np.ndarray, dict]]:
    """One greedy trial of the object with attribute ``values``: the observation before each step,
    with the step's info, until the trial ends or its time limit passes."""
    fixed = dict(zip(env.task.attributes, values))
    obs, _ = env.reset(seed=0, options=fixed)
    seen = []
    for _ in range(env.task.time_limit(1)):
        action = int(np.asarray(policy(obs[None]))[0])
        after, _, _, _, info = env.step(action)
        seen.append((obs, info))
        obs = after
        if info["trial_end"]:
            seen.append((obs, {}))
            break
    return seen


def trial_misses(env: ShapeSortEnv, policy) -> list[dict]:
    """Each object's trial that ``policy`` plays worse than perfect, with its first wrong drop. A
    wrong drop that ends the trial leads nowhere, so whether it is aliased is None there."""
    oracle = oracle_for(env.task)
    layout = slice(0, -1) if env.task.trial_right_index is not None else slice(None)  # a -v0 observation's inputs
    misses = []
    for values in itertools.product(range(env.task.n_bins), repeat=env.task.stages):
        trial = play_trial(env, policy, values)
        wrong = next((info for _, info in trial if info.get("dropped") and not info["correct"]), None)
        finished = trial[-1][1] == {}
        if wrong is None and finished:
            continue
        miss: dict = {"object": list(values), "loops": not finished}
        if wrong is not None:
            after = next(o for (_, i), (o, _) in zip(trial, trial[1:]) if i is wrong)
            perfect = {tuple(o[layout]) for o, _ in play_trial(env, oracle, values)}
            aliased = None if wrong["trial_end"] else tuple(after[layout]) in perfect
            miss.update(stage=wrong["drop_stage"], bin=wrong["drop_bin"], right_bin=values[wrong["drop_stage"]],
                        aliased=aliased)  # fmt: skip
        misses.append(miss)
    return misses


def model_misses(model: Path) -> dict:
    """The row of one model: its env, and each of its missed trials."""
    policy, file = load_policy(model)
    env_id, kwargs = file.config["env"], file.config.get("env_kwargs", {})
    env = ShapeSortEnv(max_trials=1, **{**VARIANTS[env_id], **kwargs})
    if env.continuous or env.task.queue or env.obs_type != "vector":
        raise SystemExit(f"{model}: {env_id} is not a discrete vector id without a queue (trials from x = 400)")
    objects = env.task.n_bins**env.task.stages
    return {"model": from_root(str(model)), "env": env_id, "env_kwargs": kwargs, "objects": objects,
            "misses": trial_misses(env, policy)}  # fmt: skip


def table(rows: list[dict]) -> tuple[list[str], list[list]]:
    headers = ["model", "env", "objects", "missed", "loops", "first wrong drop at stage (count)",
               "wrong drop's next observation on the perfect trial"]  # fmt: skip
    out = []
    for r in rows:
        drops = [m for m in r["misses"] if "stage" in m]
        stages = Counter(m["stage"] for m in drops)
        aliased = sum(bool(m["aliased"]) for m in drops)
        at = ", ".join(f"{s} ({n})" for s, n in sorted(stages.items())) or "-"
        loops = sum(m["loops"] for m in r["misses"])
        out.append([r["model"], r["env"].removeprefix("shapesort/"), r["objects"], len(r["misses"]), loops, at,
                    f"{aliased} of {len(drops)}" if drops else "-"])  # fmt: skip
    return headers, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, action="append", default=[], help="a model.pt (repeatable)")
    add_rows_arguments(p)
    args = p.parse_args()
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
    else:
        if not args.model:
            p.error("give --model FILE (or --from-json FILE)")
        rows = [model_misses(at_root(str(m)) if not m.exists() else m.resolve()) for m in args.model]
        save_rows(args.save, rows)
    headers, out = table(rows)
    print_table(headers, out)
    drops = [m for r in rows for m in r["misses"] if "stage" in m]
    aliased = sum(bool(m["aliased"]) for m in drops)
    missed, loops = sum(len(r["misses"]) for r in rows), sum(m["loops"] for r in rows for m in r["misses"])
    print(f"over {len(rows)} models: {missed} missed trials, {loops} of them loops (a trial cut by its time limit); "
          f"{len(drops)} with a wrong drop, {aliased} of them into an observation that the perfect trial of the "
          "same object also sees with the bonus open")  # fmt: skip


if __name__ == "__main__":
    main()
