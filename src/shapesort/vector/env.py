"""The family's native vector env: N sub-envs stepped with numpy, no Python loop over envs.

Modelled on Gymnasium's ``CartPoleVectorEnv`` (``gymnasium/envs/classic_control/cartpole.py``):
the state of every sub-env lives in arrays, and ``step`` updates them all at once. The one
loop left is over the few random streams whose block of draws runs out in a step (one every
few thousand trials a sub-env: :mod:`shapesort.vector.streams`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from shapesort.env import MAX_STEPS, ShapeSortEnv, SpecWithOwnLimit
from shapesort.errors import EnvOptionError, ResetNeeded
from shapesort.rules.inputs import parse_options
from shapesort.rules.spec import BOTH_CORRECT_BONUS, CORRECT_REWARD, MOVE_PX, START_X, WIDTH, WRONG_REWARD
from shapesort.rules.task import check_int, shown
from shapesort.vector.actions import WITHIN_WALLS, parse_actions
from shapesort.vector.frames import PixelObservations, VectorObservations
from shapesort.vector.heap import keep_freed_heap
from shapesort.vector.streams import DrawStreams

#: The most sub-envs, past any use here: each keeps a block of draws ahead (8 kB,
#: :data:`~shapesort.vector.streams.BLOCK`), 512 MiB at this bound.
MAX_ENVS = 1 << 16


class ShapeSortVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~shapesort.env.ShapeSortEnv`, stepped as one.

    Every id registers it as its ``vector_entry_point``: ``gym.make_vec(id, n)`` builds it, and
    ``vectorization_mode="sync"`` or ``"async"`` Gymnasium's vector envs of single envs.

    ## Contract

    Given the same seeds, sub-env ``i`` yields exactly the observations, rewards, terminations,
    truncations and infos of ``gym.make(id, **kwargs)`` stepped alone, and so of
    ``gym.make_vec(id, n, vectorization_mode="sync")``'s sub-env ``i``: it reads the same random
    stream, ``np_random`` seeded with ``seed + i`` (or the ``i``-th seed of a list).

    - **Spaces**: ``single_observation_space`` and ``single_action_space`` are the single env's;
      ``action_space`` is their batch (``MultiDiscrete([3] * n)``, or ``Box(-1, 1, (n, 2))``).
    - **Infos**: every key of the single env's info, as an array over envs, each with its ``_key``
      mask, as ``VectorEnv._add_info`` builds them: names are object arrays, and ``x`` is int64
      (float64 with continuous actions).
    - **Time limit**: the env's own, ``max_steps`` (by default ``task.time_limit(max_trials)``,
      500 for v0); ``max_episode_steps=N`` cuts it to N where N is shorter, as the ``TimeLimit``
      that ``gym.make`` adds over a sub-env (``-1`` adds none). A truncation is not a termination.
    - **Autoreset** (``metadata["autoreset_mode"]``): ``NEXT_STEP`` (the default) resets an ended
      sub-env on the next step, ignoring its action, with reward 0; ``SAME_STEP`` resets it in the
      step that ended it and puts the last observation and info in ``final_obs`` and
      ``final_info``; ``DISABLED`` leaves it to ``reset(options={"reset_mask": mask})``.
    - **Reset options**: those of the single env (``level``, or an attribute of the first object)
      apply to every sub-env reset, and ``reset_mask`` picks which.
    - **Rendering**: none (``render_mode=None``): watch a single env instead.

    ``get_rng_state(i)`` and ``set_rng_state(i, state)`` are the single env's, for sub-env ``i``:
    a learner that checkpoints between episodes, as ``shapesort-train`` does, resumes exactly.
    """

    metadata = {"render_modes": [], "render_fps": ShapeSortEnv.metadata["render_fps"], "autoreset_mode": None}
    spec = SpecWithOwnLimit("max_episode_steps")  # gym.make_vec gives a copy of the id's, which has none

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        disable_env_checker: bool | None = None,  # gym.make's, for single envs: the native env has none
        **env_kwargs: Any,
    ) -> None:
        if render_mode is not None:
            raise EnvOptionError(
                f"render_mode={render_mode!r}: the native vector env does not render; watch a single env, "
                'or name vectorization_mode="sync" in gym.make_vec'
            )
        self.num_envs = check_int("num_envs", num_envs, 1, MAX_ENVS)
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            modes = ", ".join(repr(m.value) for m in AutoresetMode)
            raise EnvOptionError(f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}") from None
        single = ShapeSortEnv(**env_kwargs)  # checks the kwargs, and holds the spaces
        self.task = task = single.task
        self.max_trials, self.continuous = single.max_trials, single.continuous
        # -1 is gym.make's "no TimeLimit of mine"; a TimeLimit can only cut the env's own limit
        own = max_episode_steps is None or (isinstance(max_episode_steps, int) and max_episode_steps == -1)
        cut = single.max_steps if own else check_int("max_episode_steps", max_episode_steps, 1, MAX_STEPS)
        self.max_episode_steps = min(cut, single.max_steps)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(single.observation_space, self.num_envs)
        self.action_space = batch_space(single.action_space, self.num_envs)
        if single.obs_type == "pixels":
            assert single._painter is not None
            self._frames: VectorObservations | PixelObservations = PixelObservations(single._painter)
        else:
            self._frames = VectorObservations(task)
        self._streams = DrawStreams(self.num_envs, task.n_bins)
        objects = np.array(task.objects(), dtype=np.int64).reshape(task.n_objects, task.stages)
        self._stage_values = np.ascontiguousarray(objects.T)  # [stage, object]: its value there
        # each object's name of each attribute, by flat index
        self._object_names = [np.array(task.values[a], dtype=object).take(values)
                              for a, values in zip(task.attributes, self._stage_values)]  # fmt: skip
        # each env's attribute names, kept as its objects change: gathering strings is slow
        self._shown = [np.full(self.num_envs, names[0], dtype=object) for names in self._object_names]
        n, stages = self.num_envs, task.stages
        # The integer state, a row each, the info's first: one block, so that a reset zeroes them at
        # once; steps_in_trial and elapsed are neighbours, so that a step counts both at once.
        self._ints = np.zeros((stages + 7, n), dtype=np.int64)
        self._name_rows()
        self._place_values = task.n_bins ** np.arange(stages - 1, -1, -1)  # an attribute's weight in the flat index
        self._stage_ids = np.arange(stages)[:, None]  # against stage: which row of correct a drop counts in
        # the single env's info keys, in its order, each followed by its mask's
        names = task.attributes
        keys = ["stage", "trial", *names, "x", "score", "trials_done", *(f"{name}_correct" for name in names),
                task.success_key, "steps_in_trial", *_no_drops(1, names)]  # fmt: skip
        self._info_keys = [k for key in keys for k in (key, f"_{key}")]
        self._sorted_keys = [f"sorted_{name}" for name in names]
        self._rewards = np.array([0.0, WRONG_REWARD, CORRECT_REWARD, CORRECT_REWARD + BOTH_CORRECT_BONUS])
        self.level[:] = single.level
        self.x = np.full(n, START_X, dtype=np.float64 if self.continuous else np.int64)
        self.score = np.zeros(n, dtype=np.float64)
        self.trial_right = np.ones(n, dtype=bool)
        # x -> its bin, on the 20 px grid of discrete moves (a lookup beats a floor division)
        self._bin_of_x = np.minimum(np.arange(WIDTH + 1) * task.n_bins // WIDTH, task.n_bins - 1)
        self.queued = np.full((n, task.queue), -1, dtype=np.int64)  # upcoming object indices, -1 past the end
        self._needs_reset = np.ones(n, dtype=bool)  # never reset, or ended (the autoreset's flag)
        self._started = False
        # what a step allocates: its observations, and a row per info key and per temporary
        keep_freed_heap(self.observation_space.shape, self.observation_space.dtype, 8 * n * (len(keys) + 24))

    def _name_rows(self) -> None:
        """Name the rows of ``_ints``: views, which a copy or a pickle makes arrays of their own."""
        ints, stages = self._ints, self.task.stages
        self.stage, self.trial = ints[0], ints[1]
        self.correct = ints[2 : 2 + stages]  # [stage, env]: the right drops so far
        self.all_correct, self.steps_in_trial = ints[2 + stages], ints[3 + stages]
        self.elapsed, self.obj, self.level = ints[4 + stages], ints[5 + stages], ints[6 + stages]
        self._counted = ints[3 + stages : 5 + stages]  # steps_in_trial and elapsed

    def __setstate__(self, state: dict[str, Any]) -> None:  # copy.deepcopy and pickle: one block again
        self.__dict__.update(state)
        self._name_rows()

    # ------------------------------------------------------------------ resets
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seeds = self._seeds(seed)
        if options is not None and not isinstance(options, dict):
            raise EnvOptionError(f"options must be a dict or None, got {type(options).__name__}")
        options = dict(options or {})
        mask = self._reset_mask(options.pop("reset_mask", None))
        if not self._started and not mask.all():
            raise ResetNeeded("reset every sub-env once, without reset_mask, before resetting some of them")
        fixed = parse_options(options or None, self.task)
        envs = np.flatnonzero(mask)
        for i in envs:
            self._streams.seed(int(i), seeds[i])
        self._started = True
        self._new_episodes(envs, fixed)
        self._needs_reset[envs] = False
        return self._observe(), self._infos(mask, _no_drops(self.num_envs, self.task.attributes))

    def _seeds(self, seed: Any) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            return [int(seed) + i for i in range(self.num_envs)]
        if not isinstance(seed, (list, tuple, np.ndarray)):
            raise EnvOptionError(f"seed must be an int, a list of num_envs ints (or None), or None; got {shown(seed)}")
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise EnvOptionError(f"seed: a list of seeds must have num_envs={self.num_envs} of them, got {len(seeds)}")
        return seeds

    def _reset_mask(self, mask: Any) -> np.ndarray:
        if mask is None:
            return np.ones(self.num_envs, dtype=bool)
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
            got = f"{mask.dtype} of shape {mask.shape}" if isinstance(mask, np.ndarray) else shown(mask)
            raise EnvOptionError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), got {got}")
        if not mask.any():
            raise EnvOptionError("options['reset_mask'] must reset at least one sub-env")
        return mask.copy()

    def _new_episodes(self, envs: np.ndarray, fixed: dict[str, int] | None = None, *, draw: bool = True) -> None:
        """``ShapeSortEnv.reset`` for ``envs``: a new episode and its first object (and queue).
        ``draw=False`` (no queue) leaves the first object to :meth:`_next_objects`, which draws
        it as it draws a trial's next object."""
        fixed = dict(fixed or {})
        if "level" in fixed:
            self.level[envs] = fixed.pop("level")
        self._ints[: 5 + self.task.stages, envs] = 0  # stage, trial, the counts, steps_in_trial, elapsed
        self.score[envs] = 0.0
        self.trial_right[envs] = True
        self.x[envs] = START_X
        if not draw:
            return
        stages, ahead = self.task.stages, min(self.task.queue, self.max_trials - 1)
        drawn = self._streams.take(envs, stages * (1 + ahead)).reshape(len(envs), 1 + ahead, stages)
        values = drawn[:, 0]
        for stage, name in enumerate(self.task.attributes):  # drawn even when fixed: the stream stays put
            if name in fixed:
                values[:, stage] = fixed[name]
        self.obj[envs] = self._index(values)
        self._show(envs)
        if self.task.queue:
            self.queued[envs] = -1
            self.queued[envs, :ahead] = self._index(drawn[:, 1:])

    def _next_objects(self, envs: np.ndarray) -> None:
        """``ShapeSortEnv._new_object`` after a trial: the next object, drawn or from the queue."""
        stages, queue = self.task.stages, self.task.queue
        self.stage[envs], self.steps_in_trial[envs] = 0, 0
        self.trial_right[envs] = True
        if not queue:
            self.obj[envs] = self._index(self._streams.take(envs, stages))
            self.x[envs] = START_X
            self._show(envs)
            return
        # the queue moves up; it draws only objects the episode will reach; x stays where it was
        self.obj[envs] = self.queued[envs, 0]
        self.queued[envs, :-1] = self.queued[envs, 1:]
        self.queued[envs, -1] = -1
        more = envs[self.trial[envs] + queue < self.max_trials]
        self.queued[more, -1] = self._index(self._streams.take(more, stages))
        self._show(envs)

    def _index(self, values: np.ndarray) -> np.ndarray:
        """Flat object indices of ``(..., stages)`` attribute values (``SortTask.object_index``)."""
        return values @ self._place_values

    def _show(self, envs: np.ndarray) -> None:
        obj = self.obj.take(envs)
        for names, on_show in zip(self._object_names, self._shown):
            on_show[envs] = names.take(obj)

    # ------------------------------------------------------------------ steps
    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise ResetNeeded("step() called before reset(): call envs.reset() first")
        n, mode = self.num_envs, self.autoreset_mode
        resetting = self._needs_reset  # replaced, not changed, below
        stepping = ~resetting
        if mode == AutoresetMode.DISABLED and resetting.any():
            which = ", ".join(map(str, np.flatnonzero(resetting)[:8]))
            raise ResetNeeded(f"sub-envs {which} ended: reset them with options={{'reset_mask': mask}} first")
        move, drop = parse_actions(actions, stepping, self.continuous)
        starting = None  # the envs whose first object waits for the trials' next objects
        if mode == AutoresetMode.NEXT_STEP and resetting.any():
            # Without a queue, a first object is drawn as a trial's next one is: from the env's
            # own stream, which nothing else reads in this step, so both go in one draw.
            starting = None if self.task.queue else resetting
            self._new_episodes(np.flatnonzero(resetting), draw=starting is None)
        self._counted += stepping  # steps_in_trial and elapsed
        drop &= stepping
        if self.continuous:
            moved = np.minimum(float(WIDTH), np.maximum(0.0, self.x + move * MOVE_PX))
            np.copyto(self.x, moved, where=stepping & ~drop)
        else:  # move is a MOVE_OFFSET
            np.copyto(self.x, WITHIN_WALLS.take(self.x + move), where=stepping)
        rewards, terminated, drops = self._drops(drop, starting)
        truncated = stepping & (self.elapsed >= self.max_episode_steps)
        ended = terminated | truncated
        self._needs_reset = ended  # the step's own array, not handed out
        if mode != AutoresetMode.SAME_STEP or not ended.any():
            return self._observe(), rewards, terminated, truncated, self._infos(None, drops)
        envs = np.flatnonzero(ended)
        final_obs = np.full(n, None, dtype=object)  # as VectorEnv._add_info keeps them: one array each
        for i, last in zip(envs, self._observe()[envs]):
            final_obs[i] = last
        final_info = self._infos(ended, drops)
        self._new_episodes(envs)
        self._needs_reset = np.zeros(n, dtype=bool)  # every env that ended has started again
        none = _no_drops(self.num_envs, self.task.attributes)  # the reset envs show their reset's info
        drops = {key: np.where(ended, none[key], array) for key, array in drops.items()}
        infos = self._infos(None, drops)
        infos.update(final_obs=final_obs, _final_obs=ended.copy(), final_info=final_info, _final_info=ended.copy())
        return self._observe(), rewards, terminated, truncated, infos

    def _drops(
        self, drop: np.ndarray, starting: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """``ShapeSortEnv._drop`` for the envs in ``drop``: the rewards, terminations and what each
        env's info says of its drop. Computed over every env and kept where ``drop`` holds: at
        thousands of envs that is cheaper than gathering the few that drop. The envs in
        ``starting`` (a new episode's, none of them dropping) get their first object with the
        next objects of the trials that end."""
        task, stage, obj = self.task, self.stage, self.obj  # read here before the drops change them
        if self.continuous:
            bins = np.minimum((self.x * task.n_bins // WIDTH).astype(np.int64), task.n_bins - 1)
        else:
            bins = self._bin_of_x.take(np.asarray(self.x, dtype=np.intp))  # int64 already: no copy
        hit = bins == self._stage_values.take(stage * task.n_objects + obj)  # take indexes the flat array
        correct = drop & hit
        self.correct += correct & (stage == self._stage_ids)  # each drop in its stage's row
        # what the info says of the drop: -1 where none; an array each, not rows of one block (why:
        # docs/results.md, the native vector env); keys in _no_drops' order, which _info_keys follows
        none = np.int64(-1)
        drops = {"dropped": drop, "drop_stage": np.where(drop, stage, none), "drop_bin": np.where(drop, bins, none),
                 "correct": correct}  # fmt: skip
        drops.update((key, np.where(drop, values.take(obj), none))
                     for key, values in zip(self._sorted_keys, self._stage_values))  # fmt: skip
        self.trial_right &= hit | ~drop
        on = stage + 1 < self.level
        self.stage += drop & on  # same object, same x, now on the next conveyor: stage is not read after
        last = drop & ~on
        bonus = last & self.trial_right  # only after right drops: bonus implies correct
        # the reward by what happened: nothing, a wrong drop, a right one, a right one with the bonus
        rewards = self._rewards.take(drop.view(np.int8) + correct.view(np.int8) + bonus.view(np.int8))
        self.all_correct += bonus
        self.trial += last
        terminated = last & (self.trial >= self.max_trials)
        next_object = last ^ terminated  # the trials that ended, less the episodes that did
        if starting is not None:
            next_object |= starting
        self._next_objects(np.flatnonzero(next_object))
        self.score += rewards
        drops["trial_end"] = last
        return rewards, terminated, drops

    # ------------------------------------------------------------------ what the envs show
    def _observe(self) -> np.ndarray:
        queued = self.queued if self.task.queue else None
        return self._frames.observe(self.stage, self.obj, self.x, queued, self.trial_right)

    def _infos(self, mask: np.ndarray | None, drops: dict[str, np.ndarray]) -> dict[str, Any]:
        """The single env's info of each env in ``mask`` (None: every env), as arrays with ``_key``
        masks (zeros, or None, where the mask is off), keys in its order. Each array is the
        caller's own: the integer ones are copies of the state's rows, each its own array."""
        stages = self.task.stages
        off = None if mask is None or mask.all() else ~mask  # the envs whose info is blank
        ints, x, score = [row.copy() for row in self._ints[: 4 + stages]], self.x.copy(), self.score.copy()
        shown = [names.copy() for names in self._shown]
        if off is not None:
            for row in ints:
                row[off] = 0
            x[off], score[off] = 0, 0.0
            for names in shown:
                names[off] = None
        # in the order of _info_keys
        values = [ints[0], ints[1], *shown, x, score, ints[1].copy(), *ints[2 : 3 + stages], ints[3 + stages]]
        if off is None:
            values += drops.values()
        else:
            values += (np.where(off, np.zeros_like(array), array) for array in drops.values())
        # a mask each, as VectorEnv._add_info makes them (callers write to them): the rows of one block
        masks = np.ones((len(values), self.num_envs), dtype=bool)
        if off is not None:
            masks[:, off] = False
        items: list[np.ndarray] = [masks[0]] * (2 * len(values))  # each key, then its mask
        items[::2], items[1::2] = values, masks
        return dict(zip(self._info_keys, items))

    # ------------------------------------------------------------------ RNG state
    @property
    def np_random_seed(self) -> tuple[int | None, ...]:  # type: ignore[override]  # as SyncVectorEnv's
        """Each sub-env's ``np_random_seed``, as ``SyncVectorEnv`` gives them: the seed of its last
        seeded reset, -1 after ``set_rng_state``, None before its first reset."""
        return tuple(self._streams.seeds)

    def get_rng_state(self, env: int) -> dict[str, Any]:
        """Sub-env ``env``'s ``np_random`` state, as :meth:`ShapeSortEnv.get_rng_state` gives it."""
        return self._streams.get_state(env)

    def set_rng_state(self, env: int, state: dict[str, Any]) -> None:
        """Restore sub-env ``env``'s stream, so that it draws on as a resumed single env would."""
        self._streams.set_state(env, state)


def _no_drops(n: int, attributes: tuple[str, ...]) -> dict[str, np.ndarray]:
    """What the info of ``n`` envs that did not drop says of a drop."""
    none = np.full(n, -1, dtype=np.int64)
    return {"dropped": np.zeros(n, dtype=bool), "drop_stage": none, "drop_bin": none.copy(),
            "correct": np.zeros(n, dtype=bool), **{f"sorted_{a}": none.copy() for a in attributes},
            "trial_end": np.zeros(n, dtype=bool)}  # fmt: skip


def make_vec(env_id: str, num_envs: int = 1, **kwargs: Any) -> ShapeSortVectorEnv:
    """The native vector env of a registered shapesort id: ``num_envs`` sub-envs with the id's
    kwargs, overridden by ``kwargs`` (``max_episode_steps``, ``autoreset_mode`` and the env's own)."""
    from shapesort.rules.spec import ENV_IDS  # registered as the package was imported

    if env_id not in ENV_IDS:
        raise EnvOptionError(f"unknown env id {env_id!r}; shapesort registers {', '.join(ENV_IDS)}")
    envs = gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point", **kwargs)  # with its spec
    assert isinstance(envs, ShapeSortVectorEnv)
    return envs
