"""Greedy evaluation of a trained policy: ``shapesort-eval`` and the Python API behind it.

Evaluation never learns and never explores (paper, section V). A policy that loops is not
hidden: its episode runs into the time limit, counts as truncated, and every trial it did
not finish counts as a wrong sort in the accuracies.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from shapesort import COLORS, SHAPES, STEPS_PER_TRIAL_LIMIT, make_env
from shapesort.checkpoint import (
    BEST_NAME, CHECKPOINT_FORMAT, CHECKPOINT_NAME, MODEL_FORMAT, MODEL_NAME, CheckpointError,
    default_file_mode, one_line, safe_load,
)
from shapesort.env import DisplayUnavailable, ShapeSortEnv
from shapesort._cli import positive_int

Policy = Callable[[np.ndarray], np.ndarray]  # a batch of observations -> a batch of actions

#: Eval seeds are far from the training seeds (0, 1, 2, ...), so that a held-out stream of
#: objects is scored (issue 3).
DEFAULT_EVAL_SEED = 1_000_003


@dataclass
class EvalMetrics:
    """What ``evaluate`` measures over its episodes.

    The accuracies and the both-correct rate are over every trial the episodes should have
    had (``episodes * max_trials``): a trial left unfinished by a truncation is a failure.
    """

    episodes: int
    mean_return: float
    std_return: float
    shape_accuracy: float
    color_accuracy: float
    both_correct_rate: float
    mean_steps_per_trial: float
    truncated_episodes: int
    returns: list[float] = field(default_factory=list)
    shape_confusion: list[list[int]] = field(default_factory=list)  # [true shape][bin]
    color_confusion: list[list[int]] = field(default_factory=list)  # [true color][bin]
    window_closed: bool = False

    def summary(self) -> dict:
        """The headline figures, as ``shapesort-eval --json`` prints them."""
        data = asdict(self)
        data.pop("returns")
        data.pop("window_closed")
        return data


def evaluate(policy: Policy, *, episodes: int = 100, seed: int = DEFAULT_EVAL_SEED,
             max_trials: int = 5, render_mode: str | None = None,
             on_frame: Callable[[np.ndarray], None] | None = None,
             frame_episodes: int | None = None) -> EvalMetrics:
    """Run ``episodes`` greedy episodes of ShapeSort-v0 and measure them.

    The first reset uses ``seed``; later ones continue the env's stream, so one seed fixes
    the whole evaluation. With ``render_mode="rgb_array"`` each frame of the first
    ``frame_episodes`` episodes (default: all) goes to ``on_frame``.
    With ``"human"``, closing the window ends the evaluation early (``window_closed``).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be positive, got {episodes}")
    env = make_env(max_trials=max_trials, render_mode=render_mode)
    returns, steps_total, truncated = [], 0, 0
    shape_conf = np.zeros((4, 4), dtype=np.int64)
    color_conf = np.zeros((4, 4), dtype=np.int64)
    shape_ok = color_ok = both_ok = 0
    closed = False
    try:
        for ep in range(episodes):
            obs, info = env.reset(seed=seed if ep == 0 else None)
            frames_wanted = (on_frame is not None and render_mode == "rgb_array"
                             and (frame_episodes is None or ep < frame_episodes))
            if frames_wanted:
                on_frame(env.render())
            ep_return = 0.0
            while True:
                action = int(policy(obs[None])[0])
                obs, reward, terminated, trunc, info = env.step(action)
                ep_return += reward
                steps_total += 1
                if info["dropped"]:
                    true = info["sorted_shape"] if info["drop_stage"] == 0 else info["sorted_color"]
                    conf = shape_conf if info["drop_stage"] == 0 else color_conf
                    conf[true, info["drop_bin"]] += 1
                if frames_wanted:
                    on_frame(env.render())
                if render_mode == "human" and env.unwrapped.window_closed:
                    closed = True
                    break
                if terminated or trunc:
                    truncated += int(trunc and not terminated)
                    break
            if closed:
                break
            returns.append(ep_return)
            shape_ok += info["shape_correct"]
            color_ok += info["color_correct"]
            both_ok += info["both_correct"]
    finally:
        env.close()
    n = len(returns)
    trials = max(1, n * max_trials)
    return EvalMetrics(
        episodes=n,
        mean_return=float(np.mean(returns)) if n else 0.0,
        std_return=float(np.std(returns)) if n else 0.0,
        shape_accuracy=shape_ok / trials,
        color_accuracy=color_ok / trials,
        both_correct_rate=both_ok / trials,
        mean_steps_per_trial=steps_total / trials,
        truncated_episodes=truncated,
        returns=returns,
        shape_confusion=shape_conf.tolist(),
        color_confusion=color_conf.tolist(),
        window_closed=closed,
    )


