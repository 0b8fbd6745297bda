"""The env family: every registered id, v0's recorded trajectory, and each variant's rules."""

import hashlib
import json
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import shapesort
from conftest import modules_loaded_by
from shapesort.env import ShapeSortEnv
from shapesort.errors import EnvOptionError, InvalidAction
from shapesort.evaluate import evaluate
from shapesort.registration import ENV_IDS, VARIANTS, task_of
from shapesort.rules.baselines import oracle_for
from shapesort.rules.spec import LATEST_IDS, SUPERSEDED
from shapesort.training.trial_table import greedy_score, greedy_trial_table

DATA = Path(__file__).parent / "data"
#: id -> (observation shape, stages, best return at 5 trials)
LADDER = {
    "shapesort/ShapeSort-v0": ((10,), 2, 150.0),
    "shapesort/ShapeSortSize-v0": ((14,), 3, 200.0),
    "shapesort/ShapeSortTexture-v0": ((18,), 4, 250.0),
    "shapesort/ShapeSort6-v0": ((14,), 2, 150.0),
    "shapesort/ShapeSortQueue-v0": ((27,), 2, 150.0),
    "shapesort/ShapeSortContinuous-v0": ((10,), 2, 150.0),
    "shapesort/ShapeSortPixels-v0": ((64, 64, 3), 2, 150.0),
    # the -v1 ids end their observation with the bit of the trial's drops so far
    "shapesort/ShapeSortSize-v1": ((15,), 3, 200.0),
    "shapesort/ShapeSortTexture-v1": ((19,), 4, 250.0),
    "shapesort/ShapeSort6-v1": ((15,), 2, 150.0),
    "shapesort/ShapeSortContinuous-v1": ((11,), 2, 150.0),
}
DISCRETE_VECTOR = [i for i in ENV_IDS if not VARIANTS[i].get("continuous") and "obs_type" not in VARIANTS[i]]


def test_every_family_id_is_registered_and_documented():
    assert set(LADDER) == set(ENV_IDS) and all(i in gym.registry for i in ENV_IDS)
    doc = shapesort.ShapeSortEnv.__doc__
    for env_id in LATEST_IDS:
        assert env_id.split("/")[1] in doc  # each has its row in the spec
    assert "their -v0 ids stay registered" in doc  # and the history says what superseded them
    assert len(LATEST_IDS) == 7 and set(ENV_IDS) == {*LATEST_IDS, *SUPERSEDED}
    for old, new in SUPERSEDED.items():  # a -v1 is its -v0 with the bit of the trial's drops so far
        assert VARIANTS[new] == {**VARIANTS[old], "show_trial_right": True}
        assert LADDER[new][0][0] == LADDER[old][0][0] + 1 and LADDER[new][1:] == LADDER[old][1:]


