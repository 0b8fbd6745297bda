"""``shapesort-play``: sort objects yourself with the keyboard (the seed game's human mode).

Left/Right (or A/D) move the object, Space (or Down) drops it, R starts a new episode,
Esc or Q (or closing the window) quits with a summary. The CLI is :mod:`shapesort.cli.play`.
"""

from __future__ import annotations

import sys
from typing import IO, Any

from shapesort.errors import EnvOptionError
from shapesort.registration import make_env, shapesort_env
from shapesort.rules.spec import DEFAULT_TRIALS, DROP, ENV_ID, LEFT, RIGHT


def _key_actions() -> dict[int, int]:
    import pygame

    return {
        pygame.K_LEFT: LEFT,
        pygame.K_a: LEFT,
        pygame.K_RIGHT: RIGHT,
        pygame.K_d: RIGHT,
        pygame.K_SPACE: DROP,
        pygame.K_DOWN: DROP,
    }


def play(
    *,
    trials: int = DEFAULT_TRIALS,
    seed: int | None = None,
    max_episodes: int | None = None,
    out: IO[str] | None = None,
    env_id: str = ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
) -> list[float]:
    """Run the keyboard game until the player quits; returns each finished episode's return.

    Raises ``DisplayUnavailable`` when there is no display to open the window on.
    """
    out = out or sys.stdout
    env = make_env(env_id, max_trials=trials, render_mode="human", **(env_kwargs or {}))
    if shapesort_env(env).continuous:
        env.close()
        raise EnvOptionError(f"{env_id}: continuous actions cannot be played with keys; pick a discrete variant")
    returns: list[float] = []
    try:
        window = shapesort_env(env)
        obs, info = env.reset(seed=seed)  # opens the window (DisplayUnavailable without one)
        import pygame

        if window.window_closed:  # closed while the first frame was drawn
            return returns
        pygame.key.set_repeat(200, 60)  # hold an arrow to keep moving
        actions = _key_actions()
        quit_keys = (pygame.K_ESCAPE, pygame.K_q)
        episode_over = False
        print("Left/Right move, Space drops, R restarts, Esc quits.", file=out)
        while not window.window_closed:
            for event in pygame.event.get(pygame.KEYDOWN):
                if event.key in quit_keys:
                    return returns
                if event.key == pygame.K_r or (episode_over and event.key == pygame.K_SPACE):
                    obs, info = env.reset()
                    episode_over = False
                elif not episode_over and event.key in actions:
                    obs, reward, terminated, truncated, info = env.step(actions[event.key])
                    if terminated or truncated:
                        episode_over = True
                        returns.append(info["score"])
                        print(
                            f"episode {len(returns)}: score {info['score']:+.0f}, "
                            f"{info[window.task.success_key]}/{trials} trials fully right "
                            "(Space or R: play again, Esc: quit)",
                            file=out,
                        )
                        if max_episodes is not None and len(returns) >= max_episodes:
                            return returns
                if window.window_closed:
                    break
            env.render()  # keeps the window drawn and responsive between key presses
    finally:
        env.close()
    return returns
