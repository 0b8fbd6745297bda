"""The greedy trial table: a greedy policy's exact expected return, from one trial per object.

A greedy policy is deterministic and every trial starts at x = 400, so the outcome of each
possible object (16 in v0) decides every greedy episode. The trainer scores its policy this
way after every round; the evaluator plays sampled episodes instead. In the queue variant an
object starts where the last one was dropped, so :func:`greedy_score` plays every object's
trial, with random queues, from every start the policy's own drops reach. Vector observations
are played on the task's rules, which show the policy the same rows as envs would.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from shapesort.env import ShapeSortEnv
from shapesort.rules.discounting import trial_q_values
from shapesort.rules.queue_trials import queue_trials
from shapesort.rules.spec import (
    BOTH_CORRECT_BONUS,
    CORRECT_REWARD,
    DEFAULT_TRIALS,
    DROP,
    ENV_ID,
    LEFT,
    MOVE_PX,
    RIGHT,
    START_X,
    STEPS_PER_STAGE_LIMIT,
    TRIAL_BEST_RETURN,
    VARIANTS,
    WIDTH,
    WRONG_REWARD,
)
from shapesort.rules.task import SortTask, task_of

Policy = Callable[[np.ndarray], np.ndarray]  # a batch of observations -> a batch of actions

#: Episodes, and the seed of the first, that score a greedy policy where no table is exact.
SAMPLED_EPISODES = 32
SAMPLED_SEED = 7_000_001


@dataclass
class TrialTable:
    """The greedy policy's outcome for each possible object, indexed by its attribute values.

    A greedy policy is deterministic and every trial starts at x = 400, so these trials decide
    every episode. A trial that does not loop visits each (stage, x) at most once, so it ends
    within its share of the time limit; one that loops keeps what it earned before the loop and
    forfeits the trials after it. ``expected_return`` accounts for both: it is exact.
    """

    returns: np.ndarray  # trial return, [shape, color] in v0 (one axis per attribute)
    steps: np.ndarray  # steps taken (until the loop was found, for a loop)
    unfinished: np.ndarray  # bool: the trial loops
    trial_best: float = TRIAL_BEST_RETURN  # a perfect trial's return at the table's level

    def expected_return(self, max_trials: int = DEFAULT_TRIALS) -> float:
        """Exact expected episode return over uniformly random objects."""
        loops = self.unfinished.reshape(-1)
        p_loop = loops.mean()
        finished_mean = self.returns.reshape(-1)[~loops].mean() if (~loops).any() else 0.0
        looped_mean = self.returns.reshape(-1)[loops].mean() if loops.any() else 0.0
        per_trial = (1 - p_loop) * finished_mean + p_loop * looped_mean
        # trial t is played only if the t trials before it all finished
        reached = sum((1 - p_loop) ** t for t in range(max_trials))
        return float(reached * per_trial)

    def steps_per_trial(self) -> float:
        """Expected steps of a greedy trial over uniformly random objects; infinite if one loops.
        ``SortTask.optimal_steps_per_trial()`` is the shortest possible (14.375 in v0)."""
        return float("inf") if self.unfinished.any() else float(self.steps.mean())

    @property
    def solved(self) -> bool:
        return bool((self.returns == self.trial_best).all())


def greedy_trial_table(
    policy: Policy, env_kwargs: dict[str, Any] | None = None, level: int | None = None
) -> TrialTable:
    """Run every possible trial in lockstep, one batched forward pass per step. The policy and
    the dynamics within a trial are deterministic, so a trial back at a (stage, x) it visited
    loops forever without another drop: it is stopped there and marked unfinished, as running
    it to the step cap would, in a few steps."""
    kwargs = env_kwargs or {}
    task = task_of(ENV_ID, kwargs)
    if task.queue:
        raise ValueError("no trial table is exact with a queue: use greedy_score")
    if kwargs.get("obs_type", "vector") == "vector" and not kwargs.get("continuous"):
        return _table_from_rules(policy, task, level)
    return _played_table(policy, kwargs, level)


def _played_table(policy: Policy, env_kwargs: dict[str, Any], level: int | None) -> TrialTable:
    """The trials played through one env per object: any observation, frames included."""
    envs = _trial_envs(env_kwargs, level)
    task, level = envs[0].task, envs[0].level
    objects = task.objects()
    obs = np.stack([env.reset(seed=0, options=dict(zip(task.attributes, v)))[0] for env, v in zip(envs, objects)])
    n = len(objects)
    returns, steps, finished, active = np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n, bool), np.ones(n, bool)
    visited: list[set[tuple[int, float]]] = [{(0, env.x)} for env in envs]
    for _ in range(STEPS_PER_STAGE_LIMIT * level):
        actions = policy(obs)
        for i in np.flatnonzero(active).tolist():
            obs[i], reward, terminated, _, info = envs[i].step(actions[i])
            returns[i] += reward
            steps[i] += 1
            state = (info["stage"], info["x"])
            if terminated:
                finished[i] = True
                active[i] = False
            elif state in visited[i]:
                active[i] = False  # a loop
            else:
                visited[i].add(state)
        if not active.any():
            break
    shape = (task.n_bins,) * task.stages
    best = task.trial_best_return(level)
    return TrialTable(returns.reshape(shape), steps.reshape(shape), ~finished.reshape(shape), best)


def _table_from_rules(policy: Policy, task: SortTask, level: int | None) -> TrialTable:
    """The trials of vector observations, played on the task's rules instead of through envs.

    Every step the policy sees the same rows, bit for bit, that ``_played_table``'s envs
    would give it: each (stage, object)'s prebuilt row with x / 800, and a finished trial's
    last observation. So the table is the same, without an env step's checks and info dict
    per object: Texture's 256 objects took a quarter of its training time in those.
    """
    stages, objects = task.level(level), task.objects()
    rows, x_index, bins, right_index = task.stage_rows, task.x_index, task.grid_bins.tolist(), task.trial_right_index
    wall = len(bins) - 1  # the task's grid: x = 0, 20, ..., 800
    n, start = len(objects), START_X // MOVE_PX  # positions as grid indices, x / 20
    stage, position, right_so_far = [0] * n, [start] * n, [True] * n
    returns, steps, finished = [0.0] * n, [0] * n, [False] * n
    visited = [{(0, start)} for _ in range(n)]
    obs = rows[0].copy()
    obs[:, x_index] = START_X / WIDTH
    playing = list(range(n))
    for _ in range(STEPS_PER_STAGE_LIMIT * stages):
        actions = np.asarray(policy(obs)).tolist()
        still_playing = []
        for i in playing:
            action, s, p = actions[i], stage[i], position[i]
            steps[i] += 1
            if action == DROP:
                correct = bins[p] == objects[i][s]
                right_so_far[i] = right_so_far[i] and correct
                reward = CORRECT_REWARD if correct else WRONG_REWARD
                if right_index is not None:  # the observation's bit: every drop of the trial right so far
                    obs[i, right_index] = float(right_so_far[i])
                if s + 1 == stages:  # the trial's last drop; its observation stays as it was
                    returns[i] += (reward + BOTH_CORRECT_BONUS) if right_so_far[i] else reward
                    finished[i] = True
                    continue
                returns[i] += reward
                stage[i] = s = s + 1  # the same x, on the next conveyor
            else:
                position[i] = p = max(p - 1, 0) if action == LEFT else min(p + 1, wall)
            obs[i, :x_index] = rows[s, i, :x_index]  # the stage and the object; the bit stays
            obs[i, x_index] = p * MOVE_PX / WIDTH
            if (s, p) not in visited[i]:  # else back at a (stage, x) it has visited: a loop
                visited[i].add((s, p))
                still_playing.append(i)
        playing = still_playing
        if not playing:
            break
    shape = (task.n_bins,) * task.stages
    best = task.trial_best_return(level)
    table = np.array(returns).reshape(shape), np.array(steps, dtype=np.int64).reshape(shape)
    return TrialTable(*table, ~np.array(finished).reshape(shape), best)


#: One env per object for each (kwargs, level) scored lately. The trainer scores its policy after
#: every round, and building the envs (spaces, stage rows, pixel sprites) cost a third of a
#: v0 table; a reset with the same seed and options returns each to the same start.
_ENV_CACHE: dict[str, list[ShapeSortEnv]] = {}
_ENV_CACHE_SIZE = 4


def _trial_envs(env_kwargs: dict[str, Any], level: int | None) -> list[ShapeSortEnv]:
    key = json.dumps([env_kwargs, level], sort_keys=True, default=str)
    envs = _ENV_CACHE.pop(key, None)
    if envs is None:
        probe = ShapeSortEnv(max_trials=1, **env_kwargs, level=level)
        count = 1 if probe.task.queue else len(probe.task.objects())
        envs = [probe] + [ShapeSortEnv(max_trials=1, **env_kwargs, level=level) for _ in range(count - 1)]
    _ENV_CACHE[key] = envs  # the newest last: the oldest goes first
    while len(_ENV_CACHE) > _ENV_CACHE_SIZE:
        _ENV_CACHE.pop(next(iter(_ENV_CACHE)))
    return envs


def greedy_score(
    policy: Policy,
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    max_trials: int = DEFAULT_TRIALS,
    level: int | None = None,
) -> tuple[float, float]:
    """The greedy policy's expected episode return and steps per trial, from its trial table.

    With a queue an object starts where the last was dropped, so the table is every object's
    trial from every start the policy's own drops reach (:func:`~shapesort.rules.queue_trials.
    queue_trials`). Continuous actions with a queue are played as sampled episodes instead."""
    kwargs = {**VARIANTS[env_id], **(env_kwargs or {})}  # the id's own kwargs, under the user's
    if not kwargs.get("queue"):
        table = greedy_trial_table(policy, kwargs, level)
    elif kwargs.get("obs_type", "vector") == "vector" and not kwargs.get("continuous"):
        task = task_of(ENV_ID, kwargs)
        trials = queue_trials(policy, task, level, max_trials)
        table = TrialTable(trials.returns, trials.steps, trials.unfinished, task.trial_best_return(level))
    else:
        return _sampled_score(policy, kwargs, max_trials, level)
    return table.expected_return(max_trials), table.steps_per_trial()


def _sampled_score(policy: Policy, kwargs: dict[str, Any], max_trials: int, level: int | None) -> tuple[float, float]:
    envs = [ShapeSortEnv(max_trials=max_trials, **kwargs, level=level) for _ in range(SAMPLED_EPISODES)]
    obs = np.stack([env.reset(seed=SAMPLED_SEED + i)[0] for i, env in enumerate(envs)])
    limit, n = envs[0].max_steps, len(envs)
    returns, steps, active = np.zeros(n), np.zeros(n, dtype=np.int64), np.ones(n, dtype=bool)
    for _ in range(limit):
        actions = policy(obs)
        for i in np.flatnonzero(active).tolist():
            obs[i], reward, terminated, _, _ = envs[i].step(actions[i])
            returns[i] += reward
            steps[i] += 1
            active[i] = not terminated
        if not active.any():
            break
    per_trial = float("inf") if active.any() else float(steps.mean() / max_trials)
    return float(returns.mean()), per_trial


# --------------------------------------------------------------------------- values against Q*
class ValueAccuracy(NamedTuple):
    """A Q-function's action values against the exact optimal ones, Q*, of the task's trials.

    Measured over every state of a trial, (stage, object, x) on the 41-point grid, while the
    trial's bonus is still open: every drop so far was right, as on every state the optimal
    policy plays. An observation does not show whether the bonus was lost, so those are the
    states on which its values can be compared with Q*. Q* is
    :func:`~shapesort.rules.discounting.trial_q_values`: the run's gamma, with the bootstrap
    cut at each trial's end (``trial_end_terminal``, the default).
    """

    q_bias: float  # mean over states of max_a Q(s, a) - V*(s): above 0, the values overestimate
    q_abs_error: float  # mean over states and actions of |Q(s, a) - Q*(s, a)|
    argmax_agreement: float  # share of states whose greedy action is an optimal one


def value_accuracy(
    q_values: Callable[[np.ndarray], np.ndarray],
    env_id: str,
    env_kwargs: dict[str, Any] | None,
    gamma: float,
    level: int | None = None,
) -> ValueAccuracy:
    """``q_values`` (a batch of observations -> ``(batch, 3)`` action values) against Q* on
    ``env_id`` with ``env_kwargs``, at ``gamma``.

    Raises ``ValueError`` where no Q* of an observation is exact: with a queue (the next
    objects and the start depend on the trials before) or continuous actions.
    """
    kwargs = {
        k: v for k, v in {**VARIANTS[env_id], **(env_kwargs or {})}.items() if k not in ("max_trials", "render_mode")
    }
    task = task_of(ENV_ID, kwargs)
    if task.queue or kwargs.get("continuous"):
        raise ValueError("no exact optimal values with a queue or continuous actions")
    q_star = _q_star(task.attributes, task.n_bins, gamma, level)
    q = np.asarray(q_values(trial_observations(kwargs, level)), dtype=np.float64).reshape(q_star.shape)
    return compare_values(q, q_star)


@lru_cache(maxsize=8)
def _q_star(attributes: tuple[str, ...], n_bins: int, gamma: float, level: int | None) -> np.ndarray:
    """Q* of a task without a queue, kept: a run measures against the same one all along."""
    q_star = trial_q_values(SortTask(attributes, n_bins, 0), gamma, level)
    q_star.setflags(write=False)
    return q_star


def compare_values(q: np.ndarray, q_star: np.ndarray) -> ValueAccuracy:
    """The three figures of ``q`` against ``q_star``, both ``(..., actions)``."""
    v_star = q_star.max(axis=-1)
    optimal = q_star >= v_star[..., None] - 1e-9 * np.maximum(1.0, np.abs(v_star[..., None]))  # ties count
    greedy = np.take_along_axis(optimal, q.argmax(axis=-1)[..., None], axis=-1)
    return ValueAccuracy(
        float((q.max(axis=-1) - v_star).mean()), float(np.abs(q - q_star).mean()), float(greedy.mean())
    )


_GRID = WIDTH // MOVE_PX + 1  # the 41 grid points x = 0, 20, ..., 800
#: The observations of every trial state, for the (kwargs, level) measured last.
_STATE_CACHE: dict[str, np.ndarray] = {}


def trial_observations(env_kwargs: dict[str, Any], level: int | None = None) -> np.ndarray:
    """``(stages * objects * 41, *obs_shape)``: the observation of each trial state, in
    :func:`~shapesort.rules.discounting.trial_q_values`'s order (stage, object, x).

    Vector observations are built from the task's rows, as :func:`_table_from_rules` plays
    them; any other (frames) is what an env shows there: each object is reset into an env,
    walked over the grid at each stage, and dropped into its right bin to reach the next.
    """
    key = json.dumps([env_kwargs, level], sort_keys=True, default=str)
    if key not in _STATE_CACHE:
        task = task_of(ENV_ID, env_kwargs)
        if env_kwargs.get("obs_type", "vector") == "vector":
            stages = task.level(level)
            rows = np.repeat(task.stage_rows[:stages, :, None, :], _GRID, axis=2)  # (stages, objects, 41, obs)
            rows[..., task.x_index] = np.arange(_GRID) * MOVE_PX / WIDTH
            obs = rows.reshape(-1, rows.shape[-1])
        else:
            obs = _walked_observations(env_kwargs, level)
        _STATE_CACHE.clear()  # one task at a time: frames of Texture's states are large
        _STATE_CACHE[key] = obs
    return _STATE_CACHE[key]


def _walked_observations(env_kwargs: dict[str, Any], level: int | None) -> np.ndarray:
    env = ShapeSortEnv(max_trials=1, **{k: v for k, v in env_kwargs.items() if k != "max_trials"}, level=level)
    task, stages, bins = env.task, env.level, env.task.grid_bins
    seen = []  # (objects, stages, 41, *obs_shape)
    for values in task.objects():
        obs, _ = env.reset(seed=0, options=dict(zip(task.attributes, values)))
        position, walks = START_X // MOVE_PX, []
        for stage in range(stages):
            for _ in range(position):  # to x = 0, then along the grid to the far wall
                obs = env.step(LEFT)[0]
            walks.append([obs, *(env.step(RIGHT)[0] for _ in range(_GRID - 1))])
            position = _GRID - 1
            if stage + 1 < stages:  # back into the right bin and drop: the next stage, the bonus open
                target = int(np.flatnonzero(bins == values[stage])[-1])
                for _ in range(position - target):
                    env.step(LEFT)
                obs, position = env.step(DROP)[0], target
        seen.append(walks)
    env.close()
    frames = np.array(seen)
    return frames.swapaxes(0, 1).reshape(-1, *frames.shape[3:])
