"""The training config: :class:`TrainConfig`, its presets, and loading it from flags and files.

The docstring under each field is its ``--help`` (CleanRL's style); its metadata carries the
help too, with the field's type, range and choices, and whether a resumed run may change it
(:mod:`shapesort.training.options`). A value from a flag or from a JSON or TOML file gets the
same checks and the same one-line error.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import fields
from typing import Any

from shapesort.errors import ConfigError
from shapesort.rules.spec import DEFAULT_TRIALS, ENV_ID, MAX_TRIALS, same_task_id
from shapesort.rules.task import SortTask, task_of
from shapesort.training.auto_values import (
    AUTO_ENTROPY_PER_ACTION,
    AUTO_EPISODES,
    VALUE_STATES_PER_ENV_STEP,
    auto_threads,
    buffer_capacity,
    env_settings,
    learner_for,
    observes_frames,
    resolve_auto,
)
from shapesort.training.options import (
    ENV_CHOICES,
    NOT_BLANK,
    SEED_BOUNDS,
    above,
    at_least,
    between,
    flag_of,
    options,
    setting,
)

RENDER_CHOICES = ("none", "human")
DEVICE_CHOICES = ("auto", "cpu", "cuda")
LOSS_CHOICES = ("mse", "huber")
ALGO_CHOICES = ("auto", "dqn", "sac")
#: Ceilings far past any use of this task, which keep a typo from building a million envs or a
#: network of terabytes before any error could say so.
MAX_NUM_ENVS, MAX_HIDDEN = 4096, 1 << 14
CURRICULUM_SCHEDULE = ("curriculum_threshold", "curriculum_level_steps", "curriculum_mix", "curriculum_epsilon")

#: ``paper``: the seed paper's values exactly (section VI): MSE, Adam 1e-3, gamma 0.99,
#: batch 64, a 50k buffer, epsilon x0.98 per episode, a target sync every 10 episodes,
#: 1-step targets bootstrapped across trials, an update every env step, and no early stop.
PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {
        "lr": 1e-3, "lr_end_factor": 1.0, "lr_tail_factor": 1.0, "fourier": 0, "buffer_size": 50_000,
        "eps_decay": 0.98, "gamma": 0.99, "n_step": 1, "update_every": 1, "target_sync_episodes": 10,
        "target_sync_steps": 0, "trial_end_terminal": False, "stop_at_return": None, "stop_at_steps_ratio": None,
        "episodes": 2000,
    },
}  # fmt: skip
PRESET_CHOICES = tuple(PRESETS)


@options
class TrainConfig:
    """Everything that defines a training run; the docstring under each field is its ``--help``.

    The defaults are the ``default`` preset, which solves ShapeSort; ``PRESETS["paper"]`` holds
    the seed paper's exact values (section VI). Fields marked ``fixed`` define the learner: a
    resumed run keeps the checkpoint's values and refuses a flag that changes them.
    """

    # ---- the task
    env: str = setting(ENV_ID, str, choices=ENV_CHOICES, fixed=True)
    """the env to train on: v0, or a harder variant of the family (the docs: the env pages)"""
    env_kwargs: dict = setting({}, dict, fixed=True)
    """env keyword arguments as a JSON object, over the id's own, e.g. '{"n_bins": 5}'"""
    curriculum: bool = setting(False, bool, fixed=True)
    """sort the first attribute alone, then add a stage each time the greedy return at a level reaches
    --curriculum-threshold of its best; no rung measured reaches its stop sooner (docs: the curriculum sweep)"""
    curriculum_threshold: float = setting(0.9, float, between(0, 1, open_low=True), fixed=True)
    """the share of a level's best greedy return that moves a curriculum run to the next level"""
    curriculum_level_steps: int | None = setting(None, int, at_least(1), optional=True, metavar="N", fixed=True)
    """also move a curriculum run up once it has spent N env steps at a level ('none': the threshold alone)"""
    curriculum_mix: float = setting(0.0, float, between(0, 1), fixed=True)
    """the share of a curriculum run's episodes past level 1 that replay a lower level, drawn uniformly"""
    curriculum_epsilon: float | None = setting(None, float, between(0, 1), optional=True, metavar="E", fixed=True)
    """start each new curriculum level from at least epsilon E, to find its new bins ('none': decay on)"""

    # ---- the run
    episodes: int | str = setting("auto", int, at_least(1), words=("auto",), metavar="N")
    """total episodes to reach, a resumed run's too ('auto': the env's budget from the ladder: 500 for v0)"""
    seed: int = setting(0, int, SEED_BOUNDS, fixed=True)
    """seed of every random stream (env, buffer, exploration, torch)"""
    checkpoint_dir: str = setting("checkpoints", str, NOT_BLANK, metavar="DIR")
    """folder for checkpoint.pt, model.pt, best.pt, metrics.csv"""
    fresh: bool = setting(False, bool)
    """start over: the folder's previous run (its checkpoints, model, best policy, curve and
    tensorboard logs) is removed once the new run is built"""
    trials: int = setting(DEFAULT_TRIALS, int, between(1, MAX_TRIALS), fixed=True)
    """trials per episode (the env's max_trials)"""
    render: str = setting("none", str, choices=RENDER_CHOICES)
    """none, or human to watch training in a window (slow)"""
    device: str = setting("auto", str, choices=DEVICE_CHOICES)
    """auto (CUDA when present), cpu or cuda"""
    preset: str = setting("default", str, choices=PRESET_CHOICES, fixed=True)
    """default (solves the task) or paper (the seed paper's exact values; in Python,
    TrainConfig.from_preset("paper", ...) sets them)"""
    eval_every: int = setting(1, int, at_least(1))
    """greedy evaluation every this many episodes"""
    values_every: int | str = setting("auto", int, at_least(0), words=("auto",), metavar="N")
    """measure the greedy network against the exact optimal values Q* (metrics.csv's q_bias,
    q_abs_error, argmax_agreement) at the first greedy evaluation after every N env steps (0:
    never; 'auto': a trial's states / 16, near a tenth of the updates' cost: every round in v0,
    every 2,624 env steps in Texture); not with a queue, nor without the trial cut (no exact Q*)"""
    stop_at_return: float | str | None = setting("best", float, optional=True, metavar="R", words=("best",))
    """stop once the greedy return reaches this, capped at the env's best ('best': the best, 150
    in v0; 'none' trains all episodes)"""
    stop_at_steps_ratio: float | None = setting(1.05, float, at_least(1), optional=True, metavar="X")
    """and stop only once the greedy policy's expected steps per trial are at most X times the
    shortest possible (14.375 in v0): a sorting line pays for every extra move ('none': the
    return alone; ignored with a queue, where no shortest path is fixed)"""
    max_env_steps: int | None = setting(None, int, at_least(1), optional=True)
    """also stop after the episode in which this many env steps is reached ('none': no cap)"""
    checkpoint_seconds: float = setting(10.0, float, at_least(0))
    """seconds of training between checkpoints (0: after every round), and at least 9 times the
    last one's write, so writes take at most a tenth of a run; the run's end, Ctrl-C and
    SIGTERM write one too, so only a kill -9 loses training. A checkpoint writes the agent
    (~2 MB) and the replay transitions added since the last one, in DIR/buffer/"""
    checkpoint_buffer: bool = setting(True, bool)
    """keep the replay buffer beside checkpoint.pt, in DIR/buffer/ (needed for an exact resume;
    without it a resume starts with an empty buffer)"""
    tensorboard: bool = setting(False, bool)
    """log return, accuracy, loss, epsilon, greedy return and steps/s to DIR/tensorboard (pip install tensorboard)"""
    num_envs: int = setting(1, int, between(1, MAX_NUM_ENVS), fixed=True)
    """envs stepped in lockstep with one batched forward pass, at most 4,096 (each is built and
    kept as its own env); with more than one, updates_per_step counts vector steps (as SB3 does)"""
    threads: int | str = setting("auto", int, at_least(1), words=("auto",), metavar="N")
    """torch CPU threads; a run repeats exactly for a fixed count ('auto': 2 where the CPU has them and the
    net reads vectors, 1 for frames; docs: torch threads)"""
    progress: bool = setting(True, bool)
    """show a progress bar (on stderr, when it is a terminal)"""

    # ---- the learner (fixed for the life of a run: a resume keeps the checkpoint's)
    algo: str = setting("auto", str, choices=ALGO_CHOICES, fixed=True)
    """dqn (Double DQN, for the discrete ids) or sac (Soft Actor-Critic, Haarnoja et al., 2018,
    for continuous actions); 'auto' picks the one the env's actions take"""
    tau: float = setting(0.005, float, between(0, 1, open_low=True), fixed=True)
    """SAC: the target critics' Polyak step toward the critics after every update"""
    target_entropy: float | str = setting("auto", float, words=("auto",), metavar="H", fixed=True)
    """SAC: the policy entropy that its temperature's tuning holds ('auto': -4, twice minus the
    actions' dimension: at Haarnoja et al.'s -2 paths ran long); higher keeps exploring longer"""
    random_steps: int = setting(40_000, int, at_least(0), metavar="N", fixed=True)
    """SAC: the first N env steps play uniform random actions, each held for a zeta-drawn number
    of steps (Dabney et al., 2021), so that the replay holds trips to the far bins before the
    policy acts (0: the policy from the first step; at 20,000 some far bins stayed unvalued)"""
    lr: float = setting(2e-3, float, above(0), fixed=True)
    """Adam learning rate; higher learns faster, lower is steadier (the paper: 1e-3)"""
    lr_end_factor: float = setting(0.1, float, between(0, 1, open_low=True), fixed=True)
    """anneal the learning rate linearly from --lr to this fraction of it over --lr-decay-steps env
    steps, then hold it, set at the start of each round (torch's LinearLR end_factor; 1: constant).
    A larger task's greedy policy then settles instead of swinging between rounds, at the cost of
    learning more slowly late on"""
    lr_decay_steps: int = setting(150_000, int, at_least(1), fixed=True)
    """env steps over which the learning rate anneals from --lr to --lr-end-factor x --lr"""
    lr_tail_factor: float = setting(0.1, float, between(0, 1, open_low=True), fixed=True)
    """after --lr-decay-steps, anneal the learning rate on, linearly, to this fraction of where the first
    anneal ended, over --lr-tail-steps more env steps, then hold it (1: hold from the end of the first
    anneal; a constant rate stays constant). Only a run longer than --lr-decay-steps meets it, such as
    Texture's, whose greedy policy keeps swinging at the first anneal's floor"""
    lr_tail_steps: int = setting(150_000, int, at_least(1), fixed=True)
    """env steps over which the learning rate's tail anneals, after --lr-decay-steps"""
    gamma: float | str = setting("auto", float, between(0, 1, open_low=True), words=("auto",), metavar="G", fixed=True)
    """discount factor ('auto': the shortest horizon of 0.9, 0.95, 0.97 and 0.99 whose discounted
    optimum still sorts every object right, from the env's rules: 0.9 in v0, 0.95 with size, 0.97
    with texture). Higher looks further ahead but shrinks the value gap between neighbouring
    moves (at 0.99 the paper's agent settles into move loops); lower can make a wrong drop worth
    more than a long walk to the right bin"""
    hidden: int = setting(256, int, between(1, MAX_HIDDEN), fixed=True)
    """width of the networks' two hidden layers (the paper: 256; SAC's actor and critics too); wider
    holds the values of a task with more objects more precisely (benchmarks/fit_bound.py), at an
    update cost that grows with its square; at most 16,384"""
    batch_size: int = setting(64, int, at_least(1), fixed=True)
    """minibatch size; larger gives smoother updates that cost more"""
    buffer_size: int | str = setting("auto", int, at_least(1), words=("auto",), metavar="N", fixed=True)
    """replay buffer capacity in transitions ('auto': 200,000 for vector observations, 50,000 for
    frames, which take 24.6 kB each at 64x64). Larger keeps older experience longer: a task with
    many objects, such as Texture, then keeps the values of the objects it has not met lately,
    at the cost of learning from staler moves (the paper: 50,000)"""
    eps_start: float = setting(1.0, float, between(0, 1), fixed=True)
    """initial epsilon (the share of random actions)"""
    eps_decay: float = setting(0.95, float, between(0, 1, open_low=True), fixed=True)
    """epsilon multiplier after each episode; smaller exploits sooner and risks a poor policy
    (the paper: 0.98)"""
    eps_min: float = setting(0.05, float, between(0, 1), fixed=True)
    """epsilon floor"""
    target_sync_episodes: int = setting(0, int, at_least(0), fixed=True)
    """copy the policy net to the target net every N episodes (0: off)"""
    target_sync_steps: int = setting(100, int, at_least(0), fixed=True)
    """copy the policy net to the target net every N env steps (0: off); more often spreads
    values along the move chain faster, less often is steadier (1: no target network)"""
    double: bool = setting(True, bool, fixed=True)
    """Double DQN targets, the policy net's next action valued by the target net (the paper; van
    Hasselt et al., 2016); --no-double: the target net's own max, as DQN (Mnih et al., 2015)"""
    advantage_learning: float = setting(0.0, float, between(0, 1, open_high=True), metavar="A", fixed=True)
    """each target less A times the target net's gap from the best action to the taken one (Bellemare
    et al., 2016): wider gaps between the best move and the rest, whose values are then not Q* (0: off)"""
    n_step: int = setting(1, int, at_least(1), fixed=True)
    """steps per bootstrapped return; more spreads rewards back faster but adds bias from
    exploratory moves (no off-policy correction), which lasts as long as the buffer keeps them:
    pair it with a smaller --buffer-size"""
    updates_per_step: int = setting(1, int, at_least(1), fixed=True)
    """gradient updates per env step; more learns more per step, costs more time"""
    update_every: int = setting(2, int, at_least(1), fixed=True)
    """env steps between updates, as SB3's train_freq (the paper: 1): 2 halves the updates' share of the
    time, so a run solves in fewer seconds but more env steps (--num-envs: each vector step past a multiple)"""
    learning_starts: int = setting(64, int, at_least(0), fixed=True)
    """env steps before the first update"""
    loss: str = setting("mse", str, choices=LOSS_CHOICES, fixed=True)
    """mse (the paper) or huber (less swayed by large TD errors)"""
    trial_end_terminal: bool = setting(True, bool, fixed=True)
    """do not bootstrap across the end of a trial (the next object is independent of the past)"""
    fourier: int | str = setting("auto", int, between(0, 32), words=("auto",), metavar="N", fixed=True)
    """Fourier features of the observation's scalars, the stage and x: sin and cos of pi k x for
    k = 1..N, before the first layer (0: the paper's raw inputs; 'auto': 4, and 8 for a task of
    four stages, such as texture). A task's values turn sharply at every bin edge along x, which a
    ReLU MLP fed x / 800 alone learns slowly; more frequencies hold the values of more objects, at
    a little more cost. Frames go to the CNN as they are, whatever N"""
    frame_encoder: str = setting("sprite", str, choices=("sprite", "patch", "atari"), fixed=True)
    """pixels: the CNN's convolutions, 'sprite' (8 filters on each 4x4 patch, then 8 on 3x3 windows of
    patches: about 0.6 MFLOP a 64x64 frame), 'patch' (16 and 16: 1.2 MFLOP, the default before) or
    'atari' (the Atari DQN's, Mnih et al., 2015, at half width: 2.7 MFLOP)"""
    autograd: bool = setting(False, bool, fixed=True)
    """update through autograd instead of the hand-derived backward pass: the same math, to float
    rounding, so the run takes another path; slower on a CPU (for checking the update)"""
    dueling: bool = setting(False, bool, fixed=True)
    """a dueling head (Wang et al., 2016): value and mean-subtracted advantage streams on one trunk"""
    per: bool = setting(False, bool, fixed=True)
    """prioritized replay (proportional, over a sum tree): replays surprising transitions more
    often, at some cost per update and a checkpoint that also holds the priorities"""
    per_alpha: float = setting(0.6, float, between(0, 1), fixed=True)
    """how strongly priorities skew sampling (0: uniform; Schaul et al.: 0.6)"""
    per_beta_start: float = setting(0.4, float, between(0, 1), fixed=True)
    """importance-sampling correction at the start, annealed to 1 (full correction): lower learns
    faster from rare transitions early, with more bias"""
    per_beta_steps: int = setting(100_000, int, at_least(1), fixed=True)
    """env steps over which the correction anneals from --per-beta-start to 1"""
    per_eps: float = setting(1e-3, float, above(0), fixed=True)
    """added to every |TD error| so that no transition's priority reaches 0"""

    def __post_init__(self) -> None:  # after every field's own check (options)
        if not self.target_sync_episodes and not self.target_sync_steps:
            raise ConfigError("target_sync_episodes and target_sync_steps: one of them must be > 0, got 0 and 0")
        if self.eps_min > self.eps_start:
            raise ConfigError(f"eps_min: expected at most eps_start ({self.eps_start:g}), got {self.eps_min:g}")
        from shapesort.registration import check_env_kwargs  # here: --help never imports gymnasium

        check_env_kwargs(self.env, self.env_kwargs)
        kwargs = self.env_settings
        if bool(kwargs.get("continuous")) != (self.learner == "sac"):  # before a folder or a sweep exists
            takes = "continuous actions: --algo sac" if kwargs.get("continuous") else "Discrete(3) actions: --algo dqn"
            raise ConfigError(f"algo {self.algo}: env {self.env} takes {takes}")
        flags = {"--per": self.per, "--dueling": self.dueling, "--loss": self.loss != "mse",
                 "--no-double": not self.double, "--n-step": self.n_step > 1,
                 "--advantage-learning": self.advantage_learning > 0, "--autograd": self.autograd,
                 "--values-every": self.values_every not in ("auto", 0),
                 "--curriculum-epsilon": self.curriculum_epsilon is not None}  # fmt: skip
        pixels = observes_frames(kwargs)
        if not pixels and self.frame_encoder != TrainConfig.frame_encoder:
            raise ConfigError(f"--frame-encoder {self.frame_encoder}: frames' alone (env {self.env} observes vectors)")
        dqn_only = [f for f, on in flags.items() if on] + ["pixels"] * pixels
        if self.learner == "sac" and dqn_only:
            why = "; SAC takes vector observations" if pixels else ""
            raise ConfigError(f"algo sac: {', '.join(dqn_only)}: the DQN's alone{why}")
        sac_only = [flag_of(name) for name in ("tau", "target_entropy", "random_steps")
                    if getattr(self, name) != getattr(TrainConfig, name)]  # fmt: skip
        if self.learner == "dqn" and sac_only:  # the DQN explores by epsilon, and syncs its target by steps
            raise ConfigError(f"{', '.join(sac_only)}: SAC's alone (the DQN explores by --eps-*)")
        schedule = [flag_of(name) for name in CURRICULUM_SCHEDULE[1:]  # a threshold alone: as before
                    if getattr(self, name) != getattr(TrainConfig, name)]  # fmt: skip
        if schedule and not self.curriculum:  # the fields that shape a curriculum need one
            raise ConfigError(f"{', '.join(schedule)}: a curriculum's schedule, and --curriculum is off")
        if self.target_entropy != "auto" and float(self.target_entropy) > 2 * math.log(2):
            raise ConfigError(
                f"target_entropy: expected at most 2 log 2 (uniform actions), got {self.target_entropy:g}"
            )
        own = [name for name, value in PRESETS[self.preset].items() if value != getattr(TrainConfig, name)]
        if own and all(getattr(self, name) == getattr(TrainConfig, name) for name in own):  # preset="paper" alone
            raise ConfigError(
                f"preset {self.preset!r}: none of its values is set; TrainConfig.from_preset({self.preset!r}) sets them"
            )
        if buffer_capacity(self.buffer_size, pixels) < self.batch_size:  # no batch is ever sampled
            raise ConfigError(f"buffer_size {self.buffer_size}: below batch_size {self.batch_size}, nothing is learned")

    @classmethod
    def from_preset(cls, preset: str = "default", **overrides: Any) -> TrainConfig:
        """The preset's values, with ``overrides`` on top."""
        if preset not in PRESETS:
            raise ConfigError(f"preset: expected one of {', '.join(PRESETS)}, got {preset!r}")
        return cls(**{**PRESETS[preset], **overrides, "preset": preset})

    def learning_rate(self, env_steps: int) -> float:
        """The learning rate after ``env_steps`` env steps: ``lr``, annealed towards ``lr_end_factor * lr``, then on
        by ``lr_tail_factor`` (a factor of 1 holds each anneal's start exactly; a constant rate stays constant)."""
        first = self.lr + (self.lr * self.lr_end_factor - self.lr) * min(1.0, env_steps / self.lr_decay_steps)
        if env_steps <= self.lr_decay_steps or self.lr_end_factor == 1.0:  # a constant rate stays so
            return first
        progress = min(1.0, (env_steps - self.lr_decay_steps) / self.lr_tail_steps)
        return first + (first * self.lr_tail_factor - first) * progress

    @property
    def task(self) -> SortTask:
        """The rules that ``env`` with ``env_kwargs`` plays; a run resolves it once and passes it on."""
        return task_of(self.env, self.env_kwargs)

    @property
    def stop_target(self) -> float | None:
        """The greedy return to stop at: ``stop_at_return``, capped at the best possible (at the hardest level)."""
        if self.stop_at_return is None:
            return None
        best = self.task.best_return(self.trials)
        return best if self.stop_at_return == "best" else min(float(self.stop_at_return), best)

    @property
    def episode_budget(self) -> int:
        """The episodes to reach: ``episodes``, with 'auto' the env's budget (``AUTO_EPISODES``)."""
        same = same_task_id(self.env, self.env_kwargs)  # None where the kwargs make a task no id is
        return AUTO_EPISODES.get(same or "", 500) if self.episodes == "auto" else int(self.episodes)

    @property
    def learner(self) -> str:
        """``algo``, with 'auto' the learner the env's actions take: sac for continuous ones."""
        return self.algo if self.algo != "auto" else learner_for(self.env_settings)

    @property
    def env_settings(self) -> dict[str, Any]:
        """The env's keyword arguments (:func:`env_settings` of ``env`` and ``env_kwargs``)."""
        return env_settings(self.env, self.env_kwargs)

    def sac_target_entropy(self, action_dim: int) -> float:
        """SAC's target entropy: ``target_entropy``, with 'auto' ``AUTO_ENTROPY_PER_ACTION`` a dimension."""
        return AUTO_ENTROPY_PER_ACTION * action_dim if self.target_entropy == "auto" else float(self.target_entropy)

    @property
    def discount(self) -> float:
        """The discount the learner uses: ``gamma``, with 'auto' worked out for the env."""
        return float(resolve_auto("gamma", self.gamma, self.task))

    @property
    def fourier_frequencies(self) -> int:
        """The Fourier frequencies of the network's inputs: ``fourier``, with 'auto' worked out for the env."""
        return int(resolve_auto("fourier", self.fourier, self.task))

    @property
    def values_interval(self) -> int:
        """The env steps between value measurements: ``values_every``, 'auto' worked out for the
        env's trial states; 0: none (also where no Q* is exact)."""
        task = self.task
        if not self.trial_end_terminal or task.queue or self.learner == "sac":  # an actor has no Q-table
            return 0
        if self.values_every == "auto":
            return -(-task.stages * task.n_objects * len(task.grid_bins) // VALUE_STATES_PER_ENV_STEP)
        return int(self.values_every)

    @property
    def torch_threads(self) -> int:
        """``threads``, with 'auto' ``AUTO_THREADS`` (at most the CPUs this process may use)."""
        return auto_threads(observes_frames(self.env_settings)) if self.threads == "auto" else int(self.threads)

    def replay_capacity(self, obs_shape: tuple[int, ...]) -> int:
        """The replay buffer's capacity: ``buffer_size``, with 'auto' worked out for the observation."""
        return buffer_capacity(self.buffer_size, len(obs_shape) == 3)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: The fields a resumed run may not change (those marked ``fixed``).
FIXED_ON_RESUME: tuple[str, ...] = tuple(f.name for f in fields(TrainConfig) if f.metadata["fixed"])


#: Learner fields added after 0.1.0: the value a checkpoint or config file written without the
#: field was trained with (for most, not the field's default).
BEFORE_THE_FIELD: dict[str, Any] = dict(
    lr_end_factor=1.0, fourier=0, lr_tail_factor=1.0, update_every=1, double=True, algo="auto", tau=0.005,
    target_entropy="auto", random_steps=0, frame_encoder="atari", advantage_learning=0.0,
)  # fmt: skip


def with_fields_before(saved: dict[str, Any]) -> dict[str, Any]:
    """``saved``, a config that a run wrote, with each learner field it lacks at the value the run
    was trained with: ``BEFORE_THE_FIELD``'s, and ``autograd`` on where the env observes frames
    (the hand-derived update took the CNN with the field; the MLP's had it before)."""
    filled = {**BEFORE_THE_FIELD, **saved}
    if "autograd" not in saved:
        filled["autograd"] = observes_frames(env_settings(filled.get("env", ENV_ID), filled.get("env_kwargs") or {}))
    return filled
