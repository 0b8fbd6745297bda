"""Files that torch writes and reads: written atomically, read without running code.

Every file is written to a temp file in the same folder, fsynced, and moved into place with
``os.replace`` (:func:`atomic_save`), so a crash at any moment leaves the old file or the new
one, never half of one. Every file is read with ``torch.load(weights_only=True)``
(:func:`safe_load`): loading a file never runs code from it, and there is no unsafe fallback
(PyTorch's ``torch.load`` documentation: "weights_only").
"""

from __future__ import annotations

import pickletools
import warnings
from pathlib import Path
from typing import Any

import torch

from shapesort.errors import CheckpointError
from shapesort.files.atomic import atomic_write

CHECKPOINT_FORMAT = "shapesort-checkpoint"
MODEL_FORMAT = "shapesort-model"
SEGMENT_FORMAT = "shapesort-buffer-segment"
#: The version each format is written with now.
FORMAT_VERSION = 1
CHECKPOINT_VERSION = 2  # 2: the replay buffer's rows are in segment files beside the checkpoint
#: The versions of each format that this shapesort reads.
READABLE_VERSIONS = {MODEL_FORMAT: (1,), CHECKPOINT_FORMAT: (1, 2), SEGMENT_FORMAT: (1,)}


def atomic_save(obj: Any, path: Path, *, keep_previous: Path | None = None) -> None:
    """``torch.save(obj)`` to ``path`` atomically (see :func:`atomic_write`)."""
    atomic_write(path, lambda fh: torch.save(obj, fh), keep_previous=keep_previous)


def safe_load(path: Path, *, expected_format: str | tuple[str, ...]) -> dict[str, Any]:
    """Load a shapesort file with ``weights_only=True`` and check its format and version."""
    path = Path(path)
    formats = (expected_format,) if isinstance(expected_format, str) else expected_format
    if not path.exists():
        raise CheckpointError(f"{path}: no such file")
    if path.is_dir():
        raise CheckpointError(f"{path}: is a folder, not a model or checkpoint file")
    if not path.is_file():  # a device, a pipe or a socket: reading it could block or never end
        raise CheckpointError(f"{path}: is not a regular file, not a model or checkpoint file")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: is empty")
    try:
        with warnings.catch_warnings():  # torch warns about odd pickles; we report one line
            warnings.simplefilter("ignore")
            data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - every failure mode becomes one clear line
        if "unsupported global" in str(err).lower() or _names_callables(path):
            reason = "it holds objects that could run code, which shapesort refuses to load"
            raise CheckpointError(f"{path}: not a readable shapesort file ({reason})") from None
        raise CheckpointError(f"{path}: not a shapesort model or checkpoint ({_looks_like(path)})") from None
    if not isinstance(data, dict) or data.get("format") not in formats:
        raise CheckpointError(f"{path}: not a shapesort {' or '.join(f.split('-')[1] for f in formats)} file")
    readable = READABLE_VERSIONS.get(data["format"], (FORMAT_VERSION,))
    if data.get("version") not in readable or isinstance(data.get("version"), bool):
        raise CheckpointError(
            f"{path}: format version {data.get('version')!r} is not supported "
            f"(this shapesort reads version {' or '.join(map(str, readable))})"
        )
    return data


def _names_callables(path: Path) -> bool:
    """Whether a plain pickle file imports a callable to call it (GLOBAL and REDUCE opcodes):
    what makes unpickling run code. Read with pickletools, which only lists the opcodes."""
    with open(path, "rb") as fh:
        if fh.read(1) != b"\x80":  # pickle protocols 2 and later start with PROTO
            return False
        fh.seek(0)
        try:
            names = {op.name for op, _, _ in pickletools.genops(fh)}
        except Exception:  # noqa: BLE001 - a damaged pickle names nothing we can see
            return False
    return bool(names & {"GLOBAL", "STACK_GLOBAL", "INST"}) and bool(names & {"REDUCE", "NEWOBJ", "OBJ", "INST"})


def _looks_like(path: Path) -> str:
    """What a file that torch cannot load seems to be, from its first bytes."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"PK\x03\x04"):
        return "a PyTorch file that is truncated or damaged"
    for magic, kind in ((b"\x89PNG", "a PNG image"), (b"%PDF", "a PDF document"), (b"\x80", "a pickle")):
        if head.startswith(magic):
            return f"it looks like {kind}"
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        return "it holds binary data that is no PyTorch file"
    first = text.lstrip()[:1]
    if first in ("{", "["):
        return "it looks like a JSON file"
    if "," in text.split("\n", 1)[0]:
        return "it looks like a CSV file"
    return "it looks like a text file"
