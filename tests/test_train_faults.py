"""Crashes, interrupts, hostile checkpoints and disk trouble lose nothing."""

import hashlib
import importlib
import os
import random
import shutil
import signal
import time
from pathlib import Path

import pytest
import torch

import shapesort.files.checkpoint as ckpt_mod
from conftest import wait_for_episode, wait_until
from shapesort.cli.train import main
from shapesort.errors import CheckpointError
from shapesort.files.checkpoint import read_checkpoint, read_latest_checkpoint
from shapesort.train import train


def digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def test_kill_9_at_random_moments_always_leaves_a_resumable_checkpoint(tmp_path, tiny, spawn_training):
    rng = random.Random(1234)
    for run in range(6):
        folder = tmp_path / f"run{run}"
        # a checkpoint after every round, of a large buffer: kills land inside writes too
        proc = spawn_training(folder, "--buffer-size", "30000", "--checkpoint-seconds", "0")
        wait_for_episode(folder, 1, proc)
        time.sleep(rng.uniform(0.0, 1.5))
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
        state, _ = read_latest_checkpoint(folder, log=lambda m: None)
        assert state is not None
        done = state.episode
        logged = len((folder / "metrics.csv").read_text().splitlines()) - 1
        assert logged - done in (0, 1)  # at most the episode in flight is lost
        result = train(tiny(folder, episodes=done + 1, buffer_size=30000, seed=state.config["seed"]))
        assert result.episodes == done + 1
        assert not list(folder.glob("**/.tmp-*"))  # stale temp files are cleaned up, the segments' too
        assert len((folder / "metrics.csv").read_text().splitlines()) == done + 2


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_saves_and_says_how_to_resume(tmp_path, sig, code, spawn_training):
    proc = spawn_training(tmp_path)
    wait_for_episode(tmp_path, 2, proc)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "resume with: shapesort-train" in err and str(tmp_path / "checkpoint.pt") in err
    assert "Traceback" not in err
    assert "resume with" not in out  # what went wrong goes to stderr, not stdout
    # the round in flight was finished and checkpointed: every logged episode is in it
    done = read_checkpoint(tmp_path / "checkpoint.pt").episode
    assert done >= 2 and len((tmp_path / "metrics.csv").read_text().splitlines()) == done + 1