@dataclass
class TrialTable:
    """The greedy policy's outcome for each of the 16 (shape, color) objects.

    A greedy policy is deterministic and every trial starts at x = 400, so these 16 trials
    decide every episode. A trial that does not loop visits each (stage, x) at most once, so
    it ends within 84 steps, inside its 100-step share of the time limit. A trial that loops
    keeps what it earned before the loop and runs the episode into the time limit, which
    forfeits the trials after it. ``expected_return`` accounts for both, so it is the exact
    expected greedy episode return, not an optimistic one.
    """

    returns: np.ndarray     # (4, 4) trial return, [shape, color]
    steps: np.ndarray       # (4, 4) steps taken (until the loop was found, for a loop)
    unfinished: np.ndarray  # (4, 4) bool: the trial loops

    def expected_return(self, max_trials: int = 5) -> float:
        """Exact expected episode return over uniformly random objects."""
        loops = self.unfinished.reshape(-1)
        p_loop = loops.mean()
        finished_mean = self.returns.reshape(-1)[~loops].mean() if (~loops).any() else 0.0
        looped_mean = self.returns.reshape(-1)[loops].mean() if loops.any() else 0.0
        per_trial = (1 - p_loop) * finished_mean + p_loop * looped_mean
        # trial t is played only if the t trials before it all finished
        reached = sum((1 - p_loop) ** t for t in range(max_trials))
        return float(reached * per_trial)

    @property
    def solved(self) -> bool:
        return bool((self.returns == 30).all())


def greedy_trial_table(policy: Policy, *, max_steps: int = STEPS_PER_TRIAL_LIMIT) -> TrialTable:
    """Run the 16 possible trials in lockstep, one batched forward pass per step.

    The policy is deterministic, and so are the dynamics within a trial, so a trial that
    comes back to a (stage, x) it has visited loops forever without another drop. It is
    stopped there and marked unfinished: the same outcome as running it to the step cap,
    found in a few steps instead of ``max_steps``.
    """
    envs = []
    obs = np.zeros((16, 10), dtype=np.float32)
    for i in range(16):
        env = ShapeSortEnv(max_trials=1)
        obs[i], _ = env.reset(seed=0, options={"shape": i // 4, "color": i % 4})
        envs.append(env)
    returns = np.zeros(16)
    steps = np.zeros(16, dtype=np.int64)
    finished = np.zeros(16, dtype=bool)
    active = np.ones(16, dtype=bool)
    visited: list[set] = [{(0, envs[i].x)} for i in range(16)]
    for _ in range(max_steps):
        actions = policy(obs)
        for i in np.flatnonzero(active):
            obs[i], reward, terminated, _, _ = envs[i].step(int(actions[i]))
            returns[i] += reward
            steps[i] += 1
            state = (envs[i].stage, envs[i].x)
            if terminated:
                finished[i] = True
                active[i] = False
            elif state in visited[i]:
                active[i] = False  # a loop
            else:
                visited[i].add(state)
        if not active.any():
            break
    return TrialTable(returns.reshape(4, 4), steps.reshape(4, 4), ~finished.reshape(4, 4))


# --------------------------------------------------------------------------- model files
def load_policy(path: Path, device: str = "cpu"):
    """Load a model (``model.pt``/``best.pt``) or a training checkpoint as a greedy policy.

    Returns ``(GreedyPolicy, meta)``; raises ``CheckpointError`` naming the file.
    """
    from shapesort.agent import GreedyPolicy, QNetwork

    data = safe_load(path, expected_format=(MODEL_FORMAT, CHECKPOINT_FORMAT))
    try:
        if data["format"] == MODEL_FORMAT:
            state, arch = data["policy_net"], data["architecture"]
        else:
            state, arch = data["agent"]["policy_net"], data["architecture"]
        net = QNetwork(int(arch["obs_dim"]), int(arch["n_actions"]), int(arch["hidden"]))
        net.load_state_dict(state)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"{path}: does not hold a matching Q-network ({one_line(err)})") from None
    if net.obs_dim != 10 or net.n_actions != 3:
        raise CheckpointError(
            f"{path}: network is {net.obs_dim}->{net.n_actions}, ShapeSort needs 10->3"
        )
    return GreedyPolicy(net, device), data


def default_model_path(folder: Path = Path("checkpoints")) -> Path:
    """``model.pt`` if training finished, else ``best.pt``, else the latest checkpoint."""
    for name in (MODEL_NAME, BEST_NAME, CHECKPOINT_NAME):
        if (folder / name).exists():
            return folder / name
    return folder / MODEL_NAME


# --------------------------------------------------------------------------- CLI
def format_report(metrics: EvalMetrics, model: Path, max_trials: int = 5) -> str:
    lines = [
        f"model: {model}",
        f"episodes: {metrics.episodes}" + ("  (window closed early)" if metrics.window_closed else ""),
        f"return: {metrics.mean_return:.1f} +/- {metrics.std_return:.1f} (best possible {30 * max_trials})",
        f"shape accuracy: {100 * metrics.shape_accuracy:.1f}%",
        f"color accuracy: {100 * metrics.color_accuracy:.1f}%",
        f"both correct: {100 * metrics.both_correct_rate:.1f}% of trials",
        f"steps per trial: {metrics.mean_steps_per_trial:.1f}",
        f"truncated episodes: {metrics.truncated_episodes}",
    ]
    for title, names, conf in (("shape", SHAPES, metrics.shape_confusion),
                               ("color", COLORS, metrics.color_confusion)):
        lines.append("")
        lines.append(f"{title} -> bin".ljust(12) + "".join(f"{n:>10}" for n in names))
        for name, row in zip(names, conf):
            lines.append(f"{name:<12}" + "".join(f"{v:>10}" for v in row))
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="shapesort-eval",
        description="Run a trained shapesort policy greedily (no learning, no exploration) and report how it sorts.",
    )
    p.add_argument("--model", type=Path, default=None,
                   help="model or checkpoint file (default: checkpoints/model.pt, else best.pt, else checkpoint.pt)")
    p.add_argument("--episodes", type=positive_int, default=100, help="episodes to run (default: 100)")
    p.add_argument("--render", choices=("none", "human", "rgb_array"), default="none",
                   help="none (fastest), human (a window), rgb_array (off-screen frames)")
    p.add_argument("--seed", type=int, default=DEFAULT_EVAL_SEED,
                   help=f"seed of the held-out evaluation stream (default: {DEFAULT_EVAL_SEED})")
    p.add_argument("--trials", type=positive_int, default=5, help="trials per episode (default: 5)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object and nothing else")
    p.add_argument("--record", type=Path, default=None, metavar="OUT",
                   help="record the first --record-episodes greedy episodes to OUT.gif (or .mp4 with "
                        "imageio-ffmpeg); needs pip install imageio")
    p.add_argument("--record-episodes", type=positive_int, default=1,
                   help="episodes to record with --record (default: 1)")
    return p


