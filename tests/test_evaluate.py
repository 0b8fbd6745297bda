import json
import pickle

import numpy as np
import pytest
import torch

from shapesort.agent import QNetwork
from shapesort.baselines import RandomPolicy, oracle_policy
from shapesort.checkpoint import FORMAT_VERSION, MODEL_FORMAT
from shapesort.evaluate import evaluate, greedy_trial_table, main

JSON_KEYS = {"episodes", "mean_return", "std_return", "shape_accuracy", "color_accuracy",
             "both_correct_rate", "mean_steps_per_trial", "truncated_episodes"}


def save_model(path, net=None):
    net = net or QNetwork()
    torch.save({"format": MODEL_FORMAT, "version": FORMAT_VERSION,
                "architecture": {"obs_dim": 10, "n_actions": 3, "hidden": net.hidden},
                "policy_net": net.state_dict(), "config": {}, "episode": 0, "greedy_return": 0.0}, path)
    return path


def test_oracle_scores_the_maximum():
    m = evaluate(oracle_policy, episodes=20, seed=0)
    assert m.mean_return == 150 and m.std_return == 0
    assert m.shape_accuracy == m.color_accuracy == m.both_correct_rate == 1.0
    assert m.truncated_episodes == 0
    assert np.trace(np.array(m.shape_confusion)) == 100 == np.array(m.shape_confusion).sum()
    table = greedy_trial_table(oracle_policy)
    assert table.solved and table.expected_return(5) == 150 and not table.unfinished.any()


def test_a_looping_policy_is_truncated_and_counted_as_failures():
    always_left = lambda obs: np.zeros(len(obs), dtype=int)  # noqa: E731
    m = evaluate(always_left, episodes=3, seed=0)
    assert m.truncated_episodes == 3 and m.mean_return == 0
    assert m.shape_accuracy == 0 and m.mean_steps_per_trial == 100
    table = greedy_trial_table(always_left)
    assert table.unfinished.all() and table.expected_return() == 0


def test_random_policy_is_far_from_solved():
    m = evaluate(RandomPolicy(0), episodes=20, seed=0)
    assert m.mean_return < 0


def test_trial_table_predicts_the_episode_return_of_a_greedy_policy():
    # a policy that sorts shapes right and always drops colors at once
    def shapes_only(obs):
        acts = oracle_policy(obs)
        return np.where(obs[:, 0] > 0.5, 2, acts)

    table = greedy_trial_table(shapes_only)
    m = evaluate(shapes_only, episodes=200, seed=1)
    assert m.shape_accuracy == 1.0
    # at x where the shape was dropped: right color only when it matches the shape bin
    assert table.expected_return() == pytest.approx(5 * (10 + (4 * 20 - 12 * 10) / 16))
    assert abs(m.mean_return - table.expected_return()) < 8


def test_trial_table_accounts_for_loops_that_forfeit_the_rest_of_the_episode():
    # perfect, except that crosses are pushed into the left wall forever
    def loops_on_crosses(obs):
        acts = oracle_policy(obs)
        return np.where((obs[:, 4] == 1) & (obs[:, 0] == 0), 0, acts)

    table = greedy_trial_table(loops_on_crosses)
    assert table.unfinished.sum() == 4 and not table.solved
    exact = sum(0.75 ** t for t in range(5)) * 0.75 * 30
    assert table.expected_return(5) == pytest.approx(exact)
    m = evaluate(loops_on_crosses, episodes=400, seed=2)
    assert abs(m.mean_return - exact) < 6  # 400 episodes: the standard error is about 2.5
    assert m.truncated_episodes > 200


