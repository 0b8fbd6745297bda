"""A curriculum's schedule: the threshold, a budget of env steps per level, earlier levels mixed
back in, and epsilon raised at a new level; each a learner setting that a resume keeps exactly."""

import csv

import numpy as np
import pytest

import shapesort.training.run as run_mod
from shapesort.errors import ConfigError
from shapesort.files.checkpoint import read_checkpoint
from shapesort.train import train
from shapesort.training.config import TrainConfig
from shapesort.training.curriculum import Curriculum

SIZE = "shapesort/ShapeSortSize-v0"


def test_a_level_moves_up_on_its_threshold_or_once_its_budget_is_spent():
    curriculum = Curriculum(stages=3, threshold=0.9, level_steps=1_000)
    assert not curriculum.advance(50.0, 100.0, env_steps=999)
    assert curriculum.advance(90.0, 100.0, env_steps=999) and (curriculum.level, curriculum.started_at) == (2, 999)
    assert not curriculum.advance(0.0, 100.0, env_steps=1_998)
    assert curriculum.advance(0.0, 100.0, env_steps=1_999) and curriculum.at_top
    assert not curriculum.advance(100.0, 100.0, env_steps=10**6) and curriculum.level == 3
    assert not Curriculum(stages=3, threshold=0.9).advance(0.0, 100.0, env_steps=10**9)  # no budget: no move


def test_mixed_episodes_replay_earlier_levels_at_the_asked_share_from_the_seed_and_index_alone():
    curriculum = Curriculum(stages=4, threshold=0.9, level=3, mix=0.25)
    levels = [curriculum.episode_level(seed=7, episode=e) for e in range(4_000)]
    assert set(levels) == {1, 2, 3}
    assert 0.22 < sum(level < 3 for level in levels) / len(levels) < 0.28
    assert abs(levels.count(1) - levels.count(2)) < 150  # uniform below the current level
    assert levels == [curriculum.episode_level(seed=7, episode=e) for e in range(4_000)]
    assert levels != [curriculum.episode_level(seed=8, episode=e) for e in range(4_000)]
    assert {Curriculum(stages=4, threshold=0.9, level=1, mix=1.0).episode_level(0, e) for e in range(50)} == {1}
    assert {Curriculum(stages=4, threshold=0.9, level=3).episode_level(0, e) for e in range(50)} == {3}


def test_a_schedule_without_a_curriculum_and_an_epsilon_for_sac_are_refused():
    for field, value in [("curriculum_mix", 0.2), ("curriculum_level_steps", 5_000), ("curriculum_epsilon", 0.5)]:
        with pytest.raises(ConfigError, match="--curriculum is off"):
            TrainConfig(**{field: value})
    assert TrainConfig(curriculum_threshold=0.5).curriculum_threshold == 0.5  # as before the schedule's flags
    with pytest.raises(ConfigError, match="--curriculum-epsilon"):
        TrainConfig(env="shapesort/ShapeSortContinuous-v0", curriculum=True, curriculum_epsilon=0.5)
    with pytest.raises(ConfigError, match="curriculum_mix"):
        TrainConfig(curriculum=True, curriculum_mix=1.5)


@pytest.fixture
def played_levels(monkeypatch):
    """The level each training env was at after each of its resets."""
    levels: list[int] = []
    make_env = run_mod.make_env

    def recording(env_id, **kwargs):
        env = make_env(env_id, **kwargs)
        reset = env.reset

        def reset_and_record(**options):
            out = reset(**options)
            levels.append(env.unwrapped.level)
            return out

        env.reset = reset_and_record
        return env

    monkeypatch.setattr(run_mod, "make_env", recording)
    return levels