@pytest.mark.parametrize("old", sorted(SUPERSEDED))
def test_a_v1_id_steps_as_its_v0_with_the_bit_appended(old):
    """Same seeds and actions: the same rewards, ends and infos, and the -v0's observation with
    one more input, 1 until the trial's first wrong drop and again from the next trial on."""
    envs = [gym.make(i) for i in (old, SUPERSEDED[old])]
    rng = np.random.default_rng(5)
    outs = [env.reset(seed=11) for env in envs]
    flips = 0
    for _ in range(3000):
        assert np.array_equal(outs[1][0][:-1], outs[0][0]) and outs[1][1] == outs[0][1]
        right = outs[1][0][-1]
        action = rng.uniform(-1, 1, 2).astype(np.float32) if "Continuous" in old else rng.choice(3, p=[0.3, 0.3, 0.4])
        outs = [env.step(action) for env in envs]
        assert outs[1][1:4] == outs[0][1:4] and outs[1][4] == outs[0][4]
        flips += right != outs[1][0][-1]
        if outs[0][2] or outs[0][3]:
            outs = [env.reset() for env in envs]
    assert flips > 20  # the bit was both 0 and 1, many times


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasiums_checker_passes_with_warnings_as_errors(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # gym.make says that a superseded id is out of date, as it should
        warnings.filterwarnings("ignore", message=".*out of date", category=DeprecationWarning)
        env = gym.make(env_id)  # the passive checker wraps it
        env.reset(seed=0)
        env.step(env.action_space.sample())
        check_env(env.unwrapped, skip_render_check=True)
        env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_each_id_has_its_spaces_best_return_and_time_limit(env_id):
    shape, stages, best = LADDER[env_id]
    env = gym.make(env_id)
    assert env.observation_space.shape == shape and env.unwrapped.task.stages == stages
    assert env.unwrapped.best_return == best
    assert env.spec.max_episode_steps == 50 * stages * 5  # 50 steps a stage, each trial
    assert shapesort.make_env(env_id, max_trials=2).spec.max_episode_steps == 50 * stages * 2


def _steps_to_truncation(env):
    """Play a policy that never drops until the episode is cut off; the steps it took."""
    env.reset(seed=0)
    continuous = env.unwrapped.continuous
    for step in range(1, 10_000):
        move = step % 2 if not continuous else np.array([1.0 if step % 2 else -1.0, -1.0], dtype=np.float32)
        _, _, terminated, truncated, _ = env.step(move)
        assert not terminated
        if truncated:
            return step
    raise AssertionError("never truncated")


#: kwargs whose time limit differs from the id's registered 5 trials: trial counts, attribute
#: subsets, and Texture with two attributes.
LIMIT_KWARGS = [
    *({"max_trials": t} for t in range(1, 8)),
    {"attributes": ["shape", "color", "size", "texture"]},
    {"attributes": ("size",), "max_trials": 3},
    {"attributes": ["color", "texture", "shape"], "max_trials": 2},
]


@pytest.mark.parametrize("kwargs", LIMIT_KWARGS, ids=lambda k: ",".join(f"{a}={v}" for a, v in k.items()))
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gym_make_truncates_at_the_time_limit_that_its_kwargs_imply(env_id, kwargs):
    if "attributes" in kwargs and VARIANTS[env_id].get("n_bins", 4) > 4:
        kwargs = {**kwargs, "attributes": [a for a in kwargs["attributes"] if a in ("shape", "color")] or ["shape"]}
    limit = task_of(env_id, kwargs).time_limit(kwargs.get("max_trials", 5))
    env = gym.make(env_id, **kwargs)
    assert env.spec.max_episode_steps == limit == _steps_to_truncation(env)
    assert shapesort.make_env(env_id, **kwargs).spec.max_episode_steps == limit


def test_the_specs_limit_is_the_envs_as_it_is_when_read():
    """A limit changed after construction is the one the spec says and the env truncates at: the
    spec reads the env's own limit rather than keep a copy of the first."""
    env = ShapeSortEnv(max_trials=1)
    env.spec = gym.spec("shapesort/ShapeSort-v0")  # as gym.make sets it, with no max_episode_steps
    assert env.spec.max_episode_steps == 100
    env.max_steps = 40
    assert env.spec.max_episode_steps == 40 == _steps_to_truncation(env)
    assert gym.spec("shapesort/ShapeSort-v0").max_episode_steps is None  # the registry's is untouched


@pytest.mark.parametrize("env_id", ["shapesort/ShapeSort-v0", "shapesort/ShapeSortTexture-v0"])
def test_two_attributes_get_500_steps_and_max_steps_sets_the_limit(env_id):
    env = gym.make(env_id, attributes=["shape", "color"])
    assert env.spec.max_episode_steps == 500 == _steps_to_truncation(env)
    limit = task_of(env_id).time_limit(1)
    for steps in (7, limit - 1, limit + 1, 1500):  # max_steps rules, below or above the kwargs' limit
        env = gym.make(env_id, max_trials=1, max_steps=steps)
        assert env.spec.max_episode_steps == steps == _steps_to_truncation(env)
        assert env.unwrapped.max_steps == steps
    # gym.make's TimeLimit wraps the env, so it can cut an episode short but not make it longer
    assert _steps_to_truncation(gym.make(env_id, max_trials=1, max_episode_steps=7)) == 7
    assert _steps_to_truncation(gym.make(env_id, max_trials=1, max_episode_steps=limit + 50)) == limit
    assert gym.make(env_id, max_trials=1, max_episode_steps=-1).spec.max_episode_steps == limit
    # the env itself truncates: gym.make adds no TimeLimit, and a copy made from the spec agrees
    env = gym.make(env_id, max_trials=2)
    assert str(env).startswith("<OrderEnforcing<PassiveEnvChecker<ShapeSortEnv")
    assert _steps_to_truncation(ShapeSortEnv(**{**VARIANTS[env_id], "max_trials": 2})) == env.spec.max_episode_steps
    again = gym.make(env.spec)
    assert again.spec.max_episode_steps == env.spec.max_episode_steps == _steps_to_truncation(again)
    for bad in (0, -1, 1.5, True, "9"):
        with pytest.raises(EnvOptionError, match="max_steps must be an integer"):
            gym.make(env_id, max_steps=bad)


def test_truncation_is_flagged_on_a_terminal_step_too():
    """As gymnasium's TimeLimit flags it: the limit's step is truncated whether or not it also
    ends the episode."""
    env = ShapeSortEnv(max_trials=1, max_steps=2)
    env.reset(seed=0)
    assert env.step(2)[2:4] == (False, False)  # the shape drop
    assert env.step(2)[2:4] == (True, True)  # the color drop, the last of the episode, at the limit


def test_v0_replays_its_recorded_trajectory_bit_for_bit():
    """Observations, infos, rgb frames and rewards of 3 seeds x 600 recorded actions, as
    digested by tests/data/record_v0_trajectory.py before the family landed."""
    sys.path.insert(0, str(DATA))
    try:
        from record_v0_trajectory import trajectory
    finally:
        sys.path.pop(0)
    recorded = json.loads((DATA / "v0_trajectory.json").read_text())["trajectories"]
    for want in recorded:
        assert trajectory(want["seed"]) == want


@pytest.mark.parametrize("env_id", DISCRETE_VECTOR)
def test_the_oracle_earns_the_best_return_everywhere(env_id):
    metrics = evaluate(oracle_for(task_of(env_id)), env_id=env_id, episodes=10, seed=3)
    assert metrics.mean_return == metrics.best_return == LADDER[env_id][2]
    assert metrics.all_correct_rate == 1.0 and set(metrics.accuracy.values()) == {1.0}
    summary = metrics.summary()
    for name in task_of(env_id).attributes:
        assert summary[f"{name}_accuracy"] == 1.0
        table = np.array(summary[f"{name}_confusion"])
        assert table.shape == (task_of(env_id).n_bins,) * 2 and np.trace(table) == table.sum() == 10 * 5


@pytest.mark.parametrize("env_id", [i for i in DISCRETE_VECTOR if "Queue" not in i])
def test_the_trial_table_scores_the_oracle_solved(env_id):
    table = greedy_trial_table(oracle_for(task_of(env_id)), VARIANTS[env_id])
    assert table.solved and table.returns.size == task_of(env_id).n_objects
    assert table.steps_per_trial() == pytest.approx(task_of(env_id).optimal_steps_per_trial())


def test_a_queue_is_scored_on_sampled_episodes():
    returned, steps = greedy_score(oracle_for(task_of("shapesort/ShapeSortQueue-v0")), "shapesort/ShapeSortQueue-v0")
    assert returned == 150.0 and 2 < steps < 40
    with pytest.raises(ValueError, match="queue"):
        greedy_trial_table(oracle_for(task_of("shapesort/ShapeSortQueue-v0")), {"queue": 2})


# ---------------------------------------------------------------- the variants' rules
def test_size_and_texture_sort_each_attribute_in_turn():
    env = shapesort.ShapeSortEnv(attributes=["shape", "color", "size", "texture"])
    obs, info = env.reset(seed=0, options={"shape": "cross", "color": 0, "size": "huge", "texture": "dotted"})
    assert (info["shape"], info["color"], info["size"], info["texture"]) == ("cross", "red", "huge", "dotted")
    assert list(obs[1:17].reshape(4, 4).argmax(axis=1)) == [3, 0, 3, 2]
    rewards = []
    for target in (3, 0, 3, 2):  # walk to each stage's bin, then drop
        while env.task.bin_index(env.x) != target:
            env.step(1 if env.task.bin_index(env.x) < target else 0)
        obs, reward, *_, info = env.step(2)
        rewards.append(reward)
    assert rewards == [10, 10, 10, 20] and info["all_correct"] == 1 and info["trial_end"]
    assert [info[f"{a}_correct"] for a in ("shape", "color", "size", "texture")] == [1, 1, 1, 1]
    assert info["sorted_texture"] == 2 and "both_correct" not in info


def test_a_wrong_drop_at_any_stage_forfeits_the_bonus():
    env = shapesort.ShapeSortEnv(attributes=("shape", "color", "size"))
    env.reset(seed=0, options={"shape": 0, "color": 0, "size": 1})
    rewards = [env.step(2)[1], env.step(2)[1], env.step(2)[1]]  # x = 400 is bin 2 at every stage
    assert rewards == [-10, -10, -10]
    env.reset(seed=0, options={"shape": 2, "color": 2, "size": 0})
    assert [env.step(2)[1], env.step(2)[1], env.step(2)[1]] == [10, 10, -10]


def test_a_queue_shows_whether_the_trials_drops_were_all_right_and_the_native_vector_env_agrees():
    """A wrong first drop closes the trial's bonus: the queue's last input reads 0 until the trial
    ends, and 1 again for the next object. Without it, the state after the wrong drop looked like
    the one reached by a right drop, which is worth the bonus more."""
    from shapesort.vector import ShapeSortVectorEnv

    env = shapesort.ShapeSortEnv(queue=2, max_trials=3)
    vec = ShapeSortVectorEnv(1, queue=2, max_trials=3)
    obs, _ = env.reset(seed=5, options={"shape": "cross"})  # bin 3
    vec_obs, _ = vec.reset(seed=5, options={"shape": "cross"})
    assert obs[-1] == 1.0 and env.task.trial_right_index == 26 and np.array_equal(vec_obs[0], obs)
    flags = []
    for action in (0, 0, 0, 0, 0, 0, 2, 2, 2, 2):  # a wrong shape drop at x = 280 (bin 1), then drops
        obs, reward, terminated, *_ = env.step(action)
        vec_obs, *_ = vec.step(np.array([action]))
        assert np.array_equal(vec_obs[0], obs)
        flags.append(float(obs[-1]))
        if terminated:
            break
    assert flags[:6] == [1.0] * 6 and flags[6] == 0.0  # stage 1, after the wrong drop
    assert flags[7] == 1.0  # the trial ended: the next object starts with its bonus open
    assert shapesort.ShapeSortEnv().observation_space.shape == (10,)  # no queue: v0's layout


def test_show_trial_right_adds_the_queues_last_input_to_any_vector_variant():
    """``show_trial_right=True``: the observation ends with the bit the queue shows, 1 while the
    trial's drops were all right. Without it, the state after a wrong drop reads as the one
    reached by right drops; the default layouts stay as they were."""
    from shapesort.vector import ShapeSortVectorEnv

    texture = {"attributes": ("shape", "color", "size", "texture")}
    env = gym.make("shapesort/ShapeSortTexture-v0", show_trial_right=True).unwrapped
    vec = ShapeSortVectorEnv(1, **texture, show_trial_right=True)
    assert env.observation_space.shape == (19,) and env.task.trial_right_index == 18
    assert shapesort.ShapeSortEnv(**texture).observation_space.shape == (18,)
    obs, _ = env.reset(seed=5, options={"shape": "cross", "color": "red"})  # bins 3 and 0
    vec_obs, _ = vec.reset(seed=5, options={"shape": "cross", "color": "red"})
    assert obs[-1] == 1.0 and np.array_equal(vec_obs[0], obs)
    flags = []
    for action in (1,) * 10 + (2,) * 4:  # right to x = 600 (bin 3): shape right, then color wrong
        obs, *_ = env.step(action)
        vec_obs, *_ = vec.step(np.array([action]))
        assert np.array_equal(vec_obs[0], obs)
        flags.append(float(obs[-1]))
    assert flags[:11] == [1.0] * 11 and flags[11:13] == [0.0] * 2  # the wrong color drop closes the bonus
    assert flags[13] == 1.0  # the trial ended: the next object starts with its bonus open
    with pytest.raises(EnvOptionError, match="show_trial_right must be True or False"):
        shapesort.ShapeSortEnv(show_trial_right="yes")
    with pytest.raises(EnvOptionError, match="pixel frames do not show it"):
        gym.make("shapesort/ShapeSortPixels-v0", show_trial_right=True)


def test_six_bins_split_the_belt_in_six():
    env = shapesort.ShapeSortEnv(n_bins=6)
    obs, info = env.reset(seed=1, options={"shape": "ring", "color": "orange"})
    assert obs.shape == (14,) and info["shape"] == "ring" and obs[1 + 5] == 1 and obs[7 + 5] == 1
    assert [env.task.bin_index(x) for x in (0, 133, 134, 400, 666, 667, 800)] == [0, 0, 1, 3, 4, 5, 5]


def test_a_queue_shows_the_next_objects_and_starts_each_where_the_last_was_dropped():
    env = shapesort.ShapeSortEnv(queue=2, max_trials=3)
    obs, _ = env.reset(seed=4)
    coming = [list(v) for v in env.upcoming]
    assert len(coming) == 2 and obs.shape == (27,)
    for slot, values in enumerate(coming):
        block = obs[10 + 8 * slot : 18 + 8 * slot]
        assert list(block.reshape(2, 4).argmax(axis=1)) == values and block.sum() == 2
    for _ in range(5):
        env.step(0)  # to x = 300
    env.step(2)
    obs, *_ = env.step(2)  # the trial ends at x = 300; the next object starts there
    assert env.x == 300 and round(obs[9] * 800) == 300 and env.values == coming[0]
    assert obs[18:26].sum() == 0  # trial 3 of 3 is the last: nothing queued after it
    assert obs[10:18].sum() == 2 and list(env.values) == coming[0]


def test_continuous_actions_move_by_a_fraction_of_20_px_and_drop_on_a_positive_signal():
    env = shapesort.ShapeSortEnv(continuous=True)
    env.reset(seed=0)
    obs, reward, *_ = env.step(np.array([0.5, -1.0], dtype=np.float32))
    assert env.x == 410.0 and obs[9] == np.float32(410 / 800) and reward == 0
    env.step([-7.0, -0.5])  # clipped to the box: -20 px
    assert env.x == 390.0
    *_, info = env.step([0.0, 0.3])
    assert info["dropped"] and info["drop_bin"] == 1
    for bad in ([0.0], [np.nan, 0.0], "left", [[0.0, 1.0]]):
        with pytest.raises(InvalidAction):
            env.step(bad)


def test_a_curriculum_level_plays_the_first_stages_alone_and_keeps_the_layout():
    env = shapesort.ShapeSortEnv(attributes=("shape", "color", "size"), max_trials=2)
    obs, _ = env.reset(seed=0, options={"level": 1, "shape": 2})
    assert obs.shape == (14,) and env.best_return == 2 * 20
    obs, reward, terminated, _, info = env.step(2)  # x = 400 is the square bin
    assert (reward, info["trial_end"], info["stage"]) == (20, True, 0)  # the bonus on the level's last drop
    env.reset()  # the level holds until changed
    assert env.level == 1
    env.reset(options={"level": 3})
    assert env.level == 3 and env.best_return == 2 * 40
    with pytest.raises(EnvOptionError, match="level"):
        env.reset(options={"level": 4})


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"n_bins": 7}, "n_bins"),
        ({"n_bins": 6, "attributes": ["shape", "size"]}, "'size' has only 4"),
        ({"attributes": ["shape", "weight"]}, "unknown attribute 'weight'"),
        ({"attributes": ["shape", "shape"]}, "once"),
        ({"attributes": "shape"}, "attributes"),
        ({"obs_type": "pixels", "frame_size": 2}, "frame_size"),
        ({"obs_type": "pixels", "queue": 1}, "queue"),
        ({"obs_type": "rgb"}, "obs_type"),
        ({"queue": 9}, "queue"),
        ({"level": 0}, "level"),
        ({"continuous": "yes"}, "continuous"),
        # nested lists are no names (and were unhashable: a bare TypeError)
        ({"attributes": [["shape"]]}, "attributes must be a list of names"),
        ({"attributes": [[1]]}, "attributes must be a list of names"),
        ({"attributes": b"shape"}, "attributes must be a list of names"),
        # huge ints (max_trials past 1e308 was an OverflowError; 10**5000 has no decimal repr)
        ({"n_bins": 10**400}, "n_bins must be an integer in 2..6, got an integer near 10\\*\\*400"),
        ({"queue": 10**400}, "queue"),
        ({"level": -(10**400)}, "level"),
        ({"max_trials": 10**400}, "max_trials must be an integer in 1..1000000"),
        ({"max_trials": 10**5000}, "max_trials"),
        ({"max_trials": 1_000_001}, "max_trials"),
        ({"max_trials": np.uint64(2**64 - 1)}, "max_trials"),
        ({"frame_size": 10**400}, "frame_size must be an integer in 64..256"),
        ({"obs_type": "pixels", "frame_size": 10**400}, "frame_size must be an integer in 64..256"),
        # arrays are refused, not compared element-wise (a bare "truth value is ambiguous")
        ({"render_mode": np.array(["human", "rgb_array"])}, "render_mode"),
        ({"obs_type": np.array(["vector", "pixels"])}, "obs_type"),
        # frame_size is checked whatever the obs_type, and only pixels take one
        ({"frame_size": 9999}, "frame_size must be an integer in 64..256, got 9999"),
        ({"frame_size": "96"}, "frame_size must be an integer"),
        ({"frame_size": 96}, "frame_size=96 only applies to pixel observations"),
        ({"frame_size": 65, "obs_type": "vector", "n_bins": 6}, "only applies to pixel observations"),
    ],
)
def test_a_bad_kwarg_raises_an_error_that_names_it(kwargs, words):
    with pytest.raises(EnvOptionError, match=words) as err:
        shapesort.ShapeSortEnv(**kwargs)
    assert isinstance(err.value, ValueError) and "\n" not in str(err.value) and len(str(err.value)) < 160


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gym_make_refuses_a_frame_size_it_would_ignore(env_id):
    pixels = VARIANTS[env_id].get("obs_type") == "pixels"
    with pytest.raises(EnvOptionError, match="frame_size"):
        gym.make(env_id, frame_size=9999)
    if pixels:
        assert gym.make(env_id, frame_size=96).observation_space.shape == (96, 96, 3)
    else:
        with pytest.raises(EnvOptionError, match="only applies to pixel observations"):
            gym.make(env_id, frame_size=96)
    assert gym.make(env_id, frame_size=64).observation_space == gym.make(env_id).observation_space


