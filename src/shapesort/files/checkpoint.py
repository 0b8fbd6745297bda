"""The two file formats, and the only code that writes or reads them.

- A **model** file (``model.pt``, ``best.pt``) holds a greedy policy: the Q-network's weights,
  its sizes, the config that trained it and when. :func:`write_model`, :func:`read_model`.
- A **checkpoint** (``checkpoint.pt``, and the one before it, ``checkpoint.prev.pt``) holds a
  whole training run, so that a resume is exact: :class:`TrainingState`,
  :func:`write_checkpoint`, :func:`read_checkpoint`, :func:`read_latest_checkpoint`. The replay
  buffer's rows are not in it but in append-only segments beside it (:mod:`.segments`), which
  it names.

Every file is written atomically and read without running code (:mod:`.torch_files`); the
seed's original wrote its checkpoint in place, and a crash mid-write lost it. Files hold plain
dicts, lists, numbers, strings and tensors only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

import torch

from shapesort.errors import CheckpointError

# the folder's file names live in names.py (no torch there); here they stay importable as before
from shapesort.files.names import BEST_NAME as BEST_NAME
from shapesort.files.names import CHECKPOINT_NAME as CHECKPOINT_NAME
from shapesort.files.names import MODEL_NAME as MODEL_NAME
from shapesort.files.names import PREVIOUS_NAME as PREVIOUS_NAME
from shapesort.files.segments import SEGMENTS_DIR, missing_segment, segment_refs
from shapesort.files.torch_files import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    FORMAT_VERSION,
    MODEL_FORMAT,
    atomic_save,
    safe_load,
)


def _typed(path: Path, data: dict[str, Any], cls: type) -> Any:
    """An instance of the dataclass ``cls`` from ``data``, each field's type checked."""
    values = {}
    for f in fields(cls):
        if f.name not in data and (f.default is not MISSING or f.default_factory is not MISSING):  # older files
            continue
        if f.name not in data:
            raise CheckpointError(f"{path}: holds no {f.name!r}")
        value, kinds = data[f.name], _KINDS[f.name]
        if isinstance(value, bool) or not isinstance(value, kinds):
            raise CheckpointError(f"{path}: its {f.name!r} is a {type(value).__name__}, not what shapesort writes")
        values[f.name] = value
    try:
        return cls(**values)
    except CheckpointError as err:  # a check of the record's own, which cannot know the file
        raise CheckpointError(f"{path}: {err}") from None


# --------------------------------------------------------------------------- model files
@dataclass
class ModelFile:
    """A greedy policy on disk: what ``model.pt`` and ``best.pt`` hold."""

    architecture: dict[str, int]  # the network's sizes: obs_dim, n_actions (action_dim: SAC's actor), hidden
    policy_net: dict[str, torch.Tensor]
    config: dict[str, Any]  # the TrainConfig that trained it
    episode: int
    greedy_return: float
    shapesort_version: str
    # the env it was trained on (added after 0.1.0: its files get the v0 id and their trials)
    env_id: str = "shapesort/ShapeSort-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # A file that does not name its env (0.1.0's models, a checkpoint's policy) plays its
        # config's: the config's env (0.1.0 trained v0 alone), its kwargs and its trials.
        if not self.env_kwargs:
            env_id, env_kwargs = self.config.get("env", self.env_id), self.config.get("env_kwargs") or {}
            if not isinstance(env_id, str) or not isinstance(env_kwargs, dict):
                raise CheckpointError("its config names no usable env")
            trials = self.config.get("trials")
            self.env_id, self.env_kwargs = env_id, {**env_kwargs, **({"max_trials": trials} if trials else {})}


def write_model(path: Path, model: ModelFile) -> None:
    atomic_save({"format": MODEL_FORMAT, "version": FORMAT_VERSION, **_as_dict(model)}, path)


def read_model(path: Path) -> ModelFile:
    """The policy in a model file, or in a checkpoint (its current policy net).

    A checkpoint's policy plays the env its run trains on: the id, the kwargs and the trial
    count come from the checkpoint's config, as a model file written by the run records them.
    """
    data = safe_load(path, expected_format=(MODEL_FORMAT, CHECKPOINT_FORMAT))
    if data["format"] == CHECKPOINT_FORMAT:
        state = read_checkpoint(path, data=data)
        policy = state.agent.get("policy_net", state.agent.get("actor"))  # a DQN's, or SAC's actor
        values = {**_as_dict(state), "policy_net": policy}
        return _typed(path, {**values, "greedy_return": float(state.greedy_return)}, ModelFile)
    return _typed(path, data, ModelFile)


