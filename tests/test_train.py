import csv
import json

import numpy as np
import pytest
import torch

from shapesort.checkpoint import safe_load
from shapesort.train import (
    LEARNER_FIELDS, PRESETS, TrainConfig, TrainingError, config_from_args, main, train,
)

TINY = dict(batch_size=16, buffer_size=400, learning_starts=16, stop_at_return=None,
            progress=False, device="cpu")


def tiny(folder, **kw):
    return TrainConfig.from_preset("default", checkpoint_dir=str(folder), **{**TINY, **kw})


def rows(folder):
    with open(folder / "metrics.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_short_run_writes_checkpoint_model_metrics_and_config(tmp_path):
    result = train(tiny(tmp_path, episodes=3, seed=1))
    assert result.episodes == 3 and result.stopped_by == "episodes"
    for name in ("checkpoint.pt", "checkpoint.prev.pt", "model.pt", "best.pt", "metrics.csv", "config.json"):
        assert (tmp_path / name).is_file(), name
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert ckpt["episode"] == 3 and ckpt["env_steps"] == result.env_steps
    assert set(ckpt["agent"]) >= {"policy_net", "target_net", "optimizer", "epsilon", "rng"}
    assert ckpt["buffer"]["size"] == min(400, result.env_steps)
    assert ckpt["agent"]["epsilon"] == pytest.approx(0.98 ** 3)
    model = torch.load(tmp_path / "model.pt", weights_only=True)
    assert model["architecture"] == {"obs_dim": 10, "n_actions": 3, "hidden": 256}
    metrics = rows(tmp_path)
    assert [int(r["episode"]) for r in metrics] == [1, 2, 3]
    assert int(metrics[-1]["env_steps"]) == result.env_steps
    assert {"return", "shape_accuracy", "color_accuracy", "steps", "epsilon", "loss", "time"} <= set(metrics[0])
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["seed"] == 1 and "shapesort_version" in config
    from shapesort.checkpoint import default_file_mode

    # atomic writes go through mkstemp (0o600); the final files get open()'s usual mode
    assert (tmp_path / "model.pt").stat().st_mode & 0o777 == default_file_mode()


def test_resume_continues_to_the_total_and_appends_metrics(tmp_path):
    train(tiny(tmp_path, episodes=2))
    result = train(tiny(tmp_path, episodes=4))
    assert result.episodes == 4
    assert [int(r["episode"]) for r in rows(tmp_path)] == [1, 2, 3, 4]
    fresh = train(tiny(tmp_path, episodes=1, fresh=True))
    assert fresh.episodes == 1 and len(rows(tmp_path)) == 1


def _state(folder):
    ckpt = safe_load(folder / "checkpoint.pt", expected_format="shapesort-checkpoint")
    return ckpt


def _assert_same(a, b, path="ckpt"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            if k not in ("elapsed", "checkpoint_dir"):
                _assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), path
    else:
        assert a == b, path


def straight_and_split(tmp_path, first, total, **kw):
    """One run of ``total`` episodes, and one of ``first`` resumed to ``total``."""
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(tiny(straight, episodes=total, **kw))
    train(tiny(split, episodes=first, **kw))
    train(tiny(split, episodes=total, **kw))
    return straight, split


def test_train_n_then_resume_m_equals_one_run_of_n_plus_m(tmp_path):
    straight, split = straight_and_split(tmp_path, 2, 6, seed=3, n_step=3, target_sync_steps=40)
    # weights, optimizer, epsilon, buffer, counters and every RNG stream, bit for bit
    _assert_same(_state(straight), _state(split))
    drop_time = lambda rs: [{k: v for k, v in r.items() if k != "time"} for r in rs]  # noqa: E731
    assert drop_time(rows(straight)) == drop_time(rows(split))


def test_same_seed_same_run_and_other_seed_differs(tmp_path):
    a, b, c = (train(tiny(tmp_path / n, episodes=3, seed=s)) for n, s in (("a", 5), ("b", 5), ("c", 6)))
    wa, wb, wc = (torch.load(r.model_path, weights_only=True)["policy_net"] for r in (a, b, c))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)


