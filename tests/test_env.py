import copy
import os
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env

import shapesort
from shapesort import COLORS, ENV_ID, SHAPES, ShapeSortEnv
from shapesort.errors import InvalidAction
from shapesort.registration import VARIANTS, make_env
from shapesort.rules.baselines import oracle_policy
from shapesort.rules.spec import DROP, LEFT, RIGHT, best_return, bin_index, time_limit


def move_to(env, obs, target_bin):
    """Step the object into ``target_bin``'s range; returns the last obs."""
    while bin_index(round(obs[9] * 800)) != target_bin:
        action = RIGHT if bin_index(round(obs[9] * 800)) < target_bin else LEFT
        obs, reward, terminated, truncated, _ = env.step(action)
        assert reward == 0 and not terminated and not truncated
    return obs


def test_check_env_passes_with_warnings_as_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # check_env wants the spec that gym.make attaches, to try the other render modes
        check_env(gym.make(ENV_ID).unwrapped)
        check_env(gym.make(ENV_ID, render_mode="rgb_array").unwrapped)


def test_registered_with_time_limit_and_registering_twice_is_harmless():
    # the spec fixes no number: its wrapper applies the limit of the kwargs gym.make is given
    assert gym.spec(ENV_ID).max_episode_steps is None
    assert gym.make(ENV_ID).spec.max_episode_steps == 500
    import importlib

    importlib.reload(shapesort)  # registers again
    assert gym.make(ENV_ID).spec.max_episode_steps == 500
    env = gym.make("shapesort:shapesort/ShapeSort-v0")
    assert isinstance(env.unwrapped, ShapeSortEnv)


def test_observation_layout():
    env = ShapeSortEnv()
    obs, info = env.reset(seed=3, options={"shape": "square", "color": "blue"})
    assert obs.dtype == np.float32 and obs.shape == (10,)
    expected = np.zeros(10, dtype=np.float32)
    expected[1 + 2] = 1  # square
    expected[5 + 2] = 1  # blue
    expected[9] = 0.5  # x = 400
    np.testing.assert_array_equal(obs, expected)
    assert info["shape"] == "square" and info["color"] == "blue" and info["stage"] == 0
    obs, *_ = env.step(LEFT)
    assert obs[9] == pytest.approx(380 / 800)


@pytest.mark.parametrize("shape", range(4))
@pytest.mark.parametrize("color", range(4))
def test_rewards_for_every_shape_and_color(shape, color):
    env = ShapeSortEnv(max_trials=1)
    obs, _ = env.reset(seed=0, options={"shape": shape, "color": color})
    # right shape, right color: 10 then 10 + 10
    obs = move_to(env, obs, shape)
    obs, r, term, trunc, info = env.step(DROP)
    assert (r, term, info["correct"], info["drop_bin"], info["stage"]) == (10, False, True, shape, 1)
    assert obs[0] == 1 and obs[9] == pytest.approx(info["x"] / 800)  # same x on the color conveyor
    obs = move_to(env, obs, color)
    obs, r, term, trunc, info = env.step(DROP)
    assert (r, term, trunc, info["correct"], info["trial_end"]) == (20, True, False, True, True)
    assert info["both_correct"] == 1

    # wrong shape, right color: -10 then 10 (no bonus)
    obs, _ = env.reset(options={"shape": shape, "color": color})
    obs = move_to(env, obs, (shape + 1) % 4)
    assert env.step(DROP)[1] == -10
    obs = move_to(env, env._obs(), color)
    assert env.step(DROP)[1] == 10

    # right shape, wrong color: 10 then -10
    obs, _ = env.reset(options={"shape": SHAPES[shape], "color": COLORS[color]})
    obs = move_to(env, obs, shape)
    assert env.step(DROP)[1] == 10
    move_to(env, env._obs(), (color + 2) % 4)
    _, r, _, _, info = env.step(DROP)
    assert r == -10 and info["both_correct"] == 0 and info["color_correct"] == 0


