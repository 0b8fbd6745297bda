"""The curriculum sweep: does a schedule of levels get Size and Texture to their stop sooner?

    python benchmarks/curriculum.py [--from-json docs/data/ladder.json]

Tables the ladder's rows (``benchmarks/ladder.py``: ``--arms ShapeSortTexture-v0:curriculum ...``
runs them) of the default learner on Size and Texture without a curriculum and with each
schedule in ``ladder.CURRICULUM_SCHEDULES``: 5 seeds each, and the IQM of the env steps to the
stop with a 95% bootstrap interval over seeds. A seed that did not reach the stop counts at its
cap, so an arm's IQM with an unsolved seed is a lower bound. The issue's target is the default
schedule on Texture at most 0.7x the IQM of the default without one.

Then, exact from the rules: how much of what a level taught still holds at the next. The
observation has no level input (v0's stays bit for bit), so a level-up changes the values of
the states both levels share: at level k the last stage's right drop ends the trial with the
bonus, at level k + 1 it leads on to one more stage.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np
from _runs import print_table, steps_to_stop  # noqa: E402  (run as a script folder)
from ladder import CURRICULUM_SCHEDULES, RECORDED

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("ShapeSortSize-v0", "ShapeSortTexture-v0")
#: The schedules, then those of the default's that ran before the replay skipped stale trial ends.
LEARNERS = [
    *(name for name, _ in CURRICULUM_SCHEDULES),
    *dict.fromkeys(name for _, name in RECORDED if name.startswith("curriculum") and name.endswith("-replay-kept")),
]
TARGET_RATIO = 0.7


def steps_iqm(runs: list[dict]) -> tuple[float, int]:
    """The IQM env steps to the stop of ``runs`` (an unsolved seed at its cap), and the seeds solved."""
    from shapesort.sweep.summary import iqm

    return iqm(np.array([steps_to_stop(r) for r in runs])), sum(r["stopped_by"] == "target" for r in runs)


def arm_line(variant: str, learner: str, runs: list[dict], base_iqm: float | None) -> list:
    from shapesort.rules.task import task_of
    from shapesort.sweep.summary import iqm_interval

    (centre, solved), (low, high) = steps_iqm(runs), iqm_interval(np.array([steps_to_stop(r) for r in runs]))
    stages = task_of(f"shapesort/{variant}").stages
    starts = [r["level_starts"] for r in runs if len(r.get("level_starts") or ()) == stages - 1]  # reached the top
    top_at, rate = "-", "-"
    if starts:
        from shapesort.training.config import TrainConfig

        top = statistics.median(s[-1] for s in starts)  # the default's rate schedule, at that env step
        top_at, rate = f"{top:,.0f}", f"{TrainConfig().learning_rate(int(top)):.1e}"
    levels = ", ".join(str(r.get("final_level", "-")).split(" ")[0] for r in runs) if learner != "default" else "-"
    bound = "" if solved == len(runs) else " (at least)"  # an unsolved seed counts at its cap
    return [
        variant,
        learner,
        f"{solved}/{len(runs)}",
        f"{centre:,.0f} [{low:,.0f}, {high:,.0f}]{bound}",
        "1.00" if base_iqm is None else f"{centre / base_iqm:.2f}{bound}",
        top_at,
        rate,
        levels,
        f"{statistics.median(r['greedy_return'] for r in runs):.1f} of {runs[0]['best_possible']:g}",
        f"{statistics.median(r['heldout_all_correct'] for r in runs):.2f}",
        f"{runs[0]['cap']:,}",
    ]


def sweep_table(rows: list[dict]) -> tuple[list[list], list[str]]:
    table, lines = [], []
    for variant in VARIANTS:
        base = [r for r in rows if r["variant"] == variant and r["learner"] == "default"]
        if not base:
            continue
        base_iqm, _ = steps_iqm(base)
        table.append(arm_line(variant, "default", base, None))
        caps = {r["cap"] for r in rows if r["variant"] == variant and r["learner"] in LEARNERS}
        for cap in sorted(c for c in caps if c < base[0]["cap"]):  # the default's runs had room to run on
            within = sum(r["stopped_by"] == "target" and r["env_steps"] <= cap for r in base)
            reached = f"{within} of {len(base)} seeds reached the stop within {cap:,} env steps"
            lines.append(f"{variant}: without a curriculum, {reached}.")
        for learner in LEARNERS:
            arm = (variant, learner)
            runs = sorted((r for r in rows if (r["variant"], r["learner"]) == arm), key=lambda r: r["seed"])
            if runs:
                table.append(arm_line(variant, learner, runs, base_iqm))
                if variant == "ShapeSortTexture-v0" and learner == "curriculum":
                    centre, solved = steps_iqm(runs)
                    ratio = centre / base_iqm
                    # an unsolved seed counts at its cap, so its ratio is a lower bound: met needs every seed
                    met = "met" if ratio <= TARGET_RATIO and solved == len(runs) >= 5 else "not met"
                    lines.append(
                        f"The target, Texture's stop with the default schedule in at most {TARGET_RATIO}x the IQM "
                        f"env steps without a curriculum: {ratio:.2f}x, {solved} of {len(runs)} seeds solved: {met}."
                    )
    return table, lines


def level_up_lines() -> list[str]:
    """What a level-up keeps, from the exact optimal values of the states two levels share."""
    from shapesort.rules.discounting import sorting_gamma, trial_q_values
    from shapesort.rules.task import task_of

    lines = []
    for variant in VARIANTS:
        task = task_of(f"shapesort/{variant}", {})
        gamma = sorting_gamma(task)
        for level in range(1, task.stages):
            below, above = trial_q_values(task, gamma, level), trial_q_values(task, gamma, level + 1)[:level]
            kept = (below.argmax(-1) == above.argmax(-1)).mean()
            change = np.abs(below - above)
            lines.append(
                f"{variant} (gamma {gamma:g}), level {level} to {level + 1}: the best action of "
                f"{kept:.1%} of the states the levels share stays the same; their optimal values move "
                f"by {change.mean():.2f} on average (at most {change.max():.2f})."
            )
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from-json", type=Path, default=ROOT / "docs" / "data" / "ladder.json")
    args = p.parse_args()
    rows = json.loads(args.from_json.read_text())
    table, lines = sweep_table(rows)
    headers = ["variant", "learner", "solved", "IQM env steps to the stop [95%]", "against the default",
               "median env steps at the top level's start (seeds that reached it)", "learning rate there",
               "level each seed ended at",
               "median final greedy return", "median held-out all-correct rate", "cap (env steps)"]  # fmt: skip
    print_table(headers, table)
    for line in [*lines, *level_up_lines()]:
        print(line)


if __name__ == "__main__":
    main()
