"""One run owns its folder: an OS lock on ``DIR/run.lock`` for as long as a training run lives.

Without it, two runs on one folder (a scheduler that restarts a job whose old process is still
alive, say) both write ``checkpoint.pt`` and ``metrics.csv``, and the second silently resumes
from the first one's checkpoint in flight. ``fcntl.flock`` is released by the kernel when its
holder exits, however it exits, so a run killed with kill -9 leaves no stale lock behind.
Readers (``shapesort-eval``, ``shapesort-plot``) take no lock.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Sequence
from pathlib import Path

from shapesort.errors import TrainingError

LOCK_NAME = "run.lock"


class RunLock:
    """``with RunLock(folder):`` holds the folder, or raises ``TrainingError`` naming its holder."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd: int | None = None

    def __enter__(self) -> RunLock:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            raise TrainingError(f"{self.path}: cannot create the run lock ({err.strerror or err})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise TrainingError(
                f"{self.folder}: another training run (pid {holder}) is using this folder; "
                "wait for it to end, or train into another --checkpoint-dir"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        # The file stays: removing it would let a third run lock a new file while a second
        # still waits on the old one.
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def prepare_folder(folder: Path, *, files: Sequence[str] = (), folders: Sequence[str] = ()) -> Path:
    """Create a run folder, or check an existing one: a folder, writable, and where it holds the
    run's ``files`` and ``folders`` (names in it), each of its kind. A folder where a file goes
    would fail the run's first write after it trained a round, so it is refused before."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise TrainingError(f"{folder}: cannot create the checkpoint folder ({err.strerror})") from None
    if not folder.is_dir():
        raise TrainingError(f"{folder}: is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise TrainingError(f"{folder}: the checkpoint folder is not writable")
    hint = "move it away, or train into another --checkpoint-dir"
    for name in files:
        if (folder / name).is_dir():
            raise TrainingError(f"{folder / name}: is a folder where the run keeps a file; {hint}")
    for name in folders:
        if (folder / name).exists() and not (folder / name).is_dir():
            raise TrainingError(f"{folder / name}: is a file where the run keeps a folder; {hint}")
    return folder
