"""The info dict of a :class:`~shapesort.env.ShapeSortEnv` step, whose keys the env's docstring
lists (its Info section), in v0's order whatever the attributes."""

from __future__ import annotations

from typing import Any

from shapesort.rules.task import SortTask


class StepInfo:
    """``step_info(env, dropped, ...)`` -> the info of ``env`` (a ShapeSortEnv) after a step, or
    after a reset (no drop). It runs on every step: the keys are made once, here."""

    def __init__(self, task: SortTask) -> None:
        self.success_key = task.success_key
        self.names = [task.values[a] for a in task.attributes]
        self.keys = [(a, f"{a}_correct", f"sorted_{a}") for a in task.attributes]

    def __call__(
        self,
        env: Any,
        dropped: bool,
        drop_stage: int = -1,
        drop_bin: int = -1,
        correct: bool = False,
        dropped_values: list[int] | None = None,
        trial_end: bool = False,
    ) -> dict[str, Any]:
        info: dict[str, Any] = {"stage": env.stage, "trial": env.trial}
        keys, values = self.keys, env.values
        for i, names in enumerate(self.names):
            info[keys[i][0]] = names[values[i]]
        info["x"], info["score"], info["trials_done"] = env.x, env.score, env.trial
        for i, count in enumerate(env.correct):
            info[keys[i][1]] = count
        info[self.success_key] = env.all_correct
        info["steps_in_trial"], info["dropped"], info["drop_stage"] = env.steps_in_trial, dropped, drop_stage
        info["drop_bin"], info["correct"] = drop_bin, bool(correct)
        for i in range(len(keys)):
            info[keys[i][2]] = -1 if dropped_values is None else dropped_values[i]
        info["trial_end"] = trial_end
        return info
