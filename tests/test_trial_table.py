"""The greedy trial table: a greedy policy's exact expected return, from its 16 trials."""

import numpy as np
import pytest

from shapesort.baselines import oracle_policy
from shapesort.evaluate import evaluate
from shapesort.trial_table import TrialTable, greedy_trial_table


def test_the_oracles_table_is_solved():
    table = greedy_trial_table(oracle_policy)
    assert isinstance(table, TrialTable)
    assert table.solved and table.expected_return(5) == 150 and not table.unfinished.any()
    assert (table.returns == 30).all() and table.expected_return(2) == 60


def test_a_looping_policys_table_is_unfinished_and_worth_nothing():
    always_left = lambda obs: np.zeros(len(obs), dtype=int)  # noqa: E731
    table = greedy_trial_table(always_left)
    assert table.unfinished.all() and table.expected_return() == 0 and not table.solved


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
    exact = sum(0.75**t for t in range(5)) * 0.75 * 30
    assert table.expected_return(5) == pytest.approx(exact)
    m = evaluate(loops_on_crosses, episodes=400, seed=2)
    assert abs(m.mean_return - exact) < 6  # 400 episodes: the standard error is about 2.5
    assert m.truncated_episodes > 200


def test_tables_reuse_their_envs_and_still_match_a_fresh_build(monkeypatch):
    import shapesort.trial_table as tt
    from shapesort.baselines import oracle_for
    from shapesort.task import SortTask

    size = {"attributes": ("shape", "color", "size")}
    always_left = lambda obs: np.zeros(len(obs), dtype=int)  # noqa: E731
    greedy_trial_table(always_left, size)  # leaves every cached env mid-trial, at the wall
    greedy_trial_table(always_left, {"n_bins": 6})
    reused = greedy_trial_table(oracle_for(SortTask(("shape", "color", "size"))), size)
    assert len(tt._ENV_CACHE) >= 2
    monkeypatch.setattr(tt, "_ENV_CACHE", {})
    fresh = greedy_trial_table(oracle_for(SortTask(("shape", "color", "size"))), size)
    assert reused.solved and np.array_equal(reused.returns, fresh.returns)
    assert np.array_equal(reused.steps, fresh.steps)
    for n_bins in (3, 5, 6, 2, 4):  # more kinds than the cache keeps: the oldest go
        greedy_trial_table(always_left, {"n_bins": n_bins})
    assert len(tt._ENV_CACHE) == tt._ENV_CACHE_SIZE
