"""Greedy evaluation (``evaluate``) and loading a policy from a file (``load_policy``)."""

import re

import numpy as np
import pytest
import torch

from conftest import DEFAULT_V0_ARCHITECTURE
from shapesort.agent import GreedyPolicy, QNetwork
from shapesort.errors import CheckpointError, ConfigError, EnvOptionError, ShapeSortError
from shapesort.evaluate import EvalMetrics, evaluate, find_model, load_policy
from shapesort.files.checkpoint import ModelFile
from shapesort.rules.baselines import RandomPolicy, oracle_policy

JSON_KEYS = {"episodes", "mean_return", "std_return", "shape_accuracy", "color_accuracy",
             "both_correct_rate", "mean_steps_per_trial", "truncated_episodes"}  # fmt: skip


def test_oracle_scores_the_maximum():
    m = evaluate(oracle_policy, episodes=20, seed=0)
    assert isinstance(m, EvalMetrics) and m.episodes == 20 and m.returns == [150.0] * 20
    assert m.mean_return == 150 and m.std_return == 0
    assert m.shape_accuracy == m.color_accuracy == m.both_correct_rate == 1.0
    assert m.truncated_episodes == 0
    assert np.trace(np.array(m.shape_confusion)) == 100 == np.array(m.shape_confusion).sum()


def test_a_looping_policy_is_truncated_and_counted_as_failures():
    always_left = lambda obs: np.zeros(len(obs), dtype=int)  # noqa: E731
    m = evaluate(always_left, episodes=3, seed=0)
    assert m.truncated_episodes == 3 and m.mean_return == 0
    assert m.shape_accuracy == 0 and m.mean_steps_per_trial == 100


def test_a_policy_that_returns_no_action_is_refused_as_the_env_refuses_it():
    from shapesort.errors import InvalidAction

    with pytest.raises(InvalidAction, match="must be an integer in {0, 1, 2}.*got np.float64\\(1.7\\)"):
        evaluate(lambda obs: np.full(len(obs), 1.7), episodes=1, seed=0)  # it was cut to 1, silently


def test_random_policy_is_far_from_solved():
    m = evaluate(RandomPolicy(0), episodes=20, seed=0)
    assert m.mean_return < 0


def test_one_seed_fixes_the_whole_evaluation():
    a, b, c = (evaluate(RandomPolicy(3), episodes=10, seed=s) for s in (5, 5, 6))
    assert a.returns == b.returns and a.returns != c.returns
    with pytest.raises(ValueError, match="episodes"):
        evaluate(oracle_policy, episodes=0)


def test_the_summary_is_the_headline_figures():
    summary = evaluate(oracle_policy, episodes=2, seed=0).summary()
    # 0.1.0's keys, the confusion tables, and the path quality added since
    paths = {"optimal_steps_per_trial", "path_efficiency"}
    # and, with the env family, the env's best return and the all-correct rate of any task
    assert set(summary) == JSON_KEYS | {"shape_confusion", "color_confusion"} | paths | {
        "best_return",
        "all_correct_rate",
    }


def test_rgb_array_frames_go_to_on_frame():
    frames = []
    evaluate(oracle_policy, episodes=1, render_mode="rgb_array", on_frame=frames.append)
    assert len(frames) > 10 and frames[0].shape == (600, 800, 3)
    # only the first frame_episodes episodes are drawn
    one, two = [], []
    evaluate(oracle_policy, episodes=3, seed=0, render_mode="rgb_array", on_frame=one.append, frame_episodes=1)
    evaluate(oracle_policy, episodes=3, seed=0, render_mode="rgb_array", on_frame=two.append, frame_episodes=2)
    assert 10 < len(one) < len(two)


def test_closing_the_window_ends_eval_cleanly(monkeypatch):
    import pygame

    import shapesort.drawing.rendering as rendering

    monkeypatch.setattr(rendering, "DROP_FRAMES", 1)
    calls = {"n": 0}

    def closing_policy(obs):
        calls["n"] += 1
        if calls["n"] == 5:
            pygame.event.post(pygame.event.Event(pygame.QUIT))
        return oracle_policy(obs)

    m = evaluate(closing_policy, episodes=3, render_mode="human")
    assert m.window_closed and m.episodes == 0


# --------------------------------------------------------------------------- load_policy
@pytest.mark.parametrize("name", ["model.pt", "best.pt", "checkpoint.pt"])
def test_load_policy_reads_models_and_checkpoints(name, trained_run):
    policy, model = load_policy(trained_run.folder / name)
    assert isinstance(policy, GreedyPolicy) and isinstance(model, ModelFile)
    assert model.architecture == DEFAULT_V0_ARCHITECTURE
    assert model.config["seed"] == trained_run.config.seed
    net = QNetwork(**model.architecture)
    net.load_state_dict(model.policy_net)
    obs = np.random.default_rng(0).random((50, 10), dtype=np.float32)
    expected = net(torch.from_numpy(obs)).argmax(dim=1).numpy()
    np.testing.assert_array_equal(policy(obs), expected)


