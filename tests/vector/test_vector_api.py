"""The native vector env's contract: Gymnasium's VectorEnv API, its own time limit, one-line
errors, Gymnasium's vector wrappers on top, and no torch."""

from __future__ import annotations

import platform
import re
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers.vector import NormalizeObservation, RecordEpisodeStatistics

import shapesort
from conftest import modules_loaded_by
from shapesort import ShapeSortVectorEnv, make_vec
from shapesort.errors import EnvOptionError, InvalidAction, ShapeSortError
from shapesort.registration import ENV_IDS


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spaces_metadata_and_batches(env_id: str) -> None:
    envs, single = make_vec(env_id, 5), gym.make(env_id)
    assert envs.num_envs == 5
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space == gym.vector.utils.batch_space(single.observation_space, 5)
    assert envs.action_space == gym.vector.utils.batch_space(single.action_space, 5)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (5, *single.observation_space.shape) and obs.dtype == single.observation_space.dtype
    assert all(envs.single_observation_space.contains(o) for o in obs)
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert rewards.dtype == np.float64 and terminated.dtype == truncated.dtype == np.bool_
    keys = [k for k in infos if not k.startswith("_")]
    assert keys == list(single.reset(seed=0)[1])  # every key of the single env, in its order
    assert all(infos[f"_{k}"].all() for k in keys)
    infos["_x"][0] = False  # each mask is its own, writable, as SyncVectorEnv's are
    assert infos["_stage"][0] and infos["_x"].flags.writeable


def test_it_owns_its_time_limit_and_a_truncation_is_not_a_termination() -> None:
    envs = make_vec("shapesort/ShapeSort-v0", 3)  # never drops: only the limit ends an episode
    assert envs.max_episode_steps == 500
    envs.reset(seed=0)
    for _ in range(499):
        assert not envs.step(np.zeros(3, dtype=np.int64))[3].any()
    _, _, terminated, truncated, _ = envs.step(np.zeros(3, dtype=np.int64))
    assert truncated.all() and not terminated.any()
    assert make_vec("shapesort/ShapeSortSize-v0", 2, max_trials=2).max_episode_steps == 300
    assert make_vec("shapesort/ShapeSort-v0", 2, max_episode_steps=9).max_episode_steps == 9
    # -1 keeps the family's limit, as gym.make(id, max_episode_steps=-1) does
    assert make_vec("shapesort/ShapeSort-v0", 2, max_episode_steps=-1).max_episode_steps == 500
    assert gym.make("shapesort/ShapeSort-v0", max_episode_steps=-1).spec.max_episode_steps == 500


def test_same_step_autoreset_gives_the_final_observation_and_info() -> None:
    envs = make_vec("shapesort/ShapeSort-v0", 2, autoreset_mode="SameStep", max_trials=1)
    envs.reset(seed=0, options={"shape": "circle", "color": "red"})
    # env 0: a red circle, bin 0 both times: 11 moves left (x 400 -> 180), drop, drop
    for _ in range(11):
        envs.step(np.array([0, 1]))
    envs.step(np.array([2, 1]))
    obs, rewards, terminated, _, infos = envs.step(np.array([2, 1]))
    assert terminated.tolist() == [True, False] and rewards[0] == 20.0  # right, and the bonus
    assert infos["_final_obs"].tolist() == [True, False] and infos["final_obs"][1] is None
    assert infos["final_info"]["score"][0] == 30.0 and infos["final_info"]["_score"].tolist() == [True, False]
    assert infos["score"][0] == 0.0 and infos["x"][0] == 400  # already the next episode's start
    assert obs[0][9] == 0.5 and infos["final_obs"][0][9] == 180 / 800


def test_gymnasiums_vector_wrappers_run_on_it() -> None:
    envs = RecordEpisodeStatistics(make_vec("shapesort/ShapeSort-v0", 4, max_episode_steps=20))
    envs.reset(seed=0)
    totals, seen = np.zeros(4), 0
    for _ in range(60):
        _, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
        totals += rewards
        done = terminated | truncated
        if "episode" in infos:
            assert np.allclose(infos["episode"]["r"][done], totals[done])
            assert ((infos["episode"]["l"][done] >= 1) & (infos["episode"]["l"][done] <= 20)).all()
            seen += int(done.sum())
        totals[done] = 0.0
    assert seen >= 8
    normalized = NormalizeObservation(make_vec("shapesort/ShapeSort-v0", 8))
    obs, _ = normalized.reset(seed=0)
    for _ in range(50):
        obs = normalized.step(normalized.action_space.sample())[0]
    assert obs.shape == (8, 10) and np.isfinite(obs).all()