def test_bins_cover_200px_and_x_is_clamped():
    assert [bin_index(x) for x in (0, 199, 200, 399, 400, 599, 600, 799, 800)] == [0, 0, 1, 1, 2, 2, 3, 3, 3]
    env = ShapeSortEnv()
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(LEFT)
    assert obs[9] == 0.0
    for _ in range(60):
        obs, *_ = env.step(RIGHT)
    assert obs[9] == 1.0


def test_terminates_after_max_trials_with_best_return():
    env = ShapeSortEnv(max_trials=3)
    obs, _ = env.reset(seed=1)
    total, steps, terminated = 0.0, 0, False
    while not terminated:
        obs, r, terminated, truncated, info = env.step(int(oracle_policy(obs)[0]))
        total += r
        steps += 1
        assert not truncated
        assert env.observation_space.contains(obs)
    assert total == 90 and info["trials_done"] == 3 and info["score"] == 90
    with pytest.raises(ResetNeeded):
        env.step(LEFT)


def test_time_limit_truncates_a_policy_that_never_drops():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    for step in range(1, 501):
        _, r, terminated, truncated, _ = env.step(LEFT if step % 2 else RIGHT)
        assert r == 0 and not terminated
        if truncated:
            break
    assert step == 500 and truncated
    scaled = shapesort.make_env(max_trials=2)
    assert scaled.spec.max_episode_steps == 200 == time_limit(2)
    assert make_env is shapesort.make_env and shapesort.ENV_ID == ENV_ID


def test_same_seed_same_objects_and_reset_without_seed_continues_the_stream():
    def objects(seed, n=40):
        env = ShapeSortEnv(max_trials=1)
        seen = [env.reset(seed=seed)[1]["shape"]]
        seen += [env.reset()[1]["color"] for _ in range(n)]
        return seen

    assert objects(7) == objects(7)
    assert objects(7) != objects(8)
    env = ShapeSortEnv()
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5, options={"shape": 0})  # options do not shift the stream
    env.reset()
    c, _ = env.reset(seed=5)
    np.testing.assert_array_equal(a, c)
    assert b[1] == 1


@pytest.mark.parametrize(
    "action", [3, -1, 1.5, "x", float("nan"), np.array([0, 1]), np.zeros((2, 2)), None, True, np.float32(1.0)]
)
def test_invalid_actions_raise(action):
    env = ShapeSortEnv()
    env.reset(seed=0)
    with pytest.raises(InvalidAction, match="action"):
        env.step(action)


def test_numpy_actions_are_accepted():
    env = ShapeSortEnv()
    env.reset(seed=0)
    for action in (np.int64(1), np.array(0), np.array([2]), env.action_space.sample()):
        env.step(action)


def test_step_before_reset_raises():
    with pytest.raises(ResetNeeded, match="reset"):
        ShapeSortEnv().step(0)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"shape": "hexagon"}, "shape"),
        ({"color": 9}, "color"),
        ({"colour": "red"}, "unknown"),
        ({"shape": 1.5}, "shape"),
        ("circle", "dict"),
    ],
)
def test_bad_options_raise(options, message):
    with pytest.raises(ValueError, match=message):
        ShapeSortEnv().reset(seed=0, options=options)


def test_bad_constructor_arguments_raise():
    with pytest.raises(ValueError, match="render_mode"):
        ShapeSortEnv(render_mode="window")
    with pytest.raises(ValueError, match="max_trials"):
        ShapeSortEnv(max_trials=0)


def test_rgb_array_frame_shows_the_object_and_opens_no_window():
    import pygame

    env = ShapeSortEnv(render_mode="rgb_array")
    env.reset(seed=0, options={"shape": "circle", "color": "red"})
    frame = env.render()
    assert frame.shape == (600, 800, 3) and frame.dtype == np.uint8
    env.step(RIGHT)
    moved = env.render()
    assert np.abs(moved.astype(int) - frame.astype(int)).sum() > 0
    # red pixels of the object near x = 420 on the shape conveyor
    red = (moved[:, :, 0] > 200) & (moved[:, :, 1] < 80) & (moved[:, :, 2] < 80)
    ys, xs = np.nonzero(red[60:180])
    assert len(xs) > 100 and abs(xs.mean() - 420) < 5
    assert pygame.display.get_surface() is None  # no window
    env.close()
    env.close()  # twice is safe


