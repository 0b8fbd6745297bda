"""Greedy evaluation of a trained policy: ``shapesort-eval`` and the Python API behind it.

Evaluation never learns and never explores (paper, section V). A policy that loops is not
hidden: its episode runs into the time limit, counts as truncated, and every trial it did
not finish counts as a wrong sort in the accuracies.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shapesort.checkpoint import BEST_NAME, CHECKPOINT_NAME, MODEL_NAME, ModelFile, read_model
from shapesort.errors import CheckpointError, one_line
from shapesort.registration import make_env, shapesort_env
from shapesort.spec import COLORS, DEFAULT_EVAL_SEED, DEFAULT_TRIALS, N_ACTIONS, OBS_DIM, SHAPES
from shapesort.trial_table import Policy

if TYPE_CHECKING:
    from shapesort.agent import GreedyPolicy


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

    def summary(self) -> dict[str, Any]:
        """The headline figures, as ``shapesort-eval --json`` prints them."""
        data = asdict(self)
        data.pop("returns")
        data.pop("window_closed")
        return data


def evaluate(
    policy: Policy,
    *,
    episodes: int = 100,
    seed: int = DEFAULT_EVAL_SEED,
    max_trials: int = DEFAULT_TRIALS,
    render_mode: str | None = None,
    on_frame: Callable[[np.ndarray], None] | None = None,
    frame_episodes: int | None = None,
) -> EvalMetrics:
    """Run ``episodes`` greedy episodes of ShapeSort-v0 and measure them.

    The first reset uses ``seed``; later ones continue the env's stream, so one seed fixes
    the whole evaluation. With ``render_mode="rgb_array"`` each frame of the first
    ``frame_episodes`` episodes (default: all) goes to ``on_frame``.
    With ``"human"``, closing the window ends the evaluation early (``window_closed``).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be positive, got {episodes}")
    env = make_env(max_trials=max_trials, render_mode=render_mode)

    def draw() -> None:
        frame = shapesort_env(env).render()
        if on_frame is not None and frame is not None:
            on_frame(frame)

    returns, steps_total, truncated = [], 0, 0
    shape_conf = np.zeros((len(SHAPES), len(SHAPES)), dtype=np.int64)
    color_conf = np.zeros((len(COLORS), len(COLORS)), dtype=np.int64)
    shape_ok = color_ok = both_ok = 0
    closed = False
    try:
        for ep in range(episodes):
            obs, info = env.reset(seed=seed if ep == 0 else None)
            frames_wanted = (
                on_frame is not None and render_mode == "rgb_array" and (frame_episodes is None or ep < frame_episodes)
            )
            if frames_wanted:
                draw()
            ep_return = 0.0
            while True:
                action = int(policy(obs[None])[0])
                obs, reward, terminated, trunc, info = env.step(action)
                ep_return += float(reward)
                steps_total += 1
                if info["dropped"]:
                    true = info["sorted_shape"] if info["drop_stage"] == 0 else info["sorted_color"]
                    conf = shape_conf if info["drop_stage"] == 0 else color_conf
                    conf[true, info["drop_bin"]] += 1
                if frames_wanted:
                    draw()
                if render_mode == "human" and shapesort_env(env).window_closed:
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


# --------------------------------------------------------------------------- model files
def load_policy(path: Path, device: str = "cpu") -> tuple[GreedyPolicy, ModelFile]:
    """Load a model (``model.pt``/``best.pt``) or a training checkpoint as a greedy policy.

    Returns ``(GreedyPolicy, model_file)``; raises ``CheckpointError`` naming the file.
    """
    from shapesort.agent import GreedyPolicy, QNetwork

    model = read_model(path)
    try:
        arch = model.architecture
        net = QNetwork(int(arch["obs_dim"]), int(arch["n_actions"]), int(arch["hidden"]))
        net.load_state_dict(model.policy_net)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"{path}: does not hold a matching Q-network ({one_line(err)})") from None
    if net.obs_dim != OBS_DIM or net.n_actions != N_ACTIONS:
        raise CheckpointError(
            f"{path}: network is {net.obs_dim}->{net.n_actions}, ShapeSort needs {OBS_DIM}->{N_ACTIONS}"
        )
    return GreedyPolicy(net, device), model


def default_model_path(folder: Path = Path("checkpoints")) -> Path:
    """``model.pt`` if training finished, else ``best.pt``, else the latest checkpoint."""
    for name in (MODEL_NAME, BEST_NAME, CHECKPOINT_NAME):
        if (folder / name).exists():
            return folder / name
    return folder / MODEL_NAME
