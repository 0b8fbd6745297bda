"""A curriculum over the stages of a sorting task: the seed paper's Future Work ("gradually
increase the complexity of sorting tasks to support curriculum learning").

Level ``k`` sorts the first ``k`` attributes; the observation keeps the hardest level's layout
at every level, so the network never changes shape. A run starts at level 1 and moves up once
the greedy return at its level reaches a share of that level's best, or once it has spent a
budget of env steps there (Narvekar et al., 2020, "Curriculum Learning for Reinforcement
Learning Domains", JMLR 21: a task sequence with a performance-based transition). Past level 1,
a share of the episodes can replay an earlier level, so that its values are rehearsed rather
than forgotten; and a new level can raise epsilon again, for its new bins.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from shapesort.common.replay import ReplayBuffer
    from shapesort.training.config import TrainConfig

#: Mixed into the seed of an episode's level draw, apart from every other stream of the run.
LEVEL_DRAW_KEY = 0x6C65_7665


@dataclass
class Curriculum:
    """The level a run trains at, and the rules that raise it and pick each episode's level."""

    stages: int  # the hardest level
    threshold: float  # the share of a level's best greedy return that moves the run up
    level: int = 1
    level_steps: int | None = None  # env steps at a level after which the run moves up anyway
    mix: float = 0.0  # the share of episodes past level 1 played at an earlier level
    epsilon: float | None = None  # the epsilon a new level starts from, if above the current
    started_at: int = 0  # the env step at which the current level began
    on: bool = True  # False: a run without a curriculum, at the top level throughout
    exact_trial_ends: bool = True  # each terminated transition is one step, at a trial's end

    @classmethod
    def of(cls, config: TrainConfig, stages: int) -> Curriculum:
        """The curriculum that ``config`` asks for; without one, a run at the top level throughout."""
        level = 1 if config.curriculum else stages
        schedule = (config.curriculum_level_steps, config.curriculum_mix, config.curriculum_epsilon)
        exact = config.n_step == 1 and config.trial_end_terminal
        return cls(stages, config.curriculum_threshold, level, *schedule, on=config.curriculum, exact_trial_ends=exact)

    def __str__(self) -> str:
        return f"level {self.level} of {self.stages}"

    @property
    def at_top(self) -> bool:
        return self.level >= self.stages

    def advance(self, greedy_return: float, level_best: float, env_steps: int = 0) -> bool:
        """Move up a level when ``greedy_return`` passes the threshold, or when the level's env
        step budget is spent; True if it moved."""
        if self.at_top:
            return False
        spent = self.level_steps is not None and env_steps - self.started_at >= self.level_steps
        if not (greedy_return >= self.threshold * level_best or spent):
            return False
        self.level, self.started_at = self.level + 1, env_steps
        return True

    def episode_level(self, seed: int, episode: int) -> int:
        """The level that the run's ``episode``-th episode plays: the current one, or with
        probability ``mix`` one drawn uniformly below it. The draw depends only on the run's
        seed and the episode's index, so a resumed run draws what an uninterrupted one does."""
        if self.mix <= 0 or self.level <= 1:
            return self.level
        rng = np.random.default_rng((LEVEL_DRAW_KEY, seed, episode))
        return int(rng.integers(1, self.level)) if rng.random() < self.mix else self.level

    def level_epsilon(self, epsilon: float) -> float:
        """The epsilon a new level starts from: at least ``epsilon`` (the DQN's alone: the config refuses SAC's)."""
        return epsilon if self.epsilon is None else max(epsilon, self.epsilon)

    def skip_stale_trial_ends(self, buffer: ReplayBuffer) -> None:
        """Have ``buffer`` skip the transitions with which a lower level ended its trial.

        The observation does not show the level, so the drop that ended a trial at level ``k``'s
        last stage (``terminated``, its reward with the bonus) is, at level ``k + 1``, the same
        state and action leading on to one more stage: replaying it would train the new level's
        value of that drop towards the old one. Every other transition means the same at both
        levels. The stage is the vector observation's first input, ``stage / (stages - 1)``.
        The buffer keeps every transition where the rows cannot tell a stale trial end: a frame
        does not show the stage as a number; an n-step transition is stored under its first
        stage, which may be a stage before its cut; and without the trial cut a trial end is not
        marked terminated."""
        if not self.on or self.stages < 2 or len(buffer.obs_shape) != 1 or not self.exact_trial_ends:
            return
        top = self.stages - 1

        def stale(idx: np.ndarray) -> np.ndarray:
            stage = np.rint(buffer.obs[idx, 0] * top)
            return (buffer.terminated[idx] > 0) & (stage < self.level - 1)

        buffer.skip = stale

    def reset_options(self, seed: int, episode: int) -> dict[str, int] | None:
        """The ``reset`` options of the run's ``episode``-th episode: its level, with a curriculum."""
        return {"level": self.episode_level(seed, episode)} if self.on else None
