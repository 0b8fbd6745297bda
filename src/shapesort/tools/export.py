"""Export a trained greedy policy to ONNX, for a controller that runs it without PyTorch.

The exported graph takes one float32 input, ``obs``, of shape ``(batch, *obs_shape)`` (the
model's env's observation shape; the batch axis is dynamic), and gives two outputs:
``q_values`` ``(batch, n_actions)`` float32 and ``action`` ``(batch,)`` int64, the argmax of
``q_values`` (the first one on a tie, as in torch). A SAC model's graph is its actor's
deterministic policy, with one output, ``action`` ``(batch, action_dim)`` float32: the squashed
mean action, ``[move, drop]`` in [-1, 1]. The graph's ``metadata_props`` say which env it
plays, how the observation is laid out and what each action means (:data:`METADATA_KEYS`).

The graph comes from PyTorch's TorchScript-based exporter (``torch.onnx.export(dynamo=False)``),
which needs only the ``onnx`` package; the dynamo exporter would also need onnxscript and
onnx-ir. Before anything is written, onnxruntime runs the exported bytes on thousands of the
env's observations and every action must equal the torch policy's (an actor's within
:data:`ACTION_TOLERANCE`); only then is the file moved
into place (a temp file in the same folder and ``os.replace``), so a failed export leaves no file.

The model is read as ``shapesort-eval`` reads it: ``torch.load(weights_only=True)``, which
never runs code from the file.
"""

from __future__ import annotations

import json
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

import shapesort
from shapesort.errors import ExportError, one_line
from shapesort.files.atomic import TMP_PREFIX, atomic_write
from shapesort.registration import make_env, shapesort_env
from shapesort.rules.spec import ACTION_NAMES, WIDTH

if TYPE_CHECKING:
    import gymnasium as gym

    from shapesort.agent import GreedyPolicy
    from shapesort.sac.networks import SquashedGaussianActor

INPUT_NAME = "obs"
OUTPUT_NAMES = ("q_values", "action")
ACTOR_OUTPUT_NAMES = ("action",)
#: The most an actor's exported action may differ from torch's, per number (float32 rounding).
ACTION_TOLERANCE = 1e-5
#: What each number of a continuous action means (ShapeSortContinuous-v1's ``[move, drop]``).
CONTINUOUS_ACTION_NAMES = ("move (x 20 px, -1 left to 1 right)", "drop (when > 0)")
#: What the graph's metadata_props hold (each value a string; JSON where it is a list or a dict).
METADATA_KEYS = (
    "shapesort_version",
    "model_shapesort_version",
    "env_id",
    "env_kwargs",
    "observation_shape",
    "observation_layout",
    "action_names",
    "input_name",
    "output_names",
)
#: The opset of the graph: onnxruntime 1.14 and later run it.
OPSET = 17
#: The fewest observations the check after export compares.
MIN_CHECK = 4096
INSTALL_HINT = 'pip install -e ".[export]"'
_WALK_STEPS = 128  # steps of one sampling episode before the next seed's reset
_CHUNK = 512  # observations per onnxruntime and torch call in the check


@dataclass
class ExportResult:
    """What :func:`export_policy` wrote and checked."""

    out: Path
    model: Path
    env_id: str
    env_kwargs: dict[str, Any]
    input_shape: list[int | str]  # ["batch", *obs_shape]
    n_actions: int
    size_bytes: int
    checked: int  # observations on which onnxruntime's actions equalled torch's
    max_q_difference: float  # the largest |q_onnx - q_torch| over them (an actor's: of its actions)
    metadata: dict[str, str] = field(default_factory=dict)
    input_name: str = INPUT_NAME
    output_names: list[str] = field(default_factory=lambda: list(OUTPUT_NAMES))

    def summary(self) -> dict[str, Any]:
        """The figures ``shapesort-export --json`` prints."""
        if self.output_names == list(ACTOR_OUTPUT_NAMES):
            shapes: dict[str, list[int | str]] = {"action": ["batch", self.n_actions]}
            checked = {"max_action_difference": self.max_q_difference}
        else:
            shapes = {"q_values": ["batch", self.n_actions], "action": ["batch"]}
            checked = {"max_q_difference": self.max_q_difference}
        return {
            "out": str(self.out),
            "model": str(self.model),
            "input_name": self.input_name,
            "input_shape": self.input_shape,
            "input_dtype": "float32",
            "output_names": self.output_names,
            "output_shapes": shapes,
            "env": self.env_id,
            "env_kwargs": self.env_kwargs,
            "bytes": self.size_bytes,
            "checked_observations": self.checked,
            **checked,
        }


