"""The replay buffer on disk: each transition written once, in append-only segments that a
checkpoint names, pruned once no checkpoint names them, and read back into the same slots."""

import zlib

import numpy as np
import pytest

from shapesort.common.replay import ReplayBuffer
from shapesort.dqn.prioritized_replay import PrioritizedReplayBuffer
from shapesort.errors import CheckpointError
from shapesort.files.segments import SEGMENTS_DIR, ReplaySegments, missing_segment, read_segment, write_segment


def fill(buffer, n, rng):
    for _ in range(n):
        obs = rng.integers(0, 256, buffer.obs_shape).astype(buffer.obs.dtype)
        buffer.add(obs, int(rng.integers(3)), float(rng.random()), obs + 1, bool(rng.integers(2)), False, 0.9)


def files(folder):
    """Each segment file, with what would change if it were written again."""
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (folder / SEGMENTS_DIR).glob("*")}


def same(a, b):
    assert (a.pos, a.size, a.added) == (b.pos, b.size, b.added)
    for name in a._fields:
        assert np.array_equal(getattr(a, name)[: a.size], getattr(b, name)[: b.size]), name


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_checkpoints_write_each_transition_once_and_read_back_the_same_buffer(tmp_path, cls):
    rng = np.random.default_rng(0)
    buffer, segments = cls(capacity=7, obs_dim=3, seed=1), ReplaySegments(tmp_path)
    written = []
    for added in (0, 3, 5, 0, 6, 7, 2, 7, 1):  # around the ring several times, across the wrap
        fill(buffer, added, rng)
        before = files(tmp_path)
        state = segments.save(buffer)
        segments.committed()
        written += [(ref["start"], ref["end"]) for ref in state["segments"] if ref["name"] not in before]
        # the files already on disk are the same files, never written again
        after = files(tmp_path)
        assert {name: before[name] for name in after if name in before} == {n: after[n] for n in after if n in before}
        back = cls(capacity=7, obs_dim=3, seed=5)
        ReplaySegments(tmp_path).restore(back, state)
        same(buffer, back)
        assert back.rng.bit_generator.state == buffer.rng.bit_generator.state
        if cls is PrioritizedReplayBuffer:
            assert np.array_equal(back.tree.get(np.arange(back.size)), buffer.tree.get(np.arange(buffer.size)))
    # every transition that was still kept at a checkpoint was written once, in order
    assert written == sorted(written) and all(a[1] == b[0] for a, b in zip(written, written[1:]))
    assert written[0][0] == 0 and written[-1][1] == buffer.added
    # more transitions than it holds since the last checkpoint: only the kept ones are written
    fill(buffer, 10, rng)
    state = segments.save(buffer)
    new = [(r["start"], r["end"]) for r in state["segments"] if r["end"] > written[-1][1]]
    assert new[0][0] == buffer.added - 7 and new[-1][1] == buffer.added and sum(b - a for a, b in new) == 7
    segments.committed()
    # segments that no checkpoint names any more are gone: what is left holds about the buffer
    kept = {ref["name"] for ref in state["segments"]}
    on_disk = {p.name for p in (tmp_path / SEGMENTS_DIR).iterdir()}
    assert kept <= on_disk and len(on_disk) <= 2 * buffer.capacity


def test_a_segment_holds_frames_compressed_and_reads_back_exactly(tmp_path):
    frames = np.zeros((50, 64, 64, 3), dtype=np.uint8)
    frames[:, 20:40, 10:30] = np.arange(50, dtype=np.uint8)[:, None, None, None]  # flat colour, as a scene is
    ref = write_segment(tmp_path, 100, {"obs": frames, "rewards": np.arange(50, dtype=np.float32)})
    assert (ref["start"], ref["end"]) == (100, 150) and ref["bytes"] < frames.nbytes / 20
    back = read_segment(tmp_path, ref)
    assert np.array_equal(back["obs"], frames) and back["rewards"].dtype == np.float32


def test_a_missing_cut_or_damaged_segment_is_found_and_named(tmp_path):
    ref = write_segment(tmp_path, 0, {"obs": np.arange(4000, dtype=np.float32).reshape(400, 10)})
    path = tmp_path / ref["name"]
    assert missing_segment(tmp_path, [ref]) is None
    data = bytearray(path.read_bytes())
    path.write_bytes(data[:-10])
    assert "bytes" in missing_segment(tmp_path, [ref]) and ref["name"] in missing_segment(tmp_path, [ref])
    packed = zlib.compress(np.arange(4000, dtype=np.float32).reshape(400, 10).data.cast("B"), 1)
    at = data.find(packed)
    assert at > 0
    data[at + len(packed) // 2] ^= 0xFF  # inside the compressed rows
    path.write_bytes(data)
    with pytest.raises(CheckpointError) as err:
        read_segment(tmp_path, ref)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    path.unlink()
    assert "missing" in missing_segment(tmp_path, [ref])


def test_an_inline_buffer_of_an_older_checkpoint_loads_and_its_rows_are_then_written(tmp_path):
    rng = np.random.default_rng(2)
    buffer = ReplayBuffer(capacity=9, obs_dim=3, seed=1)
    fill(buffer, 13, rng)
    old = {k: v for k, v in buffer.state_dict().items() if k != "added"}  # as 0.1.0 saved it
    back, segments = ReplayBuffer(capacity=9, obs_dim=3, seed=4), ReplaySegments(tmp_path)
    segments.restore(back, old)
    assert back.size == 9 and back.pos == buffer.pos and back.added % 9 == buffer.pos
    for name in buffer._fields:
        assert np.array_equal(getattr(back, name), getattr(buffer, name))
    state = segments.save(back)  # nothing of it was on disk: all 9 rows are written
    assert sum(ref["end"] - ref["start"] for ref in state["segments"]) == 9
    again = ReplayBuffer(capacity=9, obs_dim=3)
    ReplaySegments(tmp_path).restore(again, state)
    same(back, again)


def test_rows_that_skip_or_repeat_transitions_are_refused(tmp_path):
    rng = np.random.default_rng(3)
    buffer = ReplayBuffer(capacity=5, obs_dim=2)
    fill(buffer, 4, rng)
    header = buffer.state_dict(rows=False)
    rows = buffer.rows(0, 4)
    with pytest.raises(ValueError, match="skip or repeat"):
        ReplayBuffer(capacity=5, obs_dim=2).load_state_dict(header, [(0, rows), (2, rows)])
    with pytest.raises(ValueError, match="end at transition 2"):
        ReplayBuffer(capacity=5, obs_dim=2).load_state_dict(header, [(0, {k: v[:2] for k, v in rows.items()})])


def test_a_segment_whose_rows_are_not_the_ones_its_name_was_hashed_from_is_refused(tmp_path):
    ref = write_segment(tmp_path, 0, {"obs": np.zeros((5, 3), dtype=np.float32)})
    other = write_segment(tmp_path, 0, {"obs": np.ones((5, 3), dtype=np.float32)})
    (tmp_path / other["name"]).replace(tmp_path / ref["name"])  # whole, readable, and the wrong rows
    with pytest.raises(CheckpointError, match="hashed"):
        read_segment(tmp_path, {**ref, "bytes": (tmp_path / ref["name"]).stat().st_size})
