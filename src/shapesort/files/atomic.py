"""Atomic files: a file is written whole or not at all.

A write goes to a temp file in the same folder, is fsynced, and is moved into place with
``os.replace``, so a crash at any moment leaves the old file or the new one, never half of one
(POSIX ``rename(2)``: the replacement is atomic).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from shapesort.errors import CheckpointError

#: The name prefix of every temp file; a killed run's leftovers are found by it.
TMP_PREFIX = ".tmp-"


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def default_file_mode() -> int:
    """0o666 less the umask: what ``open()`` would give; mkstemp's temp files are 0o600."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(
    path: Path, write: Callable[[Any], None], *, keep_previous: Path | None = None, suffix: str = ""
) -> None:
    """Call ``write(binary_file)`` on a temp file and move it to ``path`` once it is complete.

    With ``keep_previous``, the file that ``path`` held before is moved there first. Raises
    ``CheckpointError`` (after removing the temp file) when the write fails.
    """
    path = Path(path)
    folder = path.parent
    try:
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX + path.name + ".", suffix=suffix, dir=folder)
    except OSError as err:
        raise CheckpointError(f"{path}: could not be written ({err.strerror or err})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, default_file_mode())
        if keep_previous is not None and path.exists():
            os.replace(path, keep_previous)
        os.replace(tmp, path)
    except BaseException as err:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(err, OSError):
            raise CheckpointError(f"{path}: could not be written ({err.strerror or err})") from None
        raise
    _fsync_dir(folder)


def remove_stale_temp_files(folder: Path, subfolders: tuple[str, ...] = ()) -> list[Path]:
    """Delete temp files that a killed run left behind in ``folder`` and in its ``subfolders``;
    returns what was removed."""
    removed = []
    for stale in (p for where in (".", *subfolders) for p in (Path(folder) / where).glob(TMP_PREFIX + "*")):
        try:
            stale.unlink()
            removed.append(stale)
        except OSError:
            pass
    return removed
