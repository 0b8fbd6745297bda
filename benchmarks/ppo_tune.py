"""A Ray Tune grid over SB3's PPO values on a shapesort id, scored by shapesort's evaluator.

    python benchmarks/ppo_tune.py [--env shapesort/ShapeSort-v0] [--seeds 0-1] [--steps 1000000]
                                  [--param NAME=V1,V2 ...] [--cpus N] [--save FILE]
    python benchmarks/ppo_tune.py --from-json FILE      # table saved rows

benchmarks/sb3_baselines.py runs PPO with rl-zoo3's layout and two discounts, and at neither does
PPO sort every object right. Its docs read the failure as credit assignment: GAE (Schulman et
al., 2016) weighs a reward k steps on by (gamma lambda)^k, so at the task's gamma of 0.9 and
SB3's lambda of 0.95 a drop 15 moves away gives a move about a tenth of its reward. This grid
asks PPO's own values where that reading points: the discount, GAE's lambda and the entropy
bonus (``--param``, as ``shapesort-sweep`` takes them; each is a keyword of SB3's ``PPO``), with
the rest as in sb3_baselines.py's arms. Each (setting, seed) is one Tune trial of one CPU that
reports its curve (20 greedy episodes every ``--eval-every`` env steps) and ends with 100
held-out episodes; the table gives, per setting, the seeds whose final policy sorts every
held-out object right, the IQM of the final held-out return with a 95% bootstrap interval, and
the highest curve point, and a line names the best setting. Rows are saved as each trial ends
(``--save``), and a rerun skips the (setting, seed) pairs already saved; a grid saved to a file
that holds another's rows adds its own to them. Needs the ``sb3`` and ``sweep`` extras. Ray
binds to the machine's interface address: on a machine whose runs may only talk to loopback,
run it inside ``unshare -n`` (docs: sweeps).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from pathlib import Path

from _runs import print_table, save_rows, seed_list, sgemm_line  # noqa: E402  (run as a script folder)

HERE = Path(__file__).resolve().parent
#: The default grid: the discount, GAE's lambda and the entropy bonus
GRID = {"gamma": [0.99, 0.995], "gae_lambda": [0.95, 1.0], "ent_coef": [0.0, 0.01]}
EVAL_EVERY = 50_000


def parse_param(text: str) -> tuple[str, list[float]]:
    """``NAME=V1,V2`` -> (NAME, [V1, V2]); the values are numbers, as SB3's PPO takes them."""
    name, sep, values = text.partition("=")
    if not sep or not name or not values:
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2, got {text!r}")
    try:
        return name, [float(v) for v in values.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: the values must be numbers, got {values!r}") from None


def settings(grid: dict[str, list[float]]) -> list[dict[str, float]]:
    """Every combination of the grid's values, in the grid's order."""
    return [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())]


def trial_name(env_id: str, values: dict[str, float], seed: int) -> str:
    """The file a trial's row is written to: its env, values and seed, as shapesort-sweep names its folders."""
    setting = "_".join(f"{k}-{v:g}" for k, v in values.items())
    return f"{env_id.split('/')[-1]}_{setting}_seed{seed}.json"


def _trial(config: dict) -> None:
    """One Tune trial: ``sb3_baselines.train_and_score`` with the setting, reporting its curve;
    its row goes to its own file as it ends, so a killed grid keeps the trials that finished."""
    from ray import tune

    trial = config["trial"]
    sys.path.insert(0, trial["benchmarks"])  # a Ray worker does not start in this folder
    from sb3_baselines import train_and_score

    row = train_and_score(
        trial["env"], "PPO", trial["steps"], trial["every"], trial["seed"], trial["values"], report=tune.report
    )
    Path(trial["out"]).write_text(json.dumps({**row, "values": trial["values"]}))


def finished(env_id: str, todo: list[tuple[dict, int]], out: Path) -> list[dict]:
    """The rows of the trials in ``todo`` whose file is in ``out``."""
    paths = [out / trial_name(env_id, values, seed) for values, seed in todo]
    return [json.loads(p.read_text()) for p in paths if p.exists()]


