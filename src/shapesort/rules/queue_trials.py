"""The trials a queue's greedy policy can meet, played on the rules: what scores it in training.

In a queue an object starts where the last one was dropped, and the observation shows the next
objects, so no single start decides a greedy episode as x = 400 does without a queue. A
deterministic policy, though, can only meet the starts its own drops lead to: the first object
starts at x = 400, and each later one where a trial ended. :func:`queue_trials` plays every
object's trial, each with ``QUEUES_PER_START`` random queues, from x = 400, then from each new
point where such a trial ended, until no new one turns up. The policy sees the rows an env would
show it: the (stage, object) row with x / 800, the queue, and whether the trial's drops were all
right so far.

Imports numpy and the task only: the env side of the package, like ``task.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from shapesort.rules import spec
from shapesort.rules.spec import DEFAULT_TRIALS, DROP, LEFT, MOVE_PX, START_X, STEPS_PER_STAGE_LIMIT, WIDTH
from shapesort.rules.task import SortTask

Policy = Callable[[np.ndarray], np.ndarray]  # a batch of observations -> a batch of actions

#: Random queues per (object, start), and the seed they are drawn from. 2 let through policies
#: that missed about one trial in a hundred on other queues.
QUEUES_PER_START, QUEUE_SEED = 8, 7_000_001
_GRID = WIDTH // MOVE_PX + 1  # 41 positions, 0 to 800


class QueueCases(NamedTuple):
    """Trials to play: an object, a start and a queue each."""

    objects: np.ndarray  # (n,) flat object indices
    starts: np.ndarray  # (n,) grid points, x / 20
    queues: np.ndarray  # (n, queue * block): the queue's part of the observation


class QueueTrials(NamedTuple):
    """How each trial played: its return, its steps, whether it looped, and where it ended."""

    returns: np.ndarray
    steps: np.ndarray
    unfinished: np.ndarray  # bool: it came back to a (stage, x) it had visited, so it loops
    ends: np.ndarray  # grid point of its last drop, or where it looped


def random_queues(task: SortTask, rows: int, rng: np.random.Generator, max_trials: int = DEFAULT_TRIALS) -> np.ndarray:
    """``(rows, queue * block)``: the queue's part of ``rows`` observations, each at a random trial
    of an episode of ``max_trials``: trial t shows ``min(queue, max_trials - 1 - t)`` objects."""
    trial = rng.integers(max_trials, size=rows)
    shown = task.one_hots[rng.integers(task.n_objects, size=(rows, task.queue))]
    shown[np.arange(task.queue)[None, :] >= np.minimum(task.queue, max_trials - 1 - trial)[:, None]] = 0.0
    return shown.reshape(rows, -1)


def queue_cases(task: SortTask, starts: list[int], max_trials: int = DEFAULT_TRIALS) -> QueueCases:
    """Every object from each grid point of ``starts``, with random queues. A start's queues come
    from its own stream: a case is the same whenever it is asked for."""
    per_start = task.n_objects * QUEUES_PER_START
    queues = [random_queues(task, per_start, np.random.default_rng([QUEUE_SEED, s]), max_trials) for s in starts]
    objects = np.tile(np.repeat(np.arange(task.n_objects), QUEUES_PER_START), len(starts))
    return QueueCases(objects, np.repeat(np.asarray(starts, dtype=np.int64), per_start), np.concatenate(queues))


def play_cases(policy: Policy, task: SortTask, level: int | None, cases: QueueCases) -> QueueTrials:
    """Each case's trial, all in lockstep: one batched forward pass a step, numpy for the rest."""
    stages, n = task.level(level), len(cases.objects)
    values = np.array(task.objects())[cases.objects]  # (n, attributes)
    position, stage = cases.starts.copy(), np.zeros(n, dtype=np.int64)
    right, finished, playing = np.ones(n, dtype=bool), np.zeros(n, dtype=bool), np.ones(n, dtype=bool)
    returns, steps = np.zeros(n), np.zeros(n, dtype=np.int64)
    visited = np.zeros((n, stages, _GRID), dtype=bool)
    visited[np.arange(n), 0, position] = True
    obs = task.stage_rows[0].take(cases.objects, axis=0)
    obs[:, task.x_index] = position * MOVE_PX / WIDTH
    obs[:, task.queue_slice] = cases.queues
    head = task.x_index + 1  # the (stage, object) row and x; the queue's part stays
    for _ in range(STEPS_PER_STAGE_LIMIT * stages):
        live = np.flatnonzero(playing)
        actions = np.asarray(policy(obs))[live]
        steps[live] += 1
        drops, moves = live[actions == DROP], live[actions != DROP]
        correct = task.grid_bins[position[drops]] == values[drops, stage[drops]]
        right[drops] &= correct
        last = stage[drops] + 1 == stages
        bonus = np.where(last & right[drops], spec.BOTH_CORRECT_BONUS, 0)
        returns[drops] += np.where(correct, spec.CORRECT_REWARD, spec.WRONG_REWARD) + bonus
        finished[drops[last]], playing[drops[last]] = True, False  # its observation stays as it was
        stage[drops[~last]] += 1  # the same x, on the next conveyor
        step = np.where(actions[actions != DROP] == LEFT, -1, 1)
        position[moves] = np.clip(position[moves] + step, 0, _GRID - 1)
        on = np.concatenate([drops[~last], moves])
        obs[on, :head] = task.stage_rows[stage[on], cases.objects[on], :head]
        obs[on, task.x_index] = position[on] * MOVE_PX / WIDTH
        obs[on, -1] = right[on]
        playing[on[visited[on, stage[on], position[on]]]] = False  # back at a (stage, x) it visited: a loop
        visited[on, stage[on], position[on]] = True
        if not playing.any():
            break
    return QueueTrials(returns, steps, ~finished, position)


def queue_trials(policy: Policy, task: SortTask, level: int | None, max_trials: int = DEFAULT_TRIALS) -> QueueTrials:
    """Every trial the greedy ``policy`` can meet on ``task`` (a queue), from x = 400 on."""
    starts, played = [START_X // MOVE_PX], []
    seen = set(starts)
    while starts:
        trials = play_cases(policy, task, level, queue_cases(task, starts, max_trials))
        played.append(trials)
        starts = sorted(set(trials.ends[~trials.unfinished].tolist()) - seen)
        seen.update(starts)
    return QueueTrials(*(np.concatenate(arrays) for arrays in zip(*played)))
