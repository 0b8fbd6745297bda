"""A run's replay buffer on disk: each transition written once, whatever the checkpoints; a
checkpoint that lost a segment falls back; leftovers are removed; old checkpoints resume."""

import shutil

import numpy as np
import torch

import shapesort.files.segments as segments_mod
from shapesort.files.checkpoint import (
    CHECKPOINT_NAME,
    PREVIOUS_NAME,
    read_checkpoint,
    read_latest_checkpoint,
    read_resumable_checkpoint,
)
from shapesort.files.segments import SEGMENTS_DIR, read_replay_buffer, write_segment
from shapesort.files.torch_files import CHECKPOINT_FORMAT, atomic_save, safe_load
from shapesort.train import train
from test_resume import assert_same_run


def named(folder, name=CHECKPOINT_NAME):
    return {ref["name"] for ref in read_checkpoint(folder / name).buffer["segments"]}


def test_a_run_writes_each_transition_once_and_keeps_only_the_named_segments(tmp_path, tiny, monkeypatch):
    written = []
    real = segments_mod.write_segment

    def spy(folder, start, fields):
        written.append((start, start + len(fields["obs"])))
        return real(folder, start, fields)

    monkeypatch.setattr(segments_mod, "write_segment", spy)
    # a checkpoint after every round, and a buffer that wraps a few times
    result = train(tiny(tmp_path, episodes=6, buffer_size=100, seed=2))
    assert len(written) > 6 and written[0][0] == 0 and written[-1][1] == result.env_steps
    assert all(a[1] == b[0] for a, b in zip(written, written[1:]))  # no transition twice, none left out
    on_disk = {p.name for p in (tmp_path / SEGMENTS_DIR).iterdir()}
    assert on_disk == named(tmp_path) | named(tmp_path, PREVIOUS_NAME)
    assert (
        sum(ref["end"] - ref["start"] for ref in read_checkpoint(tmp_path / CHECKPOINT_NAME).buffer["segments"]) < 200
    )


def test_a_checkpoint_whose_segment_is_gone_falls_back_to_the_previous_one(tmp_path, trained_run, tiny):
    folder = shutil.copytree(trained_run.folder, tmp_path / "run")
    (newest,) = named(folder) - named(folder, PREVIOUS_NAME)  # the last round's transitions
    (folder / SEGMENTS_DIR / newest).unlink()
    messages = []
    state, from_previous = read_latest_checkpoint(folder, messages.append)
    assert from_previous and state.episode == trained_run.result.episodes - 1
    assert newest in messages[0] and "missing" in messages[0] and "previous checkpoint" in messages[0]
    result = train(tiny(folder, episodes=state.episode + 2, seed=trained_run.config.seed))
    assert result.episodes == state.episode + 2


def test_a_run_killed_before_its_checkpoint_named_its_segments_resumes_exactly(tmp_path, tiny):
    kw = dict(buffer_size=150, seed=4)
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(tiny(straight, episodes=5, **kw))
    train(tiny(split, episodes=2, **kw))
    # what a kill -9 between a segment's write and the checkpoint's leaves: a segment no checkpoint names
    rows = {
        name: np.zeros((3, *shape), dtype)
        for name, shape, dtype in (("obs", (10,), np.float32), ("actions", (), np.int64))
    }
    orphan = write_segment(split / SEGMENTS_DIR, 10**6, rows)["name"]
    (split / SEGMENTS_DIR / ".tmp-000000000010-000000000020.seg.pt.x").write_bytes(
        b"half a segment"
    )  # and one cut short
    train(tiny(split, episodes=5, **kw))
    assert not (split / SEGMENTS_DIR / orphan).exists() and not list((split / SEGMENTS_DIR).glob(".tmp-*"))
    assert_same_run(straight, split)


def test_a_checkpoint_with_its_buffer_inline_resumes_exactly(tmp_path, tiny):
    """The checkpoints of shapesort 0.1.0 and until segments held the buffer's rows themselves."""
    kw = dict(buffer_size=150, seed=5)
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(tiny(straight, episodes=5, **kw))
    train(tiny(split, episodes=2, **kw))
    for name in (CHECKPOINT_NAME, PREVIOUS_NAME):
        data = safe_load(split / name, expected_format=CHECKPOINT_FORMAT)
        inline = read_replay_buffer(split, data["buffer"]).state_dict()
        inline.pop("added")  # a count the older files do not keep
        atomic_save(
            {**data, "version": 1, "buffer": {k: v.clone() if torch.is_tensor(v) else v for k, v in inline.items()}},
            split / name,
        )
    shutil.rmtree(split / SEGMENTS_DIR)
    train(tiny(split, episodes=5, **kw))
    assert_same_run(straight, split)
    assert named(split)  # the resumed run keeps its rows in segments from then on


def test_a_fresh_run_pushes_no_checkpoint_of_the_run_before_back_and_leaves_its_own_resumable(
    tmp_path, trained_run, tiny, monkeypatch
):
    folder = shutil.copytree(trained_run.folder, tmp_path / "run")
    seen = []
    real = segments_mod.ReplaySegments.committed

    def committed(self, **kw):
        real(self, **kw)
        if not seen:  # the fresh run's first checkpoint: the old run's is gone, not pushed back
            seen.append((folder / PREVIOUS_NAME).exists())

    monkeypatch.setattr(segments_mod.ReplaySegments, "committed", committed)
    train(tiny(folder, episodes=1, fresh=True, seed=trained_run.config.seed + 1))
    assert seen == [False]
    for name in (CHECKPOINT_NAME, PREVIOUS_NAME):
        assert read_resumable_checkpoint(folder / name).config["seed"] == trained_run.config.seed + 1
