"""The greedy trial table: a greedy policy's exact expected return, from its 16 trials."""

import numpy as np
import pytest

from shapesort.evaluate import evaluate
from shapesort.rules.baselines import oracle_policy
from shapesort.rules.discounting import trial_q_values
from shapesort.rules.task import task_of
from shapesort.training.trial_table import (
    TrialTable,
    ValueAccuracy,
    _walked_observations,
    greedy_trial_table,
    trial_observations,
    value_accuracy,
)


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
     ({"attributes": ("shape", "color", "size", "texture")}, None),
     ({"attributes": ("shape", "color", "size"), "show_trial_right": True}, None), ({"show_trial_right": True}, 1)],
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


# ---------------------------------------------------------------- values against Q*
EXACT_IDS = [
    "shapesort/ShapeSort-v0",
    "shapesort/ShapeSortSize-v0",
    "shapesort/ShapeSort6-v0",
    "shapesort/ShapeSortPixels-v0",
]


def q_star_function(env_id, gamma, offset=0.0):
    """A Q-function that answers Q* (plus ``offset``) for the observation of each trial state."""
    from shapesort.rules.spec import VARIANTS

    kwargs = dict(VARIANTS[env_id])
    q_star = trial_q_values(task_of(env_id, kwargs), gamma).reshape(-1, 3)
    index = {obs.tobytes(): i for i, obs in enumerate(trial_observations(kwargs))}
    assert len(index) == len(q_star)  # every state looks different
    return lambda batch: np.stack([q_star[index[obs.tobytes()]] for obs in batch]) + offset


@pytest.mark.parametrize("env_id", EXACT_IDS)
def test_q_star_itself_has_no_bias_no_error_and_always_agrees(env_id):
    assert value_accuracy(q_star_function(env_id, 0.9), env_id, {}, 0.9) == ValueAccuracy(0.0, 0.0, 1.0)


def test_q_star_plus_an_offset_is_biased_by_it_and_still_agrees():
    figures = value_accuracy(
        q_star_function("shapesort/ShapeSort-v0", 0.95, offset=2.5), "shapesort/ShapeSort-v0", {}, 0.95
    )
    assert figures.q_bias == pytest.approx(2.5) and figures.q_abs_error == pytest.approx(2.5)
    assert figures.argmax_agreement == 1.0


def test_a_policy_that_always_drops_agrees_where_dropping_is_optimal():
    env_id, gamma = "shapesort/ShapeSort-v0", 0.9
    q_star = trial_q_values(task_of(env_id, {}), gamma)
    exact = q_star_function(env_id, gamma)

    def drops(batch):  # Q*, but with the drop made the best action everywhere
        q = exact(batch)
        q[:, 2] = q.max(axis=1) + 1.0
        return q

    figures = value_accuracy(drops, env_id, {}, gamma)
    v_star = q_star.max(axis=-1)
    dropping_is_optimal = q_star[..., 2] >= v_star - 1e-9
    assert figures.argmax_agreement == pytest.approx(dropping_is_optimal.mean())
    assert 0 < figures.argmax_agreement < 1
    assert figures.q_bias == pytest.approx(1.0)  # the drop is one above the best everywhere
    assert figures.q_abs_error == pytest.approx((v_star + 1.0 - q_star[..., 2]).mean() / 3)


@pytest.mark.parametrize("kwargs", [{}, {"attributes": ["shape", "color", "size"]}, {"n_bins": 5}])
def test_the_vector_states_built_from_the_rules_are_what_an_env_shows(kwargs):
    assert np.array_equal(trial_observations(kwargs), _walked_observations(kwargs, None))
    assert np.array_equal(trial_observations(kwargs, 1), _walked_observations(kwargs, 1))


def test_no_exact_values_with_a_queue():
    with pytest.raises(ValueError, match="queue"):
        value_accuracy(lambda batch: np.zeros((len(batch), 3)), "shapesort/ShapeSortQueue-v0", {}, 0.9)