def run_grid(env_id: str, todo: list[tuple[dict, int]], steps: int, every: int, cpus: int, out: Path) -> None:
    """The (values, seed) trials on a local Ray of ``cpus`` CPUs, one CPU a trial."""
    import logging

    import ray
    from ray import tune

    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    out.mkdir(parents=True, exist_ok=True)
    trials = [
        {"benchmarks": str(HERE), "env": env_id, "steps": steps, "every": every, "seed": seed, "values": values,
         "out": str(out / trial_name(env_id, values, seed))}
        for values, seed in todo
    ]  # fmt: skip
    ray.init(num_cpus=cpus, include_dashboard=False, logging_level=logging.ERROR, object_store_memory=80 * 1024**2)
    try:
        tuner = tune.Tuner(
            tune.with_resources(_trial, {"cpu": 1}),
            param_space={"trial": tune.grid_search(trials)},
            tune_config=tune.TuneConfig(metric="greedy_return", mode="max", reuse_actors=False),
            run_config=tune.RunConfig(name="ppo_tune", storage_path=str(out / "ray"), verbose=0),
        )
        grid = tuner.fit()
        for i in range(len(grid)):
            if grid[i].error:
                print(f"a trial failed: {str(grid[i].error).splitlines()[-1][:300]}", file=sys.stderr)
    finally:
        ray.shutdown()


def by_setting(rows: list[dict]) -> dict[str, list[dict]]:
    """The rows grouped by their values (as JSON, in the rows' order of first appearance)."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(json.dumps(r["values"]), []).append(r)
    return groups


def table(rows: list[dict]) -> list[list]:
    from sb3_baselines import held_out

    out = []
    groups = by_setting(rows)
    # in the order of the values, whichever grid each setting was run in
    for values in sorted(groups, key=lambda v: tuple(json.loads(v).values())):
        runs = groups[values]
        scores = held_out(runs)
        top = max((v for r in runs for _, v in r["curve"]), default=float("nan"))
        out.append([
            ", ".join(f"{k} {v:g}" for k, v in json.loads(values).items()), len(runs),
            f"{scores['solved']}/{len(runs)}", scores["interval"], f"{scores['rate']:.2f}", f"{top:.1f}",
            f"{scores['truncated']:.0f}",
        ])  # fmt: skip
    return out


def best(rows: list[dict]) -> tuple[dict, float]:
    """The setting whose final held-out returns have the highest IQM over its seeds, and that IQM
    (the first in the rows' order on a tie)."""
    from shapesort.sweep.summary import iqm

    scored = {values: iqm([r["mean_return"] for r in runs]) for values, runs in by_setting(rows).items()}
    top = max(scored, key=lambda v: scored[v])
    return json.loads(top), scored[top]


HEADERS = ["setting", "seeds", "seeds sorting all right", "IQM final held-out return [95%]",
           "median all-correct rate", "highest curve point", "median truncated episodes"]  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="shapesort/ShapeSort-v0")
    p.add_argument("--seeds", type=seed_list, default=[0, 1], metavar="LIST")
    p.add_argument("--steps", type=int, default=1_000_000, help="env steps a trial")
    p.add_argument("--eval-every", type=int, default=EVAL_EVERY, help="env steps between curve points")
    p.add_argument("--param", type=parse_param, action="append", default=None, metavar="NAME=V1,V2",
                   help="a PPO value and the values it takes (repeatable; replaces the default grid)")  # fmt: skip
    p.add_argument("--cpus", type=int, default=os.cpu_count() or 1, help="Ray's CPUs: trials at once")
    p.add_argument("--out", type=Path, default=HERE.parent / "runs" / "ppo_tune", help="the trials' files")
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the rows as JSON to FILE")
    p.add_argument("--from-json", type=Path, default=None, help="table the rows of an earlier --save instead")
    args = p.parse_args()
    sys.path.insert(0, str(HERE.parent / "src"))
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
    else:
        if args.steps < 1 or args.eval_every < 1 or args.cpus < 1:
            p.error("--steps, --eval-every and --cpus must be at least 1")
        grid = dict(args.param) if args.param else GRID
        todo = [(values, seed) for values in settings(grid) for seed in args.seeds]
        left = [(v, s) for v, s in todo if not (args.out / trial_name(args.env, v, s)).exists()]
        if left:
            run_grid(args.env, left, args.steps, args.eval_every, args.cpus, args.out)
        rows = finished(args.env, todo, args.out)
        if args.save is not None and args.save.exists():  # a grid run after another: keep the other's rows
            kept = [r for r in json.loads(args.save.read_text()) if (r["values"], r["seed"]) not in todo]
            rows = kept + rows
        save_rows(args.save, rows)
    print_table(HEADERS, table(rows))
    if rows:
        values, score = best(rows)
        setting = ", ".join(f"{k} {v:g}" for k, v in values.items())
        print(f"the best setting by the IQM of its final held-out returns: {setting} ({score:.1f})")
    print(sgemm_line(rows))


if __name__ == "__main__":
    main()
