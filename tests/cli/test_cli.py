"""The six commands and ``python -m shapesort``: exit codes, one-line errors, what goes to
stdout (results, and with --json exactly one JSON object) and what goes to stderr."""

import csv
import gc
import json
import shutil
import signal
import subprocess
import sys
import weakref
from dataclasses import fields
from pathlib import Path

import pytest
import torch

from conftest import modules_loaded_by
from shapesort.cli import collector_paused
from shapesort.cli import eval as eval_cli
from shapesort.cli import play as play_cli
from shapesort.cli import plot as plot_cli
from shapesort.cli import sweep as sweep_cli
from shapesort.cli import train as train_cli
from shapesort.train import TrainResult, train

JSON_KEYS = {"episodes", "mean_return", "std_return", "shape_accuracy", "color_accuracy",
             "both_correct_rate", "mean_steps_per_trial", "truncated_episodes"}  # fmt: skip
PNG = b"\x89PNG\r\n\x1a\n"


def one_json_object(out: str) -> dict:
    """stdout holds one JSON object on one line, and nothing else."""
    assert out.endswith("\n") and out.count("\n") == 1, out
    data = json.loads(out)  # extra text, before or after, would fail here
    assert isinstance(data, dict)
    return data


@pytest.fixture
def run_copy(trained_run, tmp_path):
    """A copy of the shared run, for commands that write into a run folder."""
    folder = tmp_path / "run"
    shutil.copytree(trained_run.folder, folder)
    return folder


@pytest.fixture
def post_quit():
    import pygame

    def post():
        pygame.display.init()  # the event queue needs the video system
        pygame.event.post(pygame.event.Event(pygame.QUIT))

    return post


# --------------------------------------------------------------------------- bad input, every command
#: (command, arguments, words its one error line holds). Each runs with a folder to write in
#: (--checkpoint-dir, --out), which must not exist afterwards: nothing is written.
HUGE = "9" * 400  # an integer past every int64 and float: OverflowError in float(), int64 and torch
BAD_INPUT = [
    ("train", ["--seed", "-1"], "--seed: expected an integer in [0, 2**64 - 1]"),
    ("train", ["--seed", str(2**64)], "--seed: expected an integer in [0, 2**64 - 1]"),
    ("train", ["--lr", "inf"], "--lr: expected a number > 0, got 'inf'"),
    ("train", ["--lr", "nan"], "--lr: expected a number > 0, got 'nan'"),
    ("train", ["--episodes", HUGE], "--episodes: expected a positive integer or auto, got '99999999"),
    ("train", ["--gamma", HUGE], "--gamma: expected a number"),
    ("train", ["--env-kwargs", '{"attributes": [[1]]}'], "env_kwargs for shapesort/ShapeSort-v0:"),
    ("train", ["--env-kwargs", '{"n_bins": 1e999}'], "env_kwargs for shapesort/ShapeSort-v0: n_bins"),
    ("sweep", ["--param", f"episodes={HUGE}"], "--param episodes="),
    ("sweep", ["--param", "lr=inf"], "--param lr=inf: expected a number > 0, got 'inf'"),
    ("sweep", ["--param", "lr=0.001,1e-3"], "--param lr: 1e-3 is 0.001 again; give each value once"),
    ("sweep", ["--param", "env=shapesort/ShapeSortContinuous-v0", "--param", "algo=dqn"], "takes continuous actions"),
    ("train", ["--episodes", "-3"], "expected a positive integer"),
    ("train", ["--episodes", "many"], "positive integer"),
    ("train", ["--render", "window"], "invalid choice"),
    ("train", ["--device", "tpu"], "invalid choice"),
    ("train", ["--preset", "fast"], "invalid choice"),
    ("train", ["--gamma", "2"], "gamma"),
    ("train", ["--bogus"], "unrecognized"),
    ("train", ["--env-kwargs", "{oops"], "--env-kwargs: expected a JSON object"),
    ("train", ["--env-kwargs", '{"n_bins": 4, "n_bins": 5}'], "5}': the key 'n_bins' is given twice"),
    ("train", ["--env-kwargs", '{"n_bins": 7}'], "n_bins must be an integer in 2..6, got 7"),
    ("train", ["--env-kwargs", '{"weight": 1}'], "unknown keyword 'weight'"),
    ("train", ["--env-kwargs", '{"max_trials": 2}'], "--trials"),
    ("train", ["--env-kwargs", '{"max_steps": 900}'], "'max_steps' cannot be set: training keeps"),
    ("train", ["--env", "shapesort/Nope-v0"], "--env"),
    ("sweep", ["--param", "learning_rate=0.1"], "--param learning_rate: not a training setting"),
    ("sweep", ["--param", "lr=fast"], "--param lr=fast: expected a number > 0, got 'fast'"),
    ("sweep", ["--param", "lr="], "--param lr: no values (an empty grid)"),
    ("sweep", ["--param", "batch_size=0"], "batch_size=0: expected a positive integer"),
    ("sweep", ["--param", "seed=1,2"], "use --seeds"),
    ("sweep", ["--param", "dueling=maybe"], "--param dueling=maybe: expected true or false, got 'maybe'"),
    ("sweep", ["--seeds", "a-b"], "--seeds: expected seeds like 0-4"),
    ("sweep", ["--seeds", "0-99999999999"], "--seeds: expected at most 10,000 seeds in [0, 2**64 - 1]"),
    ("sweep", ["--seeds", str(2**64)], "--seeds: expected at most 10,000 seeds in [0, 2**64 - 1]"),
    ("sweep", ["--param", "env=shapesort/Nope-v0"], "env=shapesort/Nope-v0"),
    ("sweep", ["--address", "127.0.0.1:1"], "--address 127.0.0.1:1: no Ray head answers there"),
    ("sweep", ["--cpus-per-trial", "0"], "--cpus-per-trial: expected a number > 0"),
    ("sweep", ["--cpus-per-trial", "nan"], "--cpus-per-trial: expected a number > 0"),
    ("sweep", ["--max-env-steps", "0"], "--max-env-steps: expected a positive integer"),
    ("sweep", ["--scheduler", "hyperband"], "invalid choice"),
    ("train", ["--config", "/dev/null/x.yaml"], "--config /dev/null/x.yaml: cannot read it"),
    ("sweep", ["--env", "shapesort/Nope-v0"], "argument --env: expected one of shapesort/ShapeSort-v0,"),
    ("train", ["--num-envs", "100000000"], "--num-envs: expected an integer in [1, 4096]"),
    ("train", ["--hidden", "100000000"], "--hidden: expected an integer in [1, 16384]"),
    ("train", ["--buffer-size", str(2**63 - 1)], "buffer need more memory than this machine can allocate"),
    ("train", ["--trials", str(2**63 - 1)], "--trials: expected an integer in [1, 1,000,000]"),
    # a failed start leaves no folder behind (on a machine with a GPU, cuda trains)
    *([("train", ["--device", "cuda"], "PyTorch sees no CUDA GPU")] if not torch.cuda.is_available() else []),
]
FOLDER_FLAG = {"train": "--checkpoint-dir", "sweep": "--out"}


