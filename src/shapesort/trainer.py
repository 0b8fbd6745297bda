"""Train the Double DQN: :func:`train`, and the :class:`TrainingRun` that it drives.

A run plays rounds. In a round each of ``num_envs`` envs plays one episode, in lockstep,
with one batched forward pass per step (one env is the plain DQN loop). After a round come
the epsilon and target-sync schedules, the greedy evaluation, the metrics rows and, when one
is due, an atomic checkpoint. Rounds end with every env between episodes, so a checkpoint
needs no env mid-state and a resume is exact. As in Dopamine, the agent is kept apart from the run that
drives it, and both are checkpointed.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

import shapesort
from shapesort.agent import DoubleDQNAgent, resolve_device
from shapesort.checkpoint import (
    BEST_NAME,
    CHECKPOINT_NAME,
    MODEL_NAME,
    ModelFile,
    TrainingState,
    read_latest_checkpoint,
    remove_stale_temp_files,
    write_checkpoint,
    write_model,
)
from shapesort.config import TrainConfig, resumed_config
from shapesort.errors import TrainingError, one_line
from shapesort.interrupts import StopFlag
from shapesort.registration import ENV_ID, make_env, shapesort_env
from shapesort.replay import NStepCollector, ReplayBuffer
from shapesort.run_lock import RunLock, prepare_folder
from shapesort.spec import OBS_DIM, OPTIMAL_STEPS_PER_TRIAL
from shapesort.training_log import EpisodeRecord, RoundSummary, RunLog, first_reaching, require_tensorboard
from shapesort.trial_table import greedy_trial_table

CONFIG_NAME = "config.json"
#: How a run ends as asked (it then writes model.pt), or early.
FINISHED_REASONS = ("episodes", "target", "max_env_steps")
EARLY_REASONS = ("interrupt", "sigterm", "window")


def _print_to_stderr(message: str) -> None:
    print(message, file=sys.stderr)


@dataclass
class TrainResult:
    """What a call to :func:`train` did."""

    episodes: int  # episodes completed in total (this run and before)
    env_steps: int
    greedy_return: float  # the greedy return of the final policy (model.pt's when finished)
    greedy_steps: float  # its expected steps per trial (shortest possible: 14.375; inf if it loops)
    best_return: float
    solved_episode: int | None  # first episode whose greedy return reached the target
    solved_env_steps: int | None
    wall_seconds: float  # this call alone
    stopped_by: str  # one of FINISHED_REASONS or EARLY_REASONS
    checkpoint_dir: Path
    model_path: Path | None  # model.pt, written when the run ended as asked

    @property
    def finished(self) -> bool:
        return self.stopped_by in FINISHED_REASONS


def train(
    config: TrainConfig, *, explicit: set[str] | None = None, log: Callable[[str], None] | None = None
) -> TrainResult:
    """Train (or resume) a Double DQN as ``config`` says; the CLI is a thin layer over this.

    ``explicit`` names the fields that the user set on purpose: on resume, a learner field among
    them that differs from the checkpoint's is refused, and the fields not among them come from
    the checkpoint's config. By default every field counts as set.
    ``log`` prints one line (default: stderr).
    """
    log = log or _print_to_stderr
    start_time = time.perf_counter()
    folder = prepare_folder(Path(config.checkpoint_dir))
    with RunLock(folder):  # held until model.pt is written
        for stale in remove_stale_temp_files(folder):
            log(f"removed a temp file left by an interrupted run: {stale}")
        if config.tensorboard:
            require_tensorboard()
        saved, from_previous = (None, False) if config.fresh else read_latest_checkpoint(folder, log)
        if saved is not None:
            config = resumed_config(saved.config, config, set(config.to_dict()) if explicit is None else explicit)
        with TrainingRun(config, folder, start_time=start_time, log=log) as run:
            if saved is not None:
                run.restore(saved, from_previous)
                log(f"resuming from {folder / CHECKPOINT_NAME} at episode {run.episode} ({run.env_steps} env steps)")
            run.open_log(resumed=saved is not None)
            stopped_by = _run_rounds(run)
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
    )


def _run_rounds(run: TrainingRun) -> str:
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
    return stopped_by


class TrainingRun:
    """One training run in one folder: the agent, its replay buffer, the envs and the counters.

    Use it as a context manager (it closes the envs and the logs). :func:`train` is the loop:
    ``restore`` or a fresh start, then ``play_round`` and ``finish_round`` until
    ``stop_reason`` names one.
    """

    def __init__(
        self, config: TrainConfig, folder: Path, *, start_time: float, log: Callable[[str], None] = _print_to_stderr
    ):
        self.config, self.folder, self.start_time, self._say = config, folder, start_time, log
        try:
            self.device = resolve_device(config.device)
        except ValueError as err:
            raise TrainingError(str(err)) from None
        torch.set_num_threads(config.threads)
        # Subnormal floats (below 1.2e-38) take a slow path on x86 CPUs. Adam's moment estimates
        # of weights whose gradient is often zero decay into them, and they made a whole run
        # about 1.6x slower. Flushing them to zero changes no value that learning can see
        # (torch.set_flush_denormal; a no-op where the CPU lacks the mode).
        torch.set_flush_denormal(True)
        # ---- seeding: one block, every stream derived from config.seed
        torch.manual_seed(config.seed)
        buffer_seed, explore_seed = np.random.SeedSequence(config.seed).generate_state(2)
        learner = {name: getattr(config, name) for name in ("lr", "gamma", "loss", "eps_start", "eps_decay", "eps_min")}
        self.agent = DoubleDQNAgent(**learner, device=self.device, seed=int(explore_seed))
        self.buffer = ReplayBuffer(capacity=config.buffer_size, obs_dim=OBS_DIM, seed=int(buffer_seed))
        self.collectors = [
            NStepCollector(self.buffer, n=config.n_step, gamma=config.gamma) for _ in range(config.num_envs)
        ]
        # Only the first env draws when watching: one window, whatever --num-envs is.
        render_mode = None if config.render == "none" else "human"
        self.envs = [
            make_env(max_trials=config.trials, render_mode=render_mode if i == 0 else None, disable_env_checker=True)
            for i in range(config.num_envs)
        ]
        # env 0 resets with the run's seed; the others with seeds spawned from it, so that no
        # env of one run plays the object stream of an env of another seed (NumPy's
        # SeedSequence documentation: "spawn" gives independent child streams)
        children = np.random.SeedSequence(config.seed).spawn(config.num_envs)[1:]
        self.env_seeds = [config.seed, *(int(child.generate_state(1)[0]) for child in children)]
        self.target = config.stop_target
        self.episode = self.env_steps = 0
        self.best_return = -float("inf")
        self.greedy_return = float("nan")
        self.greedy_steps = self.best_steps = float("nan")
        self.solved_episode: int | None = None
        self.solved_env_steps: int | None = None
        self.elapsed_before = 0.0
        self.log: RunLog | None = None
        self._metrics_rows: int | None = None  # the rows to keep on resume; None: a fresh log
        # After falling back to checkpoint.prev.pt, the first save must not rotate the unreadable
        # checkpoint.pt over the good previous one.
        self._rotate = True
        self._checkpointed_at = time.perf_counter()

    def __enter__(self) -> TrainingRun:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.log is not None:
            self.log.close()
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------ checkpoints
    def restore(self, saved: TrainingState, from_previous: bool) -> None:
        """Continue from a checkpoint: the agent, the buffer, every RNG and every counter."""
        try:
            self.agent.load_state_dict(saved.agent)
            if saved.buffer is not None:
                self.buffer.load_state_dict(saved.buffer)
            if len(saved.env_rngs) != len(self.envs):
                raise ValueError(f"it holds {len(saved.env_rngs)} env streams, not {len(self.envs)}")
            torch.set_rng_state(saved.torch_rng)
            for env, rng_state in zip(self.envs, saved.env_rngs):
                shapesort_env(env).set_rng_state(rng_state)
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise TrainingError(f"{self.folder / CHECKPOINT_NAME}: cannot resume from it ({one_line(err)})") from None
        if saved.buffer is None:
            self._say(
                "warning: the checkpoint holds no replay buffer (--no-checkpoint-buffer): "
                "resuming with an empty one, so this run will not match an uninterrupted one"
            )
        self.episode, self.env_steps = saved.episode, saved.env_steps
        self.best_return, self.greedy_return = float(saved.best_return), float(saved.greedy_return)
        self.best_steps, self.greedy_steps = float(saved.best_steps), float(saved.greedy_steps)
        self.solved_episode, self.solved_env_steps = saved.solved_episode, saved.solved_env_steps
        if TrainConfig(**saved.config).stop_target != self.target:  # --stop-at-return changed
            reached = None if self.target is None else first_reaching(self.folder, saved.metrics_rows, self.target)
            self.solved_episode, self.solved_env_steps = reached if reached is not None else (None, None)
        self.elapsed_before = float(saved.elapsed)
        self._metrics_rows = saved.metrics_rows
        self._rotate = not from_previous

    def open_log(self, *, resumed: bool) -> None:
        """Write config.json and open the logs; a fresh run also writes its episode-0 checkpoint."""
        config = self.config
        (self.folder / CONFIG_NAME).write_text(
            json.dumps({**config.to_dict(), "shapesort_version": shapesort.__version__}, indent=2) + "\n"
        )
        self.log = RunLog(
            self.folder, config, metrics_rows=self._metrics_rows, env_steps=self.env_steps, episode=self.episode
        )
        if not resumed:
            self.checkpoint()  # a resumable state exists from the start

    def state(self) -> TrainingState:
        return TrainingState(
            config=self.config.to_dict(),
            architecture=self.agent.policy_net.architecture(),
            agent=self.agent.state_dict(),
            buffer=self.buffer.state_dict() if self.config.checkpoint_buffer else None,
            torch_rng=torch.get_rng_state(),
            env_rngs=[shapesort_env(env).get_rng_state() for env in self.envs],
            episode=self.episode,
            env_steps=self.env_steps,
            metrics_rows=self.episode,
            best_return=self.best_return,
            greedy_return=self.greedy_return,
            greedy_steps=self.greedy_steps,
            best_steps=self.best_steps,
            solved_episode=self.solved_episode,
            solved_env_steps=self.solved_env_steps,
            elapsed=self.elapsed(),
            shapesort_version=shapesort.__version__,
        )

    def checkpoint(self) -> None:
        write_checkpoint(self.folder, self.state(), rotate=self._rotate)
        self._rotate = True
        self._checkpointed_at = time.perf_counter()

    def final_greedy(self) -> tuple[float, float]:
        """The greedy return and steps per trial of the policy as it is now, for model.pt (the
        run's own state is left as the schedule made it)."""
        table = greedy_trial_table(self.agent.greedy_actions)
        return table.expected_return(self.config.trials), table.steps_per_trial()

    def model_file(self, greedy_return: float | None = None) -> ModelFile:
        """The policy as a model file, with its greedy return (default: the last evaluation's)."""
        return ModelFile(
            architecture=self.agent.policy_net.architecture(),
            policy_net={k: v.detach().cpu() for k, v in self.agent.policy_net.state_dict().items()},
            config=self.config.to_dict(),
            episode=self.episode,
            greedy_return=self.greedy_return if greedy_return is None else greedy_return,
            shapesort_version=shapesort.__version__,
            env_id=ENV_ID,
            env_kwargs={"max_trials": self.config.trials},
        )

    def elapsed(self) -> float:
        """Training seconds so far, over this call and the ones before it."""
        return self.elapsed_before + time.perf_counter() - self.start_time

    # ------------------------------------------------------------------ the loop
    def stop_reason(self) -> str | None:
        """Why the run should stop now, or None to play another round."""
        if self.target is not None and self.solved_episode is not None and self.greedy_return >= self.target:
            limit = self.config.stop_at_steps_ratio
            if limit is None or self.greedy_steps <= limit * OPTIMAL_STEPS_PER_TRIAL:
                return "target"
        if self.episode >= self.config.episodes:
            return "episodes"
        if self.config.max_env_steps is not None and self.env_steps >= self.config.max_env_steps:
            return "max_env_steps"
        return None

    def play_round(self) -> tuple[list[EpisodeRecord], list[float], float]:
        """Each of n envs plays one episode; returns the episodes, the losses and the seconds."""
        config, agent, envs = self.config, self.agent, self.envs
        round_start = time.perf_counter()
        # Always a whole round, even past config.episodes: a resumed run then groups its
        # episodes into the same rounds as an uninterrupted one, and so matches it exactly.
        n = config.num_envs
        epsilon = agent.epsilon  # what every episode of the round is played with
        # Plain lists: per-element numpy indexing costs more than the env step here.
        obs = [env.reset(seed=seed if self.episode == 0 else None)[0] for env, seed in zip(envs, self.env_seeds)]
        active = list(range(n))  # the envs still in their episode, in order
        ep_return, ep_steps = [0.0] * n, [0] * n
        final_info: list[dict[str, Any]] = [{}] * n
        final_truncated = [False] * n
        losses: list[float] = []
        while active:
            actions = [agent.act(obs[0])] if n == 1 else agent.act_batch(np.stack([obs[i] for i in active]))
            for i, action in zip(list(active), actions):
                action = int(action)
                next_obs, reward, terminated, truncated, info = envs[i].step(action)
                ep_return[i] += float(reward)
                ep_steps[i] += 1
                self.env_steps += 1
                cut = terminated or (config.trial_end_terminal and info["trial_end"])
                self.collectors[i].add(obs[i], action, float(reward), next_obs, cut, truncated)
                obs[i] = next_obs
                if terminated or truncated:  # the collector has flushed this episode
                    active.remove(i)
                    # the last drop on the last allowed step is a termination, not a truncation
                    final_info[i], final_truncated[i] = info, truncated and not terminated
                if n == 1:  # one env: update after its step, as in DQN
                    self._learn(losses, 1)
                if config.target_sync_steps and self.env_steps % config.target_sync_steps == 0:
                    agent.sync_target()
            if n > 1:  # several envs: updates per vector step (as SB3)
                self._learn(losses, len(actions))
        records = [
            EpisodeRecord(self.episode + i + 1, ep_return[i], ep_steps[i], final_truncated[i], epsilon, final_info[i])
            for i in range(n)
        ]
        return records, losses, time.perf_counter() - round_start

    def _learn(self, losses: list[float], stepped: int) -> None:
        """The updates due after ``stepped`` env steps: those of every ``update_every``-th step."""
        config, every = self.config, self.config.update_every
        if every > 1 and (self.env_steps - stepped) // every == self.env_steps // every:
            return
        if self.env_steps >= config.learning_starts and len(self.buffer) >= config.batch_size:
            for _ in range(config.updates_per_step):
                losses.append(self.agent.update(self.buffer.sample(config.batch_size, self.device)))

    def finish_round(self, played: tuple[list[EpisodeRecord], list[float], float], *, checkpoint: bool = False) -> None:
        """The schedules, the greedy evaluation, the metrics rows and, when one is due, the checkpoint.

        A checkpoint is due every ``checkpoint_seconds`` of training, at the end of the run, and
        when ``checkpoint`` says so (the run is being interrupted)."""
        records, losses, seconds = played
        config, first = self.config, self.episode
        for _ in records:
            self.episode += 1
            self.agent.decay_epsilon()
            if config.target_sync_episodes and self.episode % config.target_sync_episodes == 0:
                self.agent.sync_target()
        if self.episode // config.eval_every > first // config.eval_every:
            self._evaluate_greedy()
        now = (self.env_steps, self.agent.epsilon, losses, self.greedy_return, self.greedy_steps, self.elapsed())
        summary = RoundSummary(records, *now, seconds)
        assert self.log is not None
        self.log.write_round(summary)  # log, then checkpoint: a resume drops rows it did not see
        due = time.perf_counter() - self._checkpointed_at >= config.checkpoint_seconds
        if checkpoint or due or self.stop_reason() is not None:
            self.checkpoint()
        self.log.show_round(summary)

    def _evaluate_greedy(self) -> None:
        # the 16 possible trials decide every greedy episode (trial_table.py)
        table = greedy_trial_table(self.agent.greedy_actions)
        self.greedy_return, self.greedy_steps = table.expected_return(self.config.trials), table.steps_per_trial()
        # best.pt: the highest return, and of equal returns the shortest paths
        if (self.greedy_return, -self.greedy_steps) > (self.best_return, -self.best_steps):
            self.best_return, self.best_steps = self.greedy_return, self.greedy_steps
            write_model(self.folder / BEST_NAME, self.model_file())
        if self.target is not None and self.solved_episode is None and self.greedy_return >= self.target:
            self.solved_episode, self.solved_env_steps = self.episode, self.env_steps