def test_load_policy_of_a_saved_net(save_model, tmp_path):
    net = QNetwork(hidden=32)
    path = save_model(tmp_path / "m.pt", net, episode=7)
    policy, model = load_policy(path)
    assert model.episode == 7 and policy.net.hidden == 32
    obs = np.eye(10, dtype=np.float32)
    np.testing.assert_array_equal(policy(obs), net(torch.from_numpy(obs)).argmax(dim=1).numpy())


@pytest.mark.parametrize("source", ["model.pt", "checkpoint.pt"])
def test_load_policy_turns_away_bad_files_with_one_line(bad_path_kind, source, trained_run, bad_files, tmp_path, capfd):
    path = bad_files.make(bad_path_kind, trained_run.folder / source, tmp_path / "bad.pt")
    bad_files.assert_policy_refused(bad_path_kind, path, "does not hold a matching Q-network", capfd)


def test_load_policy_refuses_a_network_for_another_task(save_model, tmp_path):
    path = save_model(tmp_path / "m.pt", QNetwork(obs_dim=4, n_actions=2, hidden=8))
    with pytest.raises(
        CheckpointError,
        match=r"takes 4 observations and gives 2 actions, but shapesort/ShapeSort-v0 has observations of shape \(10,\)",
    ):
        load_policy(path)


@pytest.mark.parametrize(
    "env_kwargs, words",
    [({"max_trials": 5, "foo": 1}, "its env_kwargs: unknown keyword 'foo'"),
     ({"n_bins": 9}, "its env_kwargs for shapesort/ShapeSort-v0: n_bins must be an integer in 2..6, got 9")],
)  # fmt: skip
def test_a_model_files_own_env_kwargs_are_checked_and_the_error_names_the_file(save_model, tmp_path, env_kwargs, words):
    path = save_model(tmp_path / "m.pt", env_kwargs=env_kwargs)
    with pytest.raises(CheckpointError) as err:
        load_policy(path)
    assert str(err.value).startswith(f"{path}: {words}") and "\n" not in str(err.value)


def test_a_policy_for_another_env_is_refused_before_it_plays(trained_run):
    """evaluate() checks a GreedyPolicy's network against the env it is asked to play, where
    torch would fail mid-episode with a shape error."""
    policy, _ = load_policy(trained_run.folder)  # a folder, as the commands take it: its model.pt
    words = r"the policy takes 10 observations .*ShapeSortSize-v1 has observations of shape \(15,\)"
    with pytest.raises(EnvOptionError, match=words):
        evaluate(policy, env_id="shapesort/ShapeSortSize-v1", episodes=1)
    assert evaluate(policy, episodes=1).episodes == 1


def test_a_run_folders_model_is_model_then_best_then_checkpoint(tmp_path):
    with pytest.raises(CheckpointError, match="no model.pt, best.pt or checkpoint.pt") as err:
        find_model(tmp_path)  # nothing to evaluate yet
    assert str(err.value).startswith(f"{tmp_path}:") and "\n" not in str(err.value)
    for name in ("checkpoint.pt", "best.pt", "model.pt"):
        (tmp_path / name).write_bytes(b"x")
        path, note = find_model(tmp_path)
        assert path == tmp_path / name and str(path) in note and "\n" not in note
    assert find_model(tmp_path / "best.pt") == (tmp_path / "best.pt", None)  # a file is itself
    assert find_model(tmp_path / "nope.pt") == (tmp_path / "nope.pt", None)  # and load_policy says "no such file"


@pytest.mark.parametrize(
    "kwargs, words",
    [({"episodes": 0}, "episodes must be an integer in 1.."), ({"episodes": 2.5}, "episodes must be an integer"),
     ({"seed": -1}, "seed must be an integer in 0..18446744073709551615"),
     ({"env_kwargs": {"max_trials": 2}}, "'max_trials' is an argument of evaluate() itself: pass max_trials="),
     # no frame would come: it used to be silently none
     ({"on_frame": print}, "on_frame: frames come with render_mode='rgb_array', got render_mode=None")],
)  # fmt: skip
def test_evaluates_bad_arguments_are_shapesort_errors(trained_run, kwargs, words):
    policy, _ = load_policy(trained_run.folder)
    with pytest.raises(ShapeSortError, match=re.escape(words)):
        evaluate(policy, **kwargs)


@pytest.mark.parametrize("device", ["bogus", *([] if torch.cuda.is_available() else ["cuda", "cuda:0"])])
def test_a_device_torch_lacks_is_a_config_error(trained_run, device):
    with pytest.raises(ConfigError, match="device"):
        load_policy(trained_run.folder, device)


def test_a_config_takes_a_path_where_it_takes_a_folder(tmp_path):
    from shapesort.training.config import TrainConfig

    assert TrainConfig(checkpoint_dir=tmp_path / "run").checkpoint_dir == str(tmp_path / "run")


def test_a_device_or_pipe_is_not_read_as_a_model():
    with pytest.raises(CheckpointError, match="^/dev/null: is not a regular file"):
        load_policy("/dev/null")
