"""When a run checkpoints: every few seconds of training, and on Ctrl-C or SIGTERM, after which
the run finishes its round and checkpoints, never mid-write."""

from __future__ import annotations

import os
import signal
from types import FrameType
from typing import Any

#: Training seconds between checkpoints, at least, per second the last checkpoint took to
#: write: writes then take at most a tenth of a run, however slow the disk.
TRAINING_PER_WRITE = 9.0


def checkpoint_due(since_last: float, last_write: float, interval: float) -> bool:
    """Whether a checkpoint is due, ``since_last`` seconds of training after the last one ended,
    which took ``last_write`` seconds: every ``interval`` seconds (0: every round), and no
    sooner than ``TRAINING_PER_WRITE`` times the last write."""
    return since_last >= interval and (interval == 0 or since_last >= TRAINING_PER_WRITE * last_write)


class StopFlag:
    """SIGINT and SIGTERM set a flag that the loop reads after each round, so that the round in
    flight is finished and checkpointed and a checkpoint is never cut mid-write.

    A second signal stops at once; that is safe because files are only ever replaced atomically.
    A second SIGINT raises ``KeyboardInterrupt``, as Python's own handler does, so that a
    notebook's kernel lives on; a second SIGTERM exits the process.
    """

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopFlag:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signal is not None:
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            os._exit(128 + signum)
        self.signal = signum

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
