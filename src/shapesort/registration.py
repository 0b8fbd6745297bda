"""The registered env ids, and :func:`make_env`, the ``gym.make`` whose time limit follows the trials.

Gymnasium 1.x has no plugin entry points, so the package registers its ids on import (as
MiniGrid does); registering twice is harmless.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import register, registry

from shapesort.env import ShapeSortEnv
from shapesort.spec import DEFAULT_TRIALS, time_limit

ENV_ID = "shapesort/ShapeSort-v0"


def register_envs() -> None:
    if ENV_ID not in registry:
        # 100 steps a trial at the default 5 trials; make_env keeps that ratio for other counts
        register(id=ENV_ID, entry_point="shapesort.env:ShapeSortEnv", max_episode_steps=time_limit(DEFAULT_TRIALS))


def make_env(*, max_trials: int = DEFAULT_TRIALS, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """``gym.make`` of ShapeSort-v0 whose time limit scales with ``max_trials`` (100 steps a trial)."""
    kwargs.setdefault("max_episode_steps", time_limit(max_trials))
    return gym.make(ENV_ID, max_trials=max_trials, render_mode=render_mode, **kwargs)


def shapesort_env(env: gym.Env) -> ShapeSortEnv:
    """The :class:`ShapeSortEnv` inside ``env``'s wrappers (for its window and RNG state)."""
    inner = env.unwrapped
    if not isinstance(inner, ShapeSortEnv):
        raise TypeError(f"expected a ShapeSort env, got {type(inner).__name__}")
    return inner
