"""Train the Double DQN on ShapeSort-v0: ``shapesort-train`` and ``train(config)``.

Read top to bottom: the config and its presets, the seeding block, resume, then one loop
over episodes (act, store, update, sync), a greedy evaluation, a metrics row and an
atomic checkpoint after every episode.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

import shapesort
from shapesort import make_env
from shapesort._cli import positive_int
from shapesort.agent import DoubleDQNAgent, NStepCollector, ReplayBuffer, resolve_device
from shapesort.checkpoint import (
    BEST_NAME, CHECKPOINT_FORMAT, CHECKPOINT_NAME, FORMAT_VERSION, MODEL_FORMAT, MODEL_NAME,
    PREVIOUS_NAME, CheckpointError, atomic_save, one_line, remove_stale_temp_files, safe_load,
)
from shapesort.env import DisplayUnavailable
from shapesort.evaluate import greedy_trial_table

METRICS_NAME = "metrics.csv"
CONFIG_NAME = "config.json"
METRICS_COLUMNS = (
    "episode", "env_steps", "return", "shape_accuracy", "color_accuracy", "both_correct_rate",
    "steps", "truncated", "epsilon", "loss", "greedy_return", "time",
)


def _opt(help_text: str, **kwargs):
    return field(metadata={"help": help_text}, **kwargs)


@dataclass
class TrainConfig:
    """Everything that defines a training run. Field help texts are the ``--help``.

    The defaults are the ``default`` preset, which solves ShapeSort; ``PRESETS["paper"]``
    holds the seed paper's exact values (issue 3).
    """

    # ---- the run
    episodes: int = _opt("total episodes to reach; a resumed run continues up to this", default=500)
    seed: int = _opt("seed of every random stream (env, buffer, exploration, torch)", default=0)
    checkpoint_dir: str = _opt("folder for checkpoint.pt, model.pt, best.pt, metrics.csv", default="checkpoints")
    fresh: bool = _opt("ignore an existing checkpoint and start over", default=False)
    trials: int = _opt("trials per episode (the env's max_trials)", default=5)
    render: str = _opt("none, or human to watch training in a window (slow)", default="none")
    device: str = _opt("auto (CUDA when present), cpu or cuda", default="auto")
    preset: str = _opt("default (solves the task) or paper (the seed paper's exact values)", default="default")
    eval_every: int = _opt("greedy evaluation every this many episodes", default=1)
    stop_at_return: float | None = _opt(
        "stop once the greedy return reaches this, capped at the best possible (30 a trial; "
        "'none' trains all episodes)", default=150.0)
    max_env_steps: int | None = _opt(
        "also stop after the episode in which this many env steps is reached ('none': no cap)", default=None)
    checkpoint_buffer: bool = _opt(
        "keep the replay buffer in checkpoint.pt (needed for an exact resume; without it "
        "checkpoints are ~6 MB smaller and a resume starts with an empty buffer)", default=True)
    tensorboard: bool = _opt(
        "log return, accuracy, loss, epsilon, greedy return and steps/s to DIR/tensorboard "
        "(needs pip install tensorboard)", default=False)
    num_envs: int = _opt(
        "envs stepped in lockstep with one batched forward pass; with more than one, "
        "updates_per_step counts vector steps (as SB3 does)", default=1)
    threads: int = _opt("torch CPU threads; 1 is fastest for this small net and keeps runs repeatable", default=1)
    progress: bool = _opt("show a progress bar", default=True)
    # ---- the learner (fixed for the life of a run: a resume keeps the checkpoint's)
    lr: float = _opt("Adam learning rate; higher learns faster, lower is steadier", default=1e-3)
    gamma: float = _opt(
        "discount factor; higher looks further ahead but shrinks the value gap between "
        "neighbouring moves (at 0.99 the agent settles into move loops)", default=0.9)
    batch_size: int = _opt("minibatch size; larger gives smoother updates that cost more", default=64)
    buffer_size: int = _opt(
        "replay buffer capacity (transitions); larger keeps older, more varied experience", default=50_000)
    eps_start: float = _opt("initial epsilon (the share of random actions)", default=1.0)
    eps_decay: float = _opt(
        "epsilon multiplier after each episode; smaller exploits sooner and risks a poor policy", default=0.98)
    eps_min: float = _opt("epsilon floor", default=0.05)
    target_sync_episodes: int = _opt("copy the policy net to the target net every N episodes (0: off)", default=0)
    target_sync_steps: int = _opt(
        "copy the policy net to the target net every N env steps (0: off); more often spreads "
        "values along the move chain faster, less often is steadier", default=100)
    n_step: int = _opt(
        "steps per bootstrapped return; more spreads rewards back faster but adds bias from "
        "exploratory moves", default=1)
    updates_per_step: int = _opt("gradient updates per env step; more learns more per step, costs more time", default=1)
    learning_starts: int = _opt("env steps before the first update", default=64)
    loss: str = _opt("mse (the paper) or huber (less swayed by large TD errors)", default="mse")
    trial_end_terminal: bool = _opt(
        "do not bootstrap across the end of a trial (the next object is independent of the past)", default=True)

    def __post_init__(self):
        problems = []
        for name in ("episodes", "trials", "eval_every", "threads", "batch_size", "buffer_size",
                     "n_step", "updates_per_step", "num_envs"):
            if getattr(self, name) < 1:
                problems.append(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.max_env_steps is not None and self.max_env_steps < 1:
            problems.append(f"max_env_steps must be >= 1 or None, got {self.max_env_steps}")
        for name in ("target_sync_episodes", "target_sync_steps", "learning_starts"):
            if getattr(self, name) < 0:
                problems.append(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.target_sync_episodes and not self.target_sync_steps:
            problems.append("one of target_sync_episodes and target_sync_steps must be > 0")
        if self.render not in ("none", "human"):
            problems.append(f"render must be none or human, got {self.render!r}")
        if self.device not in ("auto", "cpu", "cuda"):
            problems.append(f"device must be auto, cpu or cuda, got {self.device!r}")
        if self.preset not in PRESETS:
            problems.append(f"preset must be one of {sorted(PRESETS)}, got {self.preset!r}")
        if self.loss not in ("mse", "huber"):
            problems.append(f"loss must be mse or huber, got {self.loss!r}")
        if not 0.0 < self.gamma <= 1.0:
            problems.append(f"gamma must be in (0, 1], got {self.gamma}")
        if not self.lr > 0:
            problems.append(f"lr must be > 0, got {self.lr}")
        if not (0 <= self.eps_min <= self.eps_start <= 1 and 0 < self.eps_decay <= 1):
            problems.append("epsilon needs 0 <= eps_min <= eps_start <= 1 and 0 < eps_decay <= 1")
        if problems:
            raise ValueError("; ".join(problems))

    @classmethod
    def from_preset(cls, preset: str = "default", **overrides: Any) -> "TrainConfig":
        """The preset's values, with ``overrides`` on top."""
        if preset not in PRESETS:
            raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
        return cls(**{**PRESETS[preset], **overrides, "preset": preset})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: Learner fields that a resume must not change.
