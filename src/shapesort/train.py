"""Train the Double DQN: :func:`train`, the loop over rounds that drives a :class:`TrainingRun`.

As in Dopamine, the agent is kept apart from the run that drives it, and both are
checkpointed; :mod:`shapesort.training.run` holds the run.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from shapesort.files.atomic import remove_stale_temp_files
from shapesort.files.checkpoint import CHECKPOINT_NAME, MODEL_NAME, read_latest_checkpoint, write_model
from shapesort.files.run_lock import RunLock, prepare_folder
from shapesort.files.segments import SEGMENTS_DIR
from shapesort.registration import shapesort_env
from shapesort.rules.discounting import sorting_gamma, sorting_share
from shapesort.rules.task import SortTask
from shapesort.training.config import TrainConfig
from shapesort.training.interrupts import StopFlag
from shapesort.training.log import print_to_stderr, require_tensorboard
from shapesort.training.resume import resumed_config
from shapesort.training.run import CONFIG_NAME, TrainingRun

__all__ = ["CONFIG_NAME", "EARLY_REASONS", "FINISHED_REASONS", "TrainResult", "TrainingRun", "train"]

#: How a run ends as asked (it then writes model.pt), or early.
FINISHED_REASONS = ("episodes", "target", "max_env_steps")
EARLY_REASONS = ("interrupt", "sigterm", "window")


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
    """Train (or resume) a Double DQN as ``config`` says; the CLI is a thin layer over this.

    ``explicit`` names the fields that the user set on purpose: on resume, a learner field among
    them that differs from the checkpoint's is refused, and the fields not among them come from
    the checkpoint's config. By default every field counts as set.
    ``log`` prints one line (default: stderr). ``report``, when given, receives the episode,
    env steps and latest greedy return after every round (a sweep's scheduler reads them).
    """
    log = log or print_to_stderr
    start_time = time.perf_counter()
    folder = prepare_folder(Path(config.checkpoint_dir))
    with RunLock(folder):  # held until model.pt is written
        for stale in remove_stale_temp_files(folder, subfolders=(SEGMENTS_DIR,)):
            log(f"removed a temp file left by an interrupted run: {stale}")
        if config.tensorboard:
            require_tensorboard()
        saved, from_previous = (None, False) if config.fresh else read_latest_checkpoint(folder, log)
        if saved is not None:
            config = resumed_config(saved.config, config, set(config.to_dict()) if explicit is None else explicit)
        task = config.task  # resolved once: the run and its log read this one
        _warn_of_a_short_horizon(config, task, log)
        with TrainingRun(config, task, folder, start_time=start_time, log=log) as run:
            if saved is not None:
                run.restore(saved, from_previous)
                log(f"resuming from {folder / CHECKPOINT_NAME} at episode {run.episode} ({run.env_steps} env steps)")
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
