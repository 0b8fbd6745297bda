"""Train the Double DQN: :func:`train`, the loop over rounds that drives a :class:`TrainingRun`.

As in Dopamine, the agent is kept apart from the run that drives it, and both are
checkpointed; :mod:`shapesort.training.run` holds the run.

A resumed run keeps the checkpoint's config, with the fields the user set now on top
(:func:`resumed_config`). A learner field (``fixed``) always comes from the checkpoint, and a
flag that changes one is refused; a gamma, a fourier, a buffer size or the learner (``algo``)
compares as the value it resolves to for the checkpoint's env.
"""

from __future__ import annotations

import dataclasses
import shutil
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shapesort.errors import CheckpointError, ConfigError, TrainingError, one_line
from shapesort.files.atomic import remove_stale_temp_files
from shapesort.files.checkpoint import CHECKPOINT_NAME, MODEL_NAME, read_latest_checkpoint, write_model
from shapesort.files.names import BEST_NAME, CURVE_NAME, METRICS_NAME, PREVIOUS_NAME, TENSORBOARD_DIR
from shapesort.files.run_lock import RunLock, prepare_folder
from shapesort.files.segments import SEGMENTS_DIR
from shapesort.registration import shapesort_env
from shapesort.rules.discounting import sorting_gamma, sorting_share
from shapesort.rules.task import SortTask, task_of
from shapesort.training.auto_values import (
    RESOLVED,
    buffer_capacity,
    env_settings,
    learner_for,
    observes_frames,
    resolve_auto,
)
from shapesort.training.config import FIXED_ON_RESUME, TrainConfig, with_fields_before
from shapesort.training.interrupts import StopFlag
from shapesort.training.log import print_to_stderr, require_tensorboard
from shapesort.training.options import flag_of
from shapesort.training.run import CONFIG_NAME, TrainingRun

__all__ = ["CONFIG_NAME", "EARLY_REASONS", "FINISHED_REASONS", "TrainResult", "TrainingRun", "train"]

#: How a run ends as asked (it then writes model.pt), or early.
FINISHED_REASONS = ("episodes", "target", "max_env_steps")
EARLY_REASONS = ("interrupt", "sigterm", "window")
#: The files a run keeps in its folder (its replay buffer's segments go in SEGMENTS_DIR).
RUN_FILES = (CHECKPOINT_NAME, PREVIOUS_NAME, MODEL_NAME, BEST_NAME, CONFIG_NAME, METRICS_NAME, CURVE_NAME)
#: How to resume a run that train() was called on from Python with other learner settings
PYTHON_RESUME = (
    "make the config as the run was made (TrainConfig.from_preset for a preset), or name the fields set "
    "on purpose with train(config, explicit=...), or pass fresh=True to start over"
)
#: What a fresh start removes of a run before it: the files it does not write anew at once, and the
#: checkpoint, which its first checkpoint would otherwise keep as the fallback, checkpoint.prev.pt
PREVIOUS_RUN_FILES = (CHECKPOINT_NAME, PREVIOUS_NAME, MODEL_NAME, BEST_NAME, CURVE_NAME)


@dataclass
class TrainResult:
    """What a call to :func:`train` did."""

    episodes: int  # episodes completed in total (this run and before)
    env_steps: int
    greedy_return: float  # the greedy return of the final policy (model.pt's when finished)
    greedy_steps: float  # its expected steps per trial (shortest in v0: 14.375; inf if it loops)
    best_return: float
    solved_episode: int | None  # first episode whose greedy return reached the target
    solved_env_steps: int | None
    wall_seconds: float  # this call alone
    stopped_by: str  # one of FINISHED_REASONS or EARLY_REASONS
    checkpoint_dir: Path
    model_path: Path | None  # model.pt, written when the run ended as asked
    # the run's own budget and stop (a resumed run's are its checkpoint's, not the caller's flags')
    episode_budget: int = 0  # the episodes it was to reach, 'auto' worked out
    max_env_steps: int | None = None
    stop_target: float | None = None  # the greedy return that stops it (None: it trains all episodes)
    shortest_steps_per_trial: float = 0.0  # its task's (14.375 in v0)
    stop_steps_ratio: float | None = None  # the stop's bound on steps per trial over the shortest (None: none)

    @property
    def finished(self) -> bool:
        return self.stopped_by in FINISHED_REASONS