LEARNER_FIELDS = (
    "seed", "trials", "preset", "lr", "gamma", "batch_size", "buffer_size", "eps_start",
    "eps_decay", "eps_min", "target_sync_episodes", "target_sync_steps", "n_step",
    "updates_per_step", "learning_starts", "loss", "trial_end_terminal", "num_envs",
)

#: ``paper``: the seed paper's values exactly (section VI): MSE, Adam 1e-3, gamma 0.99,
#: batch 64, a 50k buffer, epsilon x0.98 per episode, a target sync every 10 episodes,
#: 1-step targets bootstrapped across trials, and no early stop.
PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {
        "gamma": 0.99, "n_step": 1, "target_sync_episodes": 10, "target_sync_steps": 0,
        "trial_end_terminal": False, "stop_at_return": None, "episodes": 2000,
    },
}


@dataclass
class TrainResult:
    """What a call to :func:`train` did."""

    episodes: int                 # episodes completed in total (this run and before)
    env_steps: int
    greedy_return: float          # the last greedy evaluation's expected return
    best_return: float
    solved_episode: int | None    # first episode whose greedy return reached the target
    solved_env_steps: int | None
    wall_seconds: float           # this call alone
    stopped_by: str               # "episodes", "target", "max_env_steps", "interrupt", "sigterm", "window"
    checkpoint_dir: Path
    model_path: Path | None


class TrainingError(Exception):
    """A problem a user can fix (a folder, a file, a conflicting flag); one line."""


