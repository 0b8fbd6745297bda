"""The native vector env gives, sub-env by sub-env, exactly what Gymnasium's SyncVectorEnv of the
same id gives: observations, rewards, terminations, truncations and infos, over thousands of
random steps with autoresets, for every id and every autoreset mode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from shapesort import ShapeSortVectorEnv, make_vec
from shapesort.registration import ENV_IDS
from shapesort.vector import streams
from shapesort.vector.streams import BLOCK


def _actions(envs, rng: np.random.Generator) -> np.ndarray:
    """Random actions that drop often, so that trials and episodes end (and autoreset) often."""
    if envs.continuous:
        return np.stack([rng.uniform(-1.3, 1.3, envs.num_envs), rng.uniform(-1.6, 1.0, envs.num_envs)], axis=1)
    return rng.choice(3, size=envs.num_envs, p=[0.4, 0.4, 0.2])


def assert_same(ref, got, what: str) -> None:
    ref, got = np.asarray(ref), np.asarray(got)
    assert ref.shape == got.shape and np.array_equal(ref, got), what


def assert_same_infos(ref: dict, got: dict, what: str, sync=None) -> None:
    """``got`` equals SyncVectorEnv's ``ref`` key by key, dtypes included. SyncVectorEnv types
    each key as the first env's value: with continuous actions, x is a float from the reset on
    (were it an int after a reset, sync would cut every other env's float x to an int)."""
    assert set(ref) == set(got), (what, set(ref) ^ set(got))
    if sync is not None and got["x"].dtype == np.float64:
        assert all(isinstance(e.unwrapped.x, float) for e in sync.envs), what
    for key in ref:
        if key == "final_info":
            assert_same_infos(ref[key], got[key], f"{what} final_info")
        elif key == "final_obs":
            for i, (a, b) in enumerate(zip(ref[key], got[key])):
                assert (a is None) == (b is None) and (a is None or np.array_equal(a, b)), (what, key, i)
        else:
            assert ref[key].dtype == got[key].dtype, (what, key, ref[key].dtype, got[key].dtype)
            assert_same(ref[key], got[key], f"{what} {key}")


def play_both(env_id: str, n: int, steps: int, mode: str = "NextStep", seed: int = 3, **kwargs) -> int:
    """Step the sync and the native env side by side; returns how many episodes ended."""
    sync = gym.make_vec(env_id, n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": AutoresetMode(mode)},
                        **kwargs)  # fmt: skip
    native = gym.make_vec(env_id, n, autoreset_mode=mode, **kwargs)  # the default mode: the native env
    assert isinstance(native, ShapeSortVectorEnv)
    rng, ended = np.random.default_rng(seed), 0
    ref, got = sync.reset(seed=seed), native.reset(seed=seed)
    assert_same(ref[0], got[0], "reset obs")
    assert_same_infos(ref[1], got[1], "reset info", sync)
    for t in range(steps):
        actions = _actions(native, rng)
        ref, got = sync.step(actions), native.step(actions)
        for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
            assert_same(ref[k], got[k], f"{name} at step {t}")
        assert_same_infos(ref[4], got[4], f"info at step {t}", sync)
        ended += int(np.sum(ref[2] | ref[3]))
    sync.close()
    native.close()
    return ended


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_id_steps_as_sync_vector_env_does(env_id: str, mode: str) -> None:
    ended = play_both(env_id, n=3, steps=1200, mode=mode)
    assert ended >= 10  # the autoresets were exercised


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("shapesort/ShapeSortQueue-v0", {"max_trials": 2}),  # a queue longer than the episode
        ("shapesort/ShapeSortQueue-v0", {"queue": 4, "max_trials": 3, "attributes": ["shape", "size"]}),
        ("shapesort/ShapeSortPixels-v0", {"frame_size": 101, "attributes": ["shape", "color", "size", "texture"]}),
        ("shapesort/ShapeSortPixels-v0", {"n_bins": 6}),
        ("shapesort/ShapeSort-v0", {"max_episode_steps": 7}),  # truncations, often
        ("shapesort/ShapeSort-v0", {"max_steps": 5, "max_episode_steps": 8}),  # a TimeLimit past the env's own
        ("shapesort/ShapeSort-v0", {"max_steps": 8, "max_episode_steps": 5}),  # and one short of it
        ("shapesort/ShapeSortSize-v0", {"level": 2}),
        ("shapesort/ShapeSortContinuous-v0", {"max_trials": 1}),
        ("shapesort/ShapeSortTexture-v0", {"show_trial_right": True}),
        ("shapesort/ShapeSortContinuous-v0", {"show_trial_right": True, "n_bins": 3}),
    ],
)
def test_kwargs_step_as_sync_vector_env_does(env_id: str, kwargs: dict) -> None:
    play_both(env_id, n=3, steps=800, **kwargs)


