"""Issue 4's promises: crashes, interrupts, hostile files and disk trouble lose nothing."""

import hashlib
import os
import pickle
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from shapesort.checkpoint import CheckpointError, atomic_save, safe_load
from shapesort.train import TrainConfig, _load_resume_state, main, train

FAST = ["--batch-size", "16", "--learning-starts", "16", "--stop-at-return", "none",
        "--no-progress", "--device", "cpu", "--seed", "0"]


def spawn(folder: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "shapesort", "train", "--episodes", "100000",
         "--checkpoint-dir", str(folder), *FAST, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def wait_for_episode(folder: Path, episode: int, proc: subprocess.Popen, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    metrics = folder / "metrics.csv"
    while time.monotonic() < deadline:
        if metrics.exists() and len(metrics.read_text().splitlines()) > episode:
            return
        if proc.poll() is not None:
            raise AssertionError(f"training exited early: {proc.communicate()[1]}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("training made no progress")


def digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def test_kill_9_at_random_moments_always_leaves_a_resumable_checkpoint(tmp_path):
    rng = random.Random(1234)
    for run in range(6):
        folder = tmp_path / f"run{run}"
        # a large buffer makes every checkpoint write long, so kills land inside writes too
        proc = spawn(folder, "--buffer-size", "30000")
        wait_for_episode(folder, 1, proc)
        time.sleep(rng.uniform(0.0, 1.5))
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
        state, _ = _load_resume_state(folder, log=lambda m: None)
        assert state is not None
        done = state["episode"]
        logged = len((folder / "metrics.csv").read_text().splitlines()) - 1
        assert logged - done in (0, 1)  # at most the episode in flight is lost
        result = train(TrainConfig(episodes=done + 1, checkpoint_dir=str(folder), batch_size=16,
                                   learning_starts=16, buffer_size=30000, stop_at_return=None,
                                   progress=False, device="cpu"))
        assert result.episodes == done + 1
        assert not list(folder.glob(".tmp-*"))  # stale temp files are cleaned up
        assert len((folder / "metrics.csv").read_text().splitlines()) == done + 2


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_saves_and_says_how_to_resume(tmp_path, sig, code):
    proc = spawn(tmp_path)
    wait_for_episode(tmp_path, 2, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "resume with: shapesort-train" in err and str(tmp_path / "checkpoint.pt") in err
    assert "Traceback" not in err
    state = safe_load(tmp_path / "checkpoint.pt", expected_format="shapesort-checkpoint")
    assert state["episode"] >= 2


def test_a_second_ctrl_c_exits_at_once_without_corrupting(tmp_path):
    proc = spawn(tmp_path)
    wait_for_episode(tmp_path, 1, proc)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    assert proc.returncode == 130
    state, _ = _load_resume_state(tmp_path, log=lambda m: None)
    assert state["episode"] >= 1


class _Exploit:
    def __reduce__(self):
        return (os.system, ("touch PWNED",))


def _write_bad(path: Path, kind: str, good: bytes) -> None:
    if kind == "directory":
        path.mkdir()
        return
    data = {
        "empty": b"",
        "truncated": good[: len(good) // 3],
        "random": np.random.default_rng(1).bytes(5000),
        "pickle": pickle.dumps({"format": "shapesort-checkpoint", "version": 1, "x": _Exploit()}),
    }.get(kind)
    if data is not None:
        path.write_bytes(data)
        return
    state = torch.load(path.with_name("good.pt"), weights_only=True)
    if kind == "version":
        state["version"] = 7
    elif kind == "architecture":
        state["agent"]["policy_net"] = {k: v[..., :3] for k, v in state["agent"]["policy_net"].items()}
    elif kind == "format":
        state["format"] = "somebody-else"
    torch.save(state, path)


BAD_KINDS = ["empty", "truncated", "random", "pickle", "directory", "version", "architecture", "format"]


@pytest.mark.parametrize("kind", BAD_KINDS)
def test_resume_from_a_bad_checkpoint_is_one_line_exit_2_and_changes_nothing(kind, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "ck"
    assert main(["--episodes", "1", "--checkpoint-dir", str(folder), *FAST]) == 0
    good = (folder / "checkpoint.pt").read_bytes()
    (folder / "good.pt").write_bytes(good)
    for name in ("checkpoint.pt", "checkpoint.prev.pt"):
        (folder / name).unlink()
    _write_bad(folder / "checkpoint.pt", kind, good)
    (folder / "good.pt").unlink()
    before = digest(folder)
    capsys.readouterr()
    assert main(["--episodes", "3", "--checkpoint-dir", str(folder), *FAST]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shapesort-train: error:") and "\n" not in err
    assert "checkpoint.pt" in err
    assert digest(folder) == before
    assert not (tmp_path / "PWNED").exists()


def test_an_unreadable_checkpoint_falls_back_to_the_previous_one(tmp_path, capsys):
    args = ["--checkpoint-dir", str(tmp_path), *FAST]
    assert main(["--episodes", "2", *args]) == 0
    (tmp_path / "checkpoint.pt").write_bytes(b"garbage")
    capsys.readouterr()
    assert main(["--episodes", "3", *args]) == 0
    err = capsys.readouterr().err
    assert "previous checkpoint" in err and "checkpoint.prev.pt" in err
    state = safe_load(tmp_path / "checkpoint.pt", expected_format="shapesort-checkpoint")
    assert state["episode"] == 3
    # the good previous checkpoint was not overwritten by the garbage one
    prev = safe_load(tmp_path / "checkpoint.prev.pt", expected_format="shapesort-checkpoint")
    assert prev["episode"] == 2


def test_a_failed_write_keeps_the_last_good_checkpoint(tmp_path, capsys, monkeypatch):
    import shapesort.checkpoint as ckpt_mod

    args = ["--checkpoint-dir", str(tmp_path), *FAST]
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


def test_atomic_save_never_leaves_a_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "x.pt"
    atomic_save({"format": "shapesort-model", "version": 1, "a": 1}, target)

    def crash(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", crash)
    with pytest.raises(KeyboardInterrupt):
        atomic_save({"a": 2}, target)
    monkeypatch.undo()
    assert safe_load(target, expected_format="shapesort-model")["a"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["x.pt"]


def test_an_unwritable_folder_is_a_clear_error(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["--episodes", "1", "--checkpoint-dir", str(blocker), *FAST]) == 2
    assert "checkpoint folder" in capsys.readouterr().err
    with pytest.raises(CheckpointError, match="could not be written"):
        atomic_save({"a": 1}, tmp_path / "missing" / "x.pt")
