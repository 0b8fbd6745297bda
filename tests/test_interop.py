"""Other tools on shapesort: Gymnasium's vector envs, Stable-Baselines3, the quickstart notebook."""

import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from shapesort.evaluate import evaluate
from shapesort.registration import ENV_ID
from shapesort.rules.baselines import oracle_policy

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs_with_next_step_autoreset(mode):
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode)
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
        check_env(gym.make(ENV_ID).unwrapped, warn=True)


def test_sb3_example_trains_and_is_scored_by_our_evaluator():
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import sb3_dqn
    finally:
        sys.path.pop(0)

    model = sb3_dqn.train_sb3(timesteps=300, seed=0)
    metrics = evaluate(sb3_dqn.sb3_policy(model), episodes=2)
    assert metrics.episodes == 2 and -100 <= metrics.mean_return <= 150
    assert "shape -> bin" in sb3_dqn.format_report(metrics, model="SB3 DQN")  # what its main() prints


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