@pytest.mark.parametrize("kwargs", [{"max_steps": 4}, {"max_steps": 9, "max_episode_steps": 3}])
def test_truncations_in_same_step_mode_step_as_sync_vector_env_does(kwargs: dict) -> None:
    """The final observation and info of an episode that the time limit ends."""
    assert play_both("shapesort/ShapeSort-v0", n=3, steps=300, mode="SameStep", **kwargs) >= 100


def test_async_sub_envs_truncate_where_the_native_env_does() -> None:
    """Each sub-env of gym.make_vec's "async" mode is gym.make's env in another process."""
    kwargs = {"max_trials": 1, "max_steps": 6, "max_episode_steps": 4}
    envs = {mode: gym.make_vec("shapesort/ShapeSort-v0", 2, vectorization_mode=mode, **kwargs)
            for mode in ("async", "vector_entry_point")}  # fmt: skip
    try:
        rng, truncations = np.random.default_rng(0), 0
        firsts = [env.reset(seed=1)[0] for env in envs.values()]
        assert np.array_equal(*firsts)
        for _ in range(60):
            actions = rng.integers(0, 2, 2)  # moves only: only the limit ends an episode
            (obs_a, _, _, trunc_a, _), (obs_n, _, _, trunc_n, _) = (env.step(actions) for env in envs.values())
            assert np.array_equal(obs_a, obs_n) and np.array_equal(trunc_a, trunc_n)
            truncations += int(trunc_n.sum())
        assert truncations == 2 * 12  # at every 4th step of the 5 a cycle (the fifth resets)
    finally:
        for env in envs.values():
            env.close()


