"""Checkpoint and model files: atomic writes and safe loads.

The seed's original wrote its checkpoint in place, so a crash mid-write destroyed the only
copy. Here every file is written to a temp file in the same folder, fsynced, and moved into
place with ``os.replace``; the previous checkpoint is kept as ``checkpoint.prev.pt``. At
every instant at least one of the two is complete (issue 4).

Files hold plain dicts, lists, numbers, strings and tensors only, and are always read with
``torch.load(weights_only=True)``: loading a file never runs code from it, and there is no
unsafe fallback (user-expectations.md: checkpoints).
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_FORMAT = "shapesort-checkpoint"
MODEL_FORMAT = "shapesort-model"
FORMAT_VERSION = 1

CHECKPOINT_NAME = "checkpoint.pt"
PREVIOUS_NAME = "checkpoint.prev.pt"
MODEL_NAME = "model.pt"
BEST_NAME = "best.pt"
TMP_PREFIX = ".tmp-"


class CheckpointError(Exception):
    """A file that cannot be used as a shapesort checkpoint or model; the message names it."""


def one_line(err: BaseException, limit: int = 120) -> str:
    """The first line of an exception's message (or its type), short enough for one error line."""
    text = str(err).strip()
    reason = text.splitlines()[0] if text else type(err).__name__
    return reason if len(reason) <= limit else reason[: limit - 3] + "..."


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


def atomic_save(obj: Any, path: Path, *, keep_previous: Path | None = None) -> None:
    """Write ``obj`` to ``path`` so that a crash at any moment leaves a complete file.

    With ``keep_previous``, the file that ``path`` held before is moved there first.
    Raises ``CheckpointError`` (after removing the temp file) when the write fails.
    """
    path = Path(path)
    folder = path.parent
    try:
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX + path.name + ".", dir=folder)
    except OSError as err:
        raise CheckpointError(f"{path}: could not be written ({err.strerror or err})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(obj, fh)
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


def remove_stale_temp_files(folder: Path) -> list[Path]:
    """Delete temp files that a killed run left behind; returns what was removed."""
    removed = []
    for stale in Path(folder).glob(TMP_PREFIX + "*"):
        try:
            stale.unlink()
            removed.append(stale)
        except OSError:
            pass
    return removed


def safe_load(path: Path, *, expected_format: str | tuple[str, ...]) -> dict[str, Any]:
    """Load a shapesort file with ``weights_only=True`` and check its format and version."""
    path = Path(path)
    formats = (expected_format,) if isinstance(expected_format, str) else expected_format
    if not path.exists():
        raise CheckpointError(f"{path}: no such file")
    if path.is_dir():
        raise CheckpointError(f"{path}: is a directory, not a checkpoint file")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: is empty")
    try:
        with warnings.catch_warnings():  # torch warns about odd pickles; we report one line
            warnings.simplefilter("ignore")
            data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - every failure mode becomes one clear line
        reason = one_line(err)
        if "weights_only" in str(err) or "Unsupported global" in str(err):
            reason = "it holds objects that could run code, which shapesort refuses to load"
        raise CheckpointError(f"{path}: not a readable shapesort file ({reason})") from None
    if not isinstance(data, dict) or data.get("format") not in formats:
        raise CheckpointError(
            f"{path}: not a shapesort {' or '.join(f.split('-')[1] for f in formats)} file"
        )
    if data.get("version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: format version {data.get('version')!r} is not supported "
            f"(this shapesort reads version {FORMAT_VERSION})"
        )
    return data
