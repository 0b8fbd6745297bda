"""The n-step targets the trainer stores are exact: played by the discounted optimum, every
stored ``reward + discount * V*(next_obs)`` equals ``Q*(obs, action)`` from the env's rules.

n-step returns carry no off-policy correction (Sutton and Barto, 2018, section 7.3), so
an exploring run's targets are biased by the moves it made; on the optimum's own moves they
must be exact. This checks the whole path the trainer takes (its collectors, trial cuts, the
buffer and the checkpoint), not the collector alone.
"""

from __future__ import annotations

import numpy as np
import pytest

from shapesort.agent import DoubleDQNAgent
from shapesort.files.checkpoint import CHECKPOINT_NAME, read_checkpoint
from shapesort.files.segments import read_replay_buffer
from shapesort.rules.discounting import sorted_right, trial_q_values
from shapesort.rules.spec import MOVE_PX, START_X, WIDTH
from shapesort.rules.task import task_of
from shapesort.train import train


def _optimum(env_id: str, gamma: float):
    """The optimal action values of every vector observation of a trial, by its bytes."""
    task = task_of(env_id)
    # from the start, the optimum drops every object right: every state it meets has the bonus open
    assert sorted_right(task, gamma)[:, START_X // MOVE_PX].all()
    q = trial_q_values(task, gamma)
    values = {}
    for stage in range(task.stages):
        for index in range(task.n_objects):
            for grid in range(WIDTH // MOVE_PX + 1):
                obs = task.stage_rows[stage, index].copy()
                obs[task.x_index] = grid * MOVE_PX / WIDTH
                values[obs.tobytes()] = q[stage, index, grid]
    return values


@pytest.mark.parametrize(
    ("env_id", "gamma", "n_step", "num_envs"),
    [
        ("shapesort/ShapeSort-v0", 0.9, 3, 1),
        ("shapesort/ShapeSort-v0", 0.9, 1, 1),
        ("shapesort/ShapeSortSize-v0", 0.95, 3, 2),  # three stages, two envs in lockstep
    ],
)
def test_stored_n_step_targets_equal_the_optimal_values_on_the_optimums_moves(
    tmp_path, tiny, monkeypatch, env_id, gamma, n_step, num_envs
):
    values = _optimum(env_id, gamma)

    def best(obs: np.ndarray) -> np.ndarray:
        return np.array([int(np.argmax(values[row.astype(np.float32).tobytes()])) for row in np.atleast_2d(obs)])

    monkeypatch.setattr(DoubleDQNAgent, "greedy_actions", lambda self, obs: best(obs))
    monkeypatch.setattr(DoubleDQNAgent, "greedy_action", lambda self, obs: int(best(obs)[0]))
    config = tiny(
        tmp_path, env=env_id, gamma=gamma, n_step=n_step, num_envs=num_envs, episodes=4, eps_start=0.0,
        eps_min=0.0, learning_starts=10**6, buffer_size=10_000,
    )  # fmt: skip
    train(config)
    saved = read_checkpoint(tmp_path / CHECKPOINT_NAME).buffer
    assert saved is not None
    buffer = read_replay_buffer(tmp_path, saved)
    obs, next_obs, actions, rewards, terminated, discounts = (
        getattr(buffer, name)[: buffer.size]
        for name in ("obs", "next_obs", "actions", "rewards", "terminated", "discounts")
    )
    powers = gamma ** np.arange(1, n_step + 1)  # a transition spans 1..n steps
    assert len(obs) > 100 and np.isclose(discounts[:, None], powers[None]).any(axis=1).all()
    assert np.isclose(discounts, powers[-1]).mean() > 0.5  # most span n steps: there is something to check
    q_taken = np.array([values[o.tobytes()][a] for o, a in zip(obs, actions)])
    next_value = np.array([values[o.tobytes()].max() for o in next_obs])
    bootstrap = np.where(terminated > 0, 0.0, discounts * next_value)
    np.testing.assert_allclose(rewards + bootstrap, q_taken, rtol=1e-5, atol=1e-4)