@pytest.mark.parametrize("block", [BLOCK, 96])
def test_a_stream_past_its_block_draws_on_as_one_env(block: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each sub-env reads its draws ahead in blocks: past the first block it still matches. A
    short block refills every few dozen trials, the real one every few thousand."""
    monkeypatch.setattr(streams, "BLOCK", block)
    native = make_vec("shapesort/ShapeSort-v0", 2)
    assert native._streams.block.shape == (2, block)
    play_both("shapesort/ShapeSort-v0", n=2, steps=6000)  # about 2,000 draws a sub-env
    native.reset(seed=0)
    single = gym.make("shapesort/ShapeSort-v0")
    single.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3 * block):  # half the steps drop: a trial in 4 steps, its 2 draws; 1.5 blocks in all
        action = int(rng.choice([1, 2]))
        _, _, terminated, truncated, _ = single.step(action)
        native.step(np.array([action, 0]))
        if terminated or truncated:
            single.reset()
            native.step(np.array([0, 0]))  # the native env's autoreset step
    assert native.get_rng_state(0) == single.unwrapped.get_rng_state()


def test_disabled_autoreset_with_reset_masks_and_options() -> None:
    mode = AutoresetMode.DISABLED
    sync = gym.make_vec(
        "shapesort/ShapeSortSize-v0", 4, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}
    )
    native = make_vec("shapesort/ShapeSortSize-v0", 4, autoreset_mode=mode)
    seeds, options = [5, 11, 7, 8], {"shape": "cross", "level": 2}
    ref, got = sync.reset(seed=seeds, options=dict(options)), native.reset(seed=seeds, options=dict(options))
    assert_same(ref[0], got[0], "reset obs")
    assert_same_infos(ref[1], got[1], "reset info")
    rng, resets = np.random.default_rng(1), 0
    for t in range(2000):
        actions = _actions(native, rng)
        ref, got = sync.step(actions), native.step(actions)
        for k in range(4):
            assert_same(ref[k], got[k], f"{k} at step {t}")
        assert_same_infos(ref[4], got[4], f"info at step {t}")
        done = ref[2] | ref[3]
        if done.any():  # reset the ended ones, each time at another level
            options = {"reset_mask": done.copy(), "level": 1 + t % 3}
            ref, got = sync.reset(options=dict(options)), native.reset(options=dict(options))
            assert_same(ref[0], got[0], "masked reset obs")
            assert_same_infos(ref[1], got[1], "masked reset info")
            resets += 1
    assert resets >= 20
    for i in range(4):  # each stream is where the single env's is
        assert native.get_rng_state(i) == sync.envs[i].unwrapped.get_rng_state()


def test_a_stream_restored_from_a_single_envs_state_draws_on_as_it_does() -> None:
    single = gym.make("shapesort/ShapeSortTexture-v0")
    single.reset(seed=4)
    for _ in range(15):  # three trials and some of a fourth: draws made
        single.step(2)
    native = make_vec("shapesort/ShapeSortTexture-v0", 3)
    native.reset(seed=0)
    native.set_rng_state(1, single.unwrapped.get_rng_state())
    obs = native.reset(options={"reset_mask": np.array([False, True, False])})[0]
    assert np.array_equal(obs[1], single.reset()[0])
    assert np.array_equal(native.step(np.zeros(3, dtype=np.int64))[0][1], single.step(0)[0])
    assert native.get_rng_state(1) == single.unwrapped.get_rng_state()


def _walk_to_the_walls(envs: int, left: int, right: int, continuous: bool) -> list:
    """Every env moves ``left`` steps left, ``right`` steps right, then drops: from x = 400 past
    both walls, so the sprite is drawn at the first and the last column."""
    moves = [0] * left + [1] * right + [2]
    if continuous:
        return [np.tile([[-1.0, -1.0], [1.0, -1.0], [0.0, 1.0]][m], (envs, 1)) for m in moves]
    return [np.full(envs, m) for m in moves]


@pytest.mark.parametrize("kwargs", [{}, {"continuous": True}, {"frame_size": 97, "n_bins": 6}])
def test_pixel_frames_from_prebuilt_bands_match_sync_out_to_both_walls(kwargs: dict) -> None:
    """The frames come from prebuilt sprite bands (``PixelObservations.bands``) where they fit in
    ``BAND_TABLE_BYTES``, and are scattered where they do not (four attributes' objects): both
    paint what the single env paints, at every column the sprite can reach."""
    pixels = "shapesort/ShapeSortPixels-v0"
    assert make_vec(pixels, 1, **kwargs)._frames.bands is not None
    assert make_vec(pixels, 1, attributes=["shape", "color", "size", "texture"])._frames.bands is None
    sync = gym.make_vec(pixels, 2, vectorization_mode="sync", **kwargs)
    native = make_vec(pixels, 2, **kwargs)
    assert_same(sync.reset(seed=1)[0], native.reset(seed=1)[0], "reset frames")
    for t, actions in enumerate(_walk_to_the_walls(2, 25, 45, "continuous" in kwargs)):
        ref, got = sync.step(actions), native.step(actions)
        assert_same(ref[0], got[0], f"frames at step {t}")
        assert_same(ref[4]["x"], got[4]["x"].astype(ref[4]["x"].dtype), f"x at step {t}")
    assert set(native.step(actions)[4]["x"].tolist()) == {400}  # a second drop ends both trials: x is back at 400


def test_an_autoresetting_sub_envs_action_is_ignored_whatever_it_is() -> None:
    """In NEXT_STEP mode the step that resets an ended sub-env ignores its action, as
    SyncVectorEnv does: even one out of range is no error there."""
    sync = gym.make_vec("shapesort/ShapeSort-v0", 2, vectorization_mode="sync", max_episode_steps=1)
    native = make_vec("shapesort/ShapeSort-v0", 2, max_episode_steps=1)
    sync.reset(seed=0), native.reset(seed=0)
    ref, got = sync.step(np.array([0, 1])), native.step(np.array([0, 1]))
    assert ref[3].all() and got[3].all()  # both truncated at once
    for bad in (np.array([7, -5]), np.array([3, 2**40])):
        ref, got = sync.step(bad), native.step(bad)
        for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
            assert_same(ref[k], got[k], name)
        assert_same_infos(ref[4], got[4], "info")
        sync.step(np.array([0, 0])), native.step(np.array([0, 0]))  # truncated again: the next step resets


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("env_id", ["shapesort/ShapeSort-v0", "shapesort/ShapeSortQueue-v0"])
def test_a_copy_goes_on_exactly_as_the_env_it_was_made_from(env_id, how):
    # the state's rows are views of one block; a copy used to give each its own array, so that
    # a reset no longer zeroed them and a step no longer counted the time limit
    import copy
    import pickle

    envs = make_vec(env_id, 8, max_trials=2, max_steps=30)
    envs.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(5):
        envs.step(_actions(envs, rng))
    twin = copy.deepcopy(envs) if how == "deepcopy" else pickle.loads(pickle.dumps(envs))
    truncations = 0
    for t in range(300):
        actions = _actions(envs, rng)
        ref, got = envs.step(actions), twin.step(actions)
        for i, name in enumerate(("obs", "rewards", "terminated", "truncated")):
            assert_same(ref[i], got[i], f"step {t} {name}")
        assert_same_infos(ref[4], got[4], f"step {t} infos")
        truncations += int(ref[3].sum())
    assert truncations > 0  # the time limit was reached, and counted alike