def _warn_of_a_short_horizon(config: TrainConfig, task: SortTask, log: Callable[[str], None]) -> None:
    """Say so when the discount makes a wrong drop worth more than the walk to a far bin."""
    if config.gamma == "auto":
        return
    share = sorting_share(task, config.discount)
    if share < 1.0:
        log(
            f"warning: at gamma {config.discount:g} the best discounted policy sorts only {share:.1%} of "
            f"{config.env}'s objects right (a wrong drop is worth more than a long walk to the bin); "
            f"--gamma auto would use {sorting_gamma(task):g}"
        )


def train(
    config: TrainConfig,
    *,
    explicit: set[str] | None = None,
    log: Callable[[str], None] | None = None,
    report: Callable[[dict[str, float]], None] | None = None,
) -> TrainResult:
    """Train (or resume) a Double DQN, or SAC for continuous actions (``config.algo``), as
    ``config`` says; the CLI is a thin layer over this.

    ``explicit`` names the fields that the user set on purpose: on resume, a learner field among
    them that differs from the checkpoint's is refused, and the fields not among them come from
    the checkpoint's config. By default every field counts as set.
    ``log`` prints one line (default: stderr). ``report``, when given, receives the episode,
    env steps and latest greedy return after every round (a sweep's scheduler reads them).
    ``config`` is checked again, fields set after it was made included, and left unchanged; the
    caller's torch thread count and global generator are as they were when this returns.
    """
    if not isinstance(config, TrainConfig):
        raise ConfigError(f"config: expected a TrainConfig, got {type(config).__name__}")
    # checked again, as a copy: a field set after the config was made skipped its checks
    config = dataclasses.replace(config)
    with _callers_torch_state_kept():
        return _train(config, explicit, log or print_to_stderr, report)


def _train(
    config: TrainConfig,
    explicit: set[str] | None,
    log: Callable[[str], None],
    report: Callable[[dict[str, float]], None] | None,
) -> TrainResult:
    start_time = time.perf_counter()
    created = not Path(config.checkpoint_dir).exists()
    folder = prepare_folder(Path(config.checkpoint_dir), files=RUN_FILES, folders=(SEGMENTS_DIR,))
    there = None if created else {p.name for p in folder.iterdir()}
    # the lock until model.pt is written, and while a failed start's files are removed
    with RunLock(folder), _removed_if_it_fails_untrained(folder, there):
        for stale in remove_stale_temp_files(folder, subfolders=(SEGMENTS_DIR,)):
            log(f"removed a temp file left by an interrupted run: {stale}")
        if config.tensorboard:
            require_tensorboard()
        saved, from_previous = (None, False) if config.fresh else read_latest_checkpoint(folder, log)
        if saved is not None:
            if explicit is None:  # train() called from Python: every field counts as set
                config = resumed_config(saved.config, config, set(config.to_dict()), PYTHON_RESUME)
            else:
                config = resumed_config(saved.config, config, explicit)
        task = config.task  # resolved once: the run and its log read this one
        _warn_of_a_short_horizon(config, task, log)
        with _start_run(config, task, folder, start_time=start_time, log=log) as run:
            if saved is not None:
                run.restore(saved, from_previous)
                read = folder / (PREVIOUS_NAME if from_previous else CHECKPOINT_NAME)
                log(f"resuming from {read} at episode {run.episode} ({run.env_steps} env steps)")
            elif config.fresh:  # once the run is built: a start that fails leaves the folder's run whole
                _previous_run_removed(folder, log)
            run.open_log(resumed=saved is not None)
            stopped_by = _run_rounds(run, report)
        model_path, (greedy_return, greedy_steps) = None, (run.greedy_return, run.greedy_steps)
        if stopped_by in FINISHED_REASONS:
            model_path, (greedy_return, greedy_steps) = folder / MODEL_NAME, run.final_greedy()
            write_model(model_path, run.model_file(greedy_return))
    return TrainResult(
        episodes=run.episode,
        env_steps=run.env_steps,
        greedy_return=greedy_return,
        greedy_steps=greedy_steps,
        best_return=run.best_return,
        solved_episode=run.solved_episode,
        solved_env_steps=run.solved_env_steps,
        wall_seconds=time.perf_counter() - start_time,
        stopped_by=stopped_by,
        checkpoint_dir=folder,
        model_path=model_path,
        episode_budget=run.config.episode_budget,
        max_env_steps=run.config.max_env_steps,
        stop_target=run.config.stop_target,
        shortest_steps_per_trial=run.task.optimal_steps_per_trial(),
        stop_steps_ratio=run.steps_ratio_limit,
    )