def _exit_code(main, argv) -> int:
    try:
        return main(argv)
    except SystemExit as stop:  # argparse's usage errors
        return stop.code


#: (command, arguments, words) for the commands that write nothing but their report.
BAD_PLAY_INPUT = [
    ("eval", ["--env-kwargs", '{"render_mode": "human"}'], "'render_mode' is set by --render"),
    ("play", ["--env-kwargs", '{"render_mode": "rgb_array"}'], "'render_mode' is 'human': the game opens a window"),
    *((command, ["--env-kwargs", kwargs], words) for command in ("eval", "play") for kwargs, words in (
        ('{"max_trials": 3}', "'max_trials' is set by --trials"),
        ('{"bogus": 1}', "unknown keyword 'bogus'"),
        ('{"attributes": [[1]]}', "env_kwargs for shapesort/ShapeSort-v0:"),
    )),
    ("eval", ["--seed", "-1"], "--seed: expected an integer in [0, 2**64 - 1]"),
    ("eval", ["--seed", str(2**64)], "--seed: expected an integer in [0, 2**64 - 1]"),
    ("play", ["--seed", "-1"], "--seed: expected an integer in [0, 2**64 - 1] or none"),
    ("play", ["--seed", str(2**64)], "--seed: expected an integer in [0, 2**64 - 1] or none"),
    ("eval", ["--episodes", HUGE], "--episodes: expected a positive integer"),
]  # fmt: skip


