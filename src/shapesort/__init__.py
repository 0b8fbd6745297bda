"""shapesort: a two-stage sorting Gymnasium environment and a Double DQN that solves it.

Importing the package registers ``shapesort/ShapeSort-v0`` (Gymnasium 1.x has no plugin
entry points, so registration happens here, and doing it twice is harmless)::

    import gymnasium as gym
    import shapesort  # noqa: F401  (registers the env)
    env = gym.make("shapesort/ShapeSort-v0", render_mode="rgb_array")

``gym.make("shapesort:shapesort/ShapeSort-v0")`` imports the package for you.
"""

import os as _os

_os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no pygame banner on import

from gymnasium.envs.registration import register as _register, registry as _registry  # noqa: E402

from shapesort.env import COLORS, SHAPES, STEPS_PER_TRIAL_LIMIT, ShapeSortEnv  # noqa: E402

__version__ = "0.1.0"
ENV_ID = "shapesort/ShapeSort-v0"

if ENV_ID not in _registry:
    _register(
        id=ENV_ID,
        entry_point="shapesort.env:ShapeSortEnv",
        # 100 steps per trial at the default 5 trials; pass max_episode_steps to gym.make
        # along with max_trials to keep that ratio.
        max_episode_steps=STEPS_PER_TRIAL_LIMIT * 5,
    )

__all__ = ["ENV_ID", "COLORS", "SHAPES", "ShapeSortEnv", "__version__", "make_env"]


def make_env(*, max_trials: int = 5, render_mode: str | None = None, **kwargs):
    """``gym.make`` of ShapeSort-v0 whose time limit scales with ``max_trials`` (100 steps a trial)."""
    import gymnasium as gym

    kwargs.setdefault("max_episode_steps", STEPS_PER_TRIAL_LIMIT * max_trials)
    return gym.make(ENV_ID, max_trials=max_trials, render_mode=render_mode, **kwargs)
