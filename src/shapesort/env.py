"""The sorting environment of the seed paper (sections III-B and IV), and its family of variants.

It depends on gymnasium and numpy only: :mod:`shapesort.drawing.rendering` imports pygame when a
frame is drawn, so no window opens outside ``render_mode="human"``, and pixel observations are
drawn with numpy (:mod:`shapesort.drawing.pixels`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from gymnasium.error import ResetNeeded

from shapesort.drawing.pixels import MIN_FRAME, PixelPainter, check_frame_size
from shapesort.drawing.scene import SceneView
from shapesort.rules import inputs
from shapesort.rules.inputs import parse_action, parse_continuous_action, parse_options
from shapesort.rules.spec import (
    BOTH_CORRECT_BONUS,
    CORRECT_REWARD,
    DEFAULT_TRIALS,
    DROP,
    LEFT,
    MOVE_PX,
    N_ACTIONS,
    START_X,
    WIDTH,
    WRONG_REWARD,
)
from shapesort.rules.step_info import StepInfo
from shapesort.rules.task import V0_ATTRIBUTES, SortTask, check_int

OBS_TYPES = ("vector", "pixels")
MAX_STEPS = 1 << 62  #: the longest time limit: far past any use, a count of steps that an int64 holds


@dataclasses.dataclass(frozen=True)
class SpecWithOwnLimit:
    """An env's ``spec``, whose ``max_episode_steps`` is the env's own limit as read, where the spec
    given has none: ``gym.make`` gives it so when it adds no ``TimeLimit``, and the env's limit rules."""

    limit: str  # the env's attribute that holds its limit

    def __get__(self, env: Any, owner: type | None = None) -> EnvSpec | None:
        spec: Any = None if env is None else env.__dict__.get("_spec")
        own = spec is not None and spec.max_episode_steps is None  # gym.make added no TimeLimit
        return dataclasses.replace(spec, max_episode_steps=getattr(env, self.limit)) if own else spec

    def __set__(self, env: Any, spec: EnvSpec | None) -> None:
        env.__dict__["_spec"] = spec


