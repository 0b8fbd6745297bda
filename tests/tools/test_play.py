"""Keyboard play (``shapesort.tools.play.play``), on SDL's dummy display."""

import pygame
import pytest

import shapesort.drawing.rendering as rendering
from shapesort.tools.play import play


@pytest.fixture(autouse=True)
def fast_frames(monkeypatch):
    monkeypatch.setattr(rendering, "DROP_FRAMES", 1)


def post_keys(*keys):
    pygame.display.init()  # the event queue needs the video system
    for key in keys:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key))


def test_keyboard_play_scores_an_episode(capsys):
    # one trial: three lefts put x at 340 (triangle bin 1), drop; drop again at 340 (green)
    post_keys(pygame.K_LEFT, pygame.K_LEFT, pygame.K_LEFT, pygame.K_SPACE, pygame.K_SPACE)
    returns = play(trials=1, seed=0, max_episodes=1)
    assert len(returns) == 1 and returns[0] in (-20, 0, 30)
    assert "score" in capsys.readouterr().out


def test_play_writes_to_the_stream_it_is_given(capsys):
    import io

    out = io.StringIO()
    post_keys(pygame.K_LEFT, pygame.K_SPACE, pygame.K_SPACE)
    assert len(play(trials=1, seed=0, max_episodes=1, out=out)) == 1
    assert "score" in out.getvalue() and capsys.readouterr().out == ""


def test_escape_quits():
    post_keys(pygame.K_ESCAPE)
    assert play(trials=1, seed=0) == []


def test_closing_the_window_ends_play():
    pygame.display.init()
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    assert play(trials=2, seed=1) == []


def test_every_discrete_variant_plays_with_the_same_keys(capsys):
    from shapesort.cli.play import DISCRETE_IDS

    assert "shapesort/ShapeSortContinuous-v1" not in DISCRETE_IDS and len(DISCRETE_IDS) == 6
    for env_id in DISCRETE_IDS:
        post_keys(pygame.K_SPACE, pygame.K_SPACE, pygame.K_SPACE, pygame.K_SPACE)  # one drop per stage
        returns = play(trials=1, seed=0, max_episodes=1, env_id=env_id)
        assert len(returns) == 1, env_id
    assert "trials fully right" in capsys.readouterr().out


def test_the_continuous_variant_is_refused_in_one_line():
    from shapesort.errors import EnvOptionError

    with pytest.raises(EnvOptionError, match="continuous actions cannot be played with keys"):
        play(env_id="shapesort/ShapeSortContinuous-v0")
