"""The registered env ids, :func:`make_env`, and the time limit that ``gym.make`` applies to them.

One env class behind a family of ids, as MiniGrid registers its variants. Gymnasium 1.x has
no plugin entry points, so the package registers its ids on import; registering twice is
harmless.

The time limit follows the kwargs: 50 steps a stage a trial, ``SortTask.time_limit(max_trials)``.
A spec's ``max_episode_steps`` is one number fixed at registration, so the ids register none,
and instead an additional wrapper, :func:`family_time_limit`. Gymnasium's ``make``
(``gymnasium/envs/registration.py``) builds the env, adds the ``PassiveEnvChecker`` and
``OrderEnforcing``, then ``TimeLimit(max_episode_steps)`` when the call passes one, and only then
the spec's ``additional_wrappers``: so ``family_time_limit`` sees the env that the call built,
and adds the limit its kwargs imply where the call gave none. ``gym.make(id)`` is the same
``TimeLimit<OrderEnforcing<PassiveEnvChecker<ShapeSortEnv>>>`` stack as with a registered limit,
and ``env.spec.max_episode_steps`` is the limit applied.
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec, register, registry
from gymnasium.wrappers import TimeLimit

from shapesort.env import ShapeSortEnv
from shapesort.errors import ConfigError, EnvOptionError, one_line
from shapesort.rules.spec import DEFAULT_TRIALS, ENV_ID, ENV_IDS, VARIANTS
from shapesort.rules.task import task_of

__all__ = [
    "PLAY_OWN_ENV_KWARGS",
    "TRAIN_OWN_ENV_KWARGS",
    "check_env_kwargs",
    "ENV_ID",
    "ENV_IDS",
    "VARIANTS",
    "family_time_limit",
    "make_env",
    "register_envs",
    "shapesort_env",
    "task_of",
]

#: The wrapper every id registers: ``gym.make`` calls ``family_time_limit(env=env)`` last.
TIME_LIMIT_SPEC = WrapperSpec("FamilyTimeLimit", f"{__name__}:family_time_limit", {})


def register_envs() -> None:
    for env_id, kwargs in VARIANTS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="shapesort.env:ShapeSortEnv",
                kwargs=kwargs,
                max_episode_steps=None,  # family_time_limit applies the one the kwargs imply
                additional_wrappers=(TIME_LIMIT_SPEC,),
            )


def family_time_limit(env: gym.Env) -> gym.Env:
    """``env`` in a ``TimeLimit`` of ``task.time_limit(max_trials)`` steps (500 for v0), unless
    it already has one: ``gym.make(id, max_episode_steps=N)`` has applied N, which then rules."""
    layer: Any = env
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, TimeLimit):
            return env
        layer = layer.env
    inner = shapesort_env(env)
    return TimeLimit(env, max_episode_steps=inner.task.time_limit(inner.max_trials))


def make_env(
    env_id: str = ENV_ID, *, max_trials: int = DEFAULT_TRIALS, render_mode: str | None = None, **kwargs: Any
) -> gym.Env:
    """``gym.make`` of a shapesort id, which refuses other ids in one line. The time limit is
    ``gym.make``'s: 50 steps a stage a trial, or ``max_episode_steps``; other kwargs go to the env."""
    if env_id not in VARIANTS:
        raise EnvOptionError(f"unknown env id {env_id!r}; shapesort registers {', '.join(ENV_IDS)}")
    return gym.make(env_id, max_trials=max_trials, render_mode=render_mode, **kwargs)


def shapesort_env(env: gym.Env) -> ShapeSortEnv:
    """The :class:`ShapeSortEnv` inside ``env``'s wrappers (for its window and RNG state)."""
    inner = env.unwrapped
    if not isinstance(inner, ShapeSortEnv):
        raise TypeError(f"expected a ShapeSort env, got {type(inner).__name__}")
    return inner


#: Env kwargs that a training config sets through its own fields (kwarg: flag).
TRAIN_OWN_ENV_KWARGS = {"max_trials": "trials", "render_mode": "render", "level": "curriculum"}
#: Those that eval and play set through their own flags; the level is theirs to choose.
PLAY_OWN_ENV_KWARGS = {"max_trials": "trials", "render_mode": "render"}


def check_env_kwargs(env_id: str, env_kwargs: dict[str, Any], own: dict[str, str] = TRAIN_OWN_ENV_KWARGS) -> None:
    """Refuse kwargs that the env does not take, that a flag of the command sets (``own``), or
    values the env refuses, in one line with the env's own words."""
    for key, flag in own.items():
        if key in env_kwargs:
            raise ConfigError(f"env_kwargs: {key!r} is set by --{flag.replace('_', '-')}, not in env_kwargs")
    known = set(inspect.signature(ShapeSortEnv).parameters) - set(own)
    unknown = sorted(set(env_kwargs) - known)
    if unknown:
        raise ConfigError(f"env_kwargs: unknown keyword {unknown[0]!r}; the env takes {', '.join(sorted(known))}")
    try:
        ShapeSortEnv(**{**VARIANTS[env_id], **env_kwargs})
    except (ValueError, TypeError, OverflowError) as err:  # the env's own words, whatever the value's type
        raise ConfigError(f"env_kwargs for {env_id}: {one_line(err)}") from None