def check_recording(path: Path) -> None:
    """Fail before any work when the writer for ``path`` is missing (user-expectations.md)."""
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise RecordingError(f"--record {path}: the file must end in .gif or .mp4")
    try:
        import imageio  # noqa: F401
    except ImportError:
        raise RecordingError(
            "--record needs imageio: pip install imageio (from a clone: pip install -e '.[video]')") from None
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise RecordingError("--record .mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg "
                                 "(or record a .gif)") from None
    if not path.parent.exists():
        raise RecordingError(f"--record {path}: the folder {path.parent} does not exist")


class RecordingError(Exception):
    """A recording that cannot be made; one line."""


def write_video(frames: list[np.ndarray], path: Path, *, fps: int = 10, scale: float = 0.5) -> Path:
    """Write rgb frames to a GIF or MP4, downscaled by ``scale``, atomically."""
    import os
    import tempfile

    import imageio.v3 as iio
    from PIL import Image

    if scale != 1:
        size = (int(frames[0].shape[1] * scale), int(frames[0].shape[0] * scale))
        frames = [np.asarray(Image.fromarray(f).resize(size, Image.LANCZOS)) for f in frames]
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=path.suffix, dir=path.parent or ".")
    os.close(fd)
    try:
        if path.suffix.lower() == ".gif":
            iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=int(1000 / fps), loop=0)
        else:
            iio.imwrite(tmp, np.stack(frames), extension=".mp4", fps=fps)
        os.chmod(tmp, default_file_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    model = args.model if args.model is not None else default_model_path()
    render = None if args.render == "none" else args.render
    frames: list[np.ndarray] = []
    on_frame = None
    try:
        if args.record is not None:
            check_recording(args.record)
            if render == "human":
                raise RecordingError("--record draws rgb_array frames: use it with --render none or rgb_array")
            render = "rgb_array"
            on_frame = frames.append
        elif render == "rgb_array":
            on_frame = lambda frame: None  # noqa: E731  (draw every frame, as asked; keep none)
        policy, _ = load_policy(model)
    except (CheckpointError, RecordingError) as err:
        print(f"shapesort-eval: error: {err}", file=sys.stderr)
        return 2
    try:
        metrics = evaluate(policy, episodes=args.episodes, seed=args.seed, max_trials=args.trials,
                           render_mode=render, on_frame=on_frame,
                           frame_episodes=args.record_episodes if args.record is not None else None)
    except DisplayUnavailable as err:
        print(f"shapesort-eval: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shapesort-eval: interrupted", file=sys.stderr)
        return 130
    if args.record is not None:
        try:
            write_video(frames, args.record)
        except OSError as err:
            print(f"shapesort-eval: error: {args.record}: could not be written ({err.strerror or err})",
                  file=sys.stderr)
            return 2
        if not args.json:
            print(f"recorded {min(args.record_episodes, metrics.episodes)} episode(s), "
                  f"{len(frames)} frames: {args.record}")
    if args.json:
        print(json.dumps({**metrics.summary(), "model": str(model), "seed": args.seed}))
    else:
        print(format_report(metrics, model, args.trials))
    return 0


if __name__ == "__main__":
    sys.exit(main())
