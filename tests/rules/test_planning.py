"""Shortest paths over a queue's episode: the planners against brute force and each other."""

from __future__ import annotations

import numpy as np
import pytest

from shapesort.rules import planning
from shapesort.rules.spec import MOVE_PX, START_X
from shapesort.rules.task import FAR, SortTask


@pytest.mark.parametrize("task", [SortTask(queue=2), SortTask(("shape", "color", "size"), queue=2)])
def test_a_trials_cost_to_its_best_drop_point_is_its_shortest_path(task: SortTask) -> None:
    for values in task.objects()[:: max(1, task.n_objects // 16)]:
        costs = planning.trial_costs(task, values)
        for p in range(0, 41, 4):
            assert costs[p].min() == task.shortest_trial(values, start_x=p * MOVE_PX)


def test_the_all_knowing_plan_is_brute_forces_best() -> None:
    task = SortTask(queue=2)
    objects = [(3, 0), (0, 3)]  # a cross then a yellow circle: far apart, both ways
    costs = [planning.trial_costs(task, v) for v in objects]
    start = START_X // MOVE_PX
    brute = min(costs[0][start, d] + costs[1][d].min() for d in range(41))
    assert planning.episode_steps(task, objects, None) == brute


@pytest.mark.parametrize("task", [SortTask(queue=2), SortTask(n_bins=6, queue=2), SortTask(("shape", "size"), queue=4)])
def test_seeing_the_next_objects_saves_nothing_on_a_line(task: SortTask) -> None:
    """The nearest point of the bin is always an optimal drop point: every planner takes the
    episode's fewest steps, episode by episode."""
    rng = np.random.default_rng(0)
    for _ in range(30):
        objects = rng.integers(0, task.n_bins, size=(5, task.stages))
        best = planning.episode_steps(task, objects, None)
        for k in (0, 1, 2):
            assert planning.episode_steps(task, objects, k) == best


def test_a_planner_that_drops_too_deep_pays_for_it() -> None:
    """The property is not a tautology: a fixed drop at a bin's far edge costs more."""
    task = SortTask(queue=2)
    objects = [(0, 0), (3, 3)]
    costs = [planning.trial_costs(task, v) for v in objects]
    start = START_X // MOVE_PX
    far_edge = min(d for d in range(41) if costs[0][start, d] < FAR)  # x = 0, away from bin 3
    deep = costs[0][start, far_edge] + costs[1][far_edge].min()
    assert deep == planning.episode_steps(task, objects, None) + 2 * (180 // MOVE_PX)