# --------------------------------------------------------------------------- signals
class _StopFlag:
    """SIGINT/SIGTERM set a flag that the loop polls, so a checkpoint is never cut mid-write.

    A second signal exits at once; that is safe because files are only ever replaced
    atomically (issue 4).
    """

    def __init__(self):
        self.signal: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return self

    def _handle(self, signum, frame):
        if self.signal is not None:
            import os

            os._exit(128 + signum)
        self.signal = signum

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


# --------------------------------------------------------------------------- the run
def _architecture(agent: DoubleDQNAgent) -> dict[str, int]:
    net = agent.policy_net
    return {"obs_dim": net.obs_dim, "n_actions": net.n_actions, "hidden": net.hidden}


def _model_file(agent: DoubleDQNAgent, config: TrainConfig, episode: int, greedy: float) -> dict:
    net = agent.policy_net
    return {
        "format": MODEL_FORMAT, "version": FORMAT_VERSION, "architecture": _architecture(agent),
        "policy_net": {k: v.detach().cpu() for k, v in net.state_dict().items()},
        "config": config.to_dict(), "episode": episode, "greedy_return": greedy,
        "shapesort_version": shapesort.__version__,
    }


def _load_resume_state(folder: Path, log) -> tuple[dict | None, bool]:
    """The newest readable checkpoint in ``folder``, falling back to the previous one.

    Returns ``(state, from_previous)``; raises ``CheckpointError`` when neither is usable.
    """
    latest, previous = folder / CHECKPOINT_NAME, folder / PREVIOUS_NAME
    if not latest.exists() and not previous.exists():
        return None, False
    try:
        return safe_load(latest, expected_format=CHECKPOINT_FORMAT), False
    except CheckpointError as err:
        if previous.is_file():
            try:
                state = safe_load(previous, expected_format=CHECKPOINT_FORMAT)
            except CheckpointError:
                raise err from None
            log(f"warning: {err}; resuming from the previous checkpoint {previous}")
            return state, True
        raise


def _check_resumable(saved: dict, config: TrainConfig, explicit: set[str]) -> TrainConfig:
    """Keep the checkpoint's learner; allow run-length and I/O fields to change."""
    saved_cfg = saved.get("config")
    if not isinstance(saved_cfg, dict):
        raise CheckpointError(f"{config.checkpoint_dir}/{CHECKPOINT_NAME}: holds no training config")
    clashes = [
        f"--{name.replace('_', '-')} {getattr(config, name)} (checkpoint: {saved_cfg.get(name)})"
        for name in LEARNER_FIELDS
        if name in explicit and saved_cfg.get(name) != getattr(config, name)
    ]
    if clashes:
        raise TrainingError(
            "the checkpoint was trained with other settings: " + ", ".join(clashes)
            + "; drop these flags to resume, or pass --fresh to start over"
        )
    merged = {**config.to_dict(), **{k: saved_cfg[k] for k in LEARNER_FIELDS if k in saved_cfg}}
    try:
        return TrainConfig(**merged)
    except (TypeError, ValueError) as err:
        raise CheckpointError(
            f"{config.checkpoint_dir}/{CHECKPOINT_NAME}: holds an unusable config ({err})") from None


def _truncate_metrics(path: Path, rows: int) -> None:
    """Drop rows written after the checkpoint (an episode logged but not checkpointed)."""
    if not path.exists():
        return
    with open(path, newline="") as fh:
        lines = fh.read().splitlines(keepends=True)
    keep = lines[: rows + 1]
    if len(keep) != len(lines):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("".join(keep))
        tmp.replace(path)