class PolicyGraph(nn.Module):
    """What is exported: the Q-network, and the argmax of its output as the action."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        q_values = self.net(obs)
        return q_values, q_values.argmax(dim=1)


class ActorGraph(nn.Module):
    """What is exported of SAC: the actor's squashed mean action, its deterministic policy."""

    def __init__(self, actor: SquashedGaussianActor):
        super().__init__()
        self.actor = actor

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor.deterministic(obs)


def require_onnx() -> tuple[ModuleType, ModuleType]:
    """The ``onnx`` and ``onnxruntime`` modules; ``ExportError`` naming the install when either is missing."""
    try:
        import onnx
        import onnxruntime  # type: ignore[import-untyped]
    except ImportError as err:
        missing = getattr(err, "name", None) or "onnx"
        raise ExportError(f"exporting needs onnx and onnxruntime ({missing} is missing): {INSTALL_HINT}") from None
    return onnx, onnxruntime


def check_out_path(out: Path) -> Path:
    """``out`` if a ``.onnx`` file can be written there; ``ExportError`` naming the problem otherwise."""
    out = Path(out)
    if out.suffix.lower() != ".onnx":
        raise ExportError(f"{out}: the output must be a .onnx file")
    folder = out.parent
    if out.is_dir():
        raise ExportError(f"{out}: is a folder; name the .onnx file to write")
    if not folder.is_dir():
        raise ExportError(f"{out}: no folder {folder} to write it in")
    try:  # a real write: permission bits alone say nothing when running as root
        with tempfile.NamedTemporaryFile(prefix=TMP_PREFIX + out.name + ".", dir=folder):
            pass
    except OSError as err:
        raise ExportError(f"{out}: cannot write in {folder} ({err.strerror or one_line(err)})") from None
    return out


def export_policy(model: Path, out: Path, *, check: int = MIN_CHECK, seed: int = 0) -> ExportResult:
    """Export the greedy policy in ``model`` (a model file, a checkpoint or a run folder) to ``out``.

    The graph is checked with onnxruntime on ``check`` observations (at least
    :data:`MIN_CHECK`) of the model's env, drawn with ``seed``, before ``out`` is written.
    Raises ``ExportError`` (or ``CheckpointError`` for a file that is no model) with one line;
    on any error ``out`` is left as it was.
    """
    from shapesort.evaluate import find_model, load_policy, model_env

    for name, value in (("check", check), ("seed", seed)):  # numpy's own errors would name neither
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63:
            raise ExportError(f"{name}: expected an integer in [0, 2**63), got {value!r}")
    check = max(check, MIN_CHECK)
    out = check_out_path(out)
    onnx, ort = require_onnx()
    model_path, _ = find_model(Path(model))
    policy, model_file = load_policy(model_path)
    env_id, env_kwargs, trials = model_env(model_file)
    env = make_env(env_id, max_trials=trials, **env_kwargs)
    continuous = bool(getattr(policy, "continuous", False))
    outputs = ACTOR_OUTPUT_NAMES if continuous else OUTPUT_NAMES
    try:
        obs_shape, n_actions = _spaces(env, model_path, continuous)
        names = CONTINUOUS_ACTION_NAMES[:n_actions] if continuous else ACTION_NAMES[:n_actions]
        metadata = {
            "shapesort_version": shapesort.__version__,
            "model_shapesort_version": model_file.shapesort_version,
            "env_id": env_id,
            "env_kwargs": json.dumps(env_kwargs, sort_keys=True),
            "observation_shape": json.dumps(list(obs_shape)),
            "observation_layout": observation_layout(env),
            "action_names": json.dumps(list(names)),
            "input_name": INPUT_NAME,
            "output_names": json.dumps(list(outputs)),
        }
        data = to_onnx(policy.net, obs_shape, metadata, onnx, continuous)
        observations = sample_observations(env, check, seed=seed)
    finally:
        env.close()
    max_diff = check_against_torch(data, policy, observations, ort, out)
    atomic_write(out, lambda fh: fh.write(data), suffix=".onnx")
    return ExportResult(
        out=out,
        model=model_path,
        env_id=env_id,
        env_kwargs=env_kwargs,
        input_shape=["batch", *obs_shape],
        n_actions=n_actions,
        size_bytes=out.stat().st_size,
        checked=len(observations),
        max_q_difference=max_diff,
        metadata=metadata,
        output_names=list(outputs),
    )


