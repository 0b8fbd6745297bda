"""Training runs: the files they write, exact resumes, seeds, schedules, and when they stop."""

import csv
import json
import shutil
import signal

import numpy as np
import pytest
import torch

import shapesort.training.run as run_mod
from conftest import DEFAULT_V0_ARCHITECTURE, assert_same
from shapesort.errors import TrainingError
from shapesort.files.atomic import default_file_mode
from shapesort.files.checkpoint import read_checkpoint, read_model
from shapesort.train import CONFIG_NAME, TrainResult, train
from shapesort.training.config import TrainConfig
from shapesort.training.trial_table import TrialTable


def rows(folder):
    with open(folder / "metrics.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def state(folder):
    return read_checkpoint(folder / "checkpoint.pt")


def state_of_previous(folder):
    return read_checkpoint(folder / "checkpoint.prev.pt")


@pytest.fixture
def straight_and_split(tmp_path, tiny):
    def run(first, total, **kw):
        """One run of ``total`` episodes, and one of ``first`` resumed to ``total``."""
        straight, split = tmp_path / "straight", tmp_path / "split"
        train(tiny(straight, episodes=total, **kw))
        train(tiny(split, episodes=first, **kw))
        train(tiny(split, episodes=total, **kw))
        return straight, split

    return run


@pytest.fixture
def solved_table(monkeypatch):
    """Every greedy evaluation finds a perfect policy."""
    solved = TrialTable(np.full((4, 4), 30.0), np.ones((4, 4), int), np.zeros((4, 4), bool))

    def score(policy, env_id, env_kwargs, trials, level=None):
        return solved.expected_return(trials), solved.steps_per_trial()

    monkeypatch.setattr(run_mod, "greedy_score", score)


def test_short_run_writes_checkpoint_model_metrics_and_config(trained_run):
    folder, result = trained_run.folder, trained_run.result
    assert isinstance(result, TrainResult) and result.finished
    assert result.episodes == 3 and result.stopped_by == "episodes"
    assert result.checkpoint_dir == folder and result.model_path == folder / "model.pt"
    for name in ("checkpoint.pt", "checkpoint.prev.pt", "model.pt", "best.pt", "metrics.csv", CONFIG_NAME):
        assert (folder / name).is_file(), name
    ckpt = state(folder)
    assert ckpt.episode == 3 and ckpt.env_steps == result.env_steps
    assert set(ckpt.agent) >= {"policy_net", "target_net", "optimizer", "epsilon", "rng"}
    assert ckpt.buffer["size"] == min(400, result.env_steps)
    assert ckpt.agent["epsilon"] == pytest.approx(0.95**3)  # the default decay, three episodes
    assert state_of_previous(folder).episode == 2
    model = read_model(folder / "model.pt")
    assert model.architecture == DEFAULT_V0_ARCHITECTURE
    assert model.episode == 3 and model.config["seed"] == 1
    metrics = rows(folder)
    assert [int(r["episode"]) for r in metrics] == [1, 2, 3]
    assert int(metrics[-1]["env_steps"]) == result.env_steps
    assert {"return", "shape_accuracy", "color_accuracy", "steps", "epsilon", "loss", "time"} <= set(metrics[0])
    config = json.loads((folder / CONFIG_NAME).read_text())
    assert config["seed"] == 1 and "shapesort_version" in config
    # atomic writes go through mkstemp (0o600); the final files get open()'s usual mode
    assert (folder / "model.pt").stat().st_mode & 0o777 == default_file_mode()


def test_resume_continues_to_the_total_and_appends_metrics(tmp_path, tiny):
    train(tiny(tmp_path, episodes=2))
    result = train(tiny(tmp_path, episodes=4))
    assert result.episodes == 4
    assert [int(r["episode"]) for r in rows(tmp_path)] == [1, 2, 3, 4]
    fresh = train(tiny(tmp_path, episodes=1, fresh=True))
    assert fresh.episodes == 1 and len(rows(tmp_path)) == 1


def test_a_fresh_start_leaves_nothing_of_the_run_before_it(tmp_path, tiny):
    # the old model.pt stayed, and eval and export took it for the new run's; the old checkpoint
    # became the new run's fallback (checkpoint.prev.pt) at its first checkpoint
    first = train(tiny(tmp_path, episodes=3, seed=2))
    assert first.model_path is not None and (tmp_path / "best.pt").exists()
    (tmp_path / "learning_curve.png").write_bytes(b"the first run's curve")
    lines: list[str] = []
    presses = [signal.SIGINT]  # one Ctrl-C, after the first round

    def ctrl_c(progress: dict) -> None:
        if presses:
            signal.raise_signal(presses.pop())

    second = train(tiny(tmp_path, episodes=50, seed=4, fresh=True), log=lines.append, report=ctrl_c)
    assert second.stopped_by == "interrupt" and second.model_path is None  # stopped short: no model
    assert not (tmp_path / "model.pt").exists() and not (tmp_path / "learning_curve.png").exists()
    for name in ("checkpoint.pt", "checkpoint.prev.pt", "best.pt"):  # the new run's, if any
        read = read_model if name == "best.pt" else read_checkpoint
        assert not (tmp_path / name).exists() or read(tmp_path / name).config["seed"] == 4, name
    assert any("a fresh start: removed the previous run's checkpoint.pt" in line for line in lines)


def test_train_n_then_resume_m_equals_one_run_of_n_plus_m(straight_and_split):
    straight, split = straight_and_split(2, 6, seed=3, n_step=3, target_sync_steps=40)
    # weights, optimizer, epsilon, buffer, counters and every RNG stream, bit for bit
    assert_same(state(straight), state(split), ignore=("elapsed", "checkpoint_dir"))
    drop_time = lambda rs: [{k: v for k, v in r.items() if k != "time"} for r in rs]  # noqa: E731
    assert drop_time(rows(straight)) == drop_time(rows(split))


def test_advantage_learning_resumes_bit_for_bit_and_learns_other_weights(straight_and_split, tmp_path, tiny):
    straight, split = straight_and_split(2, 5, seed=4, advantage_learning=0.9)
    assert_same(state(straight), state(split), ignore=("elapsed", "checkpoint_dir"))
    plain = train(tiny(tmp_path / "plain", episodes=5, seed=4))
    gapped, base = read_model(straight / "model.pt").policy_net, read_model(plain.model_path).policy_net
    assert not all(torch.equal(gapped[k], base[k]) for k in base)  # the same seed, other targets


def test_same_seed_same_run_and_other_seed_differs(tmp_path, tiny):
    a, b, c = (train(tiny(tmp_path / n, episodes=3, seed=s)) for n, s in (("a", 5), ("b", 5), ("c", 6)))
    wa, wb, wc = (read_model(r.model_path).policy_net for r in (a, b, c))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)


