"""The two-stage shape-and-color sorting environment of the seed paper (sections III-B and IV).

This module depends on gymnasium and numpy only. pygame is imported lazily by
:mod:`shapesort.rendering`, and only when a frame is drawn, so the env trains on a
machine with no display and no pygame window ever opens outside ``render_mode="human"``.
"""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from shapesort.errors import InvalidAction
from shapesort.spec import (
    BOTH_CORRECT_BONUS,
    COLORS,
    CORRECT_REWARD,
    DEFAULT_TRIALS,
    DROP,
    LEFT,
    MOVE_PX,
    N_ACTIONS,
    OBS_DIM,
    SHAPES,
    STAGES,
    START_X,
    WIDTH,
    WRONG_REWARD,
    best_return,
    bin_index,
)

if TYPE_CHECKING:
    from shapesort.rendering import Renderer


def _one_hot_rows() -> np.ndarray:
    """Observation rows with index 9 (x) left at 0, for every (stage, shape, color)."""
    rows = np.zeros((STAGES, len(SHAPES), len(COLORS), OBS_DIM), dtype=np.float32)
    for stage in range(STAGES):
        for shape in range(len(SHAPES)):
            for color in range(len(COLORS)):
                rows[stage, shape, color, 0] = stage
                rows[stage, shape, color, 1 + shape] = 1.0
                rows[stage, shape, color, 5 + color] = 1.0
    return rows


# Copying a prebuilt row is about twice as fast as filling a fresh array, and the
# observation is built on every step (benchmarks/env_speed.py).
_OBS_ROWS = _one_hot_rows()


