"""Replay segments: a run's replay buffer on disk, in append-only files beside its checkpoint.

A frame buffer is gigabytes, and at each checkpoint most of it was on disk already. So a
checkpoint does not hold the buffer's rows: each one writes the transitions added since the
one before as a new **segment** in ``buffer/``, and ``checkpoint.pt`` names the segments that
hold the rows it needs (:class:`SegmentRef`). A segment never changes once written:

- its name is its transitions' numbers and a hash of its rows, so a write can only replace a
  file with the same bytes: the same seed writes the same files, and no write changes a file
  that a checkpoint names;
- it is written atomically and fsynced before the checkpoint that names it, so ``kill -9`` at
  any moment leaves a checkpoint whose segments are all on disk;
- it is deleted only once neither ``checkpoint.pt`` nor ``checkpoint.prev.pt`` names it.

Each field's rows are zlib-compressed, as Dopamine's replay buffer gzips each array it
checkpoints (``circular_replay_buffer.save``): a rendered frame is mostly flat colour, and
compresses many times over at zlib's fastest level. zlib's stream checksum (Adler-32) makes a
damaged segment an error, never wrong rows.

:class:`ReplaySegments` keeps a run's account: the buffer numbers its transitions as it takes
them (``ReplayBuffer.added``), so a checkpoint writes those numbered from where the last one
stopped, and names every segment that still holds a kept row. A run writes each transition
once, however often it checkpoints, and a resume reads each kept row once.
"""

from __future__ import annotations

import hashlib
import warnings
import zlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import torch

from shapesort.common.replay import ReplayBuffer
from shapesort.errors import CheckpointError
from shapesort.files.torch_files import CHECKPOINT_FORMAT, FORMAT_VERSION, SEGMENT_FORMAT, atomic_save, safe_load

#: The folder beside checkpoint.pt that holds the segments.
SEGMENTS_DIR = "buffer"
SUFFIX = ".seg.pt"
#: zlib's fastest level: flat-coloured frames compress well even so (docs/results.md, the pixel twin).
LEVEL = 1


class SegmentRef(TypedDict):
    """A segment as a checkpoint names it: its file, and the transitions ``[start, end)`` it holds."""

    name: str
    start: int
    end: int
    bytes: int  # the file's size, so a truncated file is found before a resume reads it


def write_segment(folder: Path, start: int, fields: dict[str, np.ndarray]) -> SegmentRef:
    """Write the rows of transitions ``start, start + 1, ...`` as a new segment in ``folder``."""
    rows = {len(column) for column in fields.values()}
    if len(rows) != 1:
        raise ValueError(f"a segment's fields have different lengths: {sorted(rows)}")
    end = start + rows.pop()
    packed, digest = {}, hashlib.sha256()
    for name, column in fields.items():
        # zlib reads the rows in place: a view of the buffer, never a copy of it
        compressed = zlib.compress(np.ascontiguousarray(column).data.cast("B"), LEVEL)
        digest.update(name.encode() + compressed)
        packed[name] = {"zlib": _as_tensor(compressed), "dtype": column.dtype.str, "shape": list(column.shape)}
    folder.mkdir(exist_ok=True)
    name = f"{start:012d}-{end:012d}-{digest.hexdigest()[:16]}{SUFFIX}"
    path = folder / name
    header = {"format": SEGMENT_FORMAT, "version": FORMAT_VERSION, "start": start, "end": end}
    atomic_save({**header, "fields": packed}, path)
    return {"name": name, "start": start, "end": end, "bytes": path.stat().st_size}


def _as_tensor(data: bytes) -> torch.Tensor:
    """``data`` as a uint8 tensor that shares its bytes: torch.save only reads them."""
    with warnings.catch_warnings():  # bytes are read-only, and torch warns of it
        warnings.simplefilter("ignore", UserWarning)
        return torch.frombuffer(data, dtype=torch.uint8)


def read_segment(folder: Path, ref: SegmentRef) -> dict[str, np.ndarray]:
    """The rows of one segment, checked against what the checkpoint says it holds."""
    path = folder / ref["name"]
    data = safe_load(path, expected_format=SEGMENT_FORMAT)
    if (data.get("start"), data.get("end")) != (ref["start"], ref["end"]):
        raise CheckpointError(f"{path}: holds transitions {data.get('start')}..{data.get('end')}, not {ref}")
    fields, digest = {}, hashlib.sha256()
    try:
        for name, packed in data["fields"].items():
            compressed = packed["zlib"].numpy().tobytes()
            digest.update(name.encode() + compressed)
            raw = zlib.decompress(compressed)
            column = np.frombuffer(raw, dtype=np.dtype(packed["dtype"])).reshape(packed["shape"])  # read-only
            if len(column) != ref["end"] - ref["start"]:
                raise ValueError(f"field {name!r} has {len(column)} rows")
            fields[name] = column
        if not ref["name"].endswith(f"-{digest.hexdigest()[:16]}{SUFFIX}"):
            raise ValueError("its rows are not the ones its name was hashed from")
    except (KeyError, TypeError, ValueError, zlib.error) as err:
        raise CheckpointError(f"{path}: a damaged replay segment ({err})") from None
    return fields


