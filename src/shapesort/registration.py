"""The registered env ids, and :func:`make_env`, the ``gym.make`` whose time limit follows the trials.

One env class behind a family of ids, as MiniGrid registers its variants. Gymnasium 1.x has
no plugin entry points, so the package registers its ids on import; registering twice is
harmless.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import register, registry

from shapesort.env import ShapeSortEnv
from shapesort.errors import EnvOptionError
from shapesort.rules.spec import DEFAULT_TRIALS, ENV_ID, ENV_IDS, VARIANTS
from shapesort.rules.task import task_of

__all__ = ["ENV_ID", "ENV_IDS", "VARIANTS", "make_env", "register_envs", "shapesort_env", "task_of"]


def register_envs() -> None:
    for env_id, kwargs in VARIANTS.items():
        if env_id not in registry:
            # 50 steps a stage a trial at the default 5 trials; make_env keeps that for other counts
            limit = task_of(env_id).time_limit(DEFAULT_TRIALS)
            register(id=env_id, entry_point="shapesort.env:ShapeSortEnv", max_episode_steps=limit, kwargs=kwargs)


def make_env(
    env_id: str = ENV_ID, *, max_trials: int = DEFAULT_TRIALS, render_mode: str | None = None, **kwargs: Any
) -> gym.Env:
    """``gym.make`` of a shapesort id whose time limit scales with ``max_trials`` (50 steps a
    stage a trial); other kwargs go to the env."""
    if env_id not in VARIANTS:
        raise EnvOptionError(f"unknown env id {env_id!r}; shapesort registers {', '.join(ENV_IDS)}")
    wrapper_kwargs = {k: kwargs.pop(k) for k in ("max_episode_steps", "disable_env_checker") if k in kwargs}
    wrapper_kwargs.setdefault("max_episode_steps", task_of(env_id, kwargs).time_limit(max_trials))
    return gym.make(env_id, max_trials=max_trials, render_mode=render_mode, **kwargs, **wrapper_kwargs)


def shapesort_env(env: gym.Env) -> ShapeSortEnv:
    """The :class:`ShapeSortEnv` inside ``env``'s wrappers (for its window and RNG state)."""
    inner = env.unwrapped
    if not isinstance(inner, ShapeSortEnv):
        raise TypeError(f"expected a ShapeSort env, got {type(inner).__name__}")
    return inner
