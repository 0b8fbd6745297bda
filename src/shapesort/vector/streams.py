"""One random stream per sub-env, read in blocks: what lets a batched env draw exactly what N
single envs draw.

A :class:`~shapesort.env.ShapeSortEnv` draws each attribute of an object with
``np_random.integers(n_bins)``. N envs hold N independent PCG64 generators, and no NumPy call
draws from N generators at once. But a generator's ``integers(n, size=k)`` gives the same values
as k calls of ``integers(n)``, and leaves it in the same state (both read the bit generator one
32-bit word at a time, and the half word it keeps is part of its state). So each stream draws a
block of values ahead, and a step reads from the blocks by indexing; only a stream whose block
runs out draws again, once every ``BLOCK / (stages + 1)`` trials or so.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding

from shapesort.errors import ResetNeeded

#: Values drawn ahead per stream: a refill every few thousand trials.
BLOCK = 8192


class DrawStreams:
    """``num_envs`` streams of uniform integers in ``0..n - 1``, each one env's ``np_random``."""

    def __init__(self, num_envs: int, n: int) -> None:
        if not 1 <= n <= 256:
            raise ValueError(f"n must be in 1..256, the values a uint8 block holds; got {n}")
        self.n = n
        self.generators: list[np.random.Generator | None] = [None] * num_envs
        self.seeds: list[int | None] = [None] * num_envs
        self.block = np.zeros((num_envs, BLOCK), dtype=np.uint8)  # 8 kB a stream: values below n <= 256
        self.pos = np.full(num_envs, BLOCK, dtype=np.int64)  # read so far in each block
        # the state each generator had before the first value of its block: get_state replays from it
        self.block_start: list[dict[str, Any] | None] = [None] * num_envs
        self._offsets: dict[int, np.ndarray] = {}  # np.arange(count), by count: a step draws a few counts

    def seed(self, env: int, seed: int | None) -> None:
        """Seed stream ``env`` as ``Env.reset(seed=seed)`` seeds ``np_random``; ``None`` seeds an
        unseeded stream from the OS, as ``Env.np_random`` does, and leaves a seeded one alone."""
        if seed is None and self.generators[env] is not None:
            return
        self.generators[env], self.seeds[env] = seeding.np_random(seed)
        self.pos[env] = BLOCK
        self._refill(env)

    def take(self, envs: np.ndarray, count: int) -> np.ndarray:
        """The next ``count`` values of each stream in ``envs`` (distinct indices): ``(len(envs), count)``."""
        if len(envs) == 0:
            return np.zeros((0, count), dtype=self.block.dtype)
        at = self.pos.take(envs)
        ends = at + count
        late = ends > BLOCK  # the few streams whose block ran out
        if late.any():
            for env in envs[late]:
                self._refill(int(env))
            at = self.pos.take(envs)
            ends = at + count
        offsets = self._offsets.get(count)
        if offsets is None:
            offsets = self._offsets[count] = np.arange(count)
        at += envs * BLOCK  # where each stream's next value sits in the flat blocks
        values = self.block.reshape(-1).take(at[:, None] + offsets)
        self.pos[envs] = ends
        return values

    def _refill(self, env: int) -> None:
        """Keep the unread values of ``env``'s block and draw the rest anew, after them."""
        generator, read = self.generators[env], int(self.pos[env])
        assert generator is not None, "seed a stream before drawing from it"
        self.block_start[env] = self._advanced(env, read) if read < BLOCK else dict(generator.bit_generator.state)
        unread = self.block[env, read:].copy()
        self.block[env, : len(unread)] = unread
        self.block[env, len(unread) :] = generator.integers(self.n, size=read)
        self.pos[env] = 0

    def _advanced(self, env: int, read: int) -> dict[str, Any]:
        """The state of ``env``'s generator after the first ``read`` values of its block."""
        start = self.block_start[env]
        assert start is not None
        replay = np.random.Generator(np.random.PCG64())
        replay.bit_generator.state = start
        replay.integers(self.n, size=read)
        return dict(replay.bit_generator.state)

    def get_state(self, env: int) -> dict[str, Any]:
        """What :meth:`ShapeSortEnv.get_rng_state` would give for this env: its generator's state
        after exactly the values drawn so far."""
        if self.generators[env] is None:
            raise ResetNeeded(f"sub-env {env} has not been reset yet: it has no random stream")
        return self._advanced(env, int(self.pos[env]))

    def set_state(self, env: int, state: dict[str, Any]) -> None:
        """Continue stream ``env`` from a :meth:`get_state` (or a single env's ``get_rng_state``)."""
        generator = np.random.Generator(np.random.PCG64())
        generator.bit_generator.state = state
        self.generators[env], self.seeds[env] = generator, -1  # as Env.np_random_seed after np_random is set
        self.pos[env] = BLOCK
        self._refill(env)
