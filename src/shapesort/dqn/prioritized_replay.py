"""Proportional prioritized replay (Schaul et al., 2016, "Prioritized Experience Replay", ICLR).

A transition ``i`` is sampled with probability ``P(i) = p_i^alpha / sum_k p_k^alpha``, where
``p_i = |delta_i| + eps`` is its last TD error; a new transition enters at the largest priority
seen so far, so it is replayed at least once soon (section 3.3). The bias this brings is
corrected by importance-sampling weights ``w_i = (N P(i))^-beta``, divided by the batch's
largest so that they only scale the step down, with ``beta`` annealed to 1 over training
(section 3.4). Sampling is stratified: the total priority is cut into ``B`` equal segments and
one transition is drawn from each (appendix B.2.1).

The sum tree is a flat numpy array over a power-of-two number of leaves; sampling descends it
for the whole batch at once, and a priority update rewrites the affected path of every leaf
level by level.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, NamedTuple

import numpy as np
import torch

from shapesort.common.replay import Batch, Obs, ReplayBuffer


class SumTree:
    """Sums over ``capacity`` non-negative leaves; ``find`` maps prefix sums to leaves."""

    def __init__(self, capacity: int):
        self.capacity = int(capacity)
        self.leaves = 1 << max(0, (self.capacity - 1).bit_length())  # a power of two >= capacity
        self.depth = self.leaves.bit_length() - 1
        self.nodes = np.zeros(2 * self.leaves, dtype=np.float64)  # node k has children 2k, 2k + 1; the root is 1

    @property
    def total(self) -> float:
        return float(self.nodes[1])

    def get(self, indices: np.ndarray) -> np.ndarray:
        return self.nodes[self.leaves + np.asarray(indices)]

    def set(self, indices: np.ndarray, values: np.ndarray) -> None:
        """Set leaves (the last value wins for a repeated index) and refresh their ancestors."""
        nodes = np.asarray(indices, dtype=np.int64) + self.leaves
        self.nodes[nodes] = values
        # a whole level at a time: a parent shared by two leaves is written twice, with the same sum
        for _ in range(self.depth):
            nodes >>= 1
            self.nodes[nodes] = self.nodes[2 * nodes] + self.nodes[2 * nodes + 1]

    def set_one(self, index: int, value: float) -> None:
        """:meth:`set` for one leaf, in plain Python: the buffer does this on every env step."""
        nodes = self.nodes
        node = int(index) + self.leaves
        nodes[node] = value
        for _ in range(self.depth):
            node >>= 1
            nodes[node] = nodes[2 * node] + nodes[2 * node + 1]

    def find(self, prefix: np.ndarray, filled: int | None = None) -> np.ndarray:
        """For each prefix sum ``u`` in ``[0, total)``, the leaf ``i`` with
        ``sum(leaves[:i]) <= u < sum(leaves[:i + 1])``; never a leaf at or past ``filled`` (the
        slots holding transitions, from 0: default all), whose priority is 0."""
        u = np.array(prefix, dtype=np.float64)
        node = np.ones(len(u), dtype=np.int64)
        for _ in range(self.depth):
            left = 2 * node
            go_right = u >= self.nodes[left]
            u -= np.where(go_right, self.nodes[left], 0.0)
            node = left + go_right
        # rounding can land on an empty leaf past the filled ones: step back to the last filled one
        return np.minimum(node - self.leaves, (self.capacity if filled is None else filled) - 1)


class PrioritizedSample(NamedTuple):
    batch: Batch
    indices: np.ndarray  # the buffer slots sampled, for update_priorities
    weights: torch.Tensor  # (B,) float32 importance-sampling weights, at most 1


class PrioritizedReplayBuffer(ReplayBuffer):
    """A :class:`ReplayBuffer` that samples in proportion to priority.

    Args:
        alpha: how strongly priorities skew sampling (0: uniform; the paper: 0.6).
        eps: added to every |TD error|, so that no transition becomes unsampleable.
        Other arguments as :class:`ReplayBuffer`.
    """

    def __init__(self, *, alpha: float = 0.6, eps: float = 1e-3, **buffer: Any):
        super().__init__(**buffer)  # capacity, obs_dim or obs_shape, seed
        if not 0 <= alpha <= 1:
            raise ValueError(f"alpha must be in [0, 1], got {alpha}")
        self.alpha, self.eps = float(alpha), float(eps)
        self.tree = SumTree(self.capacity)
        self.max_priority = 1.0  # of |delta| + eps, before the alpha power

    def add(
        self, obs: Obs, action: int, reward: float, next_obs: Obs, terminated: bool, truncated: bool, discount: float
    ) -> None:
        slot = self.pos
        super().add(obs, action, reward, next_obs, terminated, truncated, discount)
        self.tree.set_one(slot, self.max_priority**self.alpha)

    def sample_prioritized(self, batch_size: int, beta: float, device: torch.device | str = "cpu") -> PrioritizedSample:
        """A stratified sample of ``batch_size`` slots, with weights ``(N P(i))^-beta / max``."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        total = self.tree.total
        prefix = (np.arange(batch_size) + self.rng.random(batch_size)) * (total / batch_size)
        idx = self.tree.find(np.minimum(prefix, np.nextafter(total, 0)), self.size)
        if self.skip is not None:  # P(i) over the slots not skipped: a constant factor, which the max cancels
            top = np.nextafter(total, 0)
            idx = self.redraw_skipped(idx, lambda n: self.tree.find(self.rng.random(n) * top, self.size))
        probs = self.tree.get(idx) / total
        weights = (self.size * probs) ** -beta
        weights = (weights / weights.max()).astype(np.float32)
        batch = self._gather(idx, torch.device(device))
        return PrioritizedSample(batch, idx, torch.from_numpy(weights).to(batch.obs.device))

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """New priorities ``|delta| + eps`` for the slots just trained on."""
        priorities = np.abs(np.asarray(td_errors, dtype=np.float64)) + self.eps
        self.max_priority = max(self.max_priority, float(priorities.max()))
        self.tree.set(indices, priorities**self.alpha)

    def state_dict(self, *, rows: bool = True) -> dict[str, Any]:
        # the priorities stay with the counters, rows or not: a float per slot, not a frame
        state = super().state_dict(rows=rows)
        state["priorities"] = torch.from_numpy(self.tree.get(np.arange(self.size)).copy())
        state["max_priority"] = self.max_priority
        state["alpha"] = self.alpha
        return state

    def load_state_dict(
        self, state: dict[str, Any], rows: Iterable[tuple[int, dict[str, np.ndarray]]] | None = None
    ) -> None:
        if "priorities" not in state:
            raise ValueError("the checkpoint's buffer holds no priorities (it was not trained with --per)")
        super().load_state_dict(state, rows)
        priorities = state["priorities"].numpy()
        if priorities.shape != (self.size,):
            raise ValueError(f"buffer priorities have shape {tuple(priorities.shape)}, expected ({self.size},)")
        self.tree = SumTree(self.capacity)
        if self.size:
            self.tree.set(np.arange(self.size), priorities)
        self.max_priority = float(state["max_priority"])