def test_the_caller_gets_its_torch_threads_and_generator_back(tmp_path, tiny):
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        torch.manual_seed(123)
        expected = torch.rand(3)
        torch.manual_seed(123)
        train(tiny(tmp_path / "run", episodes=2, threads=2))
        assert torch.get_num_threads() == 1
        assert torch.equal(torch.rand(3), expected)  # as if no run had drawn from it or seeded it
    finally:
        torch.set_num_threads(before)


def test_a_field_set_after_the_config_was_made_is_checked_by_train(tmp_path, tiny):
    from shapesort.errors import ConfigError

    config = tiny(tmp_path / "run", episodes=2)
    config.lr = -1.0
    with pytest.raises(ConfigError, match="lr: expected a number > 0, got -1.0"):
        train(config)
    assert not (tmp_path / "run").exists()
    with pytest.raises(ConfigError, match="expected a TrainConfig, got dict"):
        train({"episodes": 2})  # type: ignore[arg-type]


@pytest.mark.parametrize("env", ["shapesort/ShapeSort-v0", "shapesort/ShapeSortPixels-v0"])
def test_a_run_on_two_threads_repeats_exactly(tmp_path, tiny, env):
    """Both cores, at the default batch (its matrix products and convolutions are large enough
    to split): the same seed, the same weights, frames too."""
    before = torch.get_num_threads()
    settings = dict(env=env, episodes=1000, max_env_steps=300, seed=2, threads=2, batch_size=64, learning_starts=64)
    try:
        runs = [train(tiny(tmp_path / n, **settings)) for n in "ab"]
    finally:
        torch.set_num_threads(before)
    wa, wb = (read_model(r.model_path).policy_net for r in runs)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert state(runs[0].checkpoint_dir).config["threads"] == 2
    assert any(row["loss"] not in ("", "nan") for row in rows(runs[0].checkpoint_dir))  # it updated