@pytest.mark.parametrize("command, argv, words", BAD_PLAY_INPUT)
def test_bad_eval_and_play_input_is_one_line_and_exit_2(command, argv, words, trained_run, capsys):
    main = {"eval": eval_cli.main, "play": play_cli.main}[command]
    model = ["--model", str(trained_run.folder / "model.pt")] if command == "eval" else []
    assert _exit_code(main, [*argv, *model]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    (line,) = err.strip().splitlines()
    assert line.startswith(f"shapesort-{command}: error:") and words in line and len(line) <= 400


@pytest.mark.parametrize("command, argv, words", BAD_INPUT)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(command, argv, words, capsys, tmp_path):
    main = {"train": train_cli.main, "sweep": sweep_cli.main}[command]
    assert _exit_code(main, [*argv, FOLDER_FLAG[command], str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    (line,) = err.strip().splitlines()  # one line, argparse's errors too (no usage before them)
    assert line.startswith(f"shapesort-{command}: error:") and words in line and len(line) <= 400
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- shapesort-train
def test_train_cli_reports_an_unusable_checkpoint_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert train_cli.main(["--episodes", "1", "--checkpoint-dir", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shapesort-train: error:") and err.count("\n") == 1


def test_training_cli_prints_its_summary_on_stdout_and_names_the_curve(tmp_path, tiny_flags, capsys):
    assert train_cli.main(["--episodes", "2", "--checkpoint-dir", str(tmp_path), *tiny_flags]) == 0
    out, err = capsys.readouterr()
    curve = str(tmp_path / "learning_curve.png")
    assert curve in out and "trained 2 episodes" in out and str(tmp_path / "model.pt") in out
    assert curve not in err and "trained 2 episodes" not in err
    assert (tmp_path / "learning_curve.png").read_bytes()[:8] == PNG
    assert out.splitlines()[-1].startswith("watch it: ")  # no stop (--stop-at-return none): nothing unsolved


def test_a_resumed_runs_summary_speaks_of_its_own_env_and_budget(tmp_path, capsys):
    """A resume names only the folder: the summary's shortest path and the last line's budget
    are the run's (Size's), not the flags' defaults (v0's)."""
    folder = ["--checkpoint-dir", str(tmp_path), "--learning-starts", "10"]
    assert train_cli.main(["--env", "shapesort/ShapeSortSize-v0", "--episodes", "2", *folder]) == 0
    capsys.readouterr()
    assert train_cli.main(["--episodes", "3", *folder]) == 0
    out = capsys.readouterr().out
    assert "trained 3 episodes" in out and "(shortest 22.531)" in out
    assert out.splitlines()[-1].endswith(f"--episodes 6 --checkpoint-dir {tmp_path}")


def test_a_run_that_ends_before_its_stop_says_so_last_with_the_flag_that_goes_on(tmp_path, capsys):
    assert train_cli.main(["--episodes", "2", "--checkpoint-dir", str(tmp_path), "--learning-starts", "10"]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("not solved: ") and "episode budget (2)" in last
    assert "a greedy return of 150 with paths within 1.05x the shortest" in last
    assert last.endswith(f"shapesort-train --episodes 4 --checkpoint-dir {tmp_path}")


def test_a_queue_run_that_ends_before_its_stop_names_the_return_alone(tmp_path, capsys):
    """A queue's stop asks the greedy return alone: its trials start where the last object was
    dropped, so no shortest path is fixed."""
    folder = ["--checkpoint-dir", str(tmp_path), "--learning-starts", "10"]
    assert train_cli.main(["--env", "shapesort/ShapeSortQueue-v0", "--episodes", "2", *folder]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("not solved: the stop is a greedy return of 150, and this run ended")


def test_train_json_is_one_object_and_nothing_else_on_stdout(tmp_path, tiny_flags, capfd):
    argv = ["--checkpoint-dir", str(tmp_path), *tiny_flags, "--json"]
    assert train_cli.main(["--episodes", "2", *argv]) == 0
    data = one_json_object(capfd.readouterr().out)
    assert set(data) == {f.name for f in fields(TrainResult)} | {"curve"}
    assert (data["episodes"], data["stopped_by"]) == (2, "episodes")
    assert data["checkpoint_dir"] == str(tmp_path) and data["model_path"] == str(tmp_path / "model.pt")
    assert Path(data["curve"]).read_bytes()[:8] == PNG
    assert isinstance(data["env_steps"], int) and isinstance(data["wall_seconds"], float)
    # a resume says so on stderr; stdout still holds the one object
    assert train_cli.main(["--episodes", "3", *argv]) == 0
    out, err = capfd.readouterr()
    assert one_json_object(out)["episodes"] == 3 and "resuming from" in err


# --------------------------------------------------------------------------- shapesort-eval
def test_eval_json_on_a_saved_model(save_model, tmp_path, capfd):
    path = save_model(tmp_path / "model.pt")
    assert eval_cli.main(["--model", str(path), "--episodes", "3", "--json"]) == 0
    data = one_json_object(capfd.readouterr().out)
    assert set(data) >= JSON_KEYS and data["episodes"] == 3
    assert data["model"] == str(path) and data["seed"] == 1_000_003


def test_eval_json_measures_the_model_against_q_star_where_it_is_exact(run_copy, save_model, tmp_path, tiny, capfd):
    assert eval_cli.main(["--model", str(run_copy / "model.pt"), "--episodes", "1", "--json"]) == 0
    data = one_json_object(capfd.readouterr().out)
    with open(run_copy / "metrics.csv", newline="") as fh:
        last = list(csv.DictReader(fh))[-1]
    # model.pt holds the weights that the run's last greedy evaluation measured
    for name in ("q_bias", "q_abs_error", "argmax_agreement"):
        assert data[name] == pytest.approx(float(last[name]), abs=1e-6)
    assert 0 <= data["argmax_agreement"] <= 1 and data["q_abs_error"] > 0
    # a time limit of the user's (eval takes one) leaves Q*, and so the measures, as they were
    argv = ["--model", str(run_copy / "model.pt"), "--episodes", "1", "--json", "--env-kwargs", '{"max_steps": 900}']
    assert eval_cli.main(argv) == 0
    longer = one_json_object(capfd.readouterr().out)
    assert [longer[name] for name in ("q_bias", "argmax_agreement")] == [
        data[name] for name in ("q_bias", "argmax_agreement")
    ]
    # no exact Q*: a model trained without the trial cut, and a queue's
    uncut = save_model(tmp_path / "uncut.pt", config={"trial_end_terminal": False})
    train(tiny(tmp_path / "queue", env="shapesort/ShapeSortQueue-v0", trials=1, episodes=1))
    for path in (uncut, tmp_path / "queue" / "model.pt"):
        assert eval_cli.main(["--model", str(path), "--episodes", "1", "--json"]) == 0
        assert not {"q_bias", "q_abs_error", "argmax_agreement"} & set(one_json_object(capfd.readouterr().out))


def test_eval_json_with_a_recording_is_still_one_object(run_copy, tmp_path, capfd):
    out = tmp_path / "agent.gif"
    argv = ["--model", str(run_copy / "model.pt"), "--episodes", "1", "--trials", "1", "--record", str(out), "--json"]
    assert eval_cli.main(argv) == 0
    assert one_json_object(capfd.readouterr().out)["episodes"] == 1
    assert out.is_file()


def test_eval_text_report_has_confusion_tables(save_model, tmp_path, capsys):
    path = save_model(tmp_path / "model.pt")
    assert eval_cli.main(["--model", str(path), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "shape -> bin" in out and "color -> bin" in out and "truncated episodes" in out


def test_eval_finds_the_model_in_the_default_folder_or_a_given_one(trained_run, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    shutil.copytree(trained_run.folder, tmp_path / "checkpoints")
    assert eval_cli.main(["--episodes", "1", "--json"]) == 0
    out, err = capfd.readouterr()
    model = str(Path("checkpoints") / "model.pt")
    assert one_json_object(out)["model"] == model and model in err  # the note on the choice: stderr
    (tmp_path / "checkpoints" / "model.pt").unlink()
    assert eval_cli.main(["--model", "checkpoints", "--episodes", "1"]) == 0
    out, err = capfd.readouterr()
    best = str(Path("checkpoints") / "best.pt")
    assert f"model: {best}" in out and best in err


def test_eval_renders_rgb_array_frames_from_the_cli(save_model, tmp_path, monkeypatch):
    import shapesort.drawing.rendering as rendering

    drawn = []
    real_frame = rendering.Renderer.frame
    monkeypatch.setattr(rendering.Renderer, "frame", lambda self, scene: drawn.append(1) or real_frame(self, scene))
    path = save_model(tmp_path / "model.pt")
    assert eval_cli.main(["--model", str(path), "--episodes", "1", "--render", "rgb_array"]) == 0
    assert len(drawn) > 10  # --render rgb_array really draws every frame


def test_eval_rejects_bad_model_files_with_one_line_and_exit_2(bad_path_kind, save_model, bad_files, tmp_path, capfd):
    good = save_model(tmp_path / "good.pt")
    path = bad_files.make(bad_path_kind, good, tmp_path / "bad.pt")
    before = path.read_bytes() if path.is_file() else None
    assert eval_cli.main(["--model", str(path), "--episodes", "1"]) == 2
    captured = capfd.readouterr()
    assert "PWNED" not in captured.out + captured.err and not bad_files.marker.exists()
    err = captured.err.strip()
    assert err.startswith("shapesort-eval: error:") and str(path) in err and "\n" not in err
    # --model takes a run folder too: a folder without a policy in it is that error
    reasons = {**bad_files.reasons, "directory": "a folder with no model.pt, best.pt or checkpoint.pt"}
    assert reasons.get(bad_path_kind, "does not hold a matching Q-network") in err
    assert captured.out == ""
    if before is not None:
        assert path.read_bytes() == before


def test_closing_the_window_in_the_cli_prints_a_summary_and_exits_0(save_model, tmp_path, capsys, post_quit):
    path = save_model(tmp_path / "model.pt")
    post_quit()
    assert eval_cli.main(["--model", str(path), "--episodes", "5", "--render", "human"]) == 0
    out = capsys.readouterr().out
    assert "window closed" in out and "episodes: 0" in out


# --------------------------------------------------------------------------- shapesort-play
def test_closing_the_play_window_exits_0(capsys, post_quit, monkeypatch):
    import shapesort.drawing.rendering as rendering

    monkeypatch.setattr(rendering, "DROP_FRAMES", 1)
    post_quit()
    assert play_cli.main(["--trials", "2", "--seed", "1"]) == 0
    assert "no episode finished" in capsys.readouterr().out


def test_play_json_is_one_object(capfd, post_quit):
    post_quit()
    assert play_cli.main(["--trials", "2", "--seed", "1", "--json"]) == 0
    data = one_json_object(capfd.readouterr().out)
    assert data == {
        "episodes": 0,
        "returns": [],
        "mean_return": None,
        "best_return": 60,
        "env": "shapesort/ShapeSort-v0",
    }


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_play_stopped_by_a_signal_prints_its_summary_and_exits_with_the_signals_code(capfd, monkeypatch, sig, code):
    # it exited 0, as a closed window does, so a wrapper could not tell a killed game from a finished one
    import shapesort.tools.play as play_tool

    monkeypatch.setattr(play_tool, "play", lambda **kwargs: signal.raise_signal(sig))
    before = signal.getsignal(signal.SIGTERM)
    assert play_cli.main(["--json"]) == code
    assert one_json_object(capfd.readouterr().out)["episodes"] == 0
    assert signal.getsignal(signal.SIGTERM) is before


# --------------------------------------------------------------------------- shapesort-plot
def test_plot_writes_a_png_for_one_and_several_runs(run_copy, tmp_path, capsys):
    assert plot_cli.main([str(run_copy)]) == 0
    png = run_copy / "learning_curve.png"
    assert png.read_bytes()[:8] == PNG
    assert str(png) in capsys.readouterr().out
    assert plot_cli.main([str(run_copy), str(run_copy), "--out", str(tmp_path / "two.png")]) == 0
    assert (tmp_path / "two.png").stat().st_size > 10_000
    assert plot_cli.main([str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert "nothing" in err and "no such" in err and err.count("\n") == 1


def test_plot_takes_a_runs_metrics_csv_for_its_folder(run_copy, capsys):
    # it tried to draw into metrics.csv/learning_curve.png: "cannot create the folder"
    assert plot_cli.main([str(run_copy / "metrics.csv")]) == 0
    assert capsys.readouterr().out.strip() == str(run_copy / "learning_curve.png")


def test_plot_json_is_one_object_and_nothing_else_on_stdout(run_copy, tmp_path, capfd):
    out = tmp_path / "curves.png"
    assert plot_cli.main([str(run_copy), "--out", str(out), "--json", "--title", "t"]) == 0
    data = one_json_object(capfd.readouterr().out)
    assert data == {"png": str(out), "runs": [str(run_copy)]}
    assert out.read_bytes()[:8] == PNG


# --------------------------------------------------------------------------- every command
@pytest.mark.parametrize(
    "command, argv",
    [
        ("eval", ["--episodes", "0"]),
        ("eval", ["--render", "window"]),
        ("eval", ["--seed", "x"]),
        ("play", ["--trials", "0"]),
        ("play", ["--seed", "x"]),
        ("play", ["--bogus"]),
        ("plot", []),
        ("plot", ["--smooth", "0", "somewhere"]),
        ("plot", ["--bogus", "somewhere"]),
        # Path("") is the working folder: a blank path was taken as it
        ("eval", ["--model", ""]),
        ("eval", ["--model", "  "]),
        ("plot", [""]),
        ("plot", ["somewhere", "--out", ""]),
        ("export", ["--model", ""]),
        ("sweep", ["--out", ""]),
    ],
)
def test_bad_arguments_are_one_usage_error_and_exit_2(command, argv, capsys):
    from shapesort.cli import export as export_cli

    module = {"eval": eval_cli, "play": play_cli, "plot": plot_cli, "export": export_cli, "sweep": sweep_cli}[command]
    with pytest.raises(SystemExit) as exc:
        module.main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith(f"shapesort-{command}: error:")
    if "" in argv or "  " in argv:
        assert "not blank" in err or "none of them blank" in err


# --------------------------------------------------------------------------- python -m shapesort
def test_python_dash_m_shapesort_dispatches():
    for command in ("train", "eval", "play", "plot", "export", "sweep"):
        out = subprocess.run(
            [sys.executable, "-m", "shapesort", command, "--help"], capture_output=True, text=True, timeout=120
        )
        assert out.returncode == 0 and "usage:" in out.stdout, out.stderr
        assert f"shapesort-{command}" in out.stdout
    for argv in (["dance"], []):
        out = subprocess.run([sys.executable, "-m", "shapesort", *argv], capture_output=True, text=True)
        assert out.returncode == 2 and "expected one of" in out.stderr and "Traceback" not in out.stderr
        assert len(out.stderr.strip().splitlines()) == 1
    out = subprocess.run([sys.executable, "-m", "shapesort", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("usage: python -m shapesort {train,eval,")


def test_the_train_help_loads_no_torch():
    """--help answers at once: the parser comes from the config, which needs no torch."""
    code = "from shapesort.cli.train import build_parser\nbuild_parser().format_help()"
    assert modules_loaded_by(code, "torch", "shapesort.training.config") == ["shapesort.training.config"]


class _Node:
    pass


def _a_garbage_cycle() -> weakref.ref:
    node = _Node()
    node.itself = node  # only the cyclic collector can free it
    return weakref.ref(node)


def test_collector_paused_freezes_what_the_block_made_and_no_older_garbage():
    older = _a_garbage_cycle()
    frozen_before = gc.get_freeze_count()
    with collector_paused():
        assert not gc.isenabled()
        made = [_Node() for _ in range(100)]  # stands for the objects of the imported modules
    assert gc.isenabled()
    assert older() is None  # collected first: frozen, it would never be freed
    assert gc.get_freeze_count() >= frozen_before + len(made)


def test_collector_paused_leaves_a_disabled_collector_disabled():
    gc.disable()
    try:
        with collector_paused():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_a_run_short_of_its_stop_says_to_go_on_past_where_it_got():
    """Resumed with a smaller --episodes than it had played, a run stops at once: the hint
    doubles the episodes it has, not the budget it was given."""
    from types import SimpleNamespace

    from shapesort.cli.train import _not_solved

    result = SimpleNamespace(stopped_by="episodes", episodes=45, episode_budget=10, stop_target=150.0,
                             stop_steps_ratio=1.05, max_env_steps=None, env_steps=3044)  # fmt: skip
    line = _not_solved(result, Path("R"))
    assert line.endswith("go on with shapesort-train --episodes 90 --checkpoint-dir R")
    result.stopped_by, result.max_env_steps = "max_env_steps", 3000
    assert "--max-env-steps 6088 --checkpoint-dir R" in _not_solved(result, Path("R"))
    # a hint is a command to paste: a folder with a space or a quote is quoted as the shell needs
    assert _not_solved(result, Path("my runs/it's")).endswith("""--checkpoint-dir 'my runs/it'"'"'s'""")


def test_the_summary_says_in_words_what_no_number_measures():
    """No greedy evaluation on the whole task yet (-inf), a greedy policy that loops (inf) and
    no evaluation at all (nan) read as words, not as inf or nan."""
    import math

    from shapesort.cli.train import _best, _steps

    assert (_best(150.0), _best(-math.inf)) == ("150.0", "none yet on the whole task")
    assert _steps(14.8125) == "14.81 steps a trial"
    assert (_steps(math.inf), _steps(math.nan)) == ("trials that never end", "no greedy trial yet")
