"""shapesort: a family of Gymnasium sorting envs (the seed paper's two-stage game and its
variants), with a Double DQN and a SAC that solve them.

Importing the package registers every id of the family, ``shapesort/ShapeSort-v0`` first::

    import gymnasium as gym
    import shapesort  # noqa: F401  (registers the envs)
    env = gym.make("shapesort/ShapeSort-v0", render_mode="rgb_array")

``gym.make("shapesort:shapesort/ShapeSort-v0")`` imports the package for you. The env side
needs no torch: the learner's names (``TrainConfig``, ``train``, ``TrainResult``, ``evaluate``,
``load_policy``) are imported on first use.
"""

from __future__ import annotations

import importlib
import os as _os
import sys as _sys
import types as _types
from typing import Any

_os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no pygame banner on import

from shapesort.env import ShapeSortEnv  # noqa: E402
from shapesort.errors import ShapeSortError  # noqa: E402
from shapesort.registration import ENV_ID, make_env, register_envs  # noqa: E402
from shapesort.rules.spec import COLORS, SHAPES  # noqa: E402
from shapesort.vector import ShapeSortVectorEnv, make_vec  # noqa: E402

__version__ = "0.1.0"

register_envs()

_LAZY = {
    "TrainConfig": "shapesort.training.config",
    "train": "shapesort.train",
    "TrainResult": "shapesort.train",
    "evaluate": "shapesort.evaluate",
    "load_policy": "shapesort.evaluate",
}

__all__ = [
    "COLORS",
    "ENV_ID",
    "SHAPES",
    "ShapeSortEnv",
    "ShapeSortError",
    "ShapeSortVectorEnv",
    "__version__",
    "make_env",
    "make_vec",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    # PEP 562: the learner's names load torch only when asked for
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'shapesort' has no attribute {name!r}")


def __dir__() -> list[str]:
    # PEP 562 as well: dir() and help() list the lazy names before they are loaded
    return sorted({*globals(), *_LAZY})


class _Package(_types.ModuleType):
    """The package, whose ``train`` and ``evaluate`` stay the functions.

    The design card's ``shapesort/train.py`` and ``shapesort/evaluate.py`` share their names with
    the functions they define, and importing a submodule binds it on its package (the Python
    Language Reference, "5.4.2. Submodules"). Without this guard, ``from shapesort import train``
    would give the module once anything had imported ``shapesort.train``. The modules stay in
    ``sys.modules``: ``from shapesort.train import TrainResult`` works as usual.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _LAZY and isinstance(value, _types.ModuleType):
            return
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package