@contextmanager
def _removed_if_it_fails_untrained(folder: Path, there: set[str] | None) -> Iterator[None]:
    """What a run wrote into ``folder`` is removed where it fails with no episode logged (a device,
    a display or memory it lacks), and the folder too where the run created it (``there`` is
    None; else the names it held before): nothing is left behind to resume from. A folder that
    held a run keeps every file, and a run that logged episodes keeps them."""
    try:
        yield
    except BaseException:
        metrics = folder / METRICS_NAME
        logged = metrics.is_file() and len(metrics.read_bytes().splitlines()) > 1
        if not logged and not (there and set(RUN_FILES) & there):
            for path in [folder] if there is None else [p for p in folder.iterdir() if p.name not in there]:
                shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
        raise


def _previous_run_removed(folder: Path, log: Callable[[str], None]) -> None:
    """Remove what a run before this fresh one left, so that no command takes its model, its best
    policy, its curves or its checkpoint for this run's."""
    removed = [name for name in PREVIOUS_RUN_FILES if (folder / name).is_file()]
    for name in removed:
        (folder / name).unlink()
    if (folder / TENSORBOARD_DIR).is_dir():
        shutil.rmtree(folder / TENSORBOARD_DIR)
        removed.append(f"{TENSORBOARD_DIR}/")
    if removed:
        log(f"a fresh start: removed the previous run's {', '.join(removed)}")


@contextmanager
def _callers_torch_state_kept() -> Iterator[None]:
    """A run sets torch's thread count and seeds its global generator; the caller (a notebook,
    a sweep's trial) gets both back as they were, however the run ends."""
    import torch

    threads, generator = torch.get_num_threads(), torch.random.get_rng_state()
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.random.set_rng_state(generator)


def _start_run(config: TrainConfig, task: SortTask, folder: Path, **kwargs: Any) -> TrainingRun:
    """The run's envs, learner and replay buffer, or a one-line ``TrainingError`` where the
    learner's networks and the buffer need more memory than the machine can allocate."""
    try:
        return TrainingRun(config, task, folder, **kwargs)
    except (MemoryError, RuntimeError, ValueError) as err:
        # torch's allocator says "can't allocate memory", numpy "array is too big"
        if not isinstance(err, MemoryError) and "allocate" not in str(err) and "too big" not in str(err):
            raise
        raise TrainingError(
            f"--hidden {config.hidden} and --buffer-size {config.buffer_size}: the networks and the replay "
            "buffer need more memory than this machine can allocate"
        ) from None


