"""shapesort-sweep: the grid, its one-line errors, and real Ray Tune sweeps, local and by address.

Ray binds to the machine's interface address; tests may talk to loopback only. So every test
that starts Ray runs it in a fresh network namespace that holds only loopback (``unshare -n``),
where every Ray process uses 127.0.0.1, and in a PID namespace of its own, so that stopping it
stops no other Ray on the machine.
"""

import csv
import json
import random
import shlex
import shutil
import subprocess
import sys

import pytest

from shapesort.cli.sweep import parse_param, parse_seeds
from shapesort.files.checkpoint import read_model
from shapesort.sweep.plan import finished_row, plan_sweep, setting_name, write_result

TINY = ["--param", "batch_size=16", "--param", "learning_starts=16", "--param", "buffer_size=400"]
BUDGET = ["--max-env-steps", "150"]


def in_loopback_namespace(script: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """``script`` in bash inside new network and PID namespaces, with only loopback up.

    The PID namespace keeps ``ray stop`` to this script's own Ray (it would otherwise stop every
    Ray on the machine, a developer's included), and ends every process left when bash exits.
    """
    if shutil.which("unshare") is None:
        pytest.fail("these tests need util-linux's unshare (and root) to keep Ray on loopback")
    namespaces = ["unshare", "--net", "--pid", "--fork", "--mount", "--mount-proc"]
    command = [*namespaces, "bash", "-c", f"ip link set lo up; {script}"]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def sweep_command(out, *args: str) -> str:
    argv = [sys.executable, "-m", "shapesort", "sweep", "--out", str(out), *args]
    return " ".join(shlex.quote(a) for a in argv)


def read_results(out):
    with open(out / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def run_steps(*steps: str) -> subprocess.CompletedProcess:
    """The bash ``steps``, one after another, in the loopback namespace; it must exit 0."""
    done = in_loopback_namespace("; ".join(steps))
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def until_checkpointed(metrics) -> str:
    """bash that waits until ``metrics`` holds 3 rounds (checkpointed: checkpoint_seconds=0)."""
    return f"for i in $(seq 1200); do [ $(cat {metrics} 2>/dev/null | wc -l) -ge 4 ] && break; sleep 0.25; done"


def test_seeds_and_params_parse_as_a_user_writes_them():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4] and parse_seeds("0,3,7") == [0, 3, 7]
    assert parse_seeds("0-2,9,1") == [0, 1, 2, 9]
    assert parse_param("lr=0.001,0.002") == ("lr", [0.001, 0.002])
    assert parse_param("env=shapesort/ShapeSortSize-v0") == ("env", ["shapesort/ShapeSortSize-v0"])
    assert parse_param('env_kwargs={"n_bins": 5, "queue": 1}') == ("env_kwargs", [{"n_bins": 5, "queue": 1}])
    assert parse_param("stop_at_return=best,none") == ("stop_at_return", ["best", None])
    assert parse_param("dueling=true,false") == ("dueling", [True, False])
    assert parse_param("per=True,0") == ("per", [True, False])
    assert setting_name((("env", "shapesort/ShapeSort6-v0"), ("lr", 0.001))) == "env-shapesort~ShapeSort6-v0_lr-0.001"


@pytest.mark.parametrize("out", ["a-file", "a-file/sub"])
def test_an_out_folder_under_a_file_is_one_line_before_any_trial(tmp_path, capsys, out):
    # it was a FileExistsError traceback, after the line that counted the trials
    from shapesort.cli.sweep import main

    (tmp_path / "a-file").write_text("mine")
    argv = ["--out", str(tmp_path / out), "--seeds", "0", "--param", "lr=0.001", "--max-env-steps", "10"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"shapesort-sweep: error: --out {tmp_path / out}: {tmp_path / 'a-file'} is a file, not a folder\n"
    assert (tmp_path / "a-file").read_text() == "mine"


def test_a_local_sweep_runs_reuses_finished_trials_and_runs_only_a_new_settings(tmp_path):
    """2 settings x 2 seeds on a local Ray; the same command again runs nothing (no Ray);
    a third lr value runs its own 2 trials, one of which a killed sweep had left half done."""
    out = tmp_path / "sweep"
    grid = ["--seeds", "0-1", "--param", "lr=0.001,0.002", *TINY, *BUDGET]
    first = in_loopback_namespace(sweep_command(out, *grid, "--json"))
    assert first.returncode == 0, first.stderr[-3000:]
    report = json.loads(first.stdout.strip().splitlines()[-1])
    assert report["trials"] == 4 and report["finished"] == 4 and report["ran"] == 4
    rows = read_results(out)
    assert [(r["lr"], r["seed"], r["status"]) for r in rows] == [
        ("0.001", "0", "finished"), ("0.001", "1", "finished"), ("0.002", "0", "finished"), ("0.002", "1", "finished")
    ]  # fmt: skip
    assert set(rows[0]) >= {"solved", "env_steps_to_solve", "wall_seconds", "final_greedy_return", "best_greedy_return"}
    assert all(int(r["env_steps"]) >= 150 for r in rows)
    summary = (out / "summary.md").read_text()
    assert "| 0.001 | " in summary and "/2 |" in summary and "IQM" in summary
    assert (out / "sensitivity.png").stat().st_size > 0
    assert "sweep: 4 done (0 reused), 0 running, 0 left" in first.stderr
    # a trial reserves one CPU (--cpus-per-trial's default), and trains on one torch thread
    assert [json.loads(p.read_text())["threads"] for p in out.glob("trials/*/*/config.json")] == [1] * 4

    # the same command again: every trial is reused, Ray is never started
    metrics = {p: p.read_bytes() for p in out.glob("trials/*/*/metrics.csv")}
    again = subprocess.run(sweep_command(out, *grid), shell=True, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "4 finished before, 0 to run" in again.stderr
    assert {p: p.read_bytes() for p in out.glob("trials/*/*/metrics.csv")} == metrics

    # a killed trial of a new setting: its checkpoint is there, its result.json is not
    from shapesort.train import train
    from shapesort.training.config import TrainConfig

    setting = (("lr", 0.003), ("batch_size", 16), ("learning_starts", 16), ("buffer_size", 400))
    half = out / "trials" / setting_name(setting) / "seed0"
    killed = dict(batch_size=16, learning_starts=16, buffer_size=400, lr=0.003, max_env_steps=150, episodes=100_000)
    train(TrainConfig(checkpoint_dir=str(half), progress=False, checkpoint_seconds=0, episodes=2,
                      **{k: v for k, v in killed.items() if k != "episodes"}))  # fmt: skip
    head = (half / "metrics.csv").read_text().splitlines()
    wider = ["--seeds", "0-1", "--param", "lr=0.001,0.002,0.003", *TINY, *BUDGET]
    third = in_loopback_namespace(sweep_command(out, *wider))
    assert third.returncode == 0, third.stderr[-3000:]
    assert "6 trials, 4 finished before, 2 to run" in third.stderr
    # the half-done trial continued from its checkpoint: its first rows, wall times and all, are
    # the killed run's own (a fresh start would have rewritten them with other times)
    assert (half / "metrics.csv").read_text().splitlines()[: len(head)] == head
    assert json.loads((half / "result.json").read_text())["row"]["env_steps"] >= 150
    assert {p: p.read_bytes() for p in metrics} == metrics
    assert [r["status"] for r in read_results(out)] == ["finished"] * 6
    assert "sweep: 6 done (4 reused), 0 running, 0 left" in third.stderr


def test_a_sweep_joins_a_ray_head_started_by_address(tmp_path):
    port = random.randint(20_000, 40_000)
    out = tmp_path / "sweep"
    grid = ["--seeds", "0-1", "--scheduler", "asha", *TINY, *BUDGET]
    ray = shlex.quote(str(shutil.which("ray", path=sys.prefix + "/bin") or "ray"))
    head = f"{ray} start --head --port={port} --num-cpus=2 --include-dashboard=false --object-store-memory=100000000"
    run_steps(
        f"{head} > /dev/null && {sweep_command(out, '--address', f'127.0.0.1:{port}', *grid)}",
        f"rc=$?; {ray} stop --force > /dev/null 2>&1; exit $rc",
    )
    # ASHA's first rung is at a tenth of the budget: it may stop a trial early, which then says so
    assert {r["status"] for r in read_results(out)} <= {"finished", "stopped"} and len(read_results(out)) == 2


def test_a_sweep_killed_with_kill_9_resumes_its_trial_when_rerun(tmp_path):
    """The sweep and its trial's Ray worker are killed with SIGKILL once the trial has
    checkpointed a few rounds; the same command then resumes that trial from its checkpoint."""
    out = tmp_path / "sweep"
    grid = ["--seeds", "0", "--param", "checkpoint_seconds=0", *TINY, "--max-env-steps", "3000"]
    ray = shlex.quote(str(shutil.which("ray", path=sys.prefix + "/bin") or "ray"))
    metrics = f"{out}/trials/*/seed0/metrics.csv"
    done = run_steps(
        f"{sweep_command(out, *grid)} & pid=$!",
        until_checkpointed(metrics),
        f"kill -9 $pid; {ray} stop --force > /dev/null 2>&1",  # ray stop --force SIGKILLs the workers
        f"cp {metrics} {out}/killed_metrics.csv",
        sweep_command(out, *grid),
    )
    assert "1 trials, 0 finished before, 1 to run" in done.stderr  # the rerun's plan
    killed = (out / "killed_metrics.csv").read_text().splitlines()
    final = next(out.glob("trials/*/seed0/metrics.csv")).read_text().splitlines()
    assert len(killed) >= 4 and (next(out.glob("trials/*/seed0")) / "result.json").is_file()
    # rows up to the last checkpoint survive, wall times and all: the rerun continued the trial
    assert final[:3] == killed[:3] and len(final) > len(killed)
    assert [r["status"] for r in read_results(out)] == ["finished"]


def test_a_sweep_survives_a_lost_worker_and_leaves_a_failed_trial_out_of_its_summary(tmp_path):
    """One trial's Ray worker (not the driver) is killed with SIGKILL once it has checkpointed a
    few rounds: Tune restarts the trial, which resumes from its checkpoint, and the sweep ends.
    Another trial fails for good (its folder is a file): it is marked error, and the summary
    is written without it."""
    out = tmp_path / "sweep"
    grid = ["--seeds", "0", "--param", "lr=0.001,0.002", "--param", "checkpoint_seconds=0", *TINY]
    params = dict(parse_param(grid[i + 1]) for i in range(2, len(grid), 2))
    plan = plan_sweep(out, {"preset": "default", "episodes": 100_000, "max_env_steps": 3000}, params, [0])
    kept, blocked = (t.folder for t in plan.trials)
    blocked.parent.mkdir(parents=True)
    blocked.write_text("a file where the trial's folder goes")
    metrics = kept / "metrics.csv"
    done = run_steps(
        f"{sweep_command(out, *grid, '--max-env-steps', '3000')} & pid=$!",
        until_checkpointed(metrics),
        f"pkill -9 -f 'ray::ImplicitFunc' && cp {metrics} {out}/killed_metrics.csv",  # the trial's worker only
        "wait $pid",
    )
    killed = (out / "killed_metrics.csv").read_text().splitlines()
    final = metrics.read_text().splitlines()
    assert len(killed) >= 4 and final[:3] == killed[:3] and len(final) > len(killed)
    assert "resuming from" in done.stderr  # the restarted trial picked up its checkpoint
    status = {row["lr"]: row["status"] for row in read_results(out)}
    assert status == {"0.001": "finished", "0.002": "error"}
    summary = (out / "summary.md").read_text()
    assert "1 trial(s) failed for good" in summary and "| 0.001 |" in summary and "| 0.002 |" not in summary


def test_a_finished_trial_is_reused_when_the_config_has_gained_a_field_at_its_default(tmp_path):
    plan = plan_sweep(tmp_path, {"max_env_steps": 100}, {"lr": [0.001]}, [0])
    trial = plan.trials[0]
    trial.folder.mkdir(parents=True)
    write_result(trial, plan.config(trial), {"solved": 1})
    assert finished_row(plan, trial) == {"solved": 1}
    path = trial.folder / "result.json"
    data = json.loads(path.read_text())
    del data["config"]["hidden"]  # as a trial wrote it before TrainConfig had --hidden
    path.write_text(json.dumps(data))
    assert finished_row(plan, trial) == {"solved": 1}
    data["config"]["hidden"] = 128  # a learner that differs is another trial
    path.write_text(json.dumps(data))
    assert finished_row(plan, trial) is None
    data["config"]["hidden"], data["config"]["threads"] = 256, 2  # run on two threads: the same trial
    path.write_text(json.dumps(data))
    assert finished_row(plan, trial) == {"solved": 1}
    del data["config"]["hidden"], data["config"]["fourier"]  # a trial from before --fourier trained
    path.write_text(json.dumps(data))  # on raw inputs: not today's default, so not reused for it
    assert finished_row(plan, trial) is None


def test_a_sweep_over_sac_on_continuous_actions_trains_each_trial_with_sac(tmp_path):
    """The sweep trains what shapesort-train trains: on the continuous id, SAC, with its own knob."""
    out = tmp_path / "sweep"
    grid = ["--env", "shapesort/ShapeSortContinuous-v0", "--seeds", "0", "--param", "tau=0.005,0.05",
            "--param", "hidden=32", "--cpus-per-trial", "2", *TINY, *BUDGET]  # fmt: skip
    done = in_loopback_namespace(sweep_command(out, *grid, "--json"))
    assert done.returncode == 0, done.stderr[-3000:]
    rows = read_results(out)
    assert [(r["tau"], r["status"]) for r in rows] == [("0.005", "finished"), ("0.05", "finished")]
    for row in rows:
        (folder,) = out.glob(f"trials/tau-{row['tau']}_*/seed0")
        config = json.loads((folder / "config.json").read_text())
        assert config["env"].endswith("Continuous-v0") and config["tau"] == float(row["tau"])
        assert config["threads"] == "auto"  # two CPUs a trial: shapesort-train's own count
        assert "action_dim" in read_model(folder / "model.pt").architecture  # the actor, not a Q-network
