"""Issue 5: vector envs, SB3, plots, video, configs, python -m shapesort."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import shapesort
from shapesort.baselines import oracle_policy
from shapesort.train import TrainConfig, config_from_args, train

ROOT = Path(__file__).resolve().parents[1]
TINY = dict(batch_size=16, buffer_size=400, learning_starts=16, stop_at_return=None,
            progress=False, device="cpu")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    train(TrainConfig(episodes=3, checkpoint_dir=str(folder), **TINY))
    return folder


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs_with_next_step_autoreset(mode):
    envs = gym.make_vec(shapesort.ENV_ID, num_envs=2, vectorization_mode=mode)
    try:
        obs, info = envs.reset(seed=0)
        assert obs.shape == (2, 10) and obs.dtype == np.float32
        finished = np.zeros(2, dtype=bool)
        returns = np.zeros(2)
        for _ in range(400):
            obs, reward, terminated, truncated, info = envs.step(oracle_policy(obs))
            returns += np.where(finished, 0, reward)
            if (terminated | truncated).any():
                done_now = terminated | truncated
                finished |= done_now
            if finished.all():
                break
        assert finished.all() and (returns == 150).all()
        # next-step autoreset: the step after the end returns a fresh episode's first obs
        obs, reward, *_ = envs.step(np.array([2, 2]))
        assert envs.observation_space.contains(obs)
    finally:
        envs.close()


def test_sb3_check_env_passes():
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(shapesort.ENV_ID).unwrapped, warn=True)


def test_sb3_example_trains_and_is_scored_by_our_evaluator():
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import sb3_dqn
    finally:
        sys.path.pop(0)
    from shapesort.evaluate import evaluate

    model = sb3_dqn.train_sb3(timesteps=300, seed=0)
    metrics = evaluate(sb3_dqn.sb3_policy(model), episodes=2)
    assert metrics.episodes == 2 and -100 <= metrics.mean_return <= 150


def test_plot_writes_a_png_for_one_and_several_runs(trained, tmp_path, capsys):
    from shapesort.plot import main

    assert main([str(trained)]) == 0
    png = trained / "learning_curve.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main([str(trained), str(trained), "--out", str(tmp_path / "two.png")]) == 0
    assert (tmp_path / "two.png").stat().st_size > 10_000
    assert main([str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert "nothing" in err and "no such" in err and err.count("\n") == 1


def test_training_cli_writes_and_names_the_curve(tmp_path, capsys):
    from shapesort.train import main

    assert main(["--episodes", "2", "--checkpoint-dir", str(tmp_path), "--batch-size", "16",
                 "--learning-starts", "16", "--no-progress", "--stop-at-return", "none"]) == 0
    assert str(tmp_path / "learning_curve.png") in capsys.readouterr().err
    assert (tmp_path / "learning_curve.png").is_file()


def test_eval_records_a_small_gif(trained, tmp_path, capsys):
    from PIL import Image

    from shapesort.evaluate import main

    out = tmp_path / "agent.gif"
    assert main(["--model", str(trained / "model.pt"), "--episodes", "2", "--record", str(out)]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames > 10 and gif.size == (400, 300)
    assert out.stat().st_size < 3_000_000
    assert "recorded 1 episode" in capsys.readouterr().out


@pytest.mark.parametrize("target, message", [("agent.avi", ".gif or .mp4"), ("no/dir/agent.gif", "does not exist")])
def test_eval_record_bad_targets_fail_at_start(trained, tmp_path, capsys, target, message):
    from shapesort.evaluate import main

    assert main(["--model", str(trained / "model.pt"), "--record", str(tmp_path / target)]) == 2
    assert message in capsys.readouterr().err


def test_eval_record_without_imageio_names_the_pip_command(trained, tmp_path, capsys, monkeypatch):
    from shapesort.evaluate import main

    monkeypatch.setitem(sys.modules, "imageio", None)  # import imageio now raises ImportError
    assert main(["--model", str(trained / "model.pt"), "--record", str(tmp_path / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert "pip install imageio" in err and err.count("\n") == 1


def test_config_file_reruns_a_run_and_flags_override_it(trained, tmp_path):
    saved = json.loads((trained / "config.json").read_text())
    cfg, explicit = config_from_args(["--config", str(trained / "config.json"), "--episodes", "9"])
    assert cfg.episodes == 9 and cfg.batch_size == saved["batch_size"] == 16
    assert cfg.to_dict() == {**{k: v for k, v in saved.items() if k != "shapesort_version"}, "episodes": 9}
    assert "batch_size" in explicit
    toml = tmp_path / "c.toml"
    toml.write_text('preset = "paper"\nseed = 4\n')
    cfg, _ = config_from_args(["--config", str(toml)])
    assert (cfg.preset, cfg.seed, cfg.gamma) == ("paper", 4, 0.99)


@pytest.mark.parametrize("content, message", [('{"gama": 0.9}', "unknown field"), ("{oops", "not valid")])
def test_bad_config_files_are_argparse_errors(tmp_path, capsys, content, message):
    path = tmp_path / "c.json"
    path.write_text(content)
    with pytest.raises(SystemExit) as exc:
        config_from_args(["--config", str(path)])
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_python_dash_m_shapesort_dispatches():
    for command in ("train", "eval", "play", "plot"):
        out = subprocess.run([sys.executable, "-m", "shapesort", command, "--help"],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 0 and "usage:" in out.stdout, out.stderr
    out = subprocess.run([sys.executable, "-m", "shapesort", "dance"], capture_output=True, text=True)
    assert out.returncode == 2 and "expected one of" in out.stderr


def test_quickstart_notebook_runs_headless(tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("SHAPESORT_NB_EPISODES", "8")
    monkeypatch.setenv("SHAPESORT_NB_DIR", str(tmp_path / "run"))
    nb = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)
    assert (tmp_path / "run" / "model.pt").is_file()
    text = "".join(o.get("text", "") for o in outputs)
    assert "8 episodes" in text and "mean_return" in text