def test_a_queues_table_plays_every_object_from_every_start_its_drops_reach():
    from shapesort.rules import queue_trials as qt
    from shapesort.rules.baselines import oracle_for
    from shapesort.rules.spec import DROP, RIGHT
    from shapesort.training.trial_table import greedy_score

    queue_id, task = "shapesort/ShapeSortQueue-v0", task_of("shapesort/ShapeSortQueue-v0")
    per_start = 16 * qt.QUEUES_PER_START
    cases = qt.queue_cases(task, list(range(41)))
    assert len(cases.objects) == 41 * per_start and cases.queues.shape[1] == 16
    assert set(cases.starts.tolist()) == set(range(41)) and set(cases.objects.tolist()) == set(range(16))
    filled = cases.queues.sum(axis=1) / 2  # objects queued: 2 at 3 of 5 trials, 1 at one, 0 at the last
    assert abs((filled == 2).mean() - 3 / 5) < 0.05 and abs((filled == 0).mean() - 1 / 5) < 0.05
    again = qt.queue_cases(task, [30, 3])  # a start's queues are its own, whatever else is asked
    assert np.array_equal(again.queues[:per_start], cases.queues[30 * per_start : 31 * per_start])
    # the oracle drops as soon as it is inside the bin, at the edge it came in by: its trials end at
    # x = 180, 200, 380, 400, 580 or 600, and from each every object is sorted right
    oracle = qt.queue_trials(oracle_for(task), task, None)
    assert set(oracle.ends.tolist()) == {9, 10, 19, 20, 29, 30} and (oracle.returns == 30).all()
    assert len(oracle.returns) == 6 * per_start  # x = 400, itself an edge, then the five others
    assert greedy_score(oracle_for(task), queue_id)[0] == 150.0
    assert greedy_score(lambda obs: np.full(len(obs), RIGHT), queue_id)[0] == 0.0  # every trial loops
    seen = []

    def drop_at_once(obs):
        seen.append(obs.copy())
        return np.full(len(obs), DROP)

    trials = qt.play_cases(drop_at_once, task, None, cases)
    values, bins = np.array(task.objects())[cases.objects], task.grid_bins[cases.starts]
    shape_right, color_right = values[:, 0] == bins, values[:, 1] == bins
    expected = np.where(shape_right, 10, -10) + np.where(color_right, 10, -10) + 10 * (shape_right & color_right)
    assert np.array_equal(trials.returns, expected) and not trials.unfinished.any() and (trials.steps == 2).all()
    first, second = seen
    assert np.array_equal(first[:, task.queue_slice], cases.queues) and (first[:, -1] == 1).all()
    assert np.array_equal(second[:, -1], shape_right.astype(np.float32))  # a wrong first drop closes the bonus
    assert np.array_equal(second[:, task.queue_slice], cases.queues) and (second[:, 0] == 1).all()
    assert len(qt.queue_trials(drop_at_once, task, None).returns) == per_start  # every trial ends at x = 400


def test_the_queues_trials_show_the_policy_what_an_env_would():
    """Each observation a queue trial shows the policy, walked the same way through an env."""
    from shapesort import ShapeSortEnv
    from shapesort.rules import queue_trials as qt

    task = task_of("shapesort/ShapeSortQueue-v0")
    moves = [0, 0, 0, 0, 0, 0, 2, 1, 1, 1, 2]  # to x = 280 (bin 1), drop, right to 340, drop
    for obj in (4, 13):  # (1, 0): the first drop right; (3, 1): wrong
        cases = qt.queue_cases(task, [20])
        pick = np.flatnonzero(cases.objects == obj)[:1]
        one = qt.QueueCases(cases.objects[pick], cases.starts[pick], cases.queues[pick])
        seen: list[np.ndarray] = []

        def walk(obs, seen=seen):
            seen.append(obs[0].copy())
            return np.array([moves[len(seen) - 1]])

        qt.play_cases(walk, task, None, one)
        env = ShapeSortEnv(queue=2)
        env.reset(seed=0)
        env.values, env.object = list(task.objects()[obj]), obj
        env._queue_obs = one.queues[0].copy()
        shown = [env._obs()] + [env.step(a)[0] for a in moves[: len(seen) - 1]]
        assert np.array_equal(np.stack(seen), np.stack(shown))
