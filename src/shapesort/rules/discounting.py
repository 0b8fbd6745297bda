"""What a discount factor makes optimal: the exact discounted values of a task's trials.

A learner maximizes the discounted return, not the episode return. With ``gamma`` too small
for a task, the two part ways: for an object whose bin lies far from where it is, a wrong drop
(-10, then the next stage at once) can be worth more than the long walk to the right bin,
whose +10 and later stages the discount shrinks. With 0.9, every object of v0 is still sorted
right by the discounted optimum, but 3 of the 64 objects of ``ShapeSortSize-v0`` and 55 of the
256 of ``ShapeSortTexture-v0`` are not: there, no learner of the discounted return can learn a
perfect sort at that gamma, however long it trains. This module finds such gammas from the
rules alone, solving each stage of a trial exactly over its 41 grid points (the bootstrap is
cut at a trial's end, as the trainer's ``trial_end_terminal`` does, so trials are independent).

Imports numpy and the task only: the env side of the package, like ``task.py``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from shapesort.rules.spec import BOTH_CORRECT_BONUS, CORRECT_REWARD, DROP, MOVE_PX, START_X, WIDTH, WRONG_REWARD
from shapesort.rules.task import SortTask

#: The discounts that ``gamma="auto"`` picks from, shortest horizon first.
GAMMA_CHOICES: tuple[float, ...] = (0.9, 0.95, 0.97, 0.99)
_GRID = WIDTH // MOVE_PX + 1  # 41 positions, 0 to 800


def trial_q_values(task: SortTask, gamma: float, level: int | None = None) -> np.ndarray:
    """``(stages, objects, 41, 3)``: the optimal discounted action values of a trial at each
    stage, object and grid position, while every drop so far was right (the bonus still open).

    Moves earn nothing, so within a stage the best value at ``x`` is that of the best drop point
    ``y`` reached in ``|x - y|`` moves, ``gamma**|x - y| * drop(y)``, or 0 for never dropping
    (what value iteration from 0 gives a loop). A drop's value needs only the next stage's, so
    the stages are solved from the last back.
    """
    stages = task.level(level)
    values = np.array(task.objects())[:, :stages]  # (objects, stages)
    grid = np.arange(_GRID)
    reach = gamma ** task.grid_moves.astype(np.float64)  # [x, y]
    left, right = np.maximum(grid - 1, 0), np.minimum(grid + 1, _GRID - 1)
    q = np.zeros((stages, len(values), _GRID, 3))
    after_open = after_lost = np.zeros((len(values), _GRID))  # the values after the trial: 0
    for s in reversed(range(stages)):
        right_bin = task.grid_bins[None, :] == values[:, s, None]
        bonus = BOTH_CORRECT_BONUS if s + 1 == stages else 0.0
        drop_open = np.where(right_bin, CORRECT_REWARD + bonus + gamma * after_open, WRONG_REWARD + gamma * after_lost)
        drop_lost = np.where(right_bin, CORRECT_REWARD, WRONG_REWARD) + gamma * after_lost
        v_open = np.maximum((drop_open[:, None, :] * reach[None]).max(axis=-1), 0.0)
        v_lost = np.maximum((drop_lost[:, None, :] * reach[None]).max(axis=-1), 0.0)
        q[s, :, :, 0], q[s, :, :, 1], q[s, :, :, DROP] = gamma * v_open[:, left], gamma * v_open[:, right], drop_open
        after_open, after_lost = v_open, v_lost
    return q


def sorted_right(task: SortTask, gamma: float, level: int | None = None) -> np.ndarray:
    """``(objects, 41)`` bool: whether the discounted optimum, started at each grid position,
    drops the object into its right bin at every stage of the level."""
    q = trial_q_values(task, gamma, level)
    stages = q.shape[0]
    objects = np.arange(q.shape[1])[:, None]
    x = np.broadcast_to(np.arange(_GRID), (q.shape[1], _GRID)).copy()
    right = np.ones(x.shape, dtype=bool)
    values, grid_bins = np.array(task.objects()), task.grid_bins
    for s in range(stages):
        dropped = np.zeros(x.shape, dtype=bool)
        for _ in range(_GRID + 1):  # the optimum never revisits a point, so it drops within 41 moves
            action = q[s, objects, x].argmax(axis=-1)  # ties as torch's argmax: the first
            drop_now = (action == DROP) & ~dropped
            right &= ~drop_now | (grid_bins[x] == values[:, s, None])
            dropped |= drop_now
            x = np.where(dropped, x, np.clip(x + np.where(action == 0, -1, 1), 0, _GRID - 1))
        right &= dropped
    return right


@lru_cache(maxsize=64)
def _sorting_share(attributes: tuple[str, ...], n_bins: int, queue: int, gamma: float) -> float:
    task = SortTask(attributes, n_bins, queue)
    right = sorted_right(task, gamma)
    # an object starts at x = 400, except with a queue, where it starts where the last one left
    return float(right.mean() if queue else right[:, START_X // MOVE_PX].mean())


def sorting_share(task: SortTask, gamma: float) -> float:
    """The share of (object, start) pairs that the discounted optimum sorts right at every stage:
    1.0 when a perfect sort is what ``gamma`` rewards most."""
    return _sorting_share(task.attributes, task.n_bins, task.queue, float(gamma))


def sorting_gamma(task: SortTask, choices: tuple[float, ...] = GAMMA_CHOICES) -> float:
    """The smallest of ``choices`` whose discounted optimum sorts every object right: the
    shortest horizon, which spreads values fastest (0.9 for v0), that still rewards a perfect
    sort most. The largest choice if none does."""
    for gamma in choices:
        if sorting_share(task, gamma) == 1.0:
            return gamma
    return choices[-1]