def _spaces(env: gym.Env, model: Path, continuous: bool = False) -> tuple[tuple[int, ...], int]:
    space, actions = env.observation_space, env.action_space
    if not isinstance(space, spaces.Box) or space.shape is None:
        raise ExportError(f"{model}: its env's observations ({space}) are not an array the graph can take")
    if continuous:
        if not isinstance(actions, spaces.Box) or len(actions.shape) != 1:
            raise ExportError(f"{model}: its env's actions ({actions}) are not the continuous [move, drop]")
        return tuple(int(d) for d in space.shape), int(actions.shape[0])
    if not isinstance(actions, spaces.Discrete) or int(actions.n) > len(ACTION_NAMES):
        raise ExportError(f"{model}: its env's actions ({actions}) are not the discrete left, right, drop")
    return tuple(int(d) for d in space.shape), int(actions.n)


def to_onnx(
    net: nn.Module, obs_shape: tuple[int, ...], metadata: dict[str, str], onnx: ModuleType, continuous: bool = False
) -> bytes:
    """The serialized ONNX model of :class:`PolicyGraph` around ``net`` (:class:`ActorGraph` around
    an actor), with ``metadata``."""
    graph = (ActorGraph(net) if continuous else PolicyGraph(net)).to("cpu").eval()  # type: ignore[arg-type]
    outputs = ACTOR_OUTPUT_NAMES if continuous else OUTPUT_NAMES
    example = torch.zeros((2, *obs_shape), dtype=torch.float32)
    batch = {0: "batch"}
    try:
        with tempfile.TemporaryDirectory(prefix="shapesort-export-") as scratch, warnings.catch_warnings():
            raw = Path(scratch) / "raw.onnx"
            # the TorchScript exporter warns that it is the older one; it needs no onnxscript
            warnings.simplefilter("ignore")
            torch.onnx.export(
                graph,
                (example,),
                raw,
                dynamo=False,
                input_names=[INPUT_NAME],
                output_names=list(outputs),
                dynamic_axes={INPUT_NAME: batch, **{name: batch for name in outputs}},
                opset_version=OPSET,
            )
            proto = onnx.load_model(str(raw))
        if continuous:  # the exporter loses the action's size past the tanh; the graph states it
            action_dims = proto.graph.output[0].type.tensor_type.shape.dim
            action_dims[1].Clear()
            action_dims[1].dim_value = int(graph(example).shape[1])
        proto.producer_name, proto.producer_version = "shapesort", shapesort.__version__
        proto.doc_string = (
            "shapesort SAC policy: obs -> action (the squashed mean)"
            if continuous
            else "shapesort greedy policy: obs -> q_values, action (argmax)"
        )
        onnx.helper.set_model_props(proto, metadata)
        onnx.checker.check_model(proto)
    except Exception as err:  # noqa: BLE001 - an exporter failure becomes one line
        raise ExportError(f"the ONNX export failed ({type(err).__name__}: {one_line(err)})") from None
    return bytes(proto.SerializeToString())


def observation_layout(env: gym.Env) -> str:
    """The observation's layout in words, for the graph's metadata."""
    inner = shapesort_env(env)
    shape = env.observation_space.shape or ()
    if len(shape) != 1:
        dims = " x ".join(str(d) for d in shape)
        return (
            f"an RGB frame, {dims} (height, width, channel), pixel values 0..255 given as float32; "
            f"stages sort by {', '.join(inner.task.attributes)}"
        )
    task = inner.task
    stages, n = task.stages, task.n_bins
    parts = [f"float32[{shape[0]}]: [0] stage / {max(stages - 1, 1)} (stages sort by {', '.join(task.attributes)})"]
    for a, name in enumerate(task.attributes):
        start = 1 + a * n
        parts.append(f"[{start}:{start + n}] {name} one-hot ({', '.join(task.values[name])})")
    parts.append(f"[{task.x_index}] x / {WIDTH} (0 left wall, 1 right wall; bin i is [i/{n}, (i+1)/{n}))")
    for slot in range(task.queue):
        start = task.x_index + 1 + slot * task.block
        parts.append(f"[{start}:{start + task.block}] queued object {slot + 1}'s one-hots (zeros past the last trial)")
    if task.trial_right_index is not None:
        parts.append(f"[{task.trial_right_index}] 1 while every drop of the trial so far was right, else 0")
    return "; ".join(parts)


