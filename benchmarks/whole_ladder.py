"""The ladder, whole: every rung with the in-package learner that solves it, beside the baselines.

    python benchmarks/whole_ladder.py [--ladder docs/data/ladder.json] [--baselines docs/data/sb3_baselines.json]

Runs nothing: it tables the rows that ``benchmarks/ladder.py`` and ``benchmarks/sb3_baselines.py``
saved. Each rung's learner is the one ``shapesort-train --env ID`` picks with no other flag: the
DQN's default on the discrete ids, the SAC on continuous actions. Per rung it gives the seeds that
reached the stop (the best greedy return, with paths within 1.05x the shortest except with a queue)
and the IQM over seeds of the env steps and the training seconds to the stop, each with a 95%
percentile-bootstrap interval. A seed that did not reach the stop counts at its cap (its env steps
and seconds there), so such a cell is a lower bound and says "at least".

SB3's baselines ran a fixed budget and were scored by shapesort's evaluator, not stopped: a seed
of theirs counts as solved when its final policy sorted every held-out object right, and its env
steps are those at which its curve first reached the best return (its budget where it never did).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np
from _runs import print_table, sgemm_line, steps_to_stop  # noqa: E402  (run as a script folder)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"
#: (variant, the ladder's learner): the learner that the plain command picks, rung by rung, on
#: the newest version of each id (the -v0 that a -v1 superseded is the ladder's, in docs/results.md)
RUNGS = [
    *(
        (v, "default")
        for v in (
            "ShapeSort-v0",
            "ShapeSort6-v1",
            "ShapeSortSize-v1",
            "ShapeSortTexture-v1",
            "ShapeSortQueue-v0",
            "ShapeSortPixels-v0",
        )
    ),
    ("ShapeSortContinuous-v1", "sac"),
]
LEARNER_NAMES = {"default": "DQN (default)", "sac": "SAC (default)"}


def _cell(values: list[float], bound: bool, digits: int = 0) -> str:
    from shapesort.sweep.summary import iqm, iqm_interval

    low, high = iqm_interval(np.array(values))
    at_least = " (at least)" if bound else ""
    return f"{iqm(np.array(values)):,.{digits}f} [{low:,.{digits}f}, {high:,.{digits}f}]{at_least}"


def rung(variant: str, learner: str, runs: list[dict]) -> dict:
    """One rung's figures from its ladder rows (an unsolved seed at its cap)."""
    solved = sum(r["stopped_by"] == "target" for r in runs)
    return {
        "id": f"shapesort/{variant}",
        "learner": LEARNER_NAMES.get(learner, learner),
        "solved": f"{solved}/{len(runs)}",
        "env_steps": _cell([steps_to_stop(r) for r in runs], solved < len(runs)),
        "seconds": _cell([r["train_seconds"] for r in runs], solved < len(runs)),
        "heldout": f"{statistics.median(r['heldout_all_correct'] for r in runs):.2f}",
    }


def baseline(arm: str, runs: list[dict]) -> dict:
    """An SB3 arm's figures: solved where every held-out object was sorted right."""
    reached = [r["first_best_env_steps"] for r in runs]
    values = arm.partition(", ")[2]  # what the arm changes: "gamma 0.99"
    return {
        "id": runs[0]["env"],
        "learner": f"{runs[0]['algorithm']} (SB3 baseline{', ' + values if values else ''})",
        "solved": f"{sum(r['all_correct_rate'] == 1.0 for r in runs)}/{len(runs)}",
        "env_steps": _cell([s if s is not None else r["env_steps"] for s, r in zip(reached, runs)], None in reached),
        "seconds": _cell([r["train_seconds"] for r in runs], None in reached),
        "heldout": f"{statistics.median(r['all_correct_rate'] for r in runs):.2f}",
    }


def rungs(ladder_rows: list[dict], baseline_rows: list[dict]) -> list[dict]:
    """Every rung that has rows, then every baseline arm, in the order of RUNGS and of their file."""
    out = []
    for variant, learner in RUNGS:
        runs = [r for r in ladder_rows if (r["variant"], r["learner"]) == (variant, learner)]
        if runs:
            out.append(rung(variant, learner, runs))
    for arm in dict.fromkeys(r["arm"] for r in baseline_rows):
        out.append(baseline(arm, [r for r in baseline_rows if r["arm"] == arm]))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ladder", type=Path, default=DATA / "ladder.json", help="benchmarks/ladder.py's saved rows")
    p.add_argument("--baselines", type=Path, default=DATA / "sb3_baselines.json",
                   help="benchmarks/sb3_baselines.py's saved rows")  # fmt: skip
    args = p.parse_args()
    ladder_rows, baseline_rows = json.loads(args.ladder.read_text()), json.loads(args.baselines.read_text())
    rows = rungs(ladder_rows, baseline_rows)
    headers = ["id", "learner", "seeds solved", "IQM env steps to the stop [95%]", "IQM seconds to the stop [95%]",
               "median held-out all-correct"]  # fmt: skip
    print_table(headers, [list(r.values()) for r in rows])
    tabled = set(RUNGS)
    print(sgemm_line([r for r in ladder_rows if (r["variant"], r["learner"]) in tabled] + baseline_rows))


if __name__ == "__main__":
    main()
