"""The greedy trial table: a greedy policy's exact expected return, from its 16 trials."""

import numpy as np
import pytest

from shapesort.evaluate import evaluate
from shapesort.rules.baselines import oracle_policy
from shapesort.training.trial_table import TrialTable, greedy_trial_table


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


def test_played_tables_reuse_their_envs_and_still_match_a_fresh_build(monkeypatch):
    # frames take this path; vectors the rules' (the test below holds the two equal)
    import shapesort.training.trial_table as tt
    from shapesort.rules.baselines import oracle_for
    from shapesort.rules.task import SortTask

    size = {"attributes": ("shape", "color", "size")}
    always_left = lambda obs: np.zeros(len(obs), dtype=int)  # noqa: E731
    tt._played_table(always_left, size, None)  # leaves every cached env mid-trial, at the wall
    tt._played_table(always_left, {"n_bins": 6}, None)
    reused = tt._played_table(oracle_for(SortTask(("shape", "color", "size"))), size, None)
    assert len(tt._ENV_CACHE) >= 2
    monkeypatch.setattr(tt, "_ENV_CACHE", {})
    fresh = tt._played_table(oracle_for(SortTask(("shape", "color", "size"))), size, None)
    assert reused.solved and np.array_equal(reused.returns, fresh.returns)
    assert np.array_equal(reused.steps, fresh.steps)
    for n_bins in (3, 5, 6, 2, 4):  # more kinds than the cache keeps: the oldest go
        tt._played_table(always_left, {"n_bins": n_bins}, None)
    assert len(tt._ENV_CACHE) == tt._ENV_CACHE_SIZE


def _hashed_policy(salt: int):
    """Deterministic and arbitrary: the action is a hash of the observation's bytes."""

    def policy(obs):
        return np.array([hash((salt, row.tobytes())) % 3 for row in obs])

    return policy


@pytest.mark.parametrize(
    "kwargs, level",
    [({}, None), ({}, 1), ({"n_bins": 6}, None), ({"attributes": ("shape", "color", "size")}, 2),
     ({"attributes": ("shape", "color", "size", "texture")}, None)],
)  # fmt: skip
def test_the_rules_table_shows_the_policy_what_the_envs_would_and_scores_the_same(kwargs, level):
    import shapesort.training.trial_table as tt
    from shapesort.agent import DoubleDQNAgent
    from shapesort.rules.baselines import oracle_for
    from shapesort.rules.task import task_of

    task = task_of("shapesort/ShapeSort-v0", kwargs)
    agents = [DoubleDQNAgent(seed=s, gamma=0.9, obs_dim=task.obs_dim, fourier=4, fourier_inputs=task.scalar_inputs)
              for s in range(3)]  # fmt: skip
    policies = [oracle_for(task), _hashed_policy(0), _hashed_policy(1), *(a.greedy_actions for a in agents)]
    policies += [lambda obs, a=a: np.full(len(obs), a) for a in (0, 1, 2)]  # the walls, and drops at once
    for policy in policies:
        seen: dict[str, list[np.ndarray]] = {"rules": [], "played": []}

        def recording(name, seen=seen, policy=policy):
            return lambda obs: (seen[name].append(obs.copy()), policy(obs))[1]

        rules = tt._table_from_rules(recording("rules"), task, level)
        played = tt._played_table(recording("played"), kwargs, level)
        assert len(seen["rules"]) == len(seen["played"])
        assert all(a.dtype == b.dtype and a.tobytes() == b.tobytes() for a, b in zip(seen["rules"], seen["played"]))
        for name in ("returns", "steps", "unfinished"):
            assert np.array_equal(getattr(rules, name), getattr(played, name)), name
        assert rules.trial_best == played.trial_best
    assert tt.greedy_trial_table(policies[0], kwargs, level).solved  # the oracle, by the path the trainer takes
