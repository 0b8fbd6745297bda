"""Shortest paths over a whole episode of a queue: what seeing the next objects is worth.

In a queue each object starts where the last one was dropped (``ShapeSortQueue-v0``), so where
inside a bin the agent drops changes the next trial's path. A trial's shortest path from its
actual start is what the evaluator's path efficiency compares with; this module asks how much
shorter an episode gets when the drop points are chosen for the objects to come. Three
planners, on the 20 px grid of discrete moves, every drop right:

- **myopic**: each trial's shortest path from where it starts, ending at the nearest point of
  its last bin (what a perfect sorter that ignores the queue does);
- **lookahead k**: at each trial, the drop point that minimises this trial's steps plus the
  shortest path through the next ``k`` objects (those a queue of ``k`` shows), then the same
  again at the next trial (a receding horizon);
- **all-knowing**: the fewest steps for the whole episode, every object known in advance.

On a line the three agree: the rest of an episode's cost changes by at most one step per grid
step of its start, so a drop point deeper in the bin than the nearest costs as many moves now
as it could ever save later. Seeing the next objects saves nothing, and each trial's shortest
path from its actual start is the episode's. ``benchmarks/queue_paths.py`` measures it on
random episodes.

numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shapesort.rules.spec import MOVE_PX, START_X
from shapesort.rules.task import SortTask


def trial_costs(task: SortTask, values: Sequence[int]) -> np.ndarray:
    """``[p, d]``: the fewest steps (moves and the drops) that sort an object of ``values`` right
    from grid point ``p`` with its last drop at grid point ``d`` (at least ``FAR`` where ``d`` is
    not in the last stage's bin). ``min`` over ``d`` is ``SortTask.shortest_trial`` from ``p``."""
    return task.drop_costs(values) + task.stages


def _tail(costs: list[np.ndarray], points: int) -> np.ndarray:
    """``[p]``: the fewest steps through every trial of ``costs``, in order, starting at ``p``
    (zeros when there are none)."""
    ahead = np.zeros(points, dtype=np.int64)
    for cost in reversed(costs):
        ahead = (cost + ahead[None, :]).min(axis=1)
    return ahead


def episode_steps(task: SortTask, objects: Sequence[Sequence[int]], lookahead: int | None) -> int:
    """Steps to sort ``objects`` in order from x = 400, choosing each drop point with ``lookahead``
    objects seen ahead (0: myopic; None: all of them, the episode's optimum)."""
    costs = [trial_costs(task, values) for values in objects]
    points, start = len(task.grid_bins), START_X // MOVE_PX
    if lookahead is None:
        return int(_tail(costs, points)[start])
    total = 0
    for i, cost in enumerate(costs):
        plan = cost[start] + _tail(costs[i + 1 : i + 1 + lookahead], points)
        end = int(np.argmin(plan))  # ties: the lowest x, as any fixed rule
        total += int(cost[start, end])
        start = end
    return total


def planner_steps(
    task: SortTask, trials: int, episodes: int, lookaheads: Sequence[int | None], seed: int = 0
) -> dict[int | None, float]:
    """Mean steps per trial of each planner over the same ``episodes`` random episodes of
    ``trials`` objects each (drawn uniformly, as the env draws them)."""
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, task.n_bins, size=(episodes, trials, task.stages))
    out = {}
    for k in lookaheads:
        out[k] = float(np.mean([episode_steps(task, episode, k) for episode in draws])) / trials
    return out
