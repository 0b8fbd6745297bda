"""A curriculum over the stages of a sorting task: the seed paper's Future Work ("gradually
increase the complexity of sorting tasks to support curriculum learning").

Level ``k`` sorts the first ``k`` attributes; the observation keeps the hardest level's layout
at every level, so the network never changes shape. A run starts at level 1 and moves up once
the greedy return at its level reaches a share of that level's best (Narvekar et al., 2020,
"Curriculum Learning for Reinforcement Learning Domains", JMLR 21: a task sequence with a
performance-based transition).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Curriculum:
    """The level a run trains at, and the rule that raises it."""

    stages: int  # the hardest level
    threshold: float  # the share of a level's best greedy return that moves the run up
    level: int = 1

    @property
    def at_top(self) -> bool:
        return self.level >= self.stages

    def advance(self, greedy_return: float, level_best: float) -> bool:
        """Move up a level when ``greedy_return`` passes the threshold; True if it moved."""
        if self.at_top or not greedy_return >= self.threshold * level_best:
            return False
        self.level += 1
        return True