# --------------------------------------------------------------------------- checkpoints
@dataclass
class TrainingState:
    """A whole training run between two rounds: what ``checkpoint.pt`` holds."""

    config: dict[str, Any]
    architecture: dict[str, int]
    agent: dict[str, Any]  # DoubleDQNAgent's or SACAgent's state_dict()
    buffer: dict[str, Any] | None  # ReplayBuffer.state_dict(), or None (--no-checkpoint-buffer)
    torch_rng: torch.Tensor
    env_rngs: list[dict[str, Any]]  # each env's get_rng_state()
    episode: int
    env_steps: int
    metrics_rows: int  # rows of metrics.csv that this state has seen
    best_return: float
    greedy_return: float
    solved_episode: int | None
    solved_env_steps: int | None
    elapsed: float  # training seconds before this call
    shapesort_version: str
    # added after 0.1.0, whose checkpoints lack them (and resume with these defaults)
    greedy_steps: float = float("nan")  # the last greedy evaluation's expected steps per trial
    best_steps: float = float("nan")  # those of best.pt
    level: int | None = None  # a curriculum run's level (None: the env's hardest)
    level_started: int = 0  # the env step at which that level began
    greedy_level: int | None = None  # the level of the last greedy evaluation (None: none yet)


def write_checkpoint(folder: Path, state: TrainingState, *, rotate: bool = True) -> None:
    """Write ``folder/checkpoint.pt``; with ``rotate`` the one it replaces becomes checkpoint.prev.pt."""
    folder = Path(folder)
    atomic_save(
        {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **_as_dict(state)},
        folder / CHECKPOINT_NAME,
        keep_previous=folder / PREVIOUS_NAME if rotate else None,
    )


def read_checkpoint(path: Path, *, data: dict[str, Any] | None = None) -> TrainingState:
    data = safe_load(path, expected_format=CHECKPOINT_FORMAT) if data is None else data
    return _typed(path, data, TrainingState)


def read_resumable_checkpoint(path: Path) -> TrainingState:
    """A checkpoint whose replay segments are all on disk, whole."""
    state = read_checkpoint(path)
    why = missing_segment(Path(path).parent / SEGMENTS_DIR, segment_refs_of(path, state))
    if why is not None:
        raise CheckpointError(f"{path}: {why}")
    return state


def segment_refs_of(path: Path, state: TrainingState) -> list[Any]:
    """The replay segments that the checkpoint at ``path`` names."""
    try:
        return segment_refs(state.buffer)
    except CheckpointError as err:
        raise CheckpointError(f"{path}: {err}") from None


def read_latest_checkpoint(folder: Path, log: Callable[[str], None]) -> tuple[TrainingState | None, bool]:
    """The newest readable checkpoint in ``folder``, falling back to the previous one.

    Returns ``(state, from_previous)``, or ``(None, False)`` when the folder holds none; raises
    ``CheckpointError`` when neither file is usable.
    """
    latest, previous = Path(folder) / CHECKPOINT_NAME, Path(folder) / PREVIOUS_NAME
    if not latest.exists() and not previous.exists():
        return None, False
    try:
        return read_resumable_checkpoint(latest), False
    except CheckpointError as err:
        if not previous.is_file():
            raise
        try:
            state = read_resumable_checkpoint(previous)
        except CheckpointError:
            raise err from None
        log(f"warning: {err}; resuming from the previous checkpoint {previous}")
        return state, True


def _as_dict(obj: Any) -> dict[str, Any]:
    # not dataclasses.asdict, which deep-copies every tensor (the buffer is megabytes)
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


_OPTIONAL_INT = (int, type(None))
_KINDS: dict[str, type | tuple[type, ...]] = {
    "architecture": dict,
    "policy_net": dict,
    "config": dict,
    "agent": dict,
    "buffer": (dict, type(None)),
    "torch_rng": torch.Tensor,
    "env_rngs": list,
    "episode": int,
    "env_steps": int,
    "metrics_rows": int,
    "best_return": (int, float),
    "greedy_return": (int, float),
    "solved_episode": _OPTIONAL_INT,
    "solved_env_steps": _OPTIONAL_INT,
    "elapsed": (int, float),
    "shapesort_version": str,
    "greedy_steps": (int, float),
    "best_steps": (int, float),
    "level": _OPTIONAL_INT,
    "level_started": int,
    "greedy_level": _OPTIONAL_INT,
    "env_id": str,
    "env_kwargs": dict,
}