def test_numpy_scalars_are_accepted_and_kept_as_python_values():
    env = shapesort.ShapeSortEnv(
        max_trials=np.int32(3),
        attributes=(np.str_("shape"), "color"),
        n_bins=np.int64(6),
        level=np.int64(1),
        continuous=np.bool_(False),
        obs_type=np.str_("pixels"),
        frame_size=np.int64(96),
    )
    assert json.loads(json.dumps(env.task.describe())) == {"attributes": ["shape", "color"], "n_bins": 6, "queue": 0}
    assert (type(env.max_trials), type(env.level), type(env.continuous), type(env.obs_type)) == (int, int, bool, str)
    assert env.observation_space.shape == (96, 96, 3) and env.best_return == 60


def test_huge_or_odd_actions_and_options_get_one_line_errors():
    env = shapesort.ShapeSortEnv()
    env.reset(seed=0)
    with pytest.raises(InvalidAction, match="got an integer near 10"):
        env.step(10**5000)
    for options, words in [({"shape": 10**5000}, "options\\['shape'\\] index"), ({1: 0, "b": 0}, "unknown")]:
        with pytest.raises(EnvOptionError, match=words):
            env.reset(options=options)
    continuous = shapesort.ShapeSortEnv(continuous=True)
    continuous.reset(seed=0)
    with pytest.raises(InvalidAction, match="2 numbers"):
        continuous.step([10**400, 0.0])


