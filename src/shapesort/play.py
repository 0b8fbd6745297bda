"""``shapesort-play``: sort objects yourself with the keyboard (the seed game's human mode).

Left/Right (or A/D) move the object, Space (or Down) drops it, R starts a new episode,
Esc or Q (or closing the window) quits with a summary.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from shapesort import make_env
from shapesort._cli import positive_int
from shapesort.env import DROP, LEFT, RIGHT, DisplayUnavailable


def _key_actions():
    import pygame

    return {
        pygame.K_LEFT: LEFT, pygame.K_a: LEFT,
        pygame.K_RIGHT: RIGHT, pygame.K_d: RIGHT,
        pygame.K_SPACE: DROP, pygame.K_DOWN: DROP,
    }


def play(*, trials: int = 5, seed: int | None = None, max_episodes: int | None = None,
         out=None) -> list[float]:
    """Run the keyboard game until the player quits; returns each finished episode's return."""
    out = out or sys.stdout
    env = make_env(max_trials=trials, render_mode="human")
    returns: list[float] = []
    try:
        obs, info = env.reset(seed=seed)  # opens the window (DisplayUnavailable without one)
        import pygame

        if env.unwrapped.window_closed:  # closed while the first frame was drawn
            return returns
        pygame.key.set_repeat(200, 60)  # hold an arrow to keep moving
        actions = _key_actions()
        quit_keys = (pygame.K_ESCAPE, pygame.K_q)
        episode_over = False
        print("Left/Right move, Space drops, R restarts, Esc quits.", file=out)
        while not env.unwrapped.window_closed:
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
                        print(f"episode {len(returns)}: score {info['score']:+.0f}, "
                              f"{info['both_correct']}/{trials} trials fully right "
                              "(Space or R: play again, Esc: quit)", file=out)
                        if max_episodes is not None and len(returns) >= max_episodes:
                            return returns
                if env.unwrapped.window_closed:
                    break
            env.render()  # keeps the window drawn and responsive between key presses
    finally:
        env.close()
    return returns


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="shapesort-play", description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=positive_int, default=5, help="trials per episode (default: 5)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the object stream (default: random)")
    args = parser.parse_args(argv)
    try:
        returns = play(trials=args.trials, seed=args.seed)
    except DisplayUnavailable as err:
        print(f"shapesort-play: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        returns = []
    if returns:
        mean = sum(returns) / len(returns)
        print(f"played {len(returns)} episode(s), mean score {mean:+.1f} of {30 * args.trials}")
    else:
        print("no episode finished")
    return 0


if __name__ == "__main__":
    sys.exit(main())
