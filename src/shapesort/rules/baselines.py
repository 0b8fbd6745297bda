"""Reference policies to compare learners with: the oracle (a perfect sorter) and random.

Both follow the evaluator's policy interface: a batch of observations in, actions out.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from shapesort.rules.spec import DROP, LEFT, N_ACTIONS, RIGHT, WIDTH, bin_indices
from shapesort.rules.task import SortTask


def oracle_policy(obs: np.ndarray) -> np.ndarray:
    """Move to the target bin's nearest edge and drop: the shortest correct trial (return 30)."""
    obs = np.atleast_2d(obs)
    stage = obs[:, 0] > 0.5
    target = np.where(stage, obs[:, 5:9].argmax(axis=1), obs[:, 1:5].argmax(axis=1))
    x = np.rint(obs[:, 9] * WIDTH).astype(np.int64)
    current = bin_indices(x)
    return np.where(current == target, DROP, np.where(current < target, RIGHT, LEFT))


def oracle_for(task: SortTask) -> Callable[[np.ndarray], np.ndarray]:
    """The oracle of any vector-observation task of the family: at each stage, move toward the
    bin of that stage's attribute and drop once inside it (a perfect sort; in v0 also the
    shortest, :func:`oracle_policy`)."""
    n, stages = task.n_bins, task.stages

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(obs)
        stage = np.rint(obs[:, 0] * (stages - 1)).astype(np.int64) if stages > 1 else np.zeros(len(obs), np.int64)
        one_hots = obs[:, 1 : 1 + task.block].reshape(len(obs), stages, n)
        target = one_hots[np.arange(len(obs)), stage].argmax(axis=1)
        x = obs[:, task.x_index] * WIDTH
        current = np.minimum((x * n // WIDTH).astype(np.int64), n - 1)
        return np.where(current == target, DROP, np.where(current < target, RIGHT, LEFT))

    return policy


class RandomPolicy:
    """Uniformly random actions from its own seeded Generator."""

    def __init__(self, seed: int | None = None):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.integers(0, N_ACTIONS, size=len(np.atleast_2d(obs)))
