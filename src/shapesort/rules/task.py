"""The sorting task that one :class:`~shapesort.env.ShapeSortEnv` plays, as plain data.

A task is the attributes an object is sorted by (one stage each, in order), the number of
bins per stage, and how many upcoming objects the agent sees. From it follow the observation
layout, the rewards' best case, the time limit and the shortest paths. numpy only: the env,
the evaluator and the trainer all reason with it.
"""

from __future__ import annotations

import itertools
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from shapesort.errors import EnvOptionError
from shapesort.rules.spec import (
    ATTRIBUTE_VALUES,
    BOTH_CORRECT_BONUS,
    CORRECT_REWARD,
    DEFAULT_TRIALS,
    MOVE_PX,
    START_X,
    STEPS_PER_STAGE_LIMIT,
    VARIANTS,
    WIDTH,
)

V0_ATTRIBUTES = ("shape", "color")
#: A cost no path reaches: where a drop point is not in the bin.
FAR = 1 << 40
#: The most upcoming objects a queue shows; more would crowd the observation and the scene.
MAX_QUEUE = 4


@dataclass(frozen=True)
class SortTask:
    """Which attributes are sorted, into how many bins, with how many upcoming objects shown.

    The observation vector is ``[stage, one-hot of each attribute, x / 800, one-hot of each
    attribute of each upcoming object]``; ``stage`` is ``stage / (stages - 1)`` (0 or 1 in v0).
    With a queue, or ``show_trial_right``, one more input ends it: 1 while every drop of the
    trial so far was right (:attr:`trial_right_index`).
    """

    attributes: tuple[str, ...] = V0_ATTRIBUTES
    n_bins: int = 4
    queue: int = 0
    show_trial_right: bool = False
    values: dict[str, tuple[str, ...]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        attributes = self.attributes
        # names only: a nested list is not a name, and is unhashable besides
        names = isinstance(attributes, Sequence) and all(isinstance(a, str) for a in attributes)
        if isinstance(attributes, (str, bytes)) or not names or not attributes:
            raise EnvOptionError(
                f"attributes must be a list of names from {list(ATTRIBUTE_VALUES)}, got {shown(attributes)}"
            )
        unknown = [a for a in attributes if a not in ATTRIBUTE_VALUES]
        if unknown:
            raise EnvOptionError(
                f"attributes: unknown attribute {shown(unknown[0])}; known: {', '.join(ATTRIBUTE_VALUES)}"
            )
        if len(set(attributes)) != len(attributes):
            raise EnvOptionError(f"attributes: each attribute may appear once, got {list(attributes)}")
        object.__setattr__(self, "attributes", tuple(str(a) for a in attributes))
        n_bins = check_int("n_bins", self.n_bins, 2, max(len(v) for v in ATTRIBUTE_VALUES.values()))
        object.__setattr__(self, "n_bins", n_bins)  # a NumPy integer becomes an int, for JSON and repr
        for name in self.attributes:
            if self.n_bins > len(ATTRIBUTE_VALUES[name]):
                raise EnvOptionError(
                    f"n_bins={self.n_bins}: attribute {name!r} has only {len(ATTRIBUTE_VALUES[name])} values "
                    f"({', '.join(ATTRIBUTE_VALUES[name])})"
                )
        object.__setattr__(self, "queue", check_int("queue", self.queue, 0, MAX_QUEUE))
        if not isinstance(self.show_trial_right, (bool, np.bool_)):
            raise EnvOptionError(f"show_trial_right must be True or False, got {shown(self.show_trial_right)}")
        object.__setattr__(self, "show_trial_right", bool(self.show_trial_right))
        object.__setattr__(self, "values", {a: ATTRIBUTE_VALUES[a][: self.n_bins] for a in self.attributes})

    # ---------------------------------------------------------------- sizes
    @property
    def stages(self) -> int:
        return len(self.attributes)

    @property
    def is_v0_layout(self) -> bool:
        """Shape and color into 4 bins with no queue and no bit: v0's observation and info layout."""
        return self.attributes == V0_ATTRIBUTES and self.n_bins == 4 and not self.queue and not self.show_trial_right

    @property
    def n_objects(self) -> int:
        return int(self.n_bins**self.stages)

    @property
    def block(self) -> int:
        """Length of one object's one-hots."""
        return self.stages * self.n_bins

    @property
    def x_index(self) -> int:
        return 1 + self.block

    @property
    def scalar_inputs(self) -> tuple[int, int]:
        """The observation's two inputs that are not one-hot: the stage and x."""
        return (0, self.x_index)

    @property
    def queue_slice(self) -> slice:
        """Where the queued objects' one-hots sit in the observation (empty without a queue)."""
        start = self.x_index + 1
        return slice(start, start + self.block * self.queue)

    @property
    def trial_right_index(self) -> int | None:
        """With a queue or ``show_trial_right``, the observation's last input: 1 while every drop of
        the trial so far was right (its bonus still open), else 0. None otherwise, as in v0. Without
        it, the state after a wrong drop looks the same as that state reached with every drop
        right, so a bootstrapped value of a wrong drop counts on a bonus already lost."""
        return self.x_index + 1 + self.block * self.queue if self.queue or self.show_trial_right else None

    @property
    def obs_dim(self) -> int:
        return 2 + self.block * (1 + self.queue) + (1 if self.trial_right_index is not None else 0)

    @property
    def success_key(self) -> str:
        """The info key counting trials with every stage right (v0's name with two stages)."""
        return "both_correct" if self.stages == 2 else "all_correct"

    # ---------------------------------------------------------------- rules
    def bin_index(self, x: float) -> int:
        """The bin under ``x``; ``x = 800``, the right wall, is in the last bin."""
        return min(int(x * self.n_bins // WIDTH), self.n_bins - 1)

    def trial_best_return(self, level: int | None = None) -> float:
        return (self.level(level) * CORRECT_REWARD) + BOTH_CORRECT_BONUS

    def best_return(self, trials: int = DEFAULT_TRIALS, level: int | None = None) -> float:
        """A right drop at each stage of the level and the bonus, in every trial."""
        return self.trial_best_return(level) * trials

    def time_limit(self, trials: int = DEFAULT_TRIALS) -> int:
        """50 steps a stage, each trial: the hardest level's limit (500 for v0)."""
        return STEPS_PER_STAGE_LIMIT * self.stages * trials

    def level(self, level: int | None) -> int:
        """``level`` checked (None: the hardest, every stage)."""
        if level is None:
            return self.stages
        return check_int("level", level, 1, self.stages)

    def objects(self) -> list[tuple[int, ...]]:
        """Every object, as attribute value indices, in flat-index order."""
        return list(itertools.product(range(self.n_bins), repeat=self.stages))

    def object_index(self, values: Sequence[int]) -> int:
        index = 0
        for v in values:
            index = index * self.n_bins + v
        return index

    def shortest_trial(self, values: Sequence[int], level: int | None = None, start_x: float = START_X) -> int:
        """The fewest steps that sort one object right on the 20 px grid: the moves through its
        bin at each stage of the level (the object keeps its x between stages), plus one drop a
        stage."""
        start = _snap(start_x) // MOVE_PX
        return int(self.drop_costs(values, level, [start]).min()) + self.level(level)

    def drop_costs(
        self, values: Sequence[int], level: int | None = None, starts: Sequence[int] | None = None
    ) -> np.ndarray:
        """``[s, d]``: the fewest moves that sort an object of ``values`` right at each stage of the
        level, from grid point ``starts[s]`` (every grid point: None) to the last drop at grid
        point ``d``; ``FAR`` where ``d`` is not in that stage's bin. The drops are not counted."""
        stages = self.level(level)
        cost = self.grid_moves if starts is None else self.grid_moves[np.asarray(starts)]  # [s, y]: moves to y
        for stage in range(stages):
            at_drop = np.where(self.grid_bins[None, :] == values[stage], cost, FAR)  # ready to drop at d
            if stage + 1 < stages:  # then on, from that drop point, to every point
                cost = (at_drop[:, :, None] + self.grid_moves[None, :, :]).min(axis=1)
        return at_drop

    def optimal_steps_per_trial(self, level: int | None = None) -> float:
        """The mean shortest trial over uniformly random objects from x = 400 (14.375 for v0).

        Computed once per level: the trainer's stop rule asks for it after every round."""
        level = self.level(level)
        if level not in self._optimal:
            self._optimal[level] = float(np.mean([self.shortest_trial(v, level) for v in self.objects()]))
        return self._optimal[level]

    @cached_property
    def _optimal(self) -> dict[int, float]:
        return {}

    @cached_property
    def _grid(self) -> np.ndarray:
        return np.arange(0, WIDTH + 1, MOVE_PX, dtype=np.int64)

    @cached_property
    def grid_bins(self) -> np.ndarray:
        """The bin under each of the 41 grid points x = 0, 20, ..., 800."""
        return np.minimum(self._grid * self.n_bins // WIDTH, self.n_bins - 1)

    @cached_property
    def grid_moves(self) -> np.ndarray:
        """``[x, y]``: the moves from grid point x to grid point y."""
        return np.abs(self._grid[:, None] - self._grid[None, :]) // MOVE_PX

    # ---------------------------------------------------------------- observations
    @cached_property
    def one_hots(self) -> np.ndarray:
        """``(n_objects, block)`` float32: each object's one-hots, by flat index."""
        rows = np.zeros((self.n_objects, self.block), dtype=np.float32)
        for index, values in enumerate(self.objects()):
            for a, v in enumerate(values):
                rows[index, a * self.n_bins + v] = 1.0
        return rows

    @cached_property
    def stage_rows(self) -> np.ndarray:
        """``(stages, n_objects, obs_dim)`` float32: the observation of each (stage, object)
        with x and the queue left at 0. Copying a prebuilt row is about twice as fast as filling
        a fresh array, and it happens on every step (benchmarks/env_speed.py)."""
        rows = np.zeros((self.stages, self.n_objects, self.obs_dim), dtype=np.float32)
        for stage in range(self.stages):
            rows[stage, :, 0] = stage / (self.stages - 1) if self.stages > 1 else 0.0
            rows[stage, :, 1 : 1 + self.block] = self.one_hots
        if self.trial_right_index is not None:  # a trial starts with every drop still right
            rows[:, :, self.trial_right_index] = 1.0
        return rows

    def queue_one_hots(self, upcoming: Sequence[Sequence[int]]) -> np.ndarray:
        """The queue's part of the observation: each queued object's one-hots, zeros past the end."""
        block = np.zeros(self.queue * self.block, dtype=np.float32)
        for slot, values in enumerate(upcoming):
            block[slot * self.block : (slot + 1) * self.block] = self.one_hots[self.object_index(values)]
        return block

    def describe(self) -> dict[str, Any]:
        bit = {"show_trial_right": True} if self.show_trial_right else {}  # unwritten when off, as before it
        return {"attributes": list(self.attributes), "n_bins": self.n_bins, "queue": self.queue, **bit}


#: The env kwargs that define the task (the rest choose how it is seen and acted in).
TASK_KWARGS = ("attributes", "n_bins", "queue", "show_trial_right")


def task_of(env_id: str, env_kwargs: dict[str, Any] | None = None) -> SortTask:
    """The :class:`SortTask` that ``env_id`` with ``env_kwargs`` plays."""
    kwargs = {**VARIANTS.get(env_id, {}), **(env_kwargs or {})}
    task = {k: kwargs[k] for k in TASK_KWARGS if k in kwargs}
    if isinstance(task.get("attributes"), list):
        task["attributes"] = tuple(task["attributes"])
    return SortTask(**task)


def _snap(x: float) -> int:
    return int(round(float(x) / MOVE_PX)) * MOVE_PX


def check_int(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int, if it is an integer (Python or NumPy, not bool) in ``low..high``."""
    integer = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
    if not integer or not low <= value <= high:
        raise EnvOptionError(f"{name} must be an integer in {low}..{high}, got {shown(value)}")
    return int(value)


def shown(value: Any, limit: int = 60) -> str:
    """``repr(value)`` for an error message, on one short line. A bad value may be a huge int,
    whose repr Python refuses past 4300 digits (CPython's ``sys.set_int_max_str_digits``), or
    an array, whose repr runs over several lines."""
    if isinstance(value, int) and value.bit_length() > 4 * limit:
        return f"an integer near {'-' if value < 0 else ''}10**{round((abs(value).bit_length() - 1) * 0.30103)}"
    try:
        text = " ".join(repr(value).split())
    except Exception:  # a list of huge ints, or an object whose repr fails
        text = f"a {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."
