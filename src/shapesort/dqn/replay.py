"""Replay: the buffer of transitions, the n-step collector that fills it, and the sampled batch.

- :class:`ReplayBuffer`: preallocated typed numpy arrays with a ring index, sampled with its
  own seeded ``numpy.random.Generator`` (after SB3's ``buffers.py``); it keeps ``terminated``
  apart from ``truncated`` so that a time-limit truncation is bootstrapped through.
- :class:`NStepCollector`: turns one env's one-step transitions into n-step ones.
- :class:`Batch`: a sampled minibatch, as tensors.
"""

from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple

import numpy as np
import torch

#: An observation: a float32 vector, or a uint8 frame.
Obs = np.ndarray


class Batch(NamedTuple):
    """A sampled minibatch, as tensors on the agent's device.

    It has no ``truncated`` field: a time-limit cut is bootstrapped through, so the update
    never reads it (the buffer keeps it, for the record of each transition).
    """

    obs: torch.Tensor  # (B, obs_dim) float32, or (B, H, W, 3) uint8 frames
    actions: torch.Tensor  # (B,) int64
    rewards: torch.Tensor  # (B,) float32: the (n-step) discounted reward sum
    next_obs: torch.Tensor  # (B, obs_dim) float32: the state to bootstrap from
    terminated: torch.Tensor  # (B,) float32: 1 where no bootstrapping from next_obs
    discounts: torch.Tensor  # (B,) float32: gamma ** (steps between obs and next_obs)


class ReplayBuffer:
    """A ring buffer of transitions in preallocated numpy arrays.

    Args:
        capacity: transitions kept; the oldest are overwritten first. The paper uses
            50,000. Larger keeps early random experience longer (more diverse, staler).
        obs_dim: length of an observation vector.
        seed: seed of the buffer's own Generator, so sampling is reproducible and does
            not disturb any other random stream.
        obs_shape: the shape of an image observation instead (``(H, W, 3)``); frames are
            kept as uint8, 4 times smaller than float32, and scaled by the network.
    """

    def __init__(
        self,
        *,
        capacity: int = 50_000,
        obs_dim: int = 10,
        seed: int | None = None,
        obs_shape: tuple[int, ...] | None = None,
    ):
        if capacity < 1:
            raise ValueError(f"capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.obs_shape = (int(obs_dim),) if obs_shape is None else tuple(int(n) for n in obs_shape)
        self.obs_dim = self.obs_shape[0] if len(self.obs_shape) == 1 else int(np.prod(self.obs_shape))
        dtype = np.float32 if len(self.obs_shape) == 1 else np.uint8
        self.obs = np.zeros((capacity, *self.obs_shape), dtype=dtype)
        self.next_obs = np.zeros((capacity, *self.obs_shape), dtype=dtype)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.truncated = np.zeros(capacity, dtype=np.float32)
        self.discounts = np.zeros(capacity, dtype=np.float32)
        self.pos = 0  # next slot to write
        self.size = 0  # filled slots
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return self.size

    def add(
        self, obs: Obs, action: int, reward: float, next_obs: Obs, terminated: bool, truncated: bool, discount: float
    ) -> None:
        i = self.pos
        self.obs[i] = obs
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_obs[i] = next_obs
        self.terminated[i] = terminated
        self.truncated[i] = truncated
        self.discounts[i] = discount
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample_indices(self, batch_size: int) -> np.ndarray:
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return self.rng.integers(0, self.size, size=batch_size)

    def sample(self, batch_size: int, device: torch.device | str = "cpu") -> Batch:
        return self._gather(self.sample_indices(batch_size), torch.device(device))

    def _gather(self, idx: np.ndarray, device: torch.device) -> Batch:
        if device.type == "cpu":  # from_numpy shares the gathered rows; .to() would only add overhead
            return Batch(*(torch.from_numpy(getattr(self, name)[idx]) for name in Batch._fields))
        return Batch(
            *(torch.from_numpy(getattr(self, name)[idx]).to(device, non_blocking=True) for name in Batch._fields)
        )

    # Tensors, not numpy arrays or pickled objects, so the checkpoint loads with
    # torch.load(weights_only=True), which unpickles tensors and plain containers only.
    def state_dict(self) -> dict[str, Any]:
        """The buffer as plain values and tensors. The tensors are views of the buffer's filled
        rows, not copies: a frame buffer is gigabytes, and a copy doubled a run's peak memory
        at every checkpoint. Save or copy the dict before the buffer takes another transition."""
        n = self.size
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "obs_shape": list(self.obs_shape),
            "pos": self.pos,
            "size": n,
            "rng": self.rng.bit_generator.state,
            # a prefix of a C-contiguous array is contiguous: from_numpy shares it, and torch.save
            # writes just its n rows
            **{name: torch.from_numpy(getattr(self, name)[:n]) for name in self._fields},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if int(state["obs_dim"]) != self.obs_dim or tuple(state.get("obs_shape", self.obs_shape)) != self.obs_shape:
            raise ValueError(
                f"buffer observations of shape {state.get('obs_shape', state['obs_dim'])}, not {self.obs_shape}"
            )
        n = int(state["size"])
        if n > self.capacity:
            raise ValueError(f"saved buffer holds {n} transitions, more than capacity {self.capacity}")
        for name in self._fields:
            data = state[name].numpy()
            if data.shape[0] != n:
                raise ValueError(f"buffer field {name!r} has {data.shape[0]} rows, expected {n}")
            getattr(self, name)[:n] = data
        self.size = n
        self.pos = int(state["pos"]) % self.capacity
        self.rng.bit_generator.state = state["rng"]

    _fields = ("obs", "next_obs", "actions", "rewards", "terminated", "truncated", "discounts")


class NStepCollector:
    """Turns one env's stream of one-step transitions into ``n``-step ones in ``buffer``.

    The stored reward is ``sum_k gamma**k r_k`` over up to ``n`` steps and the stored
    discount is ``gamma**k`` for the ``k`` steps it spans. At a terminal step every pending
    transition is flushed as terminal; at a truncation they are flushed bootstrapping from
    the last real observation, since a time limit is not a terminal state.

    Args:
        buffer: where the n-step transitions go (several collectors may share one).
        n: steps per return. 1 is plain DQN; larger spreads a reward back along the move
            sequence faster, at the price of some bias from exploratory actions.
        gamma: the discount.
    """

    def __init__(self, buffer: ReplayBuffer, *, n: int, gamma: float):
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.buffer, self.n, self.gamma = buffer, n, gamma
        self.pending: deque[tuple[np.ndarray, int, float]] = deque()

    def add(self, obs: Obs, action: int, reward: float, next_obs: Obs, cut: bool, truncated: bool) -> None:
        """One env step; ``cut``: no bootstrapping from ``next_obs`` (the episode, or a trial, ended)."""
        # copy: callers may reuse the array they passed (the trainer's lockstep obs buffer)
        self.pending.append((np.array(obs), action, reward))
        if cut or truncated:
            while self.pending:
                self._emit(next_obs, cut, truncated)
        elif len(self.pending) == self.n:
            self._emit(next_obs, False, False)

    def _emit(self, next_obs: Obs, terminated: bool, truncated: bool) -> None:
        ret = 0.0
        for k, (_, _, r) in enumerate(self.pending):
            ret += self.gamma**k * r
        obs, action, _ = self.pending.popleft()
        self.buffer.add(obs, action, ret, next_obs, terminated, truncated, self.gamma ** (len(self.pending) + 1))
