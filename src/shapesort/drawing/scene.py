"""What a frame of the scene shows, as plain data: the env describes, the renderer draws.

Kept apart from :mod:`shapesort.drawing.rendering` so that the env never imports pygame: the
:class:`SceneView` imports it on the first frame.
"""

from __future__ import annotations

from typing import Any


class SceneView:
    """An env's pygame renderer, made on the first frame it draws."""

    def __init__(self) -> None:
        self.renderer: Any = None

    def __getstate__(self) -> dict[str, Any]:
        # A pickle or deep copy leaves the renderer behind (pygame's Surfaces and fonts cannot be
        # pickled); the copy makes its own on its first frame, from the env it is handed then.
        return {**self.__dict__, "renderer": None}

    def draw(self, env: Any) -> Any:
        """The frame of ``env``'s scene (rgb_array), or None after showing it in the window."""
        if self.renderer is None:
            from shapesort.drawing.rendering import Renderer  # lazy: pygame only when drawing

            self.renderer = Renderer(env.task, human=env.render_mode == "human", fps=env.metadata["render_fps"])
        scene = describe_scene(env)
        if env.render_mode == "rgb_array":
            return self.renderer.frame(scene)
        if not self.renderer.show(scene, drop=env.last_drop):
            env.window_closed = True
        return None

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def describe_scene(env: Any) -> dict[str, Any]:
    """The state of a :class:`~shapesort.env.ShapeSortEnv` that a frame draws: the stage, the
    object, the queue, the score so far (typed loosely: this module must not import the env)."""
    # Drops made so far: one a stage for each finished trial, plus the drops of the trial in
    # progress. After the last trial no trial is open, whatever the stage.
    open_trial = env.trial < env.max_trials
    attempts = env.level * env.trial + (env.stage if open_trial else 0)
    return {
        "stage": env.stage,
        "level": env.level,
        "trial": min(env.trial, env.max_trials - 1),
        "max_trials": env.max_trials,
        "values": list(env.values),
        "queue": [list(v) for v in env.upcoming],
        "x": env.x,
        "score": env.score,
        "accuracy": (sum(env.correct) / attempts) if attempts else None,
        "finished": env.needs_reset and env.trial >= env.max_trials,
    }
