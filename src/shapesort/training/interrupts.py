"""Ctrl-C and SIGTERM during training: the run finishes its round and checkpoints, never mid-write."""

from __future__ import annotations

import os
import signal
from types import FrameType
from typing import Any


class StopFlag:
    """SIGINT and SIGTERM set a flag that the loop reads after each round, so that the round in
    flight is finished and checkpointed and a checkpoint is never cut mid-write.

    A second signal exits at once; that is safe because files are only ever replaced atomically.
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
            os._exit(128 + signum)
        self.signal = signum

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