def sample_observations(env: gym.Env, count: int, *, seed: int = 0) -> np.ndarray:
    """``count`` valid observations of ``env`` as a float32 array ``(count, *obs_shape)``.

    Three quarters come from short episodes of random actions, each reset with its own seed.
    Each episode draws its own action probabilities (a Dirichlet draw), so that some walk far
    to one side before they drop and others drop at once: the states between the walls, in
    every stage. The rest are ``observation_space.sample()``.
    """
    walked = count - count // 4
    rng = np.random.default_rng(seed)
    n_actions = int(getattr(env.action_space, "n", 3))  # continuous: left, right and drop's odds too
    discrete = isinstance(env.action_space, spaces.Discrete)
    rows: list[np.ndarray] = []
    episode = 0
    while len(rows) < walked:
        obs, _ = env.reset(seed=seed + episode)
        episode += 1
        rows.append(obs)
        odds = rng.dirichlet(np.full(n_actions, 0.5))
        for action in rng.choice(n_actions, size=min(_WALK_STEPS, walked - len(rows)), p=odds):
            if not discrete:  # [move, drop]: a step of random length the way the choice goes, or a drop
                move = rng.uniform(0, 1) * (-1.0 if action == 0 else 1.0)
                action = np.array([move, 1.0 if action == 2 else -1.0], dtype=np.float32)
            obs, _, terminated, truncated, _ = env.step(action if not discrete else int(action))
            rows.append(obs)
            if terminated or truncated:
                break
    env.observation_space.seed(seed)
    rows.extend(env.observation_space.sample() for _ in range(count - walked))
    return np.stack(rows).astype(np.float32)


def check_against_torch(
    data: bytes, policy: GreedyPolicy, observations: np.ndarray, ort: ModuleType, out: Path
) -> float:
    """Run the ONNX bytes in onnxruntime on ``observations``; ``ExportError`` unless every action
    equals the torch policy's. Returns the largest difference between the two's Q-values."""
    try:
        session = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    except Exception as err:  # noqa: BLE001 - onnxruntime's own errors become one line
        raise ExportError(f"{out}: not written: onnxruntime cannot load the graph ({one_line(err)})") from None
    differ, first, max_diff = 0, -1, 0.0
    continuous = bool(getattr(policy, "continuous", False))
    for start in range(0, len(observations), _CHUNK):
        chunk = observations[start : start + _CHUNK]
        expected = np.asarray(policy(chunk))
        if continuous:  # the action is the output: compared within float32 rounding
            actions = np.asarray(session.run(list(ACTOR_OUTPUT_NAMES), {INPUT_NAME: chunk})[0])
            gap = np.abs(actions - expected).max(axis=1)
            # and the same drop decision: the env drops where the second number is above 0
            wrong = np.flatnonzero((gap > ACTION_TOLERANCE) | ((actions[:, 1] > 0) != (expected[:, 1] > 0)))
            max_diff = max(max_diff, float(gap.max()))
        else:
            q_onnx, actions = session.run(list(OUTPUT_NAMES), {INPUT_NAME: chunk})
            with torch.no_grad():
                q_torch = policy.net(torch.as_tensor(chunk, device=policy.device)).cpu().numpy()
            wrong = np.flatnonzero(np.asarray(actions).reshape(-1) != expected.reshape(-1))
            max_diff = max(max_diff, float(np.max(np.abs(q_onnx - q_torch))))
        if wrong.size and first < 0:
            first = start + int(wrong[0])
        differ += int(wrong.size)
    if differ:
        raise ExportError(
            f"{out}: not written: onnxruntime's action differs from the torch policy's on {differ} of "
            f"{len(observations)} observations (the first is observation {first})"
        )
    return max_diff