def test_epsilon_and_target_sync_schedules_survive_a_resume(tmp_path, tiny):
    kw = dict(target_sync_episodes=2, target_sync_steps=0, eps_decay=0.5, eps_min=0.1)
    train(tiny(tmp_path, episodes=3, **kw))
    ckpt = state(tmp_path)
    assert ckpt.agent["epsilon"] == pytest.approx(0.125)
    # synced at episode 2, then trained through episode 3: the nets differ
    pol, tgt = ckpt.agent["policy_net"], ckpt.agent["target_net"]
    assert not all(torch.equal(pol[k], tgt[k]) for k in pol)
    train(tiny(tmp_path, episodes=4, **kw))
    ckpt = state(tmp_path)
    assert ckpt.agent["epsilon"] == pytest.approx(0.1)  # floor, not back to 1.0
    pol, tgt = ckpt.agent["policy_net"], ckpt.agent["target_net"]
    assert all(torch.equal(pol[k], tgt[k]) for k in pol)  # synced at episode 4


def test_stop_at_return_stops_early(tmp_path, tiny, solved_table):
    result = train(tiny(tmp_path, episodes=50, stop_at_return=150.0))
    assert result.stopped_by == "target" and result.episodes == 1
    assert result.solved_episode == 1 and result.greedy_return == 150
    assert result.finished and result.model_path == tmp_path / "model.pt" and result.model_path.is_file()


def test_resume_refuses_other_learner_settings(tmp_path, tiny):
    train(tiny(tmp_path, episodes=1))
    with pytest.raises(TrainingError, match="--gamma.*drop these flags to resume, or pass --fresh"):
        train(tiny(tmp_path, episodes=2, gamma=0.5), explicit={"gamma"})  # as the command calls it
    # called from Python, every field counts as set: the way out is said in Python's terms
    with pytest.raises(TrainingError, match=r"--gamma.*train\(config, explicit=\.\.\.\), or pass fresh=True"):
        train(tiny(tmp_path, episodes=2, gamma=0.5))
    # flags that were not given explicitly take the checkpoint's values
    result = train(tiny(tmp_path, episodes=2, gamma=0.5), explicit={"episodes"})
    assert result.episodes == 2
    assert state(tmp_path).config["gamma"] == "auto"


def test_resume_takes_an_explicit_gamma_that_auto_resolved_to(tmp_path, tiny):
    """'auto' is 0.9 in v0: --gamma 0.9 keeps the learner, and the checkpoint keeps 'auto'."""
    train(tiny(tmp_path, episodes=1))
    result = train(tiny(tmp_path, episodes=2, gamma=0.9), explicit={"gamma", "episodes"})
    assert result.episodes == 2 and state(tmp_path).config["gamma"] == "auto"
    with pytest.raises(TrainingError, match=r"--gamma 0.95 \(checkpoint: auto\)"):
        train(tiny(tmp_path, episodes=3, gamma=0.95), explicit={"gamma", "episodes"})


def test_lockstep_envs_log_every_episode_and_resume_exactly(straight_and_split, tiny):
    straight, split = straight_and_split(3, 7, seed=2, num_envs=3, n_step=2)
    # every round plays one episode in each env: 7 episodes asked for, 3 rounds of 3 played
    assert [int(r["episode"]) for r in rows(straight)] == list(range(1, 10)) == [int(r["episode"]) for r in rows(split)]
    assert state(straight).episode == 9
    assert_same(state(straight), state(split), ignore=("elapsed", "checkpoint_dir"))
    assert len(state(straight).env_rngs) == 3
    # the three envs draw different objects: their first episodes differ
    first = rows(straight)[:3]
    assert len({(r["return"], r["steps"]) for r in first}) > 1
    with pytest.raises(TrainingError, match="--num-envs"):
        train(tiny(split, episodes=8, seed=2, num_envs=2, n_step=2), explicit={"num_envs"})


def test_a_short_seeded_run_beats_a_random_policy_by_a_clear_margin(tmp_path):
    """80 episodes (about 4k steps, ~15 s): random scores about -50, this about +20."""
    from shapesort.evaluate import evaluate, load_policy
    from shapesort.rules.baselines import RandomPolicy

    result = train(
        TrainConfig.from_preset(
            "default", episodes=80, seed=0, checkpoint_dir=str(tmp_path), progress=False, device="cpu",
            stop_at_return=None,
        )
    )  # fmt: skip
    policy, _ = load_policy(result.model_path)
    trained = evaluate(policy, episodes=50)
    random = evaluate(RandomPolicy(0), episodes=50)
    assert trained.mean_return > random.mean_return + 40
    # it still loops on some objects (those trials count as failures), but the drops it
    # makes are mostly right, where a random drop is right one time in four
    confusion = np.array(trained.confusion["shape"]) + np.array(trained.confusion["color"])
    assert np.trace(confusion) / confusion.sum() > 0.6


