"""Checks on what a user hands the env: actions, reset options and keyword arguments, each
failing with one line.

Kept apart from the dynamics in :mod:`shapesort.env`, which call these on every step.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

from shapesort.errors import EnvOptionError, InvalidAction
from shapesort.rules.spec import MAX_TRIALS
from shapesort.rules.task import SortTask, check_int, shown


def parse_action(action: Any) -> int:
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
        raise InvalidAction(f"action must be 0 (left), 1 (right) or 2 (drop), got {shown(value)}")
    return value


def parse_continuous_action(action: Any) -> tuple[float, bool]:
    """A ``Box(-1, 1, (2,))`` action as (move in [-1, 1], drop?); values outside the box are
    clipped to it, as Gymnasium's continuous control envs do, and NaN is refused."""
    try:
        value = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int past float64's range
        raise InvalidAction(f"action must be 2 numbers [move, drop] in [-1, 1], got {shown(action)}") from None
    if value.shape != (2,):
        raise InvalidAction(f"action must be 2 numbers [move, drop] in [-1, 1], got shape {value.shape}")
    if not np.isfinite(value).all():
        raise InvalidAction(f"action must be finite, got {value.tolist()}")
    move = min(1.0, max(-1.0, float(value[0])))
    return move, bool(value[1] > 0)


def parse_options(options: Any, task: SortTask) -> dict[str, int]:
    """Reset options: a value (a name or an index) for each attribute of the first object, and
    ``level``; returns the indices to fix."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise EnvOptionError(f"options must be a dict or None, got {type(options).__name__}")
    valid = [*task.attributes, "level"]
    unknown = set(options) - set(valid)
    if unknown:
        listed = ", ".join(sorted(map(shown, unknown)))  # by repr: keys of mixed types do not sort
        raise EnvOptionError(f"unknown reset option(s) {listed}; valid options are {', '.join(valid)}")
    fixed = {}
    if options.get("level") is not None:
        fixed["level"] = task.level(options["level"])
    for key in task.attributes:
        if key not in options or options[key] is None:
            continue
        names, value = task.values[key], options[key]
        if isinstance(value, str):
            if value not in names:
                raise EnvOptionError(f"options[{key!r}] must be one of {list(names)}, got {shown(value)}")
            fixed[key] = names.index(value)
        elif isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
            if not 0 <= int(value) < len(names):
                raise EnvOptionError(f"options[{key!r}] index must be in 0..{len(names) - 1}, got {shown(int(value))}")
            fixed[key] = int(value)
        else:
            raise EnvOptionError(f"options[{key!r}] must be a name from {list(names)} or an index, got {shown(value)}")
    return fixed


def check_trials(value: Any) -> int:
    """``max_trials``: an integer in ``1..MAX_TRIALS``."""
    return check_int("max_trials", value, 1, MAX_TRIALS)


def check_choice(name: str, value: Any, choices: Sequence[str | None]) -> Any:
    """``value`` if it is one of ``choices`` (strings, or None). Anything else is refused before
    it is compared: ``in`` on an array compares element-wise and raises a bare ValueError."""
    if (value is not None and not isinstance(value, str)) or value not in choices:
        raise EnvOptionError(f"{name} must be one of {', '.join(map(repr, choices))}, got {shown(value)}")
    return None if value is None else str(value)


def check_flag(name: str, value: Any) -> bool:
    """``value`` if it is a bool (Python's or NumPy's)."""
    if not isinstance(value, (bool, np.bool_)):
        raise EnvOptionError(f"{name} must be true or false, got {shown(value)}")
    return bool(value)