def test_epsilon_and_target_sync_schedules_survive_a_resume(tmp_path):
    kw = dict(target_sync_episodes=2, target_sync_steps=0, eps_decay=0.5, eps_min=0.1)
    train(tiny(tmp_path, episodes=3, **kw))
    ckpt = _state(tmp_path)
    assert ckpt["agent"]["epsilon"] == pytest.approx(0.125)
    # synced at episode 2, then trained through episode 3: the nets differ
    pol, tgt = ckpt["agent"]["policy_net"], ckpt["agent"]["target_net"]
    assert not all(torch.equal(pol[k], tgt[k]) for k in pol)
    train(tiny(tmp_path, episodes=4, **kw))
    ckpt = _state(tmp_path)
    assert ckpt["agent"]["epsilon"] == pytest.approx(0.1)  # floor, not back to 1.0
    pol, tgt = ckpt["agent"]["policy_net"], ckpt["agent"]["target_net"]
    assert all(torch.equal(pol[k], tgt[k]) for k in pol)  # synced at episode 4


def test_stop_at_return_stops_early(tmp_path, monkeypatch):
    import shapesort.train as train_mod
    from shapesort.evaluate import TrialTable

    solved = TrialTable(np.full((4, 4), 30.0), np.ones((4, 4), int), np.zeros((4, 4), bool))
    monkeypatch.setattr(train_mod, "greedy_trial_table", lambda policy: solved)
    result = train(tiny(tmp_path, episodes=50, stop_at_return=150.0))
    assert result.stopped_by == "target" and result.episodes == 1
    assert result.solved_episode == 1 and result.greedy_return == 150


def test_resume_refuses_other_learner_settings(tmp_path):
    train(tiny(tmp_path, episodes=1))
    with pytest.raises(TrainingError, match="--gamma"):
        train(tiny(tmp_path, episodes=2, gamma=0.5), explicit={"gamma"})
    # flags that were not given explicitly take the checkpoint's values
    result = train(tiny(tmp_path, episodes=2, gamma=0.5), explicit={"episodes"})
    assert result.episodes == 2
    assert _state(tmp_path)["config"]["gamma"] == 0.9


def test_paper_preset_is_the_papers_values():
    cfg = TrainConfig.from_preset("paper")
    assert (cfg.lr, cfg.gamma, cfg.batch_size, cfg.buffer_size) == (1e-3, 0.99, 64, 50_000)
    assert (cfg.eps_start, cfg.eps_decay, cfg.eps_min) == (1.0, 0.98, 0.05)
    assert (cfg.target_sync_episodes, cfg.target_sync_steps, cfg.n_step) == (10, 0, 1)
    assert cfg.loss == "mse" and not cfg.trial_end_terminal and cfg.stop_at_return is None
    assert set(PRESETS["paper"]) - {"stop_at_return", "episodes"} <= set(LEARNER_FIELDS)


def test_flags_override_the_preset():
    cfg, explicit = config_from_args(["--preset", "paper", "--gamma", "0.95", "--episodes", "7"])
    assert (cfg.gamma, cfg.episodes, cfg.target_sync_episodes) == (0.95, 7, 10)
    assert explicit == {"preset", "gamma", "episodes"}
    cfg, _ = config_from_args(["--stop-at-return", "none", "--no-trial-end-terminal"])
    assert cfg.stop_at_return is None and cfg.trial_end_terminal is False