def missing_segment(folder: Path, refs: Iterable[SegmentRef]) -> str | None:
    """Why ``refs`` cannot all be read from ``folder`` (a file gone or cut short), or None."""
    for ref in refs:
        path = folder / ref["name"]
        if not path.is_file():
            return f"its replay segment {path} is missing"
        if path.stat().st_size != ref["bytes"]:
            return f"its replay segment {path} has {path.stat().st_size} bytes, not {ref['bytes']}"
    return None


def remove_segments_except(folder: Path, keep: set[str]) -> list[Path]:
    """Delete the segments in ``folder`` that are not named in ``keep``; returns what went."""
    removed = []
    for path in folder.glob("*" + SUFFIX) if folder.is_dir() else ():
        if path.name not in keep:
            try:
                path.unlink()
                removed.append(path)
            except OSError:
                pass
    return removed


def segment_refs(buffer_state: dict[str, Any] | None) -> list[SegmentRef]:
    """The segments that a checkpoint's buffer names (none for a buffer held inline, or none)."""
    if buffer_state is None:
        return []
    refs = buffer_state.get("segments", [])
    if not isinstance(refs, list) or not all(
        isinstance(r, dict) and isinstance(r.get("name"), str) and "/" not in r["name"] and r["name"] != ".."
        for r in refs
    ):
        raise CheckpointError("its replay buffer names its segments in a form shapesort does not write")
    return refs


#: The most bytes of rows in one segment: a checkpoint that writes a whole frame buffer (the
#: first one after a resume from rows held inline) holds one segment's compressed bytes at a time.
SEGMENT_BYTES = 64 * 2**20


class ReplaySegments:
    """The segments of one run folder's replay buffer, and how far they reach.

    Call :meth:`save` for the buffer's part of a checkpoint, and :meth:`committed` once the
    checkpoint naming them is on disk.

    Args:
        folder: the run's folder; the segments go in its ``buffer/``.
        previous: the previous checkpoint, whose segments stay until a newer one replaces it.
    """

    def __init__(self, folder: Path, previous: Path | None = None):
        self.folder = Path(folder) / SEGMENTS_DIR
        self.previous = previous
        self.refs: list[SegmentRef] = []  # the segments that the latest checkpoint names, in order
        # those that checkpoint.prev.pt names: read from it before the first pruning, since a
        # run may start beside the checkpoints of an earlier one (--fresh, or a resume)
        self._previous: list[SegmentRef] | None = None

    @property
    def saved_to(self) -> int:
        """Transitions numbered below this are on disk (those the buffer still keeps)."""
        return self.refs[-1]["end"] if self.refs else 0

    def save(self, buffer: ReplayBuffer) -> dict[str, Any]:
        """Write the transitions that are not on disk yet; returns the checkpoint's buffer entry."""
        refs = [ref for ref in self.refs if ref["end"] > buffer.added - buffer.size]  # hold a kept row
        row_bytes = sum(getattr(buffer, name)[0].nbytes for name in buffer._fields)
        most = max(1, SEGMENT_BYTES // row_bytes)  # rows per segment
        for start, end in buffer.pieces(self.saved_to):
            for a in range(start, end, most):
                refs.append(write_segment(self.folder, a, buffer.rows(a, min(a + most, end))))
        self.refs = refs
        return {**buffer.state_dict(rows=False), "segments": list(refs)}

    def committed(self, *, with_buffer: bool = True) -> None:
        """The checkpoint is on disk, naming :attr:`refs` (``with_buffer``) or no buffer: delete the
        segments that neither it nor the previous checkpoint names (those of a killed write, and
        those overwritten since)."""
        if not with_buffer:
            self.refs = []
        if self._previous is None:
            self._previous = self._read_previous()
        remove_segments_except(self.folder, {ref["name"] for ref in (*self.refs, *self._previous)})
        self._previous = list(self.refs)

    def _read_previous(self) -> list[SegmentRef]:
        path = self.previous
        if path is None or not path.is_file():
            return []
        try:
            return segment_refs(safe_load(path, expected_format=CHECKPOINT_FORMAT).get("buffer"))
        except CheckpointError:  # unreadable: no resume can use it, nor its segments
            return []

    def restore(self, buffer: ReplayBuffer, state: dict[str, Any]) -> None:
        """Load a checkpoint's buffer entry into ``buffer``: from its segments, or inline (0.1.0's
        checkpoints, whose rows the next checkpoint then writes as segments)."""
        self.refs = list(segment_refs(state))
        buffer.load_state_dict(state, self._rows(self.refs) if "segments" in state else None)

    def _rows(self, refs: list[SegmentRef]) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
        for ref in refs:  # one segment in memory at a time
            yield ref["start"], read_segment(self.folder, ref)


def read_replay_buffer(folder: Path, state: dict[str, Any]) -> ReplayBuffer:
    """The replay buffer that the checkpoint in ``folder`` holds (``state``: its buffer entry),
    for a look at what a run stored: ``buffer.obs[: buffer.size]`` and so on."""
    shape = tuple(int(n) for n in state.get("obs_shape", [state["obs_dim"]]))
    actions = tuple(int(n) for n in state.get("action_shape", []))
    buffer = ReplayBuffer(capacity=int(state["capacity"]), obs_shape=shape, action_shape=actions)
    ReplaySegments(folder).restore(buffer, state)
    return buffer
