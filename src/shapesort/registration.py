"""The registered env ids and :func:`make_env`.

One env class behind a family of ids, as MiniGrid registers its variants. Gymnasium 1.x has
no plugin entry points, so the package registers its ids on import; registering twice is
harmless.

Each id registers :class:`~shapesort.vector.ShapeSortVectorEnv` as its ``vector_entry_point``,
so ``gym.make_vec(id, n)`` builds the native vector env, as for CartPole. The time limit follows
the kwargs (50 steps a stage a trial, ``SortTask.time_limit(max_trials)``), and a spec's
``max_episode_steps`` is one number fixed at registration; so the env applies its limit itself,
as MiniGrid's envs do, and the ids register none. (A wrapper in the spec's
``additional_wrappers`` could apply it instead, but Gymnasium's ``make_vec`` refuses a vector
entry point beside one.) ``env.spec.max_episode_steps`` still says the limit, unless a
``max_episode_steps`` past it was given to ``gym.make``, whose ``TimeLimit`` writes its own.
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import register, registry

from shapesort.env import ShapeSortEnv
from shapesort.errors import ConfigError, EnvOptionError, one_line
from shapesort.rules.spec import DEFAULT_TRIALS, ENV_ID, ENV_IDS, VARIANTS
from shapesort.rules.task import task_of

__all__ = [
    "KEYBOARD_OWN_ENV_KWARGS",
    "PLAY_OWN_ENV_KWARGS",
    "TRAIN_OWN_ENV_KWARGS",
    "check_env_kwargs",
    "ENV_ID",
    "ENV_IDS",
    "VARIANTS",
    "make_env",
    "register_envs",
    "shapesort_env",
    "task_of",
]


def register_envs() -> None:
    for env_id, kwargs in VARIANTS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="shapesort.env:ShapeSortEnv",
                vector_entry_point="shapesort.vector.env:ShapeSortVectorEnv",
                kwargs=kwargs,
                max_episode_steps=None,  # the env's own limit follows its kwargs
            )


def make_env(
    env_id: str = ENV_ID, *, max_trials: int = DEFAULT_TRIALS, render_mode: str | None = None, **kwargs: Any
) -> gym.Env:
    """``gym.make`` of a shapesort id, which refuses other ids in one line. The time limit is the
    env's: 50 steps a stage a trial, or ``max_steps``; other kwargs go to ``gym.make``."""
    if env_id not in VARIANTS:
        raise EnvOptionError(f"unknown env id {env_id!r}; shapesort registers {', '.join(ENV_IDS)}")
    return gym.make(env_id, max_trials=max_trials, render_mode=render_mode, **kwargs)


def shapesort_env(env: gym.Env) -> ShapeSortEnv:
    """The :class:`ShapeSortEnv` inside ``env``'s wrappers (for its window and RNG state)."""
    inner = env.unwrapped
    if not isinstance(inner, ShapeSortEnv):
        raise TypeError(f"expected a ShapeSort env, got {type(inner).__name__}")
    return inner


#: Env kwargs that a command sets itself, each with why: a training config through its own
#: fields, and the time limit stays the family's, which the greedy trial table's scores assume.
TRAIN_OWN_ENV_KWARGS: dict[str, str] = {
    "max_trials": "is set by --trials, not in env_kwargs",
    "render_mode": "is set by --render, not in env_kwargs",
    "level": "is set by --curriculum, not in env_kwargs",
    "max_steps": "cannot be set: training keeps the family's time limit, which its scores assume",
}
#: Those that eval sets through its own flags, as training does; the level is theirs to choose.
PLAY_OWN_ENV_KWARGS: dict[str, str] = {key: TRAIN_OWN_ENV_KWARGS[key] for key in ("max_trials", "render_mode")}
#: Those of shapesort-play, which always opens a window.
KEYBOARD_OWN_ENV_KWARGS: dict[str, str] = {**PLAY_OWN_ENV_KWARGS, "render_mode": "is 'human': the game opens a window"}


def check_env_kwargs(env_id: str, env_kwargs: dict[str, Any], own: dict[str, str] = TRAIN_OWN_ENV_KWARGS) -> None:
    """Refuse kwargs that the env does not take, that the command sets itself (``own``: each
    with why), or values the env refuses, in one line with the env's own words."""
    for key, why in own.items():
        if key in env_kwargs:
            raise ConfigError(f"env_kwargs: {key!r} {why}")
    known = set(inspect.signature(ShapeSortEnv).parameters) - set(own)
    unknown = sorted(set(env_kwargs) - known)
    if unknown:
        raise ConfigError(f"env_kwargs: unknown keyword {unknown[0]!r}; the env takes {', '.join(sorted(known))}")
    try:
        ShapeSortEnv(**{**VARIANTS[env_id], **env_kwargs})
    except (ValueError, TypeError, OverflowError) as err:  # the env's own words, whatever the value's type
        raise ConfigError(f"env_kwargs for {env_id}: {one_line(err)}") from None