def test_tensorboard_curves_continue_across_a_resume(tmp_path, tiny):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train(tiny(tmp_path, episodes=2, tensorboard=True))
    steps_before = state(tmp_path).env_steps
    train(tiny(tmp_path, episodes=4, tensorboard=True))
    acc = EventAccumulator(str(tmp_path / "tensorboard"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {
        "train/return", "train/shape_accuracy", "train/color_accuracy", "train/epsilon", "train/loss",
        "train/learning_rate", "eval/greedy_return", "perf/steps_per_second",
    } <= tags  # fmt: skip
    steps = [e.step for e in acc.Scalars("train/return")]
    assert len(steps) == 4 and steps == sorted(steps) and steps[1] == steps_before
    assert steps[-1] == state(tmp_path).env_steps
    saved = state(tmp_path)
    assert acc.Scalars("train/learning_rate")[-1].value == pytest.approx(
        TrainConfig(**saved.config).learning_rate(saved.env_steps)
    )


def test_checkpoints_can_skip_the_buffer_and_resume_says_so(tmp_path, tiny, capsys):
    train(tiny(tmp_path, episodes=2, checkpoint_buffer=False))
    assert state(tmp_path).buffer is None
    result = train(tiny(tmp_path, episodes=3, checkpoint_buffer=False))
    assert result.episodes == 3
    assert "no replay buffer" in capsys.readouterr().err


def test_the_stop_target_is_capped_at_the_best_return_of_the_trials(tmp_path, tiny, solved_table):
    assert tiny(tmp_path, trials=2, stop_at_return=150.0).stop_target == 60
    result = train(tiny(tmp_path, episodes=20, trials=2, stop_at_return=150.0))
    assert result.stopped_by == "target" and result.greedy_return == 60 and result.episodes == 1


def test_a_resume_of_a_copied_run_continues_it(trained_run, tmp_path, tiny):
    """A run folder is self-contained: a copy resumes where the original stopped."""
    folder = tmp_path / "copy"
    shutil.copytree(trained_run.folder, folder)
    messages = []
    result = train(tiny(folder, episodes=4, seed=1), log=messages.append)
    assert result.episodes == 4 and [int(r["episode"]) for r in rows(folder)] == [1, 2, 3, 4]
    assert any("resuming from" in m and "episode 3" in m for m in messages)
    assert state(trained_run.folder).episode == 3  # the shared run is untouched


def test_update_every_spaces_the_updates_out(tmp_path, tiny):
    every_step = train(tiny(tmp_path / "one", episodes=3, seed=5, update_every=1))
    every_third = train(tiny(tmp_path / "three", episodes=3, seed=5, update_every=3))
    updates = [read_checkpoint(f / "checkpoint.pt").agent["updates"] for f in (tmp_path / "one", tmp_path / "three")]
    assert every_step.env_steps > 16 and updates[0] > 2 * updates[1] > 0
    assert abs(updates[1] - (every_third.env_steps - 16) / 3) <= 1


def test_metrics_rows_measure_the_greedy_network_against_q_star_where_it_is_exact(tmp_path, tiny, monkeypatch):
    measured = []
    real = run_mod.value_accuracy
    monkeypatch.setattr(run_mod, "value_accuracy", lambda *a, **k: measured.append(real(*a, **k)) or measured[-1])

    def rows(folder):
        with open(folder / "metrics.csv", newline="") as fh:
            return list(csv.DictReader(fh))

    names = ("q_bias", "q_abs_error", "argmax_agreement")
    # a round that crosses a multiple of 82 env steps measures (v0's 'auto'); the others leave them blank
    result = train(tiny(tmp_path / "v0", episodes=6))
    logged = rows(tmp_path / "v0")
    got = [tuple(float(r[name]) for name in names) for r in logged if r["q_bias"] != ""]
    assert got == [tuple(round(x, 6) for x in m) for m in measured] and 0 < len(got) <= result.env_steps // 82
    steps = [0] + [int(r["env_steps"]) for r in logged]
    assert [r["q_bias"] != "" for r in logged] == [a // 82 < b // 82 for a, b in zip(steps, steps[1:])]
    for folder, kw in (("never", {"values_every": 0}), ("uncut", {"trial_end_terminal": False})):
        train(tiny(tmp_path / folder, episodes=2, **kw))
        assert all(r["q_bias"] == r["q_abs_error"] == r["argmax_agreement"] == "" for r in rows(tmp_path / folder))
