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

import gymnasium as gym
import numpy as np

from shapesort.checkpoint import BEST_NAME, CHECKPOINT_NAME, MODEL_NAME, ModelFile, read_model
from shapesort.errors import CheckpointError, one_line
from shapesort.registration import make_env, shapesort_env
from shapesort.spec import COLORS, DEFAULT_EVAL_SEED, DEFAULT_TRIALS, N_ACTIONS, OBS_DIM, SHAPES, shortest_trial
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
    #: the shortest possible steps per trial for the objects these episodes drew (14.375 for
    #: uniformly random objects), and that over mean_steps_per_trial: 1.0 is a perfect path
    optimal_steps_per_trial: float = 0.0
    path_efficiency: float = 0.0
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
    played: list[_Episode] = []
    closed = False
    try:
        for ep in range(episodes):
            obs, _ = env.reset(seed=seed if ep == 0 else None)
            wanted = on_frame is not None and render_mode == "rgb_array"
            episode = _play(
                env, policy, obs, on_frame if wanted and (frame_episodes is None or ep < frame_episodes) else None
            )
            if episode is None:  # the window was closed: the episode in flight does not count
                closed = True
                break
            played.append(episode)
    finally:
        env.close()
    n = len(played)
    trials = max(1, n * max_trials)
    returns = [e.episode_return for e in played]
    steps = sum(e.steps for e in played)
    # over the trials the objects were drawn for (a truncation leaves the rest undrawn)
    drawn = sum(min(e.info["trial"] + 1, max_trials) for e in played)
    optimal = sum(e.shortest_steps for e in played) / drawn if drawn else 0.0
    return EvalMetrics(
        episodes=n,
        mean_return=float(np.mean(returns)) if n else 0.0,
        std_return=float(np.std(returns)) if n else 0.0,
        shape_accuracy=sum(e.info["shape_correct"] for e in played) / trials,
        color_accuracy=sum(e.info["color_correct"] for e in played) / trials,
        both_correct_rate=sum(e.info["both_correct"] for e in played) / trials,
        mean_steps_per_trial=steps / trials,
        optimal_steps_per_trial=optimal,
        path_efficiency=optimal / (steps / trials) if steps else 0.0,
        truncated_episodes=sum(e.truncated for e in played),
        returns=returns,
        shape_confusion=sum((e.shape_confusion for e in played), _confusion(SHAPES)).tolist(),
        color_confusion=sum((e.color_confusion for e in played), _confusion(COLORS)).tolist(),
        window_closed=closed,
    )


@dataclass
class _Episode:
    episode_return: float
    steps: int
    truncated: bool  # cut by the time limit, not ended by the last drop
    info: dict[str, Any]  # after the last step
    shape_confusion: np.ndarray  # [true shape][bin]
    color_confusion: np.ndarray
    shortest_steps: int = 0  # the fewest steps that would have sorted each object it drew


def _confusion(names: tuple[str, ...]) -> np.ndarray:
    return np.zeros((len(names), len(names)), dtype=np.int64)


def _play(
    env: gym.Env, policy: Policy, obs: np.ndarray, on_frame: Callable[[np.ndarray], None] | None
) -> _Episode | None:
    """One greedy episode from ``obs``; None if the human window was closed during it."""
    inner = shapesort_env(env)

    def draw() -> None:
        frame = inner.render()
        if on_frame is not None and frame is not None:
            on_frame(frame)

    if on_frame is not None:
        draw()
    episode = _Episode(0.0, 0, False, {}, _confusion(SHAPES), _confusion(COLORS))
    episode.shortest_steps = shortest_trial(inner.shape, inner.color)
    while True:
        obs, reward, terminated, truncated, info = env.step(int(policy(obs[None])[0]))
        episode.episode_return += float(reward)
        episode.steps += 1
        if info["dropped"]:
            shape_stage = info["drop_stage"] == 0
            true = info["sorted_shape"] if shape_stage else info["sorted_color"]
            (episode.shape_confusion if shape_stage else episode.color_confusion)[true, info["drop_bin"]] += 1
        if on_frame is not None:
            draw()
        if inner.render_mode == "human" and inner.window_closed:
            return None
        if info["trial_end"] and not terminated:  # a new object
            episode.shortest_steps += shortest_trial(inner.shape, inner.color)
        if terminated or truncated:
            episode.truncated, episode.info = bool(truncated and not terminated), info
            return episode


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


def find_model(path: Path) -> tuple[Path, str | None]:
    """The file to evaluate for ``path``, and a note on the choice when ``path`` is a run folder.

    A folder gives its ``model.pt`` (training finished), else ``best.pt`` (the best greedy
    policy so far), else ``checkpoint.pt`` (the latest policy).
    """
    path = Path(path)
    if not path.is_dir():
        return path, None
    for name, why in (
        (MODEL_NAME, "the finished run's model"),
        (BEST_NAME, "no model.pt yet: the best policy so far"),
        (CHECKPOINT_NAME, "no model.pt or best.pt yet: the latest checkpoint"),
    ):
        if (path / name).is_file():
            return path / name, f"evaluating {path / name} ({why})"
    raise CheckpointError(
        f"{path}: a folder with no {MODEL_NAME}, {BEST_NAME} or {CHECKPOINT_NAME} (train into it first)"
    )