class ShapeSortEnv(gym.Env):
    """Sort an object first by shape, then by color.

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
    - **Truncation**: ``shapesort.make_env(max_trials=T)`` wraps the env in a ``TimeLimit`` of
      ``100 * T`` steps. ``gym.make("shapesort/ShapeSort-v0")`` applies the registered limit,
      500 steps, whatever ``max_trials`` it is given: a Gymnasium spec's ``max_episode_steps``
      is one number fixed at registration, so pass ``max_episode_steps=100 * T`` along with
      ``max_trials=T``. The seed's game had no limit, so a policy that never dropped never
      ended. A truncation is not a terminal state: learners should bootstrap through it.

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

    ## Arguments

    ``ShapeSortEnv(render_mode=None, max_trials=5)``; ``render_mode`` is ``None``,
    ``"human"`` (a pygame window with the drop animation, at ``metadata["render_fps"]``) or
    ``"rgb_array"`` (a ``(600, 800, 3)`` uint8 frame, drawn off-screen, no window).
    ``env.best_return`` is the best episode return, ``30 * max_trials``.

    ## Example

    >>> import gymnasium as gym
    >>> import shapesort  # registers the env
    >>> env = gym.make("shapesort/ShapeSort-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["stage"], info["x"]
    ((10,), 0, 400)

    ## Version History

    - v0: the seed paper's game, with a time limit of 100 steps a trial added.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, max_trials: int = DEFAULT_TRIALS) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None, 'human' or 'rgb_array', got {render_mode!r}")
        if isinstance(max_trials, bool) or not isinstance(max_trials, numbers.Integral) or max_trials < 1:
            raise ValueError(f"max_trials must be a positive integer, got {max_trials!r}")
        self.render_mode = render_mode
        self.max_trials: int = int(max_trials)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(OBS_DIM,), dtype=np.float32)
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.best_return = best_return(self.max_trials)

        self._needs_reset: bool = True
        self._renderer: Renderer | None = None  # created on the first frame
        self._last_drop: dict[str, Any] | None = None
        # Set once the user closes the human window; eval and play then stop cleanly.
        self.window_closed: bool = False
        self._new_episode_state()

    # ----------------------------------------------------------------------- dynamics
    def _new_episode_state(self) -> None:
        self.stage = 0
        self.trial = 0
        self.shape = 0
        self.color = 0
        self.x = START_X
        self.score = 0.0
        self.shape_drop_correct = False
        self.shape_correct = 0
        self.color_correct = 0
        self.both_correct = 0
        self.steps_in_trial = 0

    def _new_object(self) -> None:
        self.shape = int(self.np_random.integers(len(SHAPES)))
        self.color = int(self.np_random.integers(len(COLORS)))
        self.x = START_X
        self.stage = 0
        self.shape_drop_correct = False
        self.steps_in_trial = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        fixed = _parse_options(options)
        self._new_episode_state()
        self._new_object()
        # Draw both indices even when fixed, so options never shift the random stream.
        if "shape" in fixed:
            self.shape = fixed["shape"]
        if "color" in fixed:
            self.color = fixed["color"]
        self._needs_reset = False
        self._last_drop = None
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info(False)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise ResetNeeded("step() called before reset() or after the episode ended: call env.reset() first")
        action = _parse_action(action)
        self.steps_in_trial += 1
        if action != DROP:  # a move: the common step, kept short (benchmarks/env_speed.py)
            self.x = max(0, self.x - MOVE_PX) if action == LEFT else min(WIDTH, self.x + MOVE_PX)
            if self.render_mode == "human":
                self.render()
            return self._obs(), 0.0, False, False, self._info(False)

        # a drop: into the bin under the object
        terminated = trial_end = False
        drop_stage, drop_x, drop_bin = self.stage, self.x, bin_index(self.x)
        sorted_shape, sorted_color = self.shape, self.color
        if self.stage == 0:
            correct = drop_bin == self.shape
            reward = CORRECT_REWARD if correct else WRONG_REWARD
            self.shape_drop_correct = correct
            self.shape_correct += int(correct)
            self.stage = 1  # same object, same x, now on the color conveyor
        else:
            correct = drop_bin == self.color
            reward = CORRECT_REWARD if correct else WRONG_REWARD
            if correct and self.shape_drop_correct:
                reward += BOTH_CORRECT_BONUS
                self.both_correct += 1
            self.color_correct += int(correct)
            self.trial += 1
            trial_end = True
            if self.trial >= self.max_trials:
                terminated = True
                self._needs_reset = True
            else:
                self._new_object()
        self.score += reward
        if self.render_mode == "human":
            # what the drop animation shows: the object as it was before it left
            self._last_drop = {
                "stage": drop_stage,
                "x": drop_x,
                "bin": drop_bin,
                "shape": sorted_shape,
                "color": sorted_color,
                "correct": correct,
            }
            self.render()
            self._last_drop = None
        info = self._info(True, drop_stage, drop_bin, correct, sorted_shape, sorted_color, trial_end)
        return self._obs(), reward, terminated, False, info

    def _obs(self) -> np.ndarray:
        obs = _OBS_ROWS[self.stage, self.shape, self.color].copy()
        obs[9] = self.x / WIDTH
        return obs

    def _info(
        self,
        dropped: bool,
        drop_stage: int = -1,
        drop_bin: int = -1,
        correct: bool = False,
        sorted_shape: int = -1,
        sorted_color: int = -1,
        trial_end: bool = False,
    ) -> dict[str, Any]:
        # positional: this runs on every step, and keyword passing costs measurably here
        return {
            "stage": self.stage,
            "trial": self.trial,
            "shape": SHAPES[self.shape],
            "color": COLORS[self.color],
            "x": self.x,
            "score": self.score,
            "trials_done": self.trial,
            "shape_correct": self.shape_correct,
            "color_correct": self.color_correct,
            "both_correct": self.both_correct,
            "steps_in_trial": self.steps_in_trial,
            "dropped": dropped,
            "drop_stage": drop_stage,
            "drop_bin": drop_bin,
            "correct": bool(correct),
            "sorted_shape": sorted_shape,
            "sorted_color": sorted_color,
            "trial_end": trial_end,
        }

    # ----------------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                'render() called without a render_mode; make the env with render_mode="rgb_array" or "human"'
            )
            return None
        if self.render_mode == "human" and self.window_closed:
            return None
        if self._renderer is None:
            from shapesort.rendering import Renderer  # lazy: pygame only when drawing

            self._renderer = Renderer(human=self.render_mode == "human", fps=self.metadata["render_fps"])
        scene = self._scene()
        if self.render_mode == "rgb_array":
            return self._renderer.frame(scene)
        if not self._renderer.show(scene, drop=self._last_drop):
            self.window_closed = True
        return None

    def _scene(self) -> dict[str, Any]:
        drops = self.shape_correct + self.color_correct
        # Drops made so far: two per finished trial, plus the shape drop of the trial in
        # progress (stage 1). After the last trial the stage stays 1 but no trial is open.
        open_trial = self.trial < self.max_trials
        attempts = 2 * self.trial + (self.stage if open_trial else 0)
        return {
            "stage": self.stage,
            "trial": min(self.trial, self.max_trials - 1),
            "max_trials": self.max_trials,
            "shape": self.shape,
            "color": self.color,
            "x": self.x,
            "score": self.score,
            "accuracy": (drops / attempts) if attempts else None,
            "finished": self._needs_reset and self.trial >= self.max_trials,
        }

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
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _parse_action(action: Any) -> int:
    """Accept a Python or NumPy integer (or a 0-d integer array) in {0, 1, 2}."""
    # The common cases first, without the general checks (bool is not type int)
    if (type(action) is int or type(action) is np.int64) and 0 <= action <= 2:
        return int(action)
    value = action
    if isinstance(value, np.ndarray):
        if value.ndim != 0 and value.shape != (1,):
            raise InvalidAction(f"action must be one integer in {{0, 1, 2}}, got an array of shape {value.shape}")
        value = value.reshape(()).item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InvalidAction(
            f"action must be an integer in {{0, 1, 2}} (0 left, 1 right, 2 drop), "
            f"got {action!r} of type {type(action).__name__}"
        )
    value = int(value)
    if not 0 <= value <= 2:
        raise InvalidAction(f"action must be 0 (left), 1 (right) or 2 (drop), got {value}")
    return value


def _parse_options(options: Any) -> dict[str, int]:
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = set(options) - {"shape", "color"}
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; valid options are 'shape' and 'color'")
    fixed = {}
    for key, names in (("shape", SHAPES), ("color", COLORS)):
        if key not in options or options[key] is None:
            continue
        value = options[key]
        if isinstance(value, str):
            if value not in names:
                raise ValueError(f"options[{key!r}] must be one of {list(names)}, got {value!r}")
            fixed[key] = names.index(value)
        elif isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
            if not 0 <= int(value) < len(names):
                raise ValueError(f"options[{key!r}] index must be in 0..{len(names) - 1}, got {value}")
            fixed[key] = int(value)
        else:
            raise ValueError(f"options[{key!r}] must be a name from {list(names)} or an index, got {value!r}")
    return fixed