def test_an_unknown_reset_option_names_the_valid_ones():
    env = shapesort.ShapeSortEnv(attributes=("shape", "color", "size"))
    with pytest.raises(EnvOptionError, match="shape, color, size, level"):
        env.reset(options={"texture": 1})
    with pytest.raises(EnvOptionError, match="options\\['size'\\]"):
        env.reset(options={"size": "enormous"})


# ---------------------------------------------------------------- pixels
def _frames(seed, actions):
    env = gym.make("shapesort/ShapeSortPixels-v0")
    out = [env.reset(seed=seed)[0]]
    for a in actions:
        obs, *_, term, trunc, _ = env.step(a)
        out.append(obs)
        if term or trunc:
            break
    return out


def test_pixel_frames_are_deterministic_uint8_and_drawn_without_pygame():
    actions = list(np.random.default_rng(0).choice(3, size=200, p=[0.4, 0.4, 0.2]))
    first, again = _frames(5, actions), _frames(5, actions)
    assert all(a.dtype == np.uint8 and a.shape == (64, 64, 3) for a in first)
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    code = (
        "import gymnasium as gym, shapesort; e = gym.make('shapesort/ShapeSortPixels-v0'); e.reset(seed=0); e.step(2)"
    )
    assert modules_loaded_by(code, "pygame") == []