def test_bad_input_is_one_line_errors() -> None:
    envs = make_vec("shapesort/ShapeSort-v0", 3)
    with pytest.raises(ResetNeeded, match="before reset"):
        envs.step(np.zeros(3, dtype=np.int64))
    envs.reset(seed=0)
    wrong_values = (np.array([0, 1, 3]), np.array([0, -1, 1]), np.array([2, 0, -1], dtype=np.int8),
                    np.array([0, 3, 1], dtype=np.uint8))  # fmt: skip
    for bad in (np.zeros(2, dtype=np.int64), np.zeros(3), np.array([True, False, True]), "x", *wrong_values):
        with pytest.raises(InvalidAction) as err:
            envs.step(bad)
        assert "\n" not in str(err.value)
    # an (n, 1) batch is an action of shape (1,) each, as a single env takes; big-endian ints are ints
    goods = (np.array([0, 1, 2], dtype=np.int8), np.array([2, 1, 0], dtype=np.uint16), np.array([[2], [1], [0]]),
             np.array([2, 1, 0], dtype=">i8"))  # fmt: skip
    for good in goods:
        assert envs.step(good)[1].shape == (3,)
    continuous = make_vec("shapesort/ShapeSortContinuous-v0", 2)
    continuous.reset(seed=0)
    for bad in (np.zeros(2), np.array([[0.0, np.nan], [0.0, 0.0]]), [["a", "b"], ["c", "d"]]):
        with pytest.raises(InvalidAction):
            continuous.step(bad)
    for kwargs in ({"num_envs": 0}, {"autoreset_mode": "sometimes"}, {"render_mode": "human"}, {"n_bins": 9},
                   {"max_episode_steps": 0}):  # fmt: skip
        with pytest.raises(EnvOptionError):
            ShapeSortVectorEnv(**{"num_envs": 2, **kwargs})
    with pytest.raises(EnvOptionError, match="unknown env id"):
        make_vec("CartPole-v1", 2)
    bad_resets = [({"options": {"reset_mask": np.zeros(3, dtype=bool)}}, "must reset at least one sub-env"),
                  ({"options": {"reset_mask": np.ones(64, dtype=int)}}, "got int64 of shape (64,)"),
                  ({"seed": [1, 2]}, "num_envs=3 of them, got 2"), ({"seed": True}, "got True"),
                  ({"seed": 1.5}, "got 1.5"), ({"options": "shape"}, "options must be a dict or None, got str"),
                  ({"options": [("shape", "circle")]}, "got list")]  # fmt: skip
    for kwargs, words in bad_resets:  # each a ShapeSortError (a ValueError too), on one line
        with pytest.raises(EnvOptionError, match=re.escape(words)) as err:
            envs.reset(**kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(ShapeSortError, match="sub-env 1 has not been reset yet"):
        make_vec("shapesort/ShapeSort-v0", 2).get_rng_state(1)


def test_np_random_seed_and_spec_are_those_of_gymnasiums_vector_envs() -> None:
    envs = make_vec("shapesort/ShapeSort-v0", 3, max_trials=4)
    sync = gym.make_vec("shapesort/ShapeSort-v0", 3, vectorization_mode="sync")
    assert envs.np_random_seed == (None, None, None)
    envs.reset(seed=7)
    sync.reset(seed=7)
    assert envs.np_random_seed == (7, 8, 9) == sync.np_random_seed
    envs.set_rng_state(1, envs.get_rng_state(1))
    assert envs.np_random_seed == (7, -1, 9)  # as a single env's after set_rng_state
    assert envs.spec is not None and envs.spec.id == "shapesort/ShapeSort-v0"  # as gym.make_vec gives it
    assert envs.spec.max_episode_steps == envs.max_episode_steps == 400
    # gym.make's own flag, which a sync call takes: the native env has no env checker to skip
    assert isinstance(gym.make_vec("shapesort/ShapeSort-v0", 2, disable_env_checker=True), ShapeSortVectorEnv)


def test_disabled_autoreset_refuses_to_step_an_ended_env() -> None:
    envs = make_vec("shapesort/ShapeSort-v0", 2, autoreset_mode="Disabled", max_episode_steps=2)
    envs.reset(seed=0)
    envs.step(np.zeros(2, dtype=np.int64))
    assert envs.step(np.zeros(2, dtype=np.int64))[3].all()
    with pytest.raises(ResetNeeded, match="reset_mask"):
        envs.step(np.zeros(2, dtype=np.int64))
    envs.reset(options={"reset_mask": np.array([True, True])})
    assert not envs.step(np.zeros(2, dtype=np.int64))[3].any()


def test_the_vector_env_imports_no_torch() -> None:
    assert modules_loaded_by("import shapesort.vector", "torch", "pygame") == []
    assert shapesort.make_vec is make_vec


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gym_make_vec_builds_the_native_env_for_every_id(env_id: str) -> None:
    """As for CartPole: an id's ``vector_entry_point`` is the native env, which ``gym.make_vec``
    builds unless the call names another mode, with the id's kwargs under the call's (that it
    steps as "sync" does: tests/vector/test_native_vector.py)."""
    envs = gym.make_vec(env_id, num_envs=3, max_trials=2)
    assert type(envs) is ShapeSortVectorEnv and envs.num_envs == 3 and envs.max_trials == 2
    assert envs.spec.id == env_id and envs.spec.kwargs["vectorization_mode"] == "vector_entry_point"
    assert (
        envs.spec.max_episode_steps == envs.max_episode_steps == gym.make(env_id, max_trials=2).spec.max_episode_steps
    )
    assert envs.single_observation_space == gym.make(env_id).observation_space
    for mode, kind in (("sync", gym.vector.SyncVectorEnv), ("async", gym.vector.AsyncVectorEnv)):
        other = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode)
        assert type(other) is kind
        other.close()


