"""Replay: the buffer of transitions, the n-step collector that fills it, and the sampled batch.

- :class:`ReplayBuffer`: preallocated typed numpy arrays with a ring index, sampled with its
  own seeded ``numpy.random.Generator`` (after SB3's ``buffers.py``); it keeps ``terminated``
  apart from ``truncated`` so that a time-limit truncation is bootstrapped through.
- :class:`NStepCollector`: turns one env's one-step transitions into n-step ones.
- :class:`Batch`: a sampled minibatch, as tensors.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

import numpy as np
import torch

#: An observation: a float32 vector, or a uint8 frame.
Obs = np.ndarray
#: Draws of a skipped slot before the sample keeps it: skipped slots are a few percent of a buffer.
SKIP_TRIES = 64


class Batch(NamedTuple):
    """A sampled minibatch, as tensors on the agent's device.

    It has no ``truncated`` field: a time-limit cut is bootstrapped through, so the update
    never reads it (the buffer keeps it, for the record of each transition).
    """

    obs: torch.Tensor  # (B, obs_dim) float32, or (B, H, W, 3) uint8 frames
    actions: torch.Tensor  # (B,) int64, or (B, action_dim) float32 for continuous actions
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
        action_shape: ``()`` for a discrete action (int64), ``(d,)`` for a continuous one
            (float32).
    """

    def __init__(
        self,
        *,
        capacity: int = 50_000,
        obs_dim: int = 10,
        seed: int | None = None,
        obs_shape: tuple[int, ...] | None = None,
        action_shape: tuple[int, ...] = (),
    ):
        if capacity < 1:
            raise ValueError(f"capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.obs_shape = (int(obs_dim),) if obs_shape is None else tuple(int(n) for n in obs_shape)
        self.obs_dim = self.obs_shape[0] if len(self.obs_shape) == 1 else int(np.prod(self.obs_shape))
        dtype = np.float32 if len(self.obs_shape) == 1 else np.uint8
        self.obs = np.zeros((capacity, *self.obs_shape), dtype=dtype)
        self.next_obs = np.zeros((capacity, *self.obs_shape), dtype=dtype)
        self.action_shape = tuple(int(n) for n in action_shape)
        self.actions = np.zeros((capacity, *self.action_shape), dtype=np.float32 if self.action_shape else np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.truncated = np.zeros(capacity, dtype=np.float32)
        self.discounts = np.zeros(capacity, dtype=np.float32)
        self.pos = 0  # next slot to write
        self.size = 0  # filled slots
        # transitions ever added: those kept are numbers added - size .. added - 1, and number t
        # sits in slot t % capacity, so a checkpoint can tell which rows are new since the last
        self.added = 0
        self.rng = np.random.default_rng(seed)
        # slots -> bool, True where a slot must not be sampled now (a curriculum's stale trial
        # ends); None samples every slot. Drawn again until none is skipped.
        self.skip: Callable[[np.ndarray], np.ndarray] | None = None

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
        self.added += 1

    def sample_indices(self, batch_size: int) -> np.ndarray:
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = self.rng.integers(0, self.size, size=batch_size)
        return idx if self.skip is None else self.redraw_skipped(idx, lambda n: self.rng.integers(0, self.size, size=n))

    def redraw_skipped(self, idx: np.ndarray, draw: Callable[[int], np.ndarray]) -> np.ndarray:
        """``idx`` with each slot that ``skip`` names drawn again by ``draw(n)``, until none is
        (a sample from the slots not skipped); as drawn, after ``SKIP_TRIES`` tries."""
        assert self.skip is not None
        for _ in range(SKIP_TRIES):
            skipped = self.skip(idx)
            if not skipped.any():
                break
            idx[skipped] = draw(int(skipped.sum()))
        return idx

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
    def state_dict(self, *, rows: bool = True) -> dict[str, Any]:
        """The buffer as plain values and tensors; with ``rows=False`` only what is not a row
        (the sizes, the counters, the sampling stream), for a checkpoint that keeps its rows
        apart (:meth:`rows`).

        The row tensors are views of the buffer's filled rows, not copies: a frame buffer is
        gigabytes, and a copy doubled a run's peak memory at every checkpoint. Save or copy the
        dict before the buffer takes another transition."""
        n = self.size
        state: dict[str, Any] = {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "obs_shape": list(self.obs_shape),
            "action_shape": list(self.action_shape),
            "pos": self.pos,
            "size": n,
            "added": self.added,
            "rng": self.rng.bit_generator.state,
        }
        if rows:
            # a prefix of a C-contiguous array is contiguous: from_numpy shares it, and
            # torch.save writes just its n rows
            state.update({name: torch.from_numpy(getattr(self, name)[:n]) for name in self._fields})
        return state

    def pieces(self, start: int) -> list[tuple[int, int]]:
        """The transitions numbered ``start`` to ``added - 1`` that the buffer still holds, as
        ranges ``[a, b)`` of numbers whose slots are contiguous (at most two: the ring wraps)."""
        a, end = max(int(start), self.added - self.size), self.added
        out = []
        while a < end:
            b = min(end, a - a % self.capacity + self.capacity)  # to the end of the arrays at most
            out.append((a, b))
            a = b
        return out

    def rows(self, start: int, end: int) -> dict[str, np.ndarray]:
        """Views of the rows of transitions ``[start, end)``, one range of :meth:`pieces`."""
        wraps = (end - 1) // self.capacity != start // self.capacity
        if wraps or not self.added - self.size <= start < end <= self.added:
            raise ValueError(f"transitions [{start}, {end}) are not one contiguous piece of the buffer")
        i = start % self.capacity
        return {name: getattr(self, name)[i : i + end - start] for name in self._fields}

    def load_state_dict(
        self, state: dict[str, Any], rows: Iterable[tuple[int, dict[str, np.ndarray]]] | None = None
    ) -> None:
        """Load :meth:`state_dict`'s dict: its own row tensors, or, when it was saved with
        ``rows=False``, ``rows``: ``(start, fields)`` pairs, each the rows of transitions
        ``start, start + 1, ...``, that together hold every transition the buffer kept."""
        if int(state["obs_dim"]) != self.obs_dim or tuple(state.get("obs_shape", self.obs_shape)) != self.obs_shape:
            raise ValueError(
                f"buffer observations of shape {state.get('obs_shape', state['obs_dim'])}, not {self.obs_shape}"
            )
        if tuple(state.get("action_shape", ())) != self.action_shape:
            raise ValueError(f"buffer actions of shape {tuple(state['action_shape'])}, not {self.action_shape}")
        n, pos = int(state["size"]), int(state["pos"]) % self.capacity
        if n > self.capacity:
            raise ValueError(f"saved buffer holds {n} transitions, more than capacity {self.capacity}")
        # a buffer saved before the count was kept: any count that puts its rows where they are
        added = int(state.get("added", n if n < self.capacity else self.capacity + pos))
        if added < n or added % self.capacity != pos:
            raise ValueError(f"saved buffer counts {added} transitions, which does not fit its {n} rows at {pos}")
        self.size, self.pos, self.added = n, pos, added
        if rows is None:  # the dict's own tensors: those of the first n slots
            for name in self._fields:
                data = state[name].numpy()
                if data.shape[0] != n:
                    raise ValueError(f"buffer field {name!r} has {data.shape[0]} rows, expected {n}")
                getattr(self, name)[:n] = data
        else:
            self._put_rows(rows)
        self.rng.bit_generator.state = state["rng"]

    def _put_rows(self, rows: Iterable[tuple[int, dict[str, np.ndarray]]]) -> None:
        """Place pieces of consecutive transitions in their slots; together, in order, they must
        hold every kept transition once (rows the buffer has overwritten since are skipped)."""
        oldest = expected = self.added - self.size  # the oldest kept transition, the next one due
        for start, fields in rows:
            length = {name: len(fields[name]) for name in self._fields}
            if len(set(length.values())) != 1:
                raise ValueError(f"the rows from transition {start} have fields of different lengths {length}")
            a, b = max(start, oldest), min(start + length["obs"], self.added)
            if a >= b:  # overwritten since, all of it
                continue
            if a != expected:
                raise ValueError(f"the saved rows skip or repeat transitions: expected {expected}, got {a}")
            for pa, pb in self.pieces(a):
                pb = min(pb, b)
                if pa >= pb:
                    break
                slot = pa % self.capacity
                for name in self._fields:
                    getattr(self, name)[slot : slot + pb - pa] = fields[name][pa - start : pb - start]
            expected = b
        if expected != self.added:
            raise ValueError(f"the saved rows end at transition {expected}, not at {self.added}")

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