ALL_FOUR = ["shape", "color", "size", "texture"]


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"n_bins": 6}, *({"attributes": ALL_FOUR, "frame_size": size} for size in (64, 72, 96))],
    ids=["v0", "six-bins", "four-at-64", "four-at-72", "four-at-96"],
)
def test_distinct_states_give_distinct_frames(kwargs):
    """Every (stage, object, x on the grid) has a frame of its own: nothing the vector shows is lost.
    At 64 px a small cross once looked the same dotted or checkered, and at 72 px a large square
    the same as a huge one; tests/drawing checks every frame size more cheaply."""
    env = shapesort.ShapeSortEnv(obs_type="pixels", **kwargs)
    painter, task = env._painter, env.task
    seen = set()
    for stage in range(task.stages):
        for index in range(task.n_objects):
            for x in range(0, 801, 20):
                seen.add(hashlib.sha1(painter.paint(stage, index, x).tobytes()).hexdigest())
    assert len(seen) == task.stages * task.n_objects * 41


def test_pixel_observations_follow_the_vector_ones():
    vector, pixels = shapesort.ShapeSortEnv(), shapesort.ShapeSortEnv(obs_type="pixels")
    vector.reset(seed=9)
    pixels.reset(seed=9)
    for a in [0, 0, 2, 1, 1, 2, 2, 2, 0, 2]:
        _, r1, t1, _, i1 = vector.step(a)
        _, r2, t2, _, i2 = pixels.step(a)
        assert (r1, t1, i1) == (r2, t2, i2)