def test_gym_make_vec_passes_the_limits_on() -> None:
    assert type(gym.make_vec("shapesort/ShapeSort-v0", num_envs=4096)) is ShapeSortVectorEnv  # as the issue asked
    assert gym.make_vec("shapesort/ShapeSort-v0", 2).max_episode_steps == 500
    assert gym.make_vec("shapesort/ShapeSort-v0", 2, max_steps=900).max_episode_steps == 900
    assert gym.make_vec("shapesort/ShapeSort-v0", 2, max_episode_steps=9).max_episode_steps == 9
    # a TimeLimit over a sub-env cannot make its episode longer than the env's own limit
    assert gym.make_vec("shapesort/ShapeSort-v0", 2, max_episode_steps=900).max_episode_steps == 500


def test_gym_make_vec_refuses_what_only_gymnasiums_vector_envs_take() -> None:
    with pytest.raises(EnvOptionError, match='does not render.*vectorization_mode="sync"'):
        gym.make_vec("shapesort/ShapeSort-v0", 2, render_mode="rgb_array")
    frames = gym.make_vec("shapesort/ShapeSort-v0", 2, vectorization_mode="sync", render_mode="rgb_array")
    frames.reset(seed=0)
    assert frames.render()[0].shape == (600, 800, 3)
    with pytest.raises(gym.error.Error, match="vector_kwargs"):
        gym.make_vec("shapesort/ShapeSort-v0", 2, vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the trim threshold is glibc's malloc's")
def test_a_loop_that_only_steps_keeps_its_memory() -> None:
    # In a fresh process, 4,096 v0 envs' fresh arrays (about a megabyte a step) used to go back to
    # the OS at each step and be faulted in again: about 130 page faults a step, the step three
    # times slower. Faults are counted, not timed: the count does not depend on the machine.
    code = (
        "import resource, gymnasium as gym, numpy as np, shapesort\n"
        "envs = gym.make_vec('shapesort/ShapeSort-v0', 4096)\n"
        "envs.reset(seed=0)\n"
        "actions = np.random.default_rng(0).integers(0, 3, size=(16, 4096))\n"
        "for i in range(30): envs.step(actions[i % 16])\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
        "for i in range(200): envs.step(actions[i % 16])\n"
        "print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 200)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert float(out.stdout) < 10, out.stdout