def train(config: TrainConfig, *, explicit: set[str] | None = None, log=None) -> TrainResult:
    """Train (or resume) a Double DQN as ``config`` says; the CLI is a thin layer over this.

    ``explicit`` names the fields the user set on purpose, so that a resume can refuse a
    clash with the checkpoint's learner settings; by default every learner field is taken
    as explicit. ``log`` prints one line (default: stderr).
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    explicit = set(LEARNER_FIELDS) if explicit is None else explicit
    start_time = time.perf_counter()
    folder = Path(config.checkpoint_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise TrainingError(f"{folder}: cannot create the checkpoint folder ({err.strerror})") from None
    if not folder.is_dir():
        raise TrainingError(f"{folder}: is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise TrainingError(f"{folder}: the checkpoint folder is not writable")
    for stale in remove_stale_temp_files(folder):
        log(f"removed a temp file left by an interrupted run: {stale}")
    if config.tensorboard:
        _require_tensorboard()  # fail before anything is written, not after the first checkpoint

    saved, from_previous = (None, False) if config.fresh else _load_resume_state(folder, log)
    if saved is not None:
        config = _check_resumable(saved, config, explicit)
    try:
        device = resolve_device(config.device)
    except ValueError as err:
        raise TrainingError(str(err)) from None
    torch.set_num_threads(config.threads)

    # ---- seeding: one block, every stream derived from config.seed
    torch.manual_seed(config.seed)
    buffer_seed, explore_seed = np.random.SeedSequence(config.seed).generate_state(2)
    agent = DoubleDQNAgent(
        lr=config.lr, gamma=config.gamma, loss=config.loss, eps_start=config.eps_start,
        eps_decay=config.eps_decay, eps_min=config.eps_min, device=device, seed=int(explore_seed),
    )
    buffer = ReplayBuffer(capacity=config.buffer_size, obs_dim=10, seed=int(buffer_seed))
    k = config.num_envs
    collectors = [NStepCollector(n=config.n_step, gamma=config.gamma) for _ in range(k)]
    render_mode = None if config.render == "none" else "human"
    # Only the first env draws when watching: one window, whatever --num-envs is.
    envs = [make_env(max_trials=config.trials, render_mode=render_mode if i == 0 else None,
                     disable_env_checker=True) for i in range(k)]
    episode = env_steps = 0
    best_return = -float("inf")
    greedy_return = float("nan")
    solved_episode = solved_steps = None
    elapsed_before = 0.0
    metrics_path = folder / METRICS_NAME
    if saved is not None:
        try:
            agent.load_state_dict(saved["agent"])
            if saved["buffer"] is not None:
                buffer.load_state_dict(saved["buffer"])
            else:
                log("warning: the checkpoint holds no replay buffer (--no-checkpoint-buffer): "
                    "resuming with an empty one, so this run will not match an uninterrupted one")
            torch.set_rng_state(saved["torch_rng"])
            if len(saved["env_rngs"]) != k:
                raise ValueError(f"it holds {len(saved['env_rngs'])} env streams, not {k}")
            for env, rng_state in zip(envs, saved["env_rngs"]):
                env.unwrapped.np_random = np.random.Generator(np.random.PCG64())
                env.unwrapped.np_random.bit_generator.state = rng_state
            episode, env_steps = int(saved["episode"]), int(saved["env_steps"])
            best_return = float(saved["best_return"])
            greedy_return = float(saved["greedy_return"])
            solved_episode, solved_steps = saved["solved_episode"], saved["solved_env_steps"]
            elapsed_before = float(saved["elapsed"])
            _truncate_metrics(metrics_path, int(saved["metrics_rows"]))
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            for env in envs:
                env.close()
            raise TrainingError(f"{folder / CHECKPOINT_NAME}: cannot resume from it ({one_line(err)})") from None
        log(f"resuming from {folder / CHECKPOINT_NAME} at episode {episode} ({env_steps} env steps)")
    elif metrics_path.exists():
        metrics_path.unlink()  # a fresh run starts its own log
    (folder / CONFIG_NAME).write_text(json.dumps(
        {**config.to_dict(), "shapesort_version": shapesort.__version__}, indent=2) + "\n")

    def checkpoint_state() -> dict:
        return {
            "format": CHECKPOINT_FORMAT, "version": FORMAT_VERSION,
            "shapesort_version": shapesort.__version__,
            "config": config.to_dict(),
            "architecture": _architecture(agent),
            "agent": agent.state_dict(),
            "buffer": buffer.state_dict() if config.checkpoint_buffer else None,
            "torch_rng": torch.get_rng_state(),
            "env_rngs": [env.unwrapped.np_random.bit_generator.state for env in envs],
            "episode": episode, "env_steps": env_steps, "metrics_rows": episode,
            "best_return": best_return, "greedy_return": greedy_return,
            "solved_episode": solved_episode, "solved_env_steps": solved_steps,
            "elapsed": elapsed_before + time.perf_counter() - start_time,
        }

    # After falling back to checkpoint.prev.pt, the first save must not rotate the unreadable
    # checkpoint.pt over the good previous one.
    rotate = not from_previous

    def save_checkpoint() -> None:
        nonlocal rotate
        previous = folder / PREVIOUS_NAME if rotate else None
        atomic_save(checkpoint_state(), folder / CHECKPOINT_NAME, keep_previous=previous)
        rotate = True

    if saved is None:
        save_checkpoint()  # episode 0: a resumable state exists from the start
    tb = _tensorboard_writer(folder, env_steps) if config.tensorboard else None
    progress = _progress_bar(config, episode)
    new_metrics = not metrics_path.exists()
    metrics_file = open(metrics_path, "a", newline="")
    writer = csv.writer(metrics_file)
    if new_metrics:
        writer.writerow(METRICS_COLUMNS)
    stopped_by = "episodes"
    greedy_policy = agent.greedy_actions
    # 150 is the best return of 5 trials; with --trials K the best is 30 K, so cap the target
    target = None if config.stop_at_return is None else min(config.stop_at_return, 30.0 * config.trials)
    trials = config.trials

    def learn() -> None:
        if env_steps >= config.learning_starts and len(buffer) >= config.batch_size:
            for _ in range(config.updates_per_step):
                losses.append(agent.update(buffer.sample(config.batch_size, device)))

    def reached_target() -> bool:
        return target is not None and solved_episode is not None and greedy_return >= target
    try:
        with _StopFlag() as stop:
            while episode < config.episodes:
                if reached_target():
                    stopped_by = "target"
                    break
                if config.max_env_steps is not None and env_steps >= config.max_env_steps:
                    stopped_by = "max_env_steps"
                    break
                # ---- one round: each of n envs plays one episode, in lockstep, with one
                # batched forward pass per step (n = 1 is the plain DQN loop). Rounds end
                # with every env between episodes, so a checkpoint needs no env mid-state.
                round_start = time.perf_counter()
                n = min(k, config.episodes - episode)
                # Plain lists: per-element numpy indexing costs more than the env step here.
                obs = [envs[i].reset(seed=config.seed + i if episode == 0 else None)[0] for i in range(n)]
                active = list(range(n))  # the envs still in their episode, in order
                ep_return, ep_steps = [0.0] * n, [0] * n
                final_info: list[dict] = [{}] * n
                final_truncated = [False] * n
                losses: list[float] = []
                while active:
                    if n == 1:
                        actions = [agent.act(obs[0])]
                    else:
                        actions = agent.act_batch(np.stack([obs[i] for i in active]))
                    for i, action in zip(list(active), actions):
                        action = int(action)
                        next_obs, reward, terminated, truncated, info = envs[i].step(action)
                        ep_return[i] += reward
                        ep_steps[i] += 1
                        env_steps += 1
                        cut = terminated or (config.trial_end_terminal and info["trial_end"])
                        collectors[i].add(buffer, obs[i], action, reward, next_obs, cut, truncated)
                        obs[i] = next_obs
                        if terminated or truncated:  # the collector has flushed this episode
                            active.remove(i)
                            final_info[i], final_truncated[i] = info, truncated
                        if n == 1:  # one env: update after its step, as in DQN
                            learn()
                        if config.target_sync_steps and env_steps % config.target_sync_steps == 0:
                            agent.sync_target()
                    if n > 1:  # several envs: updates per vector step (as SB3)
                        learn()
                    if stop.signal is not None:
                        raise _Interrupted("sigterm" if stop.signal == signal.SIGTERM else "interrupt")
                    if config.render == "human" and envs[0].unwrapped.window_closed:
                        raise _Interrupted("window")

                # ---- the round's episodes: schedules, greedy evaluation, log, checkpoint
                first = episode
                for _ in range(n):
                    episode += 1
                    agent.decay_epsilon()
                    if config.target_sync_episodes and episode % config.target_sync_episodes == 0:
                        agent.sync_target()
                if episode // config.eval_every > first // config.eval_every or episode == config.episodes:
                    # the 16 possible trials decide every greedy episode
                    greedy_return = greedy_trial_table(greedy_policy).expected_return(trials)
                    if greedy_return > best_return:
                        best_return = greedy_return
                        atomic_save(_model_file(agent, config, episode, greedy_return), folder / BEST_NAME)
                    if target is not None and solved_episode is None and greedy_return >= target:
                        solved_episode, solved_steps = episode, env_steps
                loss = round(float(np.mean(losses)), 6) if losses else ""
                elapsed = round(elapsed_before + time.perf_counter() - start_time, 3)
                for i in range(n):  # log, then checkpoint (resume drops rows it did not see)
                    info = final_info[i]
                    writer.writerow([
                        first + i + 1, env_steps, ep_return[i], info["shape_correct"] / trials,
                        info["color_correct"] / trials, info["both_correct"] / trials, ep_steps[i],
                        int(final_truncated[i]), round(agent.epsilon, 6), loss,
                        "" if np.isnan(greedy_return) else greedy_return, elapsed,
                    ])
                metrics_file.flush()
                save_checkpoint()
                if tb is not None:
                    _log_tensorboard(tb, env_steps, float(np.mean(ep_return)), final_info, trials, losses,
                                     agent.epsilon, greedy_return, sum(ep_steps),
                                     time.perf_counter() - round_start)
                if progress is not None:
                    right = sum(f["shape_correct"] + f["color_correct"] for f in final_info)
                    progress.update(n)
                    progress.set_postfix(
                        ret=f"{np.mean(ep_return):.0f}", acc=f"{right / (2 * trials * n):.0%}",
                        greedy=f"{greedy_return:.0f}", eps=f"{agent.epsilon:.2f}", refresh=False)
            else:
                if reached_target():
                    stopped_by = "target"
    except _Interrupted as why:
        stopped_by = why.args[0]
    finally:
        metrics_file.close()
        if tb is not None:
            tb.close()
        if progress is not None:
            progress.close()
        for env in envs:
            env.close()

    model_path = None
    if stopped_by in ("episodes", "target", "max_env_steps"):
        model_path = folder / MODEL_NAME
        atomic_save(_model_file(agent, config, episode, greedy_return), model_path)
    return TrainResult(
        episodes=episode, env_steps=env_steps, greedy_return=greedy_return,
        best_return=best_return, solved_episode=solved_episode, solved_env_steps=solved_steps,
        wall_seconds=time.perf_counter() - start_time, stopped_by=stopped_by,
        checkpoint_dir=folder, model_path=model_path,
    )


class _Interrupted(Exception):
    pass


def _require_tensorboard() -> None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        raise TrainingError(
            "--tensorboard needs the tensorboard package: pip install tensorboard "
            "(from a clone: pip install -e '.[tensorboard]')") from None


def _tensorboard_writer(folder: Path, global_step: int):
    from torch.utils.tensorboard import SummaryWriter
    # purge_step drops events a killed run logged after its last checkpoint (those at the
    # checkpoint's own step were logged after it was saved, and stay), so a resumed
    # run continues the same curves from the restored global step (user-expectations.md).
    return SummaryWriter(log_dir=str(folder / "tensorboard"), purge_step=global_step + 1 if global_step else None)


def _log_tensorboard(tb, step, ep_return, infos, trials, losses, epsilon, greedy, ep_steps, seconds):
    """One point per round (per episode with one env), against the global env step."""
    tb.add_scalar("train/return", ep_return, step)
    tb.add_scalar("train/shape_accuracy", np.mean([i["shape_correct"] for i in infos]) / trials, step)
    tb.add_scalar("train/color_accuracy", np.mean([i["color_correct"] for i in infos]) / trials, step)
    tb.add_scalar("train/epsilon", epsilon, step)
    if losses:
        tb.add_scalar("train/loss", float(np.mean(losses)), step)
    if not np.isnan(greedy):
        tb.add_scalar("eval/greedy_return", greedy, step)
    if seconds > 0:
        tb.add_scalar("perf/steps_per_second", ep_steps / seconds, step)


def _progress_bar(config: TrainConfig, initial: int):
    if not config.progress:
        return None
    from tqdm import tqdm

    # disable=None: a bar on a terminal, none when stderr is a file or a pipe (CI logs)
    return tqdm(total=config.episodes, initial=initial, unit="ep", desc="train",
                dynamic_ncols=True, file=sys.stderr, disable=None)


# --------------------------------------------------------------------------- CLI
def _parse_optional_float(text: str) -> float | None:
    if text.lower() in ("none", "off"):
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'none', got {text!r}") from None


def _parse_optional_positive_int(text: str) -> int | None:
    if text.lower() in ("none", "off"):
        return None
    return positive_int(text)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shapesort-train",
        description=(
            "Train a Double DQN to sort objects by shape, then color. Resumes from "
            "CHECKPOINT_DIR/checkpoint.pt unless --fresh; writes model.pt at the end."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        argument_default=argparse.SUPPRESS,
    )
    defaults = TrainConfig()
    paper = PRESETS["paper"]
    choices = {"render": ("none", "human"), "device": ("auto", "cpu", "cuda"),
               "preset": tuple(PRESETS), "loss": ("mse", "huber")}
    for f in fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        default = getattr(defaults, f.name)
        help_text = f.metadata["help"]
        if f.name in paper:
            help_text += f" (paper preset: {paper[f.name]})"
        help_text += f" [default: {default}]"
        if f.name == "fresh":
            parser.add_argument(flag, action="store_true", help=help_text)
        elif isinstance(default, bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, help=help_text)
        elif f.name == "stop_at_return":
            parser.add_argument(flag, type=_parse_optional_float, metavar="R", help=help_text)
        elif f.name == "max_env_steps":
            parser.add_argument(flag, type=_parse_optional_positive_int, metavar="N", help=help_text)
        elif f.name in choices:
            parser.add_argument(flag, choices=choices[f.name], help=help_text)
        elif isinstance(default, int) and f.name in ("episodes", "trials", "eval_every", "threads",
                                                     "batch_size", "buffer_size", "n_step",
                                                     "updates_per_step", "num_envs"):
            parser.add_argument(flag, type=positive_int, help=help_text)
        else:
            parser.add_argument(flag, type=type(default), help=help_text)
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="take fields from FILE (JSON or TOML, e.g. a run's config.json); flags override it")
    # ArgumentDefaultsHelpFormatter would print "==SUPPRESS==": the defaults are in the help text.
    parser.formatter_class = argparse.HelpFormatter
    return parser


def load_config_file(path: Path) -> dict[str, Any]:
    """Fields from a JSON (or TOML) config, such as the ``config.json`` every run writes."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ValueError(f"--config {path}: cannot read it ({err.strerror or err})") from None
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (ValueError, ImportError) as err:
        raise ValueError(f"--config {path}: not valid {path.suffix.lstrip('.') or 'JSON'} ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"--config {path}: expected an object of config fields")
    data.pop("shapesort_version", None)
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"--config {path}: unknown field(s) {', '.join(unknown)}")
    return data


