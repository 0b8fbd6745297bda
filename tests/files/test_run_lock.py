"""One run owns its folder: a second run is refused, a killed one leaves no stale lock."""

import os
import shutil
import signal
import subprocess

from conftest import train_command, wait_for_episode
from shapesort.cli.eval import main as eval_main
from shapesort.cli.plot import main as plot_main
from shapesort.cli.train import main as train_main
from shapesort.files.run_lock import LOCK_NAME, RunLock


def test_a_second_run_on_a_locked_folder_exits_2_naming_the_folder_and_the_holder(tmp_path, tiny_flags, capsys):
    with RunLock(tmp_path):
        assert train_main(["--episodes", "2", "--checkpoint-dir", str(tmp_path), *tiny_flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shapesort-train: error:") and "\n" not in err
    assert str(tmp_path) in err and f"pid {os.getpid()}" in err
    assert not (tmp_path / "checkpoint.pt").exists()  # nothing was written
    assert train_main(["--episodes", "2", "--checkpoint-dir", str(tmp_path), *tiny_flags]) == 0  # released


def test_eval_and_plot_read_a_folder_that_a_run_holds(trained_run, tmp_path, capsys):
    folder = shutil.copytree(trained_run.folder, tmp_path / "run")
    with RunLock(folder):
        assert eval_main(["--model", str(folder), "--episodes", "1", "--json"]) == 0
        assert plot_main([str(folder), "--out", str(tmp_path / "locked.png")]) == 0
    assert (tmp_path / "locked.png").is_file()


def test_a_live_run_refuses_a_second_and_a_run_killed_with_kill_9_leaves_no_stale_lock(
    tmp_path, tiny_flags, spawn_training
):
    folder = tmp_path / "run"
    proc = spawn_training(folder)
    try:
        wait_for_episode(folder, 2, proc)
        argv = train_command("--episodes", "100000", "--checkpoint-dir", str(folder), *tiny_flags)
        second = subprocess.run(argv, capture_output=True, text=True)
        assert second.returncode == 2
        assert f"pid {proc.pid}" in second.stderr and str(folder) in second.stderr
        assert proc.poll() is None  # the holder ran on, untouched
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
    assert (folder / LOCK_NAME).exists()  # the file stays; the kernel dropped the lock itself
    argv = train_command("--episodes", "3", "--checkpoint-dir", str(folder), *tiny_flags)
    resumed = subprocess.run(argv, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming from" in resumed.stderr