@pytest.mark.parametrize("argv, message", [
    (["--episodes", "-3"], "positive integer"),
    (["--episodes", "many"], "positive integer"),
    (["--render", "window"], "invalid choice"),
    (["--device", "tpu"], "invalid choice"),
    (["--preset", "fast"], "invalid choice"),
    (["--gamma", "2"], "gamma"),
    (["--bogus"], "unrecognized"),
])
def test_cli_errors_are_one_line_and_exit_2(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(argv + ["--checkpoint-dir", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_cli_reports_an_unusable_checkpoint_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["--episodes", "1", "--checkpoint-dir", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shapesort-train: error:") and err.count("\n") == 1


def test_help_shows_field_docs_and_paper_values(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "--target-sync-episodes" in out and "paper preset: 10" in out and "discount factor" in out


def test_lockstep_envs_log_every_episode_and_resume_exactly(tmp_path):
    straight, split = straight_and_split(tmp_path, 3, 7, seed=2, num_envs=3, n_step=2)
    assert [int(r["episode"]) for r in rows(straight)] == list(range(1, 8))
    _assert_same(_state(straight), _state(split))
    assert len(_state(straight)["env_rngs"]) == 3
    # the three envs draw different objects: their first episodes differ
    first = rows(straight)[:3]
    assert len({(r["return"], r["steps"]) for r in first}) > 1
    with pytest.raises(TrainingError, match="--num-envs"):
        train(tiny(split, episodes=8, seed=2, num_envs=2, n_step=2), explicit={"num_envs"})


def test_a_short_seeded_run_beats_a_random_policy_by_a_clear_margin(tmp_path):
    """80 episodes (about 4k steps, ~15 s): random scores about -50, this about +20."""
    from shapesort.baselines import RandomPolicy
    from shapesort.evaluate import evaluate, load_policy

    result = train(TrainConfig.from_preset("default", episodes=80, seed=0, checkpoint_dir=str(tmp_path),
                                           progress=False, device="cpu", stop_at_return=None))
    policy, _ = load_policy(result.model_path)
    trained = evaluate(policy, episodes=50)
    random = evaluate(RandomPolicy(0), episodes=50)
    assert trained.mean_return > random.mean_return + 40
    # it still loops on some objects (those trials count as failures), but the drops it
    # makes are mostly right, where a random drop is right one time in four
    confusion = np.array(trained.shape_confusion) + np.array(trained.color_confusion)
    assert np.trace(confusion) / confusion.sum() > 0.6


def test_tensorboard_curves_continue_across_a_resume(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train(tiny(tmp_path, episodes=2, tensorboard=True))
    steps_before = _state(tmp_path)["env_steps"]
    train(tiny(tmp_path, episodes=4, tensorboard=True))
    acc = EventAccumulator(str(tmp_path / "tensorboard"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/return", "train/shape_accuracy", "train/color_accuracy", "train/epsilon",
            "train/loss", "eval/greedy_return", "perf/steps_per_second"} <= tags
    steps = [e.step for e in acc.Scalars("train/return")]
    assert len(steps) == 4 and steps == sorted(steps) and steps[1] == steps_before
    assert steps[-1] == _state(tmp_path)["env_steps"]


def test_checkpoints_can_skip_the_buffer_and_resume_says_so(tmp_path, capsys):
    train(tiny(tmp_path, episodes=2, checkpoint_buffer=False))
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert ckpt["buffer"] is None
    result = train(tiny(tmp_path, episodes=3, checkpoint_buffer=False))
    assert result.episodes == 3
    assert "no replay buffer" in capsys.readouterr().err


def test_the_stop_target_is_capped_at_the_best_return_of_the_trials(tmp_path, monkeypatch):
    import shapesort.train as train_mod
    from shapesort.evaluate import TrialTable

    solved = TrialTable(np.full((4, 4), 30.0), np.ones((4, 4), int), np.zeros((4, 4), bool))
    monkeypatch.setattr(train_mod, "greedy_trial_table", lambda policy: solved)
    result = train(tiny(tmp_path, episodes=20, trials=2, stop_at_return=150.0))
    assert result.stopped_by == "target" and result.greedy_return == 60 and result.episodes == 1