def test_eval_json_on_a_saved_model(tmp_path, capsys):
    path = save_model(tmp_path / "model.pt")
    assert main(["--model", str(path), "--episodes", "3", "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    data = json.loads(out[0])
    assert JSON_KEYS <= set(data) and data["episodes"] == 3


def test_eval_text_report_has_confusion_tables(tmp_path, capsys):
    path = save_model(tmp_path / "model.pt")
    assert main(["--model", str(path), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "shape -> bin" in out and "color -> bin" in out and "truncated episodes" in out


def test_eval_renders_rgb_array_and_human_headless(tmp_path, monkeypatch):
    import shapesort.rendering as rendering

    drawn = []
    real_frame = rendering.Renderer.frame
    monkeypatch.setattr(rendering.Renderer, "frame", lambda self, scene: drawn.append(1) or real_frame(self, scene))
    path = save_model(tmp_path / "model.pt")
    assert main(["--model", str(path), "--episodes", "1", "--render", "rgb_array"]) == 0
    assert len(drawn) > 10  # --render rgb_array really draws every frame
    frames = []
    evaluate(oracle_policy, episodes=1, render_mode="rgb_array", on_frame=frames.append)
    assert len(frames) > 10 and frames[0].shape == (600, 800, 3)


def test_closing_the_window_ends_eval_cleanly(monkeypatch):
    import pygame

    import shapesort.rendering as rendering

    monkeypatch.setattr(rendering, "DROP_FRAMES", 1)
    calls = {"n": 0}

    def closing_policy(obs):
        calls["n"] += 1
        if calls["n"] == 5:
            pygame.event.post(pygame.event.Event(pygame.QUIT))
        return oracle_policy(obs)

    m = evaluate(closing_policy, episodes=3, render_mode="human")
    assert m.window_closed and m.episodes == 0


def _bad_files(tmp_path):
    class Boom:
        def __reduce__(self):
            return (print, ("PWNED",))

    files = {
        "empty": b"",
        "random": np.random.default_rng(0).bytes(3000),
        "pickle": pickle.dumps({"format": MODEL_FORMAT, "x": Boom()}),
    }
    good = save_model(tmp_path / "good.pt").read_bytes()
    files["truncated"] = good[: len(good) // 2]
    paths = {}
    for name, data in files.items():
        paths[name] = tmp_path / f"{name}.pt"
        paths[name].write_bytes(data)
    other_arch = tmp_path / "arch.pt"
    save_model(other_arch, QNetwork(10, 3, 64))
    data = torch.load(other_arch, weights_only=True)
    data["architecture"]["hidden"] = 256  # claims 256, holds 64
    torch.save(data, other_arch)
    paths["architecture"] = other_arch
    version = tmp_path / "version.pt"
    torch.save({"format": MODEL_FORMAT, "version": 99}, version)
    paths["version"] = version
    paths["directory"] = tmp_path
    paths["missing"] = tmp_path / "nope.pt"
    return paths


@pytest.mark.parametrize("kind", ["empty", "random", "pickle", "truncated", "architecture",
                                  "version", "directory", "missing"])
def test_eval_rejects_bad_model_files_with_one_line_and_exit_2(kind, tmp_path, capsys):
    path = _bad_files(tmp_path)[kind]
    before = path.read_bytes() if path.is_file() else None
    assert main(["--model", str(path), "--episodes", "1"]) == 2
    captured = capsys.readouterr()
    assert "PWNED" not in captured.out + captured.err
    err = captured.err.strip()
    assert err.startswith("shapesort-eval: error:") and str(path) in err and "\n" not in err
    if before is not None:
        assert path.read_bytes() == before


@pytest.mark.parametrize("argv", [["--episodes", "0"], ["--render", "window"], ["--seed", "x"]])
def test_eval_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and "Traceback" not in capsys.readouterr().err


def test_closing_the_window_in_the_cli_prints_a_summary_and_exits_0(tmp_path, capsys):
    import pygame

    path = save_model(tmp_path / "model.pt")
    pygame.display.init()
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    assert main(["--model", str(path), "--episodes", "5", "--render", "human"]) == 0
    out = capsys.readouterr().out
    assert "window closed" in out and "episodes: 0" in out