def test_checkpoints_every_few_seconds_lose_at_most_that_much_to_a_kill_9(tmp_path, tiny_flags, spawn_training):
    proc = spawn_training(tmp_path, "--checkpoint-seconds", "1")
    wait_for_episode(tmp_path, 3, proc)
    assert read_checkpoint(tmp_path / "checkpoint.pt").episode < 3  # not after every round
    # a later checkpoint comes once a second of training has passed
    wait_until(lambda: read_checkpoint(tmp_path / "checkpoint.pt").episode > 0, proc, timeout=30)
    first = read_checkpoint(tmp_path / "checkpoint.pt")  # when it falls due is checkpoint_due's, tested without a clock
    wait_for_episode(tmp_path, first.episode + 3, proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    state = read_checkpoint(tmp_path / "checkpoint.pt")
    logged = len((tmp_path / "metrics.csv").read_text().splitlines()) - 1
    assert logged > state.episode  # rows logged after the last checkpoint, lost to the kill
    # the resume drops the rows logged after the checkpoint, and goes on from it
    assert main(["--episodes", str(state.episode + 1), "--checkpoint-dir", str(tmp_path), *tiny_flags]) == 0
    assert read_checkpoint(tmp_path / "checkpoint.pt").episode == state.episode + 1
    assert len((tmp_path / "metrics.csv").read_text().splitlines()) == state.episode + 2


def test_a_second_ctrl_c_exits_at_once_without_corrupting(tmp_path, spawn_training):
    proc = spawn_training(tmp_path)
    wait_for_episode(tmp_path, 1, proc)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    assert proc.returncode == 130
    state, _ = read_latest_checkpoint(tmp_path, log=lambda m: None)
    assert state.episode >= 1


@pytest.mark.parametrize("sig, code, reason", [(signal.SIGINT, 130, "interrupt"), (signal.SIGTERM, 143, "sigterm")])
def test_json_says_what_a_stopped_run_did(tmp_path, spawn_training, sig, code, reason):
    import json

    proc = spawn_training(tmp_path, "--json")
    wait_for_episode(tmp_path, 1, proc)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == code and "resume with:" in err
    (line,) = out.splitlines()  # exactly one JSON object, as --json promises, and nothing else
    summary = json.loads(line)
    assert summary["stopped_by"] == reason and summary["episodes"] >= 1 and summary["curve"] is None
    assert summary["model_path"] is None and summary["checkpoint_dir"] == str(tmp_path)


def _pressing_ctrl_c(times: int):
    """A ``report`` callback that presses Ctrl-C after each of the first ``times`` rounds."""
    left = [times]

    def report(progress: dict) -> None:
        if left[0] > 0:
            left[0] -= 1
            signal.raise_signal(signal.SIGINT)

    return report


def test_ctrl_c_in_a_notebook_stops_the_run_and_a_second_one_raises_keyboard_interrupt(tmp_path, tiny):
    # in-process, as train() runs in a notebook: the kernel must outlive a second Ctrl-C, which
    # used to end the process with os._exit
    first = train(tiny(tmp_path / "once", episodes=50), report=_pressing_ctrl_c(1))
    assert first.stopped_by == "interrupt" and first.episodes < 50
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        train(tiny(tmp_path / "twice", episodes=50), report=_pressing_ctrl_c(2))
    assert signal.getsignal(signal.SIGINT) is before  # the caller's handler again
    state, _ = read_latest_checkpoint(tmp_path / "twice", log=lambda m: None)
    assert state.episode >= 1  # a whole checkpoint, which a resume goes on from
    assert train(tiny(tmp_path / "twice", episodes=state.episode + 2)).episodes == state.episode + 2


def test_resume_from_a_bad_checkpoint_is_one_line_exit_2_and_changes_nothing(
    bad_kind, trained_run, bad_files, tiny_flags, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "ck"
    shutil.copytree(trained_run.folder, folder)
    good = tmp_path / "good.pt"
    shutil.copy(folder / "checkpoint.pt", good)
    for name in ("checkpoint.pt", "checkpoint.prev.pt"):
        (folder / name).unlink()
    bad_files.make(bad_kind, good, folder / "checkpoint.pt")
    good.unlink()
    before = digest(folder)
    capsys.readouterr()
    assert main(["--episodes", "5", "--checkpoint-dir", str(folder), *tiny_flags]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("shapesort-train: error:") and "\n" not in err
    assert "checkpoint.pt" in err
    assert captured.out == ""
    assert digest(folder) == before
    assert not bad_files.marker.exists() and "PWNED" not in captured.out + captured.err
    # each kind is turned away for its own reason; a readable file whose network does not fit, at restore
    assert bad_files.reasons.get(bad_kind, "cannot resume from it") in err


@pytest.mark.parametrize(
    "content, words",
    [
        (b"a,b,c\n1,2\n", "row 2 is not a shapesort metrics row"),
        (b"\xff\xfe\x00\x01", "is not a shapesort metrics file (not text)"),
    ],
    ids=["not-its-columns", "binary"],
)
def test_a_damaged_metrics_file_stops_a_resume_before_it_trains_and_is_kept_as_it_was(
    content, words, trained_run, tiny_flags, tmp_path, capsys
):
    folder = tmp_path / "ck"
    shutil.copytree(trained_run.folder, folder)
    (folder / "metrics.csv").write_bytes(content)
    before = digest(folder)
    capsys.readouterr()
    assert main(["--episodes", "5", "--checkpoint-dir", str(folder), *tiny_flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"shapesort-train: error: {folder / 'metrics.csv'}: ") and words in err
    assert "move it away" in err
    assert digest(folder) == before  # no episode trained, no row added, no header written


@pytest.mark.parametrize("name, kind", [("buffer", "file"), ("metrics.csv", "folder"), ("config.json", "folder"),
                                        ("checkpoint.pt", "folder"), ("learning_curve.png", "folder")])  # fmt: skip
def test_a_file_or_folder_of_the_wrong_kind_in_a_run_folder_is_refused_before_the_run_trains(
    name, kind, trained_run, tiny_flags, tmp_path, capsys
):
    folder = tmp_path / "ck"
    shutil.copytree(trained_run.folder, folder)
    entry = folder / name
    shutil.rmtree(entry) if entry.is_dir() else entry.unlink(missing_ok=True)
    entry.mkdir() if kind == "folder" else entry.write_text("")
    before = digest(folder)
    capsys.readouterr()
    assert main(["--episodes", "5", "--checkpoint-dir", str(folder), *tiny_flags]) == 2
    err = capsys.readouterr().err.strip()
    other = "file" if kind == "folder" else "folder"
    assert err == (f"shapesort-train: error: {entry}: is a {kind} where the run keeps a {other}; "
                   "move it away, or train into another --checkpoint-dir")  # fmt: skip
    assert digest(folder) == before


def test_an_unreadable_checkpoint_falls_back_to_the_previous_one(tmp_path, tiny_flags, capsys):
    args = ["--checkpoint-dir", str(tmp_path), *tiny_flags]
    assert main(["--episodes", "2", *args]) == 0
    (tmp_path / "checkpoint.pt").write_bytes(b"garbage")
    capsys.readouterr()
    assert main(["--episodes", "3", *args]) == 0
    err = capsys.readouterr().err
    assert "previous checkpoint" in err and "checkpoint.prev.pt" in err
    assert f"resuming from {tmp_path / 'checkpoint.prev.pt'} at episode 1" in err  # the file it read
    assert read_checkpoint(tmp_path / "checkpoint.pt").episode == 3
    # the good previous checkpoint was not overwritten by the garbage one
    assert read_checkpoint(tmp_path / "checkpoint.prev.pt").episode == 2


def test_a_failed_write_keeps_the_last_good_checkpoint(tmp_path, tiny_flags, capsys, monkeypatch):
    args = ["--checkpoint-dir", str(tmp_path), *tiny_flags]
    assert main(["--episodes", "2", *args]) == 0
    before = {n: (tmp_path / n).read_bytes() for n in ("checkpoint.pt", "checkpoint.prev.pt", "best.pt", "model.pt")}
    real_save = torch.save

    def full_disk(obj, fh, *a, **kw):
        real_save(obj, fh, *a, **kw)
        fh.truncate(100)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ckpt_mod.torch, "save", full_disk)
    capsys.readouterr()
    assert main(["--episodes", "4", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("shapesort-train: error:") and "No space left on device" in err
    assert str(tmp_path) in err and ".pt: could not be written" in err
    monkeypatch.setattr(ckpt_mod.torch, "save", real_save)
    assert {n: (tmp_path / n).read_bytes() for n in before} == before
    assert not list(tmp_path.glob(".tmp-*"))


def test_an_unwritable_folder_is_a_clear_error(tmp_path, tiny_flags, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["--episodes", "1", "--checkpoint-dir", str(blocker), *tiny_flags]) == 2
    assert "checkpoint folder" in capsys.readouterr().err
    with pytest.raises(CheckpointError, match="could not be written"):
        ckpt_mod.atomic_save({"a": 1}, tmp_path / "missing" / "x.pt")


def test_a_read_only_folder_is_a_clear_error_and_nothing_is_written(tmp_path, tiny_flags, capsys, monkeypatch):
    import shapesort.files.run_lock as run_lock_mod

    folder = tmp_path / "ro"
    folder.mkdir()
    # the tests may run as root, who can write anywhere: report the folder as read-only instead
    real_access = os.access
    monkeypatch.setattr(run_lock_mod.os, "access", lambda p, mode: False if Path(p) == folder else real_access(p, mode))
    assert main(["--episodes", "1", "--checkpoint-dir", str(folder), *tiny_flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"shapesort-train: error: {folder}: the checkpoint folder is not writable"
    assert list(folder.iterdir()) == []


def test_a_checkpoint_waits_nine_times_its_last_write_so_writes_take_at_most_a_tenth():
    from shapesort.training.interrupts import TRAINING_PER_WRITE, checkpoint_due

    assert TRAINING_PER_WRITE == 9.0
    assert checkpoint_due(10.0, 0.05, 10.0)  # a vector buffer's write: the interval decides
    assert not checkpoint_due(9.9, 0.05, 10.0)
    assert not checkpoint_due(10.0, 3.0, 10.0)  # a gigabyte of frames took 3 s: wait 27 s
    assert not checkpoint_due(26.9, 3.0, 10.0) and checkpoint_due(27.0, 3.0, 10.0)
    assert checkpoint_due(0.0, 3.0, 0.0)  # 0 asks for one after every round, whatever it costs


def test_a_failed_start_leaves_nothing_behind_and_keeps_what_was_there(tmp_path, tiny_flags, trained_run, capsys,
                                                                      monkeypatch):  # fmt: skip
    """A run that fails before it logs an episode removes what it wrote, and the folder it
    created; a folder's own files, and a run's, stay. An error that is not about memory stays
    what it is."""
    train_mod = importlib.import_module("shapesort.train")  # the package's train is the function

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(train_mod, "TrainingRun", no_memory)
    new, mine, held = tmp_path / "new", tmp_path / "mine", tmp_path / "held"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    shutil.copytree(trained_run.folder, held)
    before = digest(held)
    for folder in (new, mine, held):
        capsys.readouterr()
        assert main(["--episodes", "5", "--checkpoint-dir", str(folder), *tiny_flags]) == 2
        assert "need more memory than this machine can allocate" in capsys.readouterr().err
    assert not new.exists()
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    assert digest(held) == before

    def a_bug(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(train_mod, "TrainingRun", a_bug)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["--episodes", "1", "--checkpoint-dir", str(new), *tiny_flags])
    assert not new.exists()
