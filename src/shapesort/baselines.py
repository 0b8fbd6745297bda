"""Reference policies to compare learners with: the oracle (a perfect sorter) and random.

Both follow the evaluator's policy interface: a batch of observations in, actions out.
"""

from __future__ import annotations

import numpy as np

from shapesort.spec import DROP, LEFT, N_ACTIONS, RIGHT, WIDTH, bin_indices


def oracle_policy(obs: np.ndarray) -> np.ndarray:
    """Move to the target bin's nearest edge and drop: the shortest correct trial (return 30)."""
    obs = np.atleast_2d(obs)
    stage = obs[:, 0] > 0.5
    target = np.where(stage, obs[:, 5:9].argmax(axis=1), obs[:, 1:5].argmax(axis=1))
    x = np.rint(obs[:, 9] * WIDTH).astype(np.int64)
    current = bin_indices(x)
    return np.where(current == target, DROP, np.where(current < target, RIGHT, LEFT))


class RandomPolicy:
    """Uniformly random actions from its own seeded Generator."""

    def __init__(self, seed: int | None = None):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.integers(0, N_ACTIONS, size=len(np.atleast_2d(obs)))
