"""One training run in one folder: :class:`TrainingRun`, which :func:`shapesort.train.train` drives.

The run owns the agent, its replay buffer, the envs and the counters. It plays rounds: in a
round each of ``num_envs`` envs plays one episode, in lockstep, with one batched forward pass
per step (one env is the plain DQN loop). After a round come the epsilon and target-sync
schedules, the greedy evaluation (and a curriculum's level), the metrics rows and, when one is
due, an atomic checkpoint. Rounds end with every env between episodes, so a checkpoint needs
no env mid-state and a resume is exact.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

import shapesort
from shapesort.agent import DoubleDQNAgent, resolve_device
from shapesort.common.replay import NStepCollector, ReplayBuffer
from shapesort.dqn.prioritized_replay import PrioritizedReplayBuffer
from shapesort.errors import TrainingError, one_line
from shapesort.files.atomic import atomic_write
from shapesort.files.checkpoint import (
    BEST_NAME,
    CHECKPOINT_NAME,
    PREVIOUS_NAME,
    ModelFile,
    TrainingState,
    write_checkpoint,
    write_model,
)
from shapesort.files.names import CONFIG_NAME
from shapesort.files.segments import ReplaySegments
from shapesort.registration import make_env, shapesort_env
from shapesort.rules.task import SortTask
from shapesort.sac.agent import SACAgent
from shapesort.training.config import TrainConfig
from shapesort.training.curriculum import Curriculum
from shapesort.training.interrupts import checkpoint_due
from shapesort.training.log import EpisodeRecord, RoundSummary, RunLog, first_reaching, print_to_stderr
from shapesort.training.trial_table import ValueAccuracy, greedy_score, value_accuracy

AGENT_SETTINGS = ("lr", "loss", "eps_start", "eps_decay", "eps_min", "double", "advantage_learning",
                  "frame_encoder", "autograd")  # fmt: skip


def _replay_buffer(config: TrainConfig, obs_shape: tuple, action_shape: tuple, seed: int) -> ReplayBuffer:
    """The run's replay buffer: uniform, or proportional prioritized with ``--per``."""
    capacity = config.replay_capacity(obs_shape)
    if config.per:
        return PrioritizedReplayBuffer(
            capacity=capacity, obs_shape=obs_shape, seed=seed, alpha=config.per_alpha, eps=config.per_eps
        )
    return ReplayBuffer(capacity=capacity, obs_shape=obs_shape, action_shape=action_shape, seed=seed)


def _learner(config: TrainConfig, task: SortTask, obs_shape: tuple[int, ...], action_shape: tuple[int, ...],
             device: torch.device, seed: int) -> DoubleDQNAgent | SACAgent:  # fmt: skip
    """The run's learner: SAC for continuous actions, else the Double DQN."""
    if config.learner == "sac":
        return SACAgent(obs_shape[0], action_shape[0], hidden=config.hidden, lr=config.lr, tau=config.tau, seed=seed,
                        target_entropy=config.sac_target_entropy(action_shape[0]), device=device,
                        random_steps=config.random_steps, fourier=config.fourier_frequencies,
                        fourier_inputs=task.scalar_inputs)  # fmt: skip
    return DoubleDQNAgent(
        **{name: getattr(config, name) for name in AGENT_SETTINGS}, gamma=config.discount, hidden=config.hidden,
        obs_shape=obs_shape, dueling=config.dueling, fourier_inputs=task.scalar_inputs, device=device, seed=seed,
        fourier=config.fourier_frequencies if len(obs_shape) == 1 else 0,  # a frame has no scalar to encode
    )  # fmt: skip