def test_a_spent_budget_moves_a_run_up_and_a_new_level_raises_epsilon(tmp_path, tiny, played_levels):
    said: list[str] = []
    held = dict(curriculum=True, curriculum_threshold=1.0, curriculum_level_steps=150, curriculum_epsilon=0.6)
    config = tiny(tmp_path, env=SIZE, episodes=12, eps_decay=0.5, eps_min=0.0, **held)
    train(config, log=said.append)
    assert any("curriculum: level 2 of 3" in line for line in said)
    state = read_checkpoint(tmp_path / "checkpoint.pt")
    assert state.level in (2, 3) and state.level_started >= 150
    assert played_levels[0] == 1 and set(played_levels) >= {1, 2}
    with open(tmp_path / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    first_at_2 = next(i for i, row in enumerate(rows) if row["level"] == "2")  # its greedy evaluation's level
    # epsilon halves each episode; the first episode at the new level is played from 0.6 again
    epsilons = [float(row["epsilon"]) for row in rows]
    assert epsilons[first_at_2 - 1] < 0.6 and epsilons[first_at_2] == 0.6 and epsilons[first_at_2 + 1] == 0.3


def test_a_run_with_mixed_levels_plays_earlier_levels_and_resumes_exactly(tmp_path, tiny, monkeypatch, played_levels):
    from test_resume import assert_same_run, straight_and_split

    def perfect(policy, env_id, env_kwargs, trials, level=None):  # every level passed at once
        return (10 * (3 if level is None else level) + 10) * trials, 5.0

    monkeypatch.setattr(run_mod, "greedy_score", perfect)
    kw = dict(env=SIZE, curriculum=True, curriculum_mix=0.5, curriculum_level_steps=10**6, stop_at_return=None)
    straight, split = straight_and_split(tmp_path, tiny, 4, 12, **kw)
    assert_same_run(straight, split)
    started = [read_checkpoint(folder / "checkpoint.pt").level_started for folder in (straight, split)]
    assert started[0] == started[1] > 0
    at_top = played_levels[2:12]  # the straight run's episodes after it reached level 3
    assert 3 in at_top and {1, 2} & set(at_top)
    with open(straight / "metrics.csv", newline="") as fh:  # each row names the level it was played at
        assert [int(row["episode_level"]) for row in csv.DictReader(fh)] == played_levels[:12]


def test_a_curriculum_run_begun_before_the_episode_level_column_resumes_without_it(tmp_path, tiny):
    held = dict(env=SIZE, curriculum=True, curriculum_threshold=1.0)
    train(tiny(tmp_path, episodes=3, **held))
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    drop = lines[0].split(",").index("episode_level")
    old = [",".join(c for i, c in enumerate(line.split(",")) if i != drop) for line in lines]
    (tmp_path / "metrics.csv").write_text("\r\n".join(old) + "\r\n")
    train(tiny(tmp_path, episodes=5, **held), explicit={"episodes"})
    with open(tmp_path / "metrics.csv", newline="") as fh:
        table = list(csv.reader(fh))
    assert table[0] == old[0].split(",") and "level" in table[0] and len(table) == 6
    assert all(len(row) == len(table[0]) for row in table)


def _staged_buffer(buffer_class=None, **kwargs):
    """A buffer of 3-stage transitions (the stage as obs[0] = stage / 2): at each stage one that
    ended its trial and one that did not, ten times over."""
    from shapesort.common.replay import ReplayBuffer

    buffer = (buffer_class or ReplayBuffer)(capacity=60, obs_dim=3, seed=0, **kwargs)
    for _ in range(10):
        for stage in range(3):
            for ended in (True, False):
                obs = np.array([stage / 2, 0.0, 0.0], dtype=np.float32)
                buffer.add(obs, 0, 1.0, obs, terminated=ended, truncated=False, discount=0.9)
    return buffer


@pytest.mark.parametrize("prioritized", [False, True])
def test_a_level_up_skips_the_trial_ends_of_the_levels_below_and_nothing_else(prioritized):
    from shapesort.dqn.prioritized_replay import PrioritizedReplayBuffer

    buffer = _staged_buffer(PrioritizedReplayBuffer, alpha=0.6) if prioritized else _staged_buffer()
    curriculum = Curriculum(stages=3, threshold=0.9)
    curriculum.skip_stale_trial_ends(buffer)

    def sampled_kinds():  # (stage, ended) of each slot of a large sample
        idx = buffer.sample_prioritized(2_000, beta=0.4).indices if prioritized else buffer.sample_indices(2_000)
        return set(zip(np.rint(buffer.obs[idx, 0] * 2).astype(int).tolist(), buffer.terminated[idx].tolist()))

    everything = {(s, e) for s in range(3) for e in (0.0, 1.0)}
    assert sampled_kinds() == everything  # level 1: nothing is stale yet
    curriculum.level = 2  # a level-1 trial ended at stage 0: at level 2 it leads on to stage 1
    assert sampled_kinds() == everything - {(0, 1.0)}
    curriculum.level = 3
    assert sampled_kinds() == everything - {(0, 1.0), (1, 1.0)}


def test_a_run_without_a_curriculum_and_buffers_whose_rows_cannot_tell_a_stale_trial_end_skip_nothing():
    from shapesort.common.replay import ReplayBuffer

    buffer = _staged_buffer()
    Curriculum(stages=3, threshold=0.9, level=3, on=False).skip_stale_trial_ends(buffer)
    assert buffer.skip is None
    # an n-step transition is stored under its first stage; without the trial cut a trial end is not terminated
    for learner in [dict(n_step=3), dict(trial_end_terminal=False)]:
        Curriculum.of(TrainConfig(env=SIZE, curriculum=True, **learner), 3).skip_stale_trial_ends(buffer)
        assert buffer.skip is None, learner
    Curriculum.of(TrainConfig(env=SIZE, curriculum=True), 3).skip_stale_trial_ends(buffer)
    assert buffer.skip is not None
    frames = ReplayBuffer(capacity=4, obs_shape=(8, 8, 3), seed=0)
    Curriculum(stages=2, threshold=0.9, level=2).skip_stale_trial_ends(frames)
    assert frames.skip is None
    # and a buffer that skips nothing draws the very slots it drew before skipping existed
    plain, again = _staged_buffer(), _staged_buffer()
    Curriculum(stages=3, threshold=0.9, level=1).skip_stale_trial_ends(again)
    assert np.array_equal(plain.sample_indices(500), again.sample_indices(500))


def test_a_curriculum_run_evaluated_every_few_episodes_resumes_with_its_rows_levels(tmp_path, tiny, monkeypatch):
    """Between two greedy evaluations the metrics rows carry the last one's level: a resumed run
    reads it from the checkpoint, so its rows match an uninterrupted run's."""
    from test_resume import assert_same_run, straight_and_split

    def perfect(policy, env_id, env_kwargs, trials, level=None):  # floats, as a real score
        return float((10 * (3 if level is None else level) + 10) * trials), 5.0

    monkeypatch.setattr(run_mod, "greedy_score", perfect)
    kw = dict(env=SIZE, curriculum=True, eval_every=3, stop_at_return=None)
    straight, split = straight_and_split(tmp_path, tiny, 4, 9, **kw)
    assert_same_run(straight, split)
    assert read_checkpoint(split / "checkpoint.pt").greedy_level in (2, 3)
