"""Property-based fuzzing of the env's invariants (issue 4): arbitrary seeds and actions."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import shapesort
from shapesort.rules.spec import BIN_WIDTH, COLORS, SHAPES, time_limit

REWARDS = {-10.0, 0.0, 10.0, 20.0}


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    max_trials=st.integers(1, 5),
    actions=st.lists(st.integers(0, 2), min_size=1, max_size=600),
    limit=st.integers(1, 600),  # below the env's own limit (100 a trial) and above it
)
def test_every_step_keeps_the_invariants(seed, max_trials, actions, limit):
    env = shapesort.make_env(max_trials=max_trials, max_episode_steps=limit)
    obs, info = env.reset(seed=seed)
    total, shape_right, trials = 0.0, False, 0
    for steps, action in enumerate(actions, start=1):
        prev = obs
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        # the observation lies in the space and is one-hot consistent
        assert env.observation_space.contains(obs)
        assert obs[0] in (0.0, 1.0) and obs[1:5].sum() == 1 and obs[5:9].sum() == 1
        x = round(float(obs[9]) * 800)
        assert x % 20 == 0 and 0 <= x <= 800
        # the rewards follow the rules, judged from the observation before the step
        assert reward in REWARDS
        px = round(float(prev[9]) * 800)
        bin_ = min(px // BIN_WIDTH, 3)
        if action in (0, 1):
            assert reward == 0 and not info["dropped"]
            assert x == (max(0, px - 20) if action == 0 else min(800, px + 20))
            assert obs[0] == prev[0] and np.array_equal(obs[1:9], prev[1:9])
        elif prev[0] == 0:
            right = bin_ == prev[1:5].argmax()
            assert reward == (10 if right else -10) and info["drop_bin"] == bin_
            assert obs[0] == 1 and x == px and np.array_equal(obs[1:9], prev[1:9])
            shape_right = right
        else:
            right = bin_ == prev[5:9].argmax()
            assert reward == (10 if right else -10) + (10 if right and shape_right else 0)
            assert info["trial_end"]
            trials += 1
            if not terminated:  # a new object from x = 400
                assert obs[0] == 0 and x == 400
        # the info agrees with the observation and the running totals
        assert info["score"] == total and info["trials_done"] == trials
        if not terminated:
            assert info["stage"] == obs[0]
            assert info["shape"] == SHAPES[obs[1:5].argmax()] and info["color"] == COLORS[obs[5:9].argmax()]
        # termination after exactly max_trials trials; the time limit truncates
        assert terminated == (trials == max_trials)
        # the env's own limit, or gym.make's TimeLimit where shorter, flags its step, terminal or not
        assert truncated == (steps >= min(limit, time_limit(max_trials)))
        if terminated or truncated:
            break
    env.close()


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), actions=st.lists(st.integers(0, 2), max_size=80))
def test_the_same_seed_replays_the_same_episode(seed, actions):
    def run():
        env = shapesort.ShapeSortEnv()
        out = [env.reset(seed=seed)[0].tobytes()]
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            out.append((obs.tobytes(), r))
            if term:
                break
        return out

    assert run() == run()


FAMILY_KWARGS = [
    {"attributes": ("shape", "color", "size")},
    {"attributes": ("shape", "color", "size", "texture")},
    {"n_bins": 6},
    {"n_bins": 3, "attributes": ("size", "texture")},
    {"queue": 2},
    {"queue": 4, "n_bins": 5},
]


@settings(max_examples=120, deadline=None)
@given(
    kwargs=st.sampled_from(FAMILY_KWARGS),
    seed=st.integers(0, 2**32 - 1),
    max_trials=st.integers(1, 4),
    level=st.integers(1, 4),
    actions=st.lists(st.integers(0, 2), min_size=1, max_size=400),
)
def test_every_variant_keeps_its_invariants(kwargs, seed, max_trials, level, actions):
    """Each drop is scored against the attribute of its stage, read from the observation before it."""
    env = shapesort.ShapeSortEnv(max_trials=max_trials, **kwargs)
    task = env.task
    level = min(level, task.stages)
    obs, info = env.reset(seed=seed, options={"level": level})
    n, stages, total, trials, trial_right = task.n_bins, task.stages, 0.0, 0, True
    for action in actions:
        prev, prev_x = obs, env.x
        obs, reward, terminated, _, info = env.step(action)
        total += reward
        assert env.observation_space.contains(obs)
        one_hots = obs[1 : 1 + task.block].reshape(stages, n)
        assert (one_hots.sum(axis=1) == 1).all()
        stage = round(float(prev[0]) * (stages - 1)) if stages > 1 else 0
        assert stage < level
        if action != 2:
            assert reward == 0 and np.array_equal(obs[: task.x_index], prev[: task.x_index])
        else:
            target = int(prev[1 : 1 + task.block].reshape(stages, n)[stage].argmax())
            right = task.bin_index(prev_x) == target
            trial_right = trial_right and right
            last = stage == level - 1
            assert reward == (10 if right else -10) + (10 if last and trial_right else 0)
            assert info["trial_end"] == last
            if last:
                trials, trial_right = trials + 1, True
                if not terminated and task.queue:  # the queue moved up, from where the drop was
                    assert np.array_equal(one_hots.reshape(-1), prev[task.x_index + 1 : task.x_index + 1 + task.block])
                    assert env.x == prev_x
        # a queue slot past the episode's last trial is empty; every other slot holds one object
        for slot in range(task.queue):
            block = obs[task.x_index + 1 + slot * task.block : task.x_index + 1 + (slot + 1) * task.block]
            assert block.sum() == (stages if info["trial"] + 1 + slot < max_trials else 0)
        assert info["score"] == total and info["trials_done"] == trials
        assert terminated == (trials == max_trials)
        if terminated:
            break


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    actions=st.lists(
        # no subnormals: the trainer's torch.set_flush_denormal(True) holds for the whole test process
        st.tuples(st.floats(-3, 3, allow_nan=False, allow_subnormal=False), st.floats(-1, 1, allow_subnormal=False)),
        min_size=1,
        max_size=300,
    ),
)
def test_continuous_actions_keep_the_invariants(seed, actions):
    """x moves by the clipped move times 20 px and stays in [0, 800]; a positive drop signal scores."""
    env = shapesort.ShapeSortEnv(continuous=True, max_trials=3)
    obs, _ = env.reset(seed=seed)
    for action in actions:
        move, drop = (float(v) for v in np.array(action, dtype=np.float32))  # what the env receives
        x = env.x
        obs, reward, terminated, _, info = env.step(np.array([move, drop], dtype=np.float32))
        assert env.observation_space.contains(obs) and 0.0 <= env.x <= 800.0
        if drop > 0:
            assert info["dropped"] and reward in REWARDS - {0.0} and info["drop_bin"] == min(int(x * 4 // 800), 3)
        else:
            assert reward == 0 and env.x == pytest.approx(min(800.0, max(0.0, x + 20 * max(-1.0, min(1.0, move)))))
        if terminated:
            break


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), actions=st.lists(st.integers(0, 2), min_size=1, max_size=200))
def test_pixel_frames_follow_the_vector_state(seed, actions):
    """A pixel env and a vector env given the same seed and actions agree on everything but the
    observation, and equal states give equal frames."""
    pixels, vector = shapesort.ShapeSortEnv(obs_type="pixels"), shapesort.ShapeSortEnv()
    frames: dict[bytes, bytes] = {}
    frame, _ = pixels.reset(seed=seed)
    state, _ = vector.reset(seed=seed)
    for action in actions:
        assert frames.setdefault(state.tobytes(), frame.tobytes()) == frame.tobytes()
        frame, r1, t1, _, i1 = pixels.step(action)
        state, r2, t2, _, i2 = vector.step(action)
        assert (r1, t1, i1) == (r2, t2, i2) and frame.dtype == np.uint8 and frame.shape == (64, 64, 3)
        if t1:
            break