class TrainingRun:
    """One training run in one folder: the agent, its replay buffer, the envs and the counters.

    Use it as a context manager (it closes the envs and the logs). :func:`train` is the loop:
    ``restore`` or a fresh start, then ``play_round`` and ``finish_round`` until
    ``stop_reason`` names one.
    """

    def __init__(
        self,
        config: TrainConfig,
        task: SortTask,
        folder: Path,
        *,
        start_time: float,
        log: Callable[[str], None] = print_to_stderr,
    ):
        self.config, self.folder, self.start_time, self._say = config, folder, start_time, log
        try:
            self.device = resolve_device(config.device)
        except ValueError as err:
            raise TrainingError(str(err)) from None
        torch.set_num_threads(config.torch_threads)
        # Subnormal floats (below 1.2e-38) take a slow path on x86 CPUs; Adam's moments of weights
        # whose gradient is often zero decay into them, which made a run 1.6x slower. Flushing them
        # changes no value that learning sees (torch.set_flush_denormal; a no-op without the mode).
        torch.set_flush_denormal(True)
        # ---- seeding: one block, every stream derived from config.seed
        torch.manual_seed(config.seed)
        buffer_seed, explore_seed = np.random.SeedSequence(config.seed).generate_state(2)
        watch = None if config.render == "none" else "human"  # the first env alone draws: one window
        kwargs = {"max_trials": config.trials, "disable_env_checker": True, **config.env_kwargs}
        self.envs = [
            make_env(config.env, render_mode=watch if i == 0 else None, **kwargs) for i in range(config.num_envs)
        ]
        # a vector for the MLP, a frame for the CNN; a discrete action is an int, a continuous one a vector
        spaces = (self.envs[0].observation_space, self.envs[0].action_space)
        obs_shape, action_shape = (tuple(int(n) for n in space.shape or ()) for space in spaces)
        self.task, self.discrete = task, not action_shape
        self.curriculum = Curriculum.of(config, self.task.stages)
        self.agent = _learner(config, task, obs_shape, action_shape, self.device, int(explore_seed))
        self.buffer = _replay_buffer(config, obs_shape, action_shape, int(buffer_seed))
        self.curriculum.skip_stale_trial_ends(self.buffer)
        self.segments = ReplaySegments(folder, previous=folder / PREVIOUS_NAME)
        self.collectors = [
            NStepCollector(self.buffer, n=config.n_step, gamma=config.discount) for _ in range(config.num_envs)
        ]
        # env 0 resets with the run's seed, the others with seeds spawned from it: no env plays
        # another seed's object stream (NumPy's SeedSequence: "spawn" gives independent streams)
        children = np.random.SeedSequence(config.seed).spawn(config.num_envs)[1:]
        self.env_seeds = [config.seed, *(int(child.generate_state(1)[0]) for child in children)]
        self.target = config.stop_target
        self.episode = self.env_steps = 0
        self.best_return, self.greedy_return = -float("inf"), float("nan")
        self.greedy_steps = self.best_steps = float("nan")
        self.greedy_level: int | None = None  # the level the last greedy evaluation played
        self.values: ValueAccuracy | None = None  # its network against Q*, when measured
        self.values_every = config.values_interval
        self.solved_episode: int | None = None
        self.solved_env_steps: int | None = None
        self.elapsed_before = 0.0
        self.log: RunLog | None = None
        self._metrics_rows: int | None = None  # the rows to keep on resume; None: a fresh log
        self._rotate = True  # False after a fall-back to checkpoint.prev.pt: no rotating a broken file over it
        self._checkpointed_at, self._write_seconds = time.perf_counter(), 0.0  # last checkpoint: end, write time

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
                self.segments.restore(self.buffer, saved.buffer)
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
        self.curriculum.level, self.curriculum.started_at = saved.level or self.task.stages, saved.level_started
        self.greedy_level = saved.greedy_level  # the level of the metrics rows until the next evaluation
        if TrainConfig(**saved.config).stop_target != self.target:  # --stop-at-return changed
            top = self.task.stages if self.config.curriculum else None
            reached = None if self.target is None else first_reaching(self.folder, saved.metrics_rows, self.target, top)
            self.solved_episode, self.solved_env_steps = reached if reached is not None else (None, None)
        self.elapsed_before = float(saved.elapsed)
        self._metrics_rows = saved.metrics_rows
        self._rotate = not from_previous

    def open_log(self, *, resumed: bool) -> None:
        """Open the logs (a damaged metrics.csv stops a resume with every file as it was), then write
        config.json; a fresh run also writes its episode-0 checkpoint."""
        self.log = RunLog(
            self.folder,
            self.config,
            self.task.attributes,
            metrics_rows=self._metrics_rows,
            env_steps=self.env_steps,
            episode=self.episode,
        )
        text = json.dumps({**self.config.to_dict(), "shapesort_version": shapesort.__version__}, indent=2) + "\n"
        atomic_write(self.folder / CONFIG_NAME, lambda fh: fh.write(text.encode()))
        if not resumed:
            self.checkpoint()  # a resumable state exists from the start

    def state(self, buffer: dict[str, Any] | None = None) -> TrainingState:  # buffer: its entry
        return TrainingState(
            config=self.config.to_dict(),
            architecture=self.agent.policy_net.architecture(),
            agent=self.agent.state_dict(),
            buffer=buffer,
            torch_rng=torch.get_rng_state(),
            env_rngs=[shapesort_env(env).get_rng_state() for env in self.envs],
            episode=self.episode,
            env_steps=self.env_steps,
            metrics_rows=self.episode,
            best_return=self.best_return,
            greedy_return=self.greedy_return,
            greedy_steps=self.greedy_steps,
            best_steps=self.best_steps,
            level=self.curriculum.level,
            level_started=self.curriculum.started_at,
            greedy_level=self.greedy_level,
            solved_episode=self.solved_episode,
            solved_env_steps=self.solved_env_steps,
            elapsed=self.elapsed(),
            shapesort_version=shapesort.__version__,
        )

    def checkpoint(self) -> None:
        start = time.perf_counter()  # the new transitions first: a checkpoint names only what is on disk
        buffer = self.segments.save(self.buffer) if self.config.checkpoint_buffer else None
        write_checkpoint(self.folder, self.state(buffer), rotate=self._rotate)
        self.segments.committed(with_buffer=buffer is not None)
        self._rotate, self._checkpointed_at = True, time.perf_counter()
        self._write_seconds = self._checkpointed_at - start

    def final_greedy(self) -> tuple[float, float]:
        """The greedy return and steps per trial of the policy as it is now, for model.pt (the
        run's own state is left as the schedule made it)."""
        return greedy_score(self.agent.greedy_actions, self.config.env, self.config.env_kwargs, self.config.trials)

    def model_file(self, greedy_return: float | None = None) -> ModelFile:
        """The policy as a model file, with its greedy return (default: the last evaluation's)."""
        return ModelFile(
            architecture=self.agent.policy_net.architecture(),
            policy_net={k: v.detach().cpu() for k, v in self.agent.policy_net.state_dict().items()},
            config=self.config.to_dict(),
            episode=self.episode,
            greedy_return=self.greedy_return if greedy_return is None else greedy_return,
            shapesort_version=shapesort.__version__,
            env_id=self.config.env,
            env_kwargs={**self.config.env_kwargs, "max_trials": self.config.trials},
        )

    def elapsed(self) -> float:
        """Training seconds so far, over this call and the ones before it."""
        return self.elapsed_before + time.perf_counter() - self.start_time

    @property
    def steps_ratio_limit(self) -> float | None:
        """The stop's bound on the greedy steps per trial over the shortest; None with a queue."""
        return None if self.task.queue else self.config.stop_at_steps_ratio

    # ------------------------------------------------------------------ the loop
    def stop_reason(self) -> str | None:
        """Why the run should stop now, or None to play another round."""
        solved = self.solved_episode is not None and self._greedy_on_the_task()
        if self.target is not None and solved and self.greedy_return >= self.target:
            limit = self.steps_ratio_limit
            if limit is None or self.greedy_steps <= limit * self.task.optimal_steps_per_trial():
                return "target"
        if self.episode >= self.config.episode_budget:
            return "episodes"
        if self.config.max_env_steps is not None and self.env_steps >= self.config.max_env_steps:
            return "max_env_steps"
        return None

    def _greedy_on_the_task(self) -> bool:
        """Whether the last greedy return measures the whole task: a curriculum's, only when
        it was played at the top level."""
        return not self.config.curriculum or self.greedy_level == self.task.stages

    def play_round(self) -> tuple[list[EpisodeRecord], list[float], float]:
        """Each of n envs plays one episode; returns the episodes, the losses and the seconds."""
        config, agent, envs = self.config, self.agent, self.envs
        round_start = time.perf_counter()
        # Always a whole round, even past config.episodes: a resumed run then groups its
        # episodes into the same rounds as an uninterrupted one, and so matches it exactly.
        n = config.num_envs
        epsilon = agent.epsilon  # what every episode of the round is played with
        # Plain lists: per-element numpy indexing costs more than the env step here.
        # a curriculum sets the level at every reset: a resumed run's new envs start at the top
        options = [self.curriculum.reset_options(config.seed, self.episode + i) for i in range(n)]
        obs = [
            env.reset(seed=seed if self.episode == 0 else None, options=opts)[0]
            for env, seed, opts in zip(envs, self.env_seeds, options)
        ]
        active = list(range(n))  # the envs still in their episode, in order
        ep_return, ep_steps = [0.0] * n, [0] * n
        final_info: list[dict[str, Any]] = [{}] * n
        final_truncated = [False] * n
        losses: list[float] = []
        while active:
            actions = [agent.act(obs[0])] if n == 1 else agent.act_batch(np.stack([obs[i] for i in active]))
            for row, (i, action) in enumerate(zip(list(active), actions)):
                action = int(action) if self.discrete else action
                next_obs, reward, terminated, truncated, info = envs[i].step(action)
                if info["trial_end"] or truncated:  # the next trial's exploration starts afresh
                    agent.end_holds(row)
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
        played = zip(ep_return, ep_steps, final_truncated, final_info, options)
        records = [EpisodeRecord(self.episode + i + 1, r, steps, trunc, epsilon, info, (opts or {}).get("level"))
                   for i, (r, steps, trunc, info, opts) in enumerate(played)]  # fmt: skip
        return records, losses, time.perf_counter() - round_start

    def _learn(self, losses: list[float], stepped: int) -> None:
        """The updates due after ``stepped`` env steps: those of every ``update_every``-th step."""
        config, every = self.config, self.config.update_every
        if every > 1 and (self.env_steps - stepped) // every == self.env_steps // every:
            return
        if self.env_steps >= config.learning_starts and len(self.buffer) >= config.batch_size:
            for _ in range(config.updates_per_step):
                if isinstance(self.buffer, PrioritizedReplayBuffer):
                    losses.append(self._prioritized_update())
                else:
                    losses.append(self.agent.update(self.buffer.sample(config.batch_size, self.device)))

    def _prioritized_update(self) -> float:
        """Sample by priority, weight the loss, and give the sampled slots their new TD errors."""
        config, buffer = self.config, self.buffer
        assert isinstance(buffer, PrioritizedReplayBuffer)
        progress = min(1.0, self.env_steps / config.per_beta_steps)
        beta = config.per_beta_start + (1.0 - config.per_beta_start) * progress
        sample = buffer.sample_prioritized(config.batch_size, beta, self.device)
        assert isinstance(self.agent, DoubleDQNAgent)  # TrainConfig refuses --per for SAC
        loss = self.agent.update(sample.batch, sample.weights)
        buffer.update_priorities(sample.indices, self.agent.last_td_errors)
        return loss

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
        learning_rate = config.learning_rate(self.env_steps)
        self.agent.set_learning_rate(learning_rate)  # for the next round
        self.values = None  # measured this round, or blank
        if self.episode // config.eval_every > first // config.eval_every:
            self._evaluate_greedy(self.env_steps - sum(record.steps for record in records))
        summary = RoundSummary(
            records, self.env_steps, self.agent.epsilon, learning_rate, losses, self.greedy_return, self.greedy_steps,
            self.elapsed(), seconds, self.greedy_level, self.values, getattr(self.agent, "last_losses", {}),
        )  # fmt: skip
        assert self.log is not None
        self.log.write_round(summary)  # log, then checkpoint: a resume drops rows it did not see
        since = time.perf_counter() - self._checkpointed_at
        due = checkpoint_due(since, self._write_seconds, config.checkpoint_seconds)
        if checkpoint or due or self.stop_reason() is not None:
            self.checkpoint()
        self.log.show_round(summary)

    def _evaluate_greedy(self, round_start: int) -> None:
        # one trial per possible object decides every greedy episode (trial_table.py)
        config, level, every = self.config, self.curriculum.level, self.values_every
        score = greedy_score(self.agent.greedy_actions, config.env, config.env_kwargs, config.trials, level)
        self.greedy_return, self.greedy_steps = score
        self.greedy_level = level
        if every and self.env_steps // every > round_start // every:  # the same weights against Q*
            assert isinstance(self.agent, DoubleDQNAgent)  # values_interval is 0 for SAC
            self.values = value_accuracy(self.agent.q_values, config.env, config.env_kwargs, config.discount, level)
        if self.curriculum.advance(self.greedy_return, self.task.best_return(config.trials, level), self.env_steps):
            self.agent.epsilon = self.curriculum.level_epsilon(self.agent.epsilon)
            self._say(f"curriculum: {self.curriculum} from episode {self.episode + 1}")
        if not self._greedy_on_the_task():
            return  # best.pt and the stop target are about the whole task
        # best.pt: the highest return, and of equal returns the shortest paths
        if (self.greedy_return, -self.greedy_steps) > (self.best_return, -self.best_steps):
            self.best_return, self.best_steps = self.greedy_return, self.greedy_steps
            write_model(self.folder / BEST_NAME, self.model_file())
        if self.target is not None and self.solved_episode is None and self.greedy_return >= self.target:
            self.solved_episode, self.solved_env_steps = self.episode, self.env_steps