def test_render_without_mode_warns_and_returns_none():
    env = ShapeSortEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_mode_runs_headless_and_closing_the_window_is_reported():
    import pygame

    env = ShapeSortEnv(render_mode="human")
    env.metadata = {**env.metadata, "render_fps": 1000}
    env.reset(seed=0)
    env.step(DROP)  # the drop animation
    assert pygame.display.get_surface() is not None and not env.window_closed
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    env.step(LEFT)
    assert env.window_closed
    env.step(RIGHT)  # stepping on after the window closed still works, without drawing
    env.close()
    env.close()


def test_human_mode_without_a_display_says_what_to_do():
    env = dict(os.environ)
    for key in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY"):
        env.pop(key, None)
    code = (
        "from shapesort import ShapeSortEnv\n"
        "from shapesort.errors import DisplayUnavailable\n"
        "try:\n    ShapeSortEnv(render_mode='human').reset(seed=0)\n"
        "except DisplayUnavailable as e:\n    print('UNAVAILABLE', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert "UNAVAILABLE" in out.stdout and "or render without a window" in out.stdout, out.stderr
    assert "--render" not in out.stdout  # no flag: train and play have no rgb_array mode


def test_env_module_does_not_import_torch_or_pygame():
    code = "import sys, shapesort.env; print('torch' in sys.modules, 'pygame' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["False", "False"], out.stderr


def test_best_return_is_30_a_trial():
    assert ShapeSortEnv().best_return == 150 == best_return()
    env = make_env(max_trials=3)
    assert env.unwrapped.best_return == 90 == best_return(3)


def test_rng_state_round_trip_replays_the_same_objects():
    env = make_env(max_trials=1)
    env.reset(seed=11)
    saved = env.unwrapped.get_rng_state()
    first = [env.reset()[1]["shape"] + env.reset()[1]["color"] for _ in range(30)]
    other = make_env(max_trials=1)
    other.reset(seed=99)
    other.unwrapped.set_rng_state(saved)
    assert [other.reset()[1]["shape"] + other.reset()[1]["color"] for _ in range(30)] == first
    # the state is a copy: drawing on after saving it does not change it
    env.unwrapped.set_rng_state(saved)
    assert [env.reset()[1]["shape"] + env.reset()[1]["color"] for _ in range(30)] == first


def test_invalid_action_is_also_gymnasiums_and_a_value_error():
    from gymnasium.error import InvalidAction as GymInvalidAction

    env = ShapeSortEnv()
    env.reset(seed=0)
    for kind in (GymInvalidAction, ValueError, shapesort.ShapeSortError):
        with pytest.raises(kind):
            env.step(7)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("env_id", [ENV_ID, "shapesort/ShapeSortPixels-v0"])
@pytest.mark.parametrize("wrapped", [False, True], ids=["class", "gym.make"])
def test_an_env_copies_and_pickles_after_rendering(how, env_id, wrapped):
    """The pygame renderer (its Surfaces cannot be pickled) stays behind; the copy makes its own on
    its first frame, and draws and steps as the original does."""
    env = (
        gym.make(env_id, render_mode="rgb_array")
        if wrapped
        else ShapeSortEnv(render_mode="rgb_array", **VARIANTS[env_id])
    )
    env.reset(seed=4)
    env.step(RIGHT)
    frame = env.render()
    twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    assert np.array_equal(twin.render(), frame)
    for action in [LEFT, DROP, RIGHT, RIGHT, DROP, DROP] * 4:
        (obs, *rest), (twin_obs, *twin_rest) = env.step(action), twin.step(action)
        assert np.array_equal(obs, twin_obs) and rest == twin_rest
        if rest[1] or rest[2]:
            env.reset()
            twin.reset()
    assert np.array_equal(twin.render(), env.render())
    env.close()
    twin.close()