def _run_rounds(run: TrainingRun, report: Callable[[dict[str, float]], None] | None = None) -> str:
    """Play rounds until the run says why it stops.

    Ctrl-C, SIGTERM and a closed training window end the run after the round in flight, which
    is finished and checkpointed first: nothing is lost, and no file is cut mid-write.
    """
    stopped_by = run.stop_reason()
    with StopFlag() as stop:
        while stopped_by is None:
            played = run.play_round()
            early = None
            if stop.signal is not None:
                early = "sigterm" if stop.signal == signal.SIGTERM else "interrupt"
            elif run.config.render == "human" and shapesort_env(run.envs[0]).window_closed:
                early = "window"
            run.finish_round(played, checkpoint=early is not None)
            stopped_by = early or run.stop_reason()
            if report is not None:
                report({"episode": run.episode, "env_steps": run.env_steps, "greedy_return": run.greedy_return})
    return stopped_by


# ---------------------------------------------------------------- what a resume keeps
def _same_learner_value(name: str, saved_cfg: dict[str, Any], config: TrainConfig) -> bool:
    """Whether ``config`` keeps the checkpoint's value of a learner field. A gamma or a fourier
    compares as the value it resolves to, so that ``--gamma 0.9`` resumes a v0 run saved with
    ``auto``, and the default's ``auto`` a v0 run saved with 4 frequencies; so does a buffer
    size (``--buffer-size 200000`` resumes a vector run saved with ``auto``)."""
    saved, now = saved_cfg.get(name), getattr(config, name)
    if (name not in RESOLVED and name not in ("buffer_size", "algo")) or saved == now:
        return bool(saved == now)
    env, env_kwargs = saved_cfg.get("env", config.env), saved_cfg.get("env_kwargs", config.env_kwargs)
    try:
        kwargs = env_settings(env, env_kwargs)
        if name == "algo":  # 'auto' is the learner that the run's env takes
            return {saved, now} <= {learner_for(kwargs), "auto"}
        if name == "buffer_size":  # 'auto' is a number for the run's observation: a vector's or a frame's
            frames = observes_frames(kwargs)
            return bool(buffer_capacity(saved, frames) == buffer_capacity(now, frames))
        task = task_of(env, env_kwargs)
        return bool(resolve_auto(name, saved, task) == resolve_auto(name, now, task))
    except (TypeError, ValueError, ConfigError):  # an old or damaged config: a change, as before
        return False


def _as_flag(name: str, value: Any, alone: bool = True) -> str:
    """A setting as the flag that sets it: ``--dueling`` or ``--no-dueling`` for a bool, else
    ``--lr 0.001`` (the value alone where not ``alone``)."""
    flag = flag_of(name)
    if isinstance(value, bool):
        return flag if value else f"--no-{flag[2:]}"
    return f"{flag} {value}" if alone else f"{value}"


def resumed_config(
    saved_cfg: dict[str, Any],
    config: TrainConfig,
    explicit: set[str],
    how_to_resume: str = "drop these flags to resume, or pass --fresh to start over",
) -> TrainConfig:
    """The checkpoint's config, with the fields that the user set now on top.

    The learner's fields (``fixed``) always come from the checkpoint, and a flag that changes
    one is refused. Every other field comes from the checkpoint too unless the user set it, so
    that a resumed paper-preset run keeps its ``stop_at_return=None`` and ``episodes``.
    """
    saved_cfg = with_fields_before(saved_cfg)
    clashes = [
        f"{_as_flag(name, getattr(config, name))} (checkpoint: {_as_flag(name, saved_cfg.get(name), alone=False)})"
        for name in FIXED_ON_RESUME
        if name in explicit and not _same_learner_value(name, saved_cfg, config)
    ]
    if clashes:
        raise TrainingError(
            "the checkpoint was trained with other settings: " + ", ".join(clashes) + f"; {how_to_resume}"
        )
    here = {"checkpoint_dir", "fresh"}  # where the run is now, and how it was started
    kept = {k: v for k, v in saved_cfg.items() if k in FIXED_ON_RESUME or (k not in explicit and k not in here)}
    merged = {**config.to_dict(), **kept}
    try:
        return TrainConfig(**merged)
    except (TypeError, ConfigError) as err:
        raise CheckpointError(
            f"{config.checkpoint_dir}/checkpoint.pt: holds an unusable config ({one_line(err)})"
        ) from None
