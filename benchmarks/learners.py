"""The learner ablation: each variant of the ladder x each learner, over seeds, on shapesort-sweep.

    python benchmarks/learners.py [--seeds 0-4] [--cap 150000] [--variants v0,Size,...]
                                  [--arms default,dueling,...] [--save FILE]
    python benchmarks/learners.py --from-json FILE [FILE ...]    # table saved rows

Each learner arm is one ``shapesort-sweep`` whose grid is the variants (``--param env=...``),
into ``runs/learners/<arm>``, so a rerun reuses every finished trial and resumes a killed one.
A run solves when it stops at its variant's target: the best greedy return, with paths within
1.05x the shortest (the return alone with a queue). Sweeps start Ray, so on a machine whose
tests may only talk to loopback run this inside ``unshare -n`` (docs: sweeps).

For each (variant, arm) it prints solved k/n, the interquartile mean of the env steps to solve
with a 95% percentile bootstrap over the seeds (an unsolved seed counts at the cap, so an IQM
over unsolved seeds is a lower bound, marked '>'), the IQM of the final greedy return over the
variant's best, and the median all-correct rate of ``shapesort-eval --episodes 100`` on each
final model of the ``--heldout-arms`` (the default's). ``--save FILE`` adds every trial's row to FILE, as JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "learners"
VARIANTS = {
    "v0": "ShapeSort-v0",
    "Size": "ShapeSortSize-v0",
    "Texture": "ShapeSortTexture-v0",
    "6": "ShapeSort6-v0",
    "Queue": "ShapeSortQueue-v0",
    "Pixels": "ShapeSortPixels-v0",
}
#: Each arm's settings over the default preset (Hessel et al., 2018, "Rainbow", add the same three
#: to DQN one at a time, and all together), and under every arm an update every env step: the
#: default's update ratio when the vector cells ran, before --update-every 2. A ``--param`` of
#: the same name replaces it (the pixel cells give ``update_every=2``, the default's today).
BASE = ["update_every=1"]
ARMS = {
    "default": [],
    "dueling": ["dueling=true"],
    "per": ["per=true"],
    "nstep3": ["n_step=3"],
    "all": ["dueling=true", "per=true", "n_step=3"],
}


def base_settings(extra: list[str]) -> list[str]:
    """``BASE``, less the settings that ``extra`` (``--param``) gives again."""
    given = {item.split("=", 1)[0] for item in extra}
    return [item for item in BASE if item.split("=", 1)[0] not in given]


def update_every(extra: list[str]) -> int:
    """The update ratio that a sweep with ``--param`` items ``extra`` ran at."""
    sys.path.insert(0, str(ROOT / "src"))
    from shapesort.training.config import TrainConfig

    settings = dict(item.split("=", 1) for item in [*base_settings(extra), *extra])
    return int(settings.get("update_every", TrainConfig().update_every))


def sweep(arm: str, variants: list[str], seeds: str, cap: int, extra: list[str]) -> Path:
    out = RUNS / arm
    envs = ",".join(f"shapesort/{VARIANTS[v]}" for v in variants)
    command = [sys.executable, "-m", "shapesort", "sweep", "--out", str(out), "--seeds", seeds,
               "--param", f"env={envs}", "--max-env-steps", str(cap)]  # fmt: skip
    for item in [*base_settings(extra), *ARMS[arm], *extra]:
        command += ["--param", item]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"sweep {arm} failed:\n{done.stderr[-2000:]}")
    return out


def heldout_all_correct(folder: Path) -> float:
    """``shapesort-eval --episodes 100`` of a trial's final model: its all-correct rate."""
    out = subprocess.run(
        [sys.executable, "-m", "shapesort", "eval", "--model", str(folder / "model.pt"), "--episodes", "100", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(json.loads(out.stdout)["all_correct_rate"])


def trial_folder(out: Path, row: dict) -> Path:
    """The run folder of a results.csv row: the trial of that env and seed."""
    for folder in sorted((out / "trials").glob(f"*/seed{row['seed']}")):
        if json.loads((folder / "config.json").read_text())["env"] == row["env"]:
            return folder
    raise SystemExit(f"no trial folder for {row['env']} seed {row['seed']} under {out}")


def cell(rows: list[dict]) -> dict:
    sys.path.insert(0, str(ROOT / "src"))
    from shapesort.rules.spec import DEFAULT_TRIALS
    from shapesort.rules.task import task_of
    from shapesort.sweep.summary import iqm, iqm_interval

    best = task_of(rows[0]["env"], {}).best_return(DEFAULT_TRIALS)
    steps = np.array([float(r["env_steps_to_solve"]) if r["solved"] == "1" else float(r["cap"]) for r in rows])
    finals = np.array([float(r["final_greedy_return"]) / best for r in rows])
    low, high = iqm_interval(steps)
    return {
        "solved": sum(r["solved"] == "1" for r in rows),
        "runs": len(rows),
        "iqm_steps": iqm(steps),
        "ci": (low, high),
        "bound": any(r["solved"] != "1" for r in rows),
        "iqm_final_share": iqm(finals),
        "heldout": float(np.median([float(r["heldout_all_correct"]) for r in rows]))
        if all("heldout_all_correct" in r for r in rows)
        else None,
        "cap": int(rows[0]["cap"]),
        # rows saved before the field ran at BASE's update every env step
        "update_every": int(rows[0].get("update_every", 1)),
    }


def table(rows: list[dict]) -> None:
    print("| variant | learner | seeds | env-step cap | update every | solved | IQM env steps to solve | 95% CI "
          "| IQM final greedy / best | median held-out all-correct |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for variant in VARIANTS.values():
        for arm in ARMS:
            group = [r for r in rows if r["arm"] == arm and r["env"] == f"shapesort/{variant}"]
            if not group:
                continue
            c = cell(group)
            mark = "> " if c["bound"] else ""
            print(
                f"| {variant} | {arm} | {c['runs']} | {c['cap']:,} | {c['update_every']} | {c['solved']}/{c['runs']} "
                f"| {mark}{c['iqm_steps']:,.0f} | [{c['ci'][0]:,.0f}, {c['ci'][1]:,.0f}] "
                f"| {c['iqm_final_share']:.2f} | {'-' if c['heldout'] is None else format(c['heldout'], '.2f')} |"
            )


def best_arms(rows: list[dict]) -> None:
    """A line per variant: each arm's solved seeds and IQM final greedy share, side by side."""
    for variant in VARIANTS.values():
        parts = []
        for arm in ARMS:
            group = [r for r in rows if r["arm"] == arm and r["env"] == f"shapesort/{variant}"]
            if group:
                c = cell(group)
                parts.append(f"{arm} {c['solved']}/{c['runs']} and {c['iqm_final_share']:.2f}")
        if parts:
            print(f"{variant}, solved and IQM final greedy / best: {'; '.join(parts)}.")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0-4")
    p.add_argument("--cap", type=int, default=150_000)
    p.add_argument("--variants", default="v0,Size,Texture,6,Queue")
    p.add_argument("--arms", default=",".join(ARMS))
    p.add_argument("--param", action="append", default=[],
                   help="a setting under every arm, as in shapesort-sweep (it replaces BASE's)")  # fmt: skip
    p.add_argument("--heldout-arms", default="default", help="the arms whose final models get a held-out eval")
    p.add_argument("--save", type=Path, default=None, help="add this run's rows to FILE (JSON)")
    p.add_argument("--from-json", type=Path, nargs="+", default=None, help="table saved rows instead of running")
    args = p.parse_args()
    if args.from_json:
        rows = [row for path in args.from_json for row in json.loads(path.read_text())]
        table(rows)
        best_arms(rows)
        return
    sys.path.insert(0, str(ROOT / "src"))
    from shapesort.sweep.summary import read_rows

    variants = args.variants.split(",")
    envs = {f"shapesort/{VARIANTS[v]}" for v in variants}
    saved = json.loads(args.save.read_text()) if args.save and args.save.exists() else []
    ratio = update_every(args.param)
    for arm in args.arms.split(","):
        out = sweep(arm, variants, args.seeds, args.cap, args.param)
        for row in read_rows(out / "results.csv"):
            if row["env"] not in envs:
                continue
            row = {"arm": arm, "cap": args.cap, "update_every": ratio, **row}
            if arm in args.heldout_arms.split(","):
                row["heldout_all_correct"] = heldout_all_correct(trial_folder(out, row))
            saved = [r for r in saved if (r["arm"], r["env"], r["seed"]) != (arm, row["env"], row["seed"])]
            saved.append(row)
        if args.save:
            args.save.write_text(json.dumps(saved, indent=1) + "\n")
    table(saved)
    best_arms(saved)


if __name__ == "__main__":
    main()