def config_from_args(argv: Sequence[str] | None = None) -> tuple[TrainConfig, set[str]]:
    """The config that ``argv`` asks for: preset, then ``--config FILE``, then flags."""
    parser = build_parser()
    args = vars(parser.parse_args(argv))
    try:
        from_file = load_config_file(args.pop("config")) if "config" in args else {}
        preset = args.get("preset", from_file.get("preset", "default"))
        values = {**from_file, **args}
        values.pop("preset", None)
        config = TrainConfig.from_preset(preset, **values)
    except (TypeError, ValueError) as err:
        parser.error(str(err))
    return config, set(from_file) | set(args)


def main(argv: Sequence[str] | None = None) -> int:
    config, explicit = config_from_args(argv)
    try:
        result = train(config, explicit=explicit)
    except (TrainingError, CheckpointError, DisplayUnavailable) as err:
        print(f"shapesort-train: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the loop took over the signals: nothing was changed
        print("shapesort-train: interrupted during start-up", file=sys.stderr)
        return 130
    folder = result.checkpoint_dir
    if result.stopped_by in ("interrupt", "sigterm", "window"):
        how = {"interrupt": "interrupted", "sigterm": "terminated", "window": "window closed"}[result.stopped_by]
        print(
            f"{how} at episode {result.episodes}: the checkpoint {folder / CHECKPOINT_NAME} holds every "
            f"finished episode; resume with: shapesort-train --episodes {config.episodes} "
            f"--checkpoint-dir {folder}", file=sys.stderr)
        return {"interrupt": 130, "sigterm": 143, "window": 0}[result.stopped_by]
    solved = (f"; reached {config.stop_at_return:g} at episode {result.solved_episode} "
              f"({result.solved_env_steps} env steps)") if result.solved_episode else ""
    from shapesort.plot import plot_runs

    curve = plot_runs([folder], folder / "learning_curve.png", title=f"shapesort-train, seed {config.seed}")
    print(
        f"trained {result.episodes} episodes, {result.env_steps} env steps, "
        f"{result.wall_seconds:.1f} s; greedy return {result.greedy_return:.1f} "
        f"(best {result.best_return:.1f}){solved}\n"
        f"model: {result.model_path}  best: {folder / BEST_NAME}\n"
        f"metrics: {folder / METRICS_NAME}  curve: {curve}  config: {folder / CONFIG_NAME}\n"
        f"watch it: shapesort-eval --model {result.model_path} --render human", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
