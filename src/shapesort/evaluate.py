"""Greedy evaluation of a trained policy: ``shapesort-eval`` and the Python API behind it.

Evaluation never learns and never explores (paper, section V). A policy that loops is not
hidden: its episode runs into the time limit, counts as truncated, and every trial it did
not finish counts as a wrong sort in the accuracies.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from shapesort.env import ShapeSortEnv
from shapesort.errors import CheckpointError, ConfigError, EnvOptionError, one_line
from shapesort.files.checkpoint import BEST_NAME, CHECKPOINT_NAME, MODEL_NAME, ModelFile, read_model
from shapesort.registration import PLAY_OWN_ENV_KWARGS, check_env_kwargs, make_env, shapesort_env
from shapesort.rules.spec import DEFAULT_EVAL_SEED, DEFAULT_TRIALS, ENV_ID, VARIANTS
from shapesort.rules.task import check_int
from shapesort.training.config import TrainConfig, with_fields_before
from shapesort.training.trial_table import Policy, ValueAccuracy, value_accuracy

if TYPE_CHECKING:
    from shapesort.agent import GreedyPolicy


@dataclass
class EvalMetrics:
    """What ``evaluate`` measures over its episodes.

    The accuracies and the all-correct rate are over every trial the episodes should have
    had (``episodes * max_trials``): a trial left unfinished by a truncation is a failure.
    """

    episodes: int
    mean_return: float
    std_return: float
    best_return: float  # the env's best episode return (150 in v0)
    #: the share of trials with every stage right (v0 calls it both_correct_rate)
    all_correct_rate: float
    mean_steps_per_trial: float
    truncated_episodes: int
    #: the shortest possible steps per trial for the objects these episodes drew (14.375 for
    #: uniformly random objects in v0), and that over mean_steps_per_trial: 1.0 is a perfect path
    optimal_steps_per_trial: float = 0.0
    path_efficiency: float = 0.0
    accuracy: dict[str, float] = field(default_factory=dict)  # per attribute: the share of right drops
    confusion: dict[str, list[list[int]]] = field(default_factory=dict)  # per attribute: [true value][bin]
    returns: list[float] = field(default_factory=list)
    window_closed: bool = False

    # v0's names, kept for code written against 0.1
    @property
    def shape_accuracy(self) -> float:
        return self.accuracy.get("shape", 0.0)

    @property
    def color_accuracy(self) -> float:
        return self.accuracy.get("color", 0.0)

    @property
    def both_correct_rate(self) -> float:
        return self.all_correct_rate

    @property
    def shape_confusion(self) -> list[list[int]]:
        return self.confusion.get("shape", [])

    @property
    def color_confusion(self) -> list[list[int]]:
        return self.confusion.get("color", [])

    def summary(self) -> dict[str, Any]:
        """The headline figures, as ``shapesort-eval --json`` prints them: v0's keys, and one
        ``<attribute>_accuracy`` and ``<attribute>_confusion`` per attribute."""
        data = asdict(self)
        for key in ("returns", "window_closed", "accuracy", "confusion"):
            data.pop(key)
        data["both_correct_rate"] = self.all_correct_rate
        data.update({f"{a}_accuracy": v for a, v in self.accuracy.items()})
        data.update({f"{a}_confusion": v for a, v in self.confusion.items()})
        return data


def evaluate(
    policy: Policy,
    *,
    episodes: int = 100,
    seed: int = DEFAULT_EVAL_SEED,
    max_trials: int = DEFAULT_TRIALS,
    env_id: str = ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
    render_mode: str | None = None,
    on_frame: Callable[[np.ndarray], None] | None = None,
    frame_episodes: int | None = None,
) -> EvalMetrics:
    """Run ``episodes`` greedy episodes of ``env_id`` (default ShapeSort-v0) and measure them.

    The first reset uses ``seed``; later ones continue the env's stream, so one seed fixes
    the whole evaluation. With ``render_mode="rgb_array"`` each frame of the first
    ``frame_episodes`` episodes (default: all) goes to ``on_frame``.
    With ``"human"``, closing the window ends the evaluation early (``window_closed``).
    ``policy`` maps a batch of observations to a batch of actions, which the env checks as its
    ``step`` does: a discrete action is an integer (1.0 or 1.7 raises ``InvalidAction``).
    """
    check_int("episodes", episodes, 1, 2**63 - 1)  # EnvOptionError: a ShapeSortError and a ValueError
    check_int("seed", seed, 0, 2**64 - 1)
    own = sorted(set(env_kwargs or {}) & {"max_trials", "render_mode"})
    if own:
        raise ConfigError(f"env_kwargs: {own[0]!r} is an argument of evaluate() itself: pass {own[0]}=")
    if on_frame is not None and render_mode != "rgb_array":  # none would come: say so, not nothing
        raise ConfigError(f"on_frame: frames come with render_mode='rgb_array', got render_mode={render_mode!r}")
    env = make_env(env_id, max_trials=max_trials, render_mode=render_mode, **(env_kwargs or {}))
    net = getattr(policy, "net", None)  # a GreedyPolicy's: checked here, not by torch mid-episode
    if net is not None and (mismatch := _spaces_mismatch(net, shapesort_env(env), env_id)):
        env.close()
        raise EnvOptionError(f"env_id {env_id!r}: the policy {mismatch}")
    task = shapesort_env(env).task
    played: list[_Episode] = []
    closed = False
    try:
        for ep in range(episodes):
            obs, _ = env.reset(seed=seed if ep == 0 else None)
            framed = frame_episodes is None or ep < frame_episodes
            episode = _play(env, policy, obs, on_frame if framed else None)
            if episode is None:  # the window was closed: the episode in flight does not count
                closed = True
                break
            played.append(episode)
        best = shapesort_env(env).best_return
    finally:
        env.close()
    n = len(played)
    trials = max(1, n * max_trials)
    returns = [e.episode_return for e in played]
    steps = sum(e.steps for e in played)
    # over the trials the objects were drawn for (a truncation leaves the rest undrawn)
    drawn = sum(min(e.info["trial"] + 1, max_trials) for e in played)
    optimal = sum(e.shortest_steps for e in played) / drawn if drawn else 0.0
    confusion = {
        a: sum((e.confusion[s] for e in played), _confusion(task.n_bins)) for s, a in enumerate(task.attributes)
    }
    return EvalMetrics(
        episodes=n,
        mean_return=float(np.mean(returns)) if n else 0.0,
        std_return=float(np.std(returns)) if n else 0.0,
        best_return=best,
        all_correct_rate=sum(e.info[task.success_key] for e in played) / trials,
        mean_steps_per_trial=steps / trials,
        optimal_steps_per_trial=optimal,
        path_efficiency=optimal / (steps / trials) if steps else 0.0,
        truncated_episodes=sum(e.truncated for e in played),
        accuracy={a: sum(e.info[f"{a}_correct"] for e in played) / trials for a in task.attributes},
        confusion={a: c.tolist() for a, c in confusion.items()},
        returns=returns,
        window_closed=closed,
    )


@dataclass
class _Episode:
    episode_return: float
    steps: int
    truncated: bool  # cut by the time limit, not ended by the last drop
    info: dict[str, Any]  # after the last step
    confusion: list[np.ndarray]  # per stage: [true value][bin]
    shortest_steps: int = 0  # the fewest steps that would have sorted each object it drew


def _confusion(n_bins: int) -> np.ndarray:
    return np.zeros((n_bins, n_bins), dtype=np.int64)


def _play(
    env: gym.Env, policy: Policy, obs: np.ndarray, on_frame: Callable[[np.ndarray], None] | None
) -> _Episode | None:
    """One greedy episode from ``obs``; None if the human window was closed during it."""
    inner = shapesort_env(env)
    task = inner.task

    def draw() -> None:
        frame = inner.render()
        if on_frame is not None and frame is not None:
            on_frame(frame)

    def shortest() -> int:  # from where this object starts (the last drop's x with a queue)
        return task.shortest_trial(inner.values, inner.level, inner.x)

    if on_frame is not None:
        draw()
    episode = _Episode(0.0, 0, False, {}, [_confusion(task.n_bins) for _ in task.attributes], shortest())
    sorted_keys = [f"sorted_{a}" for a in task.attributes]
    while True:
        action = policy(obs[None])[0]
        obs, reward, terminated, truncated, info = env.step(action)  # the env checks it: 1.7 is no action
        episode.episode_return += float(reward)
        episode.steps += 1
        if info["dropped"]:
            stage = info["drop_stage"]
            episode.confusion[stage][info[sorted_keys[stage]], info["drop_bin"]] += 1
        if on_frame is not None:
            draw()
        if inner.render_mode == "human" and inner.window_closed:
            return None
        if info["trial_end"] and not terminated:  # a new object
            episode.shortest_steps += shortest()
        if terminated or truncated:
            episode.truncated, episode.info = bool(truncated and not terminated), info
            return episode


# --------------------------------------------------------------------------- model files
def load_policy(
    path: Path, device: str = "cpu", *, env_id: str | None = None, env_kwargs: dict[str, Any] | None = None
) -> tuple[GreedyPolicy, ModelFile]:
    """Load a model (``model.pt``/``best.pt``) or a training checkpoint as a greedy policy; a run
    folder gives the file that :func:`find_model` picks, as the commands do.

    The policy is checked against the env it will play: ``env_id`` with ``env_kwargs``, by
    default the model's own. Returns ``(GreedyPolicy, model_file)``; raises
    ``CheckpointError`` naming the file, and both envs when the spaces differ.
    """
    from shapesort.agent import GreedyPolicy, build_policy_network

    path, _ = find_model(path)
    model = read_model(path)
    kind = "actor" if "action_dim" in model.architecture else "Q-network"
    try:
        net = build_policy_network(model.architecture)
        net.load_state_dict(model.policy_net)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"{path}: does not hold a matching {kind} ({one_line(err)})") from None
    _check_spaces(path, net, model, env_id, env_kwargs)
    return GreedyPolicy(net, _device(device)), model


def _device(device: Any) -> Any:
    """``device`` as torch takes it (``resolve_device``), or a ``ConfigError`` where it has none."""
    from shapesort.agent import resolve_device

    try:
        return resolve_device(device)
    except ValueError as err:
        raise ConfigError(str(err)) from None


def model_values(
    q_values: Callable[[np.ndarray], np.ndarray], model: ModelFile, env_id: str, env_kwargs: dict[str, Any]
) -> ValueAccuracy | None:
    """The model's action values against the exact optimum Q* of ``env_id`` with ``env_kwargs``,
    at the gamma it was trained with; None where no Q* is exact: a queue, continuous actions,
    or a model trained without the trial cut (its values then bootstrap across trials, which
    an observation cannot tell apart)."""
    # Q* does not depend on the time limit, which training keeps as the family's
    env_kwargs = {key: value for key, value in env_kwargs.items() if key != "max_steps"}
    try:
        config = TrainConfig(**{**with_fields_before(model.config), "env": env_id, "env_kwargs": env_kwargs})
    except (TypeError, ConfigError):  # an old or foreign config: no gamma to measure against
        return None
    if not config.trial_end_terminal or config.task.queue or {**VARIANTS[env_id], **env_kwargs}.get("continuous"):
        return None
    return value_accuracy(q_values, env_id, env_kwargs, config.discount)


def model_env(model: ModelFile) -> tuple[str, dict[str, Any], int]:
    """The env a model was trained on: its id, its kwargs (without max_trials) and its trials."""
    kwargs = dict(model.env_kwargs)
    trials = int(kwargs.pop("max_trials", DEFAULT_TRIALS))
    return model.env_id, kwargs, trials


def _check_spaces(
    path: Path, net: Any, model: ModelFile, env_id: str | None, env_kwargs: dict[str, Any] | None
) -> None:
    own_id, own_kwargs, _ = model_env(model)
    target = own_id if env_id is None else env_id
    kwargs = own_kwargs if env_id is None and env_kwargs is None else dict(env_kwargs or {})
    if target not in VARIANTS:
        raise CheckpointError(f"{path}: made for env {target!r}, which shapesort does not register")
    if env_kwargs is not None:  # the user's, checked as shapesort-train checks them (one line each)
        check_env_kwargs(target, env_kwargs, PLAY_OWN_ENV_KWARGS)
    elif env_id is None:  # the file's own: a file written by hand, or by another version, may lack them
        try:
            check_env_kwargs(target, own_kwargs, PLAY_OWN_ENV_KWARGS)
        except ConfigError as err:
            raise CheckpointError(f"{path}: its {err}") from None
    mismatch = _spaces_mismatch(net, ShapeSortEnv(**{**VARIANTS[target], **kwargs}), target)
    if mismatch:
        trained = own_id + (f" {json.dumps(own_kwargs)}" if own_kwargs else "")
        raise CheckpointError(f"{path}: the model (trained on {trained}) {mismatch}")


def _spaces_mismatch(net: Any, env: ShapeSortEnv, env_id: str) -> str | None:
    """What in ``net``'s inputs and outputs does not fit ``env`` (named ``env_id``), or None."""
    obs_shape, space = env.observation_space.shape, env.action_space
    takes = tuple(getattr(net, "obs_shape", (getattr(net, "obs_dim", 0),)))
    if hasattr(net, "action_dim"):  # an actor: continuous actions of its size
        fits, gives = space.shape == (net.action_dim,) and not hasattr(space, "n"), f"{net.action_dim} numbers as"
    else:
        fits, gives = getattr(space, "n", None) == net.n_actions, str(net.n_actions)
    if obs_shape == takes and fits:
        return None
    size = str(takes[0]) if len(takes) == 1 else "x".join(map(str, takes))
    return (f"takes {size} observations and gives {gives} actions, but {env_id} has observations of shape "
            f"{obs_shape} and {space} actions")  # fmt: skip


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
