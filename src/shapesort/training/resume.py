"""What a resumed run keeps: the checkpoint's config, with the fields the user set now on top.

A learner field (``fixed``) always comes from the checkpoint, and a flag that changes one is
refused; a gamma, a fourier, a buffer size or the learner (``algo``) compares as the value it
resolves to for the checkpoint's env.
"""

from __future__ import annotations

from typing import Any

from shapesort.errors import CheckpointError, ConfigError, TrainingError, one_line
from shapesort.rules.task import task_of
from shapesort.training.auto_values import RESOLVED, auto_buffer_size, resolve_auto
from shapesort.training.config import BEFORE_THE_FIELD, FIXED_ON_RESUME, TrainConfig, env_settings, learner_for


def _same_learner_value(name: str, saved_cfg: dict[str, Any], config: TrainConfig) -> bool:
    """Whether ``config`` keeps the checkpoint's value of a learner field. A gamma or a fourier
    compares as the value it resolves to, so that ``--gamma 0.9`` resumes a v0 run saved with
    ``auto``, and the default's ``auto`` a v0 run saved with 4 frequencies; so does a buffer
    size (``--buffer-size 200000`` resumes a vector run saved with ``auto``)."""
    saved, now = saved_cfg.get(name), getattr(config, name)
    if (name not in RESOLVED and name not in ("buffer_size", "algo")) or saved == now:
        return bool(saved == now)
    env, env_kwargs = saved_cfg.get("env", config.env), saved_cfg.get("env_kwargs", config.env_kwargs)
    try:
        kwargs = env_settings(env, env_kwargs)
        if name == "algo":  # 'auto' is the learner that the run's env takes
            return {saved, now} <= {learner_for(kwargs), "auto"}
        if name == "buffer_size":  # 'auto' is a number for the run's observation: a vector's or a frame's
            frames = kwargs.get("obs_type") == "pixels"
            return bool(_buffer_size(saved, frames) == _buffer_size(now, frames))
        task = task_of(env, env_kwargs)
        return bool(resolve_auto(name, saved, task) == resolve_auto(name, now, task))
    except (TypeError, ValueError, ConfigError):  # an old or damaged config: a change, as before
        return False


def _buffer_size(value: Any, frames: bool) -> int:
    return auto_buffer_size(frames) if value == "auto" else int(value)


def resumed_config(saved_cfg: dict[str, Any], config: TrainConfig, explicit: set[str]) -> TrainConfig:
    """The checkpoint's config, with the fields that the user set now on top.

    The learner's fields (``fixed``) always come from the checkpoint, and a flag that changes
    one is refused. Every other field comes from the checkpoint too unless the user set it, so
    that a resumed paper-preset run keeps its ``stop_at_return=None`` and ``episodes``.
    """
    saved_cfg = {**BEFORE_THE_FIELD, **saved_cfg}
    clashes = [
        f"--{name.replace('_', '-')} {getattr(config, name)} (checkpoint: {saved_cfg.get(name)})"
        for name in FIXED_ON_RESUME
        if name in explicit and not _same_learner_value(name, saved_cfg, config)
    ]
    if clashes:
        raise TrainingError(
            "the checkpoint was trained with other settings: "
            + ", ".join(clashes)
            + "; drop these flags to resume, or pass --fresh to start over"
        )
    here = {"checkpoint_dir", "fresh"}  # where the run is now, and how it was started
    kept = {k: v for k, v in saved_cfg.items() if k in FIXED_ON_RESUME or (k not in explicit and k not in here)}
    merged = {**config.to_dict(), **kept}
    try:
        return TrainConfig(**merged)
    except (TypeError, ConfigError) as err:
        raise CheckpointError(
            f"{config.checkpoint_dir}/checkpoint.pt: holds an unusable config ({one_line(err)})"
        ) from None
