"""The discounted optimum of each task: which gammas reward a perfect sort most."""

import numpy as np
import pytest

from shapesort.rules.discounting import GAMMA_CHOICES, sorted_right, sorting_gamma, sorting_share, trial_q_values
from shapesort.rules.spec import DROP, MOVE_PX, START_X
from shapesort.rules.task import SortTask, task_of

V0 = SortTask(("shape", "color"), 4, 0)
SIZE = SortTask(("shape", "color", "size"), 4, 0)


def test_v0_values_are_the_discounted_shortest_path():
    # a circle (bin 0) that is red (bin 0): 11 moves left to x = 180, drop, drop again there
    gamma = 0.9
    q = trial_q_values(V0, gamma)
    start = START_X // MOVE_PX
    red_circle = V0.object_index([0, 0])
    # the return of the optimal path, discounted: 11 moves, +10, then at once +10 and the bonus
    expected = gamma**11 * (10 + gamma * 20)
    assert q[0, red_circle, start].max() == pytest.approx(expected)
    assert q[0, red_circle, start].argmax() == 0  # left
    # in the right bin at the last stage, a drop earns 20 and ends the trial
    assert q[1, red_circle, 0, DROP] == pytest.approx(20)
    # a wrong last drop: -10, the trial ends
    assert q[1, red_circle, 40, DROP] == pytest.approx(-10)


def test_gamma_09_prefers_a_wrong_drop_for_some_objects_of_the_harder_variants():
    assert sorting_share(V0, 0.9) == 1.0
    assert sorting_share(SIZE, 0.9) == pytest.approx(61 / 64)
    # the objects it gives up on: a wrong drop at once instead of the long walk
    right = sorted_right(SIZE, 0.9)[:, START_X // MOVE_PX]
    wrong = [SIZE.objects()[i] for i in np.flatnonzero(~right)]
    assert len(wrong) == 3
    q = trial_q_values(SIZE, 0.9)
    bins = np.minimum(np.arange(41) * MOVE_PX * 4 // 800, 3)
    for values in wrong:  # at some stage the optimum drops into a bin that is not the object's own
        drops_wrong = [
            ((q[s, SIZE.object_index(values)].argmax(-1) == DROP) & (bins != values[s])).any() for s in range(3)
        ]
        assert any(drops_wrong)
    # while every object of v0 is dropped only into its own bins
    q0 = trial_q_values(V0, 0.9)
    for values in V0.objects():
        for s in range(2):
            assert not ((q0[s, V0.object_index(values)].argmax(-1) == DROP) & (bins != values[s])).any()
    assert sorting_share(SIZE, 0.95) == 1.0


@pytest.mark.parametrize(
    "env_id, gamma",
    [
        ("shapesort/ShapeSort-v0", 0.9),
        ("shapesort/ShapeSortSize-v0", 0.95),
        ("shapesort/ShapeSortTexture-v0", 0.97),
        ("shapesort/ShapeSort6-v0", 0.9),
        ("shapesort/ShapeSortQueue-v0", 0.9),
    ],
)
def test_the_sorting_gamma_is_the_shortest_horizon_that_rewards_a_perfect_sort(env_id, gamma):
    task = task_of(env_id, {})
    assert sorting_gamma(task) == gamma
    assert sorting_share(task, gamma) == 1.0
    smaller = [g for g in GAMMA_CHOICES if g < gamma]
    assert all(sorting_share(task, g) < 1.0 for g in smaller)


def test_the_discounted_optimum_agrees_with_the_env_on_every_v0_trial():
    from shapesort.training.trial_table import greedy_trial_table

    q = trial_q_values(V0, 0.9)

    def optimum(obs):
        stage = np.rint(obs[:, 0]).astype(int)
        shape, color = obs[:, 1:5].argmax(1), obs[:, 5:9].argmax(1)
        x = np.rint(obs[:, 9] * 800 / MOVE_PX).astype(int)
        return q[stage, shape * 4 + color, x].argmax(-1)

    table = greedy_trial_table(optimum)
    assert table.solved
    # and on the shortest paths: the discount rewards the fewest moves
    assert table.steps_per_trial() == pytest.approx(V0.optimal_steps_per_trial())


def _value_iteration(task: SortTask, gamma: float) -> np.ndarray:
    """The same values by plain value iteration over (bonus open or lost, stage, object, x)."""
    stages, values = task.stages, np.array(task.objects())
    bins = np.minimum(np.arange(41) * MOVE_PX * task.n_bins // 800, task.n_bins - 1)
    left, right = np.maximum(np.arange(41) - 1, 0), np.minimum(np.arange(41) + 1, 40)
    v = np.zeros((2, stages + 1, len(values), 41))  # [open, lost]
    for _ in range(41 * stages + 1):
        q = np.zeros((2, stages, len(values), 41, 3))
        for s in range(stages):
            last, ok = s + 1 == stages, bins[None, :] == values[:, s, None]
            for b in (0, 1):
                q[b, s, :, :, 0], q[b, s, :, :, 1] = gamma * v[b, s][:, left], gamma * v[b, s][:, right]
            q[0, s, :, :, DROP] = np.where(ok, 10 + 10 * last + gamma * v[0, s + 1], -10 + gamma * v[1, s + 1])
            q[1, s, :, :, DROP] = np.where(ok, 10, -10) + gamma * v[1, s + 1]
        v[:, :stages] = q.max(-1)
    return q[0]


@pytest.mark.parametrize("task, gamma", [(V0, 0.9), (SIZE, 0.95), (SortTask(("shape", "color"), 6, 0), 0.97)])
def test_the_closed_form_matches_plain_value_iteration(task, gamma):
    np.testing.assert_allclose(trial_q_values(task, gamma), _value_iteration(task, gamma), rtol=1e-12, atol=1e-12)
