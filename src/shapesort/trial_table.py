"""The greedy trial table: a greedy policy's exact expected return, from 16 trials.

A greedy policy is deterministic and every trial starts at x = 400, so the outcome of each
of the 16 (shape, color) objects decides every greedy episode. The trainer scores its policy
this way after every round; the evaluator plays sampled episodes instead.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shapesort.env import ShapeSortEnv
from shapesort.spec import (
    COLORS,
    DEFAULT_TRIALS,
    N_OBJECTS,
    OBS_DIM,
    SHAPES,
    START_X,
    STEPS_PER_TRIAL_LIMIT,
    TRIAL_BEST_RETURN,
)

Policy = Callable[[np.ndarray], np.ndarray]  # a batch of observations -> a batch of actions


@dataclass
class TrialTable:
    """The greedy policy's outcome for each of the 16 (shape, color) objects.

    A greedy policy is deterministic and every trial starts at x = 400, so these 16 trials
    decide every episode. A trial that does not loop visits each (stage, x) at most once, so
    it ends within 84 steps, inside its 100-step share of the time limit. A trial that loops
    keeps what it earned before the loop and runs the episode into the time limit, which
    forfeits the trials after it. ``expected_return`` accounts for both, so it is the exact
    expected greedy episode return, not an optimistic one.
    """

    returns: np.ndarray  # (4, 4) trial return, [shape, color]
    steps: np.ndarray  # (4, 4) steps taken (until the loop was found, for a loop)
    unfinished: np.ndarray  # (4, 4) bool: the trial loops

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

        :data:`shapesort.spec.OPTIMAL_STEPS_PER_TRIAL` is the shortest possible, 14.375.
        """
        return float("inf") if self.unfinished.any() else float(self.steps.mean())

    @property
    def solved(self) -> bool:
        return bool((self.returns == TRIAL_BEST_RETURN).all())


def greedy_trial_table(policy: Policy, *, max_steps: int = STEPS_PER_TRIAL_LIMIT) -> TrialTable:
    """Run the 16 possible trials in lockstep, one batched forward pass per step.

    The policy is deterministic, and so are the dynamics within a trial, so a trial that
    comes back to a (stage, x) it has visited loops forever without another drop. It is
    stopped there and marked unfinished: the same outcome as running it to the step cap,
    found in a few steps instead of ``max_steps``.
    """
    n, colors = N_OBJECTS, len(COLORS)
    envs = []
    obs = np.zeros((n, OBS_DIM), dtype=np.float32)
    for i in range(n):
        env = ShapeSortEnv(max_trials=1)
        obs[i], _ = env.reset(seed=0, options={"shape": i // colors, "color": i % colors})
        envs.append(env)
    returns = np.zeros(n)
    steps = np.zeros(n, dtype=np.int64)
    finished = np.zeros(n, dtype=bool)
    active = np.ones(n, dtype=bool)
    visited: list[set[tuple[int, int]]] = [{(0, START_X)} for _ in range(n)]
    for _ in range(max_steps):
        actions = policy(obs)
        for i in np.flatnonzero(active).tolist():
            obs[i], reward, terminated, _, info = envs[i].step(int(actions[i]))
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
    shape = (len(SHAPES), colors)
    return TrialTable(returns.reshape(shape), steps.reshape(shape), ~finished.reshape(shape))