class ShapeSortEnv(gym.Env):
    """Sort an object first by shape, then by color (v0); the variants add stages, bins and more.

    ## Description

    An object with a random shape (circle, triangle, square, cross) and a random color
    (red, green, blue, yellow) sits on a conveyor that spans an 800 px wide scene. In stage 0
    the agent moves it left or right and drops it into one of 4 shape bins. In stage 1 the
    same object, at the same x, sits on a second conveyor and goes into one of 4 color bins.
    Bin ``i`` covers ``x`` in ``[200 i, 200 i + 200)`` (``x = 800`` counts as bin 3), and
    bins follow the one-hot order below. A trial is one object through both stages; an
    episode is ``max_trials`` trials. This is the seed paper's game (sections III-B, IV).

    ## Observation space

    ``Box(0, 1, (10,), float32)``:

    | Index | Observation                       | Values                 |
    |-------|-----------------------------------|------------------------|
    | 0     | stage (0 = shape, 1 = color)      | {0, 1}                 |
    | 1-4   | shape one-hot: circle, triangle, square, cross | {0, 1}    |
    | 5-8   | color one-hot: red, green, blue, yellow        | {0, 1}    |
    | 9     | normalized position ``x / 800``   | [0, 1], steps of 0.025 |

    ## Action space

    ``Discrete(3)``: 0 moves left 20 px, 1 moves right 20 px (``x`` is clamped to
    [0, 800]), 2 drops the object into the bin under it. Anything else (3, -1, 1.5, "x",
    an array of two) raises :class:`InvalidAction`.

    ## Rewards

    - Stage 0 drop: +10 into the right shape bin, -10 otherwise.
    - Stage 1 drop: +10 into the right color bin, -10 otherwise, and +10 more when the shape
      drop of the same trial was right too (a fully correct trial pays 10 + 20 = 30).
    - A move pays 0. The best episode return is ``30 * max_trials`` (150 by default).

    ## Starting state

    Each trial draws its shape and color uniformly from ``self.np_random`` and starts the
    object at ``x = 400`` in stage 0. ``reset(options={"shape": ..., "color": ...})`` fixes
    the first trial's object (a name or an index) for demos and tests.

    ## Episode end

    - **Termination**: after the color drop of trial ``max_trials``.
    - **Truncation**: at step ``max_steps`` of an episode, ``100 * T`` steps for ``max_trials=T``
      by default (500), whether or not the step also terminates; ``env.spec.max_episode_steps``
      says it. The env keeps its own limit, as MiniGrid's do, so that ``gym.make_vec`` can build
      the native vector env: ``max_steps=N`` sets the limit, above the default too, while
      ``gym.make(id, max_episode_steps=N)`` adds a ``TimeLimit``, which can cut an episode
      shorter but not lengthen it (its spec says N all the same). The seed's game had no limit,
      so a policy that never dropped never ended. A truncation is not a terminal state:
      learners should bootstrap through it.

    ## Info

    Every step returns ``stage``, ``trial``, ``shape`` and ``color`` (names of the object now
    on the conveyor), ``x``, ``score`` (the episode return so far), ``trials_done``,
    ``shape_correct`` and ``color_correct`` (counts of right drops so far),
    ``both_correct`` (trials with both right), ``steps_in_trial``; and for the transition
    itself ``dropped`` (bool), ``drop_stage``, ``drop_bin`` (-1 without a drop), ``correct``,
    ``sorted_shape`` and ``sorted_color`` (indices of the object dropped, -1 without a drop),
    and ``trial_end`` (True when this step finished a trial; the next observation is then a
    new, independent object).

    ``trial`` is the 0-based index of the trial in progress, in ``0 .. max_trials - 1``. After
    the last drop no trial is in progress: ``trial`` then equals ``trials_done``, that is
    ``max_trials``, and ``shape`` and ``color`` still name the object just sorted.

    ## Variants

    Each id is this class with the keyword arguments shown (and each -v1 ``show_trial_right=True``);
    ``gym.make`` kwargs override them.
    The rules above hold in every variant, stage by stage: +10 or -10 a drop, and +10 more on a
    trial's last drop when every drop of the trial was right. With ``S`` stages a trial's best
    return is ``10 S + 10`` and the time limit is ``50 S`` steps a trial.

    | id                      | kwargs                     | stages | obs                 | best return |
    |-------------------------|----------------------------|--------|---------------------|-------------|
    | ShapeSort-v0            | (none)                     | 2      | Box (10,)           | 150         |
    | ShapeSortSize-v1        | attributes=shape,color,size | 3     | Box (15,)           | 200         |
    | ShapeSortTexture-v1     | ... + texture              | 4      | Box (19,)           | 250         |
    | ShapeSort6-v1           | n_bins=6                   | 2      | Box (15,)           | 150         |
    | ShapeSortQueue-v0       | queue=2                    | 2      | Box (27,)           | 150         |
    | ShapeSortContinuous-v1  | continuous=True            | 2      | Box (11,)           | 150         |
    | ShapeSortPixels-v0      | obs_type="pixels"          | 2      | Box (64, 64, 3) uint8 | 150       |

    - **Observation** (vector), with ``n`` bins a stage and ``q`` queued objects; a queue slot
      past the episode's last trial is all zeros:

      | Index                         | Observation                                   |
      |-------------------------------|-----------------------------------------------|
      | 0                             | stage / (S - 1): 0, 0.5, 1 with 3 stages       |
      | 1 .. S n                      | one-hot of each attribute, in stage order      |
      | S n + 1                       | x / 800                                        |
      | S n + 2 .. S n (1 + q) + 1    | one-hot of each queued object, next first      |
      | S n (1 + q) + 2, with a queue or ``show_trial_right`` | 1 while the trial's drops were all right, or 0 |

      Sizes: small, medium, large, huge. Textures: solid, striped, dotted,
      checkered. With ``n_bins=6`` shapes add diamond and ring, colors purple and orange, and
      bin ``i`` covers ``x`` in ``[800 i / 6, 800 (i + 1) / 6)``.
    - **Observation** (pixels): an RGB frame of ``frame_size`` (64 to 256) square: the top bar
      lights the stage's segment, the object's sprite shows its shape, color, size and texture
      at a column that follows x, and the bins of the stage run along the bottom.
    - **Actions** (continuous): ``Box(-1, 1, (2,), float32)``: ``[move, drop]``. ``move`` times
      20 px is added to x (clipped to the box first); ``drop > 0`` drops instead of moving.
    - **Starting state** (queue): the observation also shows the next ``queue`` objects, and
      each object starts where the previous one was dropped, so where inside a bin the agent
      drops matters for the next object. Elsewhere every object starts at ``x = 400``.
    - **Hidden** without a queue or ``show_trial_right=True``: whether the trial's bonus is still
      open (a state after a wrong drop looks like one reached by right drops, worth a bonus more).
    - **Curriculum**: ``level`` (1 to S, default S) sorts only the first ``level`` attributes;
      ``reset(options={"level": k})`` changes it, and it holds until changed. The observation
      keeps the full layout at every level; ``best_return`` follows the level.
    - **Episode end**: termination after the last drop of trial ``max_trials`` (the drop of stage
      ``level``); truncation after ``50 S`` steps a trial, at every level (or ``max_steps``).
    - **Info**: per attribute ``a``: ``a`` (the value's name), ``a_correct``, ``sorted_a``. The
      count of fully right trials is ``both_correct`` with two stages, ``all_correct`` else.

    ## Arguments

    ``ShapeSortEnv(render_mode=None, max_trials=5, *, attributes=("shape", "color"), n_bins=4,
    queue=0, show_trial_right=False, continuous=False, obs_type="vector", frame_size=64,
    level=None, max_steps=None)``; ``max_trials`` is at most 1,000,000, ``max_steps`` is the time
    limit (``None``: 50 steps a stage a trial), and ``frame_size`` applies to pixels alone
    (with ``obs_type="vector"``, any but 64 is refused). ``render_mode`` is ``None``, ``"human"`` (a
    pygame window with the drop animation, at ``metadata["render_fps"]``) or ``"rgb_array"`` (an
    ``(H, 800, 3)`` uint8 frame, drawn off-screen, no window; H is 600 for two stages).
    ``env.best_return`` is the best episode return at the current level, and ``env.task`` the
    :class:`SortTask`. A bad argument raises :class:`EnvOptionError` (a ``ValueError``) that names it.

    ## Example

    >>> import gymnasium as gym
    >>> import shapesort  # registers the env
    >>> env = gym.make("shapesort/ShapeSort-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["stage"], info["x"]
    ((10,), 0, 400)

    ## Version History

    - v0: the seed paper's game, with a time limit of 100 steps a trial added.
    - v0, same dynamics: the time limit follows the kwargs (it used to be the registered limit of
      5 trials, whatever ``max_trials`` and ``attributes`` it was given), and is the env's own
      since ``gym.make_vec`` gives the native vector env; a ``frame_size`` with vector
      observations is refused, not ignored; and pixel frames draw sizes and textures so that no
      two objects look alike at any ``frame_size``.
    - v1 of Size, Texture, 6 and Continuous: the observation shows whether the trial's bonus is
      still open; their -v0 ids stay registered without it (``gym.make`` calls them out of date).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}
    spec = SpecWithOwnLimit("max_steps")

    def __init__(
        self,
        render_mode: str | None = None,
        max_trials: int = DEFAULT_TRIALS,
        *,
        attributes: Any = V0_ATTRIBUTES,
        n_bins: int = 4,
        queue: int = 0,
        show_trial_right: bool = False,
        continuous: bool = False,
        obs_type: str = "vector",
        frame_size: int = MIN_FRAME,
        level: int | None = None,
        max_steps: int | None = None,
    ) -> None:
        self.render_mode = inputs.check_choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))
        self.max_trials: int = inputs.check_trials(max_trials)
        attributes = tuple(attributes) if isinstance(attributes, list) else attributes
        self.task = task = SortTask(attributes, n_bins, queue, show_trial_right)
        self.level: int = task.level(level)
        limit = task.time_limit(self.max_trials) if max_steps is None else max_steps
        self.max_steps: int = check_int("max_steps", limit, 1, MAX_STEPS)
        self.continuous: bool = inputs.check_flag("continuous", continuous)
        self.obs_type: str = inputs.check_choice("obs_type", obs_type, OBS_TYPES)
        frame_size = check_frame_size(frame_size, self.obs_type)  # checked whatever the obs_type
        self._painter: PixelPainter | None = None
        if obs_type == "pixels":
            self._painter = PixelPainter(task, frame_size)
            self.observation_space: spaces.Space = self._painter.space
        else:
            self.observation_space = spaces.Box(0.0, 1.0, shape=(task.obs_dim,), dtype=np.float32)
        self.action_space: spaces.Space = (
            spaces.Box(-1.0, 1.0, (2,), np.float32) if continuous else spaces.Discrete(N_ACTIONS)
        )
        self._rows = task.stage_rows
        self._x_index, self._right_index = task.x_index, task.trial_right_index  # read on every step
        self._step_info = StepInfo(task)
        self.needs_reset: bool = True
        self._view = SceneView()  # its pygame renderer is made on the first frame
        self.last_drop: dict[str, Any] | None = None
        self.window_closed: bool = False  # set once the user closes the human window: eval and play then stop
        self._new_episode_state()

    @property
    def best_return(self) -> float:
        return self.task.best_return(self.max_trials, self.level)

    # ----------------------------------------------------------------------- dynamics
    def _new_episode_state(self) -> None:
        self.stage, self.trial, self.object = 0, 0, 0
        self.values = [0] * self.task.stages
        self.upcoming: list[list[int]] = []  # the queued objects, next first
        self._start_x: float = float(START_X) if self.continuous else START_X  # as moves make it: one type
        self.x = self._start_x
        self.score, self.trial_right = 0.0, True
        self.correct = [0] * self.task.stages
        self.all_correct, self.steps_in_trial, self.elapsed_steps = 0, 0, 0  # elapsed: this episode's, for the limit

    def _draw(self) -> list[int]:
        # one draw per attribute, in stage order: v0 draws its shape, then its color
        n = self.task.n_bins
        return [int(self.np_random.integers(n)) for _ in self.task.attributes]

    def _new_object(self, first: bool = False) -> None:
        if self.task.queue:
            if first:
                ahead = min(self.task.queue, self.max_trials - 1)
                self.values, self.upcoming = self._draw(), [self._draw() for _ in range(ahead)]
            else:  # the queue moves up; it draws only objects the episode will reach
                self.values = self.upcoming.pop(0)
                if self.trial + self.task.queue < self.max_trials:
                    self.upcoming.append(self._draw())
            self._queue_obs = self.task.queue_one_hots(self.upcoming)
        else:
            self.values = self._draw()
        self.object = self.task.object_index(self.values)
        if first or not self.task.queue:  # a queued object starts where the last was dropped
            self.x = self._start_x
        self.stage = 0
        self.trial_right = True
        self.steps_in_trial = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        fixed = parse_options(options, self.task)
        self.level = fixed.pop("level", self.level)
        self._new_episode_state()
        self._new_object(first=True)
        # Draw every value even when fixed, so options never shift the random stream.
        for stage, name in enumerate(self.task.attributes):
            if name in fixed:
                self.values[stage] = fixed[name]
        self.object = self.task.object_index(self.values)
        self.needs_reset = False
        self.last_drop = None
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._step_info(self, False)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.needs_reset:
            raise ResetNeeded("step() called before reset() or after the episode ended: call env.reset() first")
        if self.continuous:
            move, drop = parse_continuous_action(action)
        else:
            action = parse_action(action)
            drop, move = action == DROP, -1.0 if action == LEFT else 1.0
        self.steps_in_trial += 1
        self.elapsed_steps += 1
        if not drop:  # a move: the common step, kept short (benchmarks/env_speed.py)
            if self.continuous:
                self.x = min(float(WIDTH), max(0.0, self.x + move * MOVE_PX))
            else:
                self.x = max(0, self.x - MOVE_PX) if move < 0 else min(WIDTH, self.x + MOVE_PX)
            if self.render_mode == "human":
                self.render()
            return self._obs(), 0.0, False, self.elapsed_steps >= self.max_steps, self._step_info(self, False)
        return self._drop()

    def _drop(self) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """A drop into the bin under the object: score it, then the next stage or object."""
        terminated = trial_end = False
        drop_stage, drop_x, drop_bin = self.stage, self.x, self.task.bin_index(self.x)
        dropped_values = self.values
        correct = drop_bin == self.values[self.stage]
        reward = CORRECT_REWARD if correct else WRONG_REWARD
        self.correct[self.stage] += int(correct)
        self.trial_right = self.trial_right and correct
        if self.stage + 1 < self.level:
            self.stage += 1  # same object, same x, now on the next conveyor
        else:
            if self.trial_right:
                reward += BOTH_CORRECT_BONUS
                self.all_correct += 1
            self.trial += 1
            trial_end = True
            if self.trial >= self.max_trials:
                terminated = True
                self.needs_reset = True
            else:
                self._new_object()
        self.score += reward
        if self.render_mode == "human":
            # what the drop animation shows: the object as it was before it left
            self.last_drop = {"stage": drop_stage, "x": drop_x, "bin": drop_bin, "values": dropped_values}
            self.last_drop["correct"] = correct
            self.render()
            self.last_drop = None
        info = self._step_info(self, True, drop_stage, drop_bin, correct, dropped_values, trial_end)
        return self._obs(), reward, terminated, self.elapsed_steps >= self.max_steps, info

    def _obs(self) -> np.ndarray:
        if self._painter is not None:
            return self._painter.paint(self.stage, self.object, self.x)
        obs = self._rows[self.stage, self.object].copy()
        obs[self._x_index] = self.x / WIDTH
        if self.task.queue:
            obs[self.task.queue_slice] = self._queue_obs
        if self._right_index is not None:
            obs[-1] = float(self.trial_right)
        return obs

    # ----------------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn('render() needs a render_mode: make the env with render_mode="rgb_array" or "human"')
            return None
        if self.render_mode == "human" and self.window_closed:
            return None
        return self._view.draw(self)

    # ----------------------------------------------------------------------- RNG state
    def get_rng_state(self) -> dict[str, Any]:
        """The state of ``np_random``, the env's only source of randomness (a plain dict)."""
        return dict(self.np_random.bit_generator.state)

    def set_rng_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_rng_state`, so that a resumed run draws the same objects."""
        generator = np.random.Generator(np.random.PCG64())
        generator.bit_generator.state = state
        self.np_random = generator

    def close(self) -> None:
        self._view.close()
