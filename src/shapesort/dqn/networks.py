"""The Q-networks: the paper's MLP (with an optional dueling head) and a CNN for frames.

:func:`build_network` rebuilds either from the ``architecture()`` dict that model files keep.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TypedDict

import numpy as np
import torch
from torch import nn

if sys.version_info >= (3, 11):
    from typing import Unpack
else:  # PEP 692's Unpack for **kwargs came to typing in 3.11
    from typing_extensions import Unpack

#: The most observations whose encoding FourierFeatures.encode_numpy keeps (about 5 MB).
NUMPY_ENCODINGS_KEPT = 1 << 14


class FourierFeatures(nn.Module):
    """``obs -> [obs, sin(pi k x), cos(pi k x)]`` for ``k = 1 .. frequencies`` and each encoded input x.

    The Fourier basis of Konidaris, Osentoski and Thomas (2011, "Value Function Approximation in
    Reinforcement Learning using the Fourier Basis"), per input, as in Tancik et al. (2020,
    "Fourier Features Let Networks Learn High Frequency Functions in Low Dimensional Domains"):
    a ReLU MLP fed a scalar such as x / 800 learns a function with sharp turns in it slowly,
    and a task's optimal values turn at every bin edge. Inputs are expected in [0, 1], as every
    shapesort observation is. ``inputs`` picks the inputs to encode (default: all); a one-hot
    input gains only constants, so the trainer encodes a task's scalars alone, the stage and x.
    No parameters: the encoding is fixed, so the update's gradients stop at the first layer.
    """

    def __init__(self, in_dim: int, frequencies: int, inputs: Sequence[int] | None = None):
        super().__init__()
        self.in_dim, self.frequencies = in_dim, frequencies
        self.inputs = tuple(range(in_dim)) if inputs is None else tuple(sorted(set(int(i) for i in inputs)))
        if not self.inputs or not all(0 <= i < in_dim for i in self.inputs):
            raise ValueError(f"inputs: expected indices in 0..{in_dim - 1}, got {inputs!r}")
        self.out_dim = in_dim + 2 * frequencies * len(self.inputs)
        # the angles pi k x of every encoded input as one product, obs @ projection: each column
        # has one nonzero, so each angle is x * (pi k) exactly, as a multiply would give it
        projection = torch.zeros(in_dim, len(self.inputs) * frequencies)
        scales = torch.arange(1, frequencies + 1, dtype=torch.float32) * torch.pi
        for j, i in enumerate(self.inputs):
            projection[i, j * frequencies : (j + 1) * frequencies] = scales
        self.projection: torch.Tensor
        self.register_buffer("projection", projection, persistent=False)
        self._np_projection = projection.numpy().copy()  # for the agent's numpy acting path
        self._np_encoded: dict[bytes, np.ndarray] = {}  # encode_numpy's results, by observation
        self._angles: dict[int, torch.Tensor] = {}  # encode_into's buffers, by row count

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        angles = obs @ self.projection
        return torch.cat([obs, angles.sin(), angles.cos()], dim=1)

    def encode_into(self, out: torch.Tensor) -> None:
        """``forward`` of the observations already in ``out[:, :in_dim]``, written into the rest of
        ``out`` (rows of ``out_dim``) with no new tensors: three ops."""
        d, rows, width = self.in_dim, out.shape[0], self.projection.shape[1]
        angles = self._angles.get(rows)
        if angles is None or angles.device != out.device:
            angles = self._angles[rows] = torch.empty(rows, width, dtype=out.dtype, device=out.device)
        torch.mm(out[:, :d], self.projection, out=angles)
        torch.sin(angles, out=out[:, d : d + width])
        torch.cos(angles, out=out[:, d + width :])

    def encode_numpy(self, obs: np.ndarray) -> np.ndarray:
        """``forward`` for one float32 observation in numpy (the agent's fast acting path).

        Each encoding is kept, read-only, for the observation's next visit, up to
        ``NUMPY_ENCODINGS_KEPT`` of them. The agent acts right after an update, which leaves
        little of the loop's code and data in the CPU's caches, and there each numpy function's
        first call pays cache misses (benchmarks/where_time_goes.py): one lookup replaces four.
        """
        key = obs.tobytes()
        encoded = self._np_encoded.get(key)
        if encoded is None:
            angles = obs @ self._np_projection
            encoded = np.concatenate((obs, np.sin(angles), np.cos(angles)))
            if len(self._np_encoded) < NUMPY_ENCODINGS_KEPT:
                encoded.flags.writeable = False
                self._np_encoded[key] = encoded
        return encoded

    def inputs_mask(self) -> int:
        """The encoded inputs as a bit mask (bit ``i``: input ``i``), as a model file keeps them."""
        return inputs_mask(self.inputs)


def inputs_mask(inputs: Sequence[int]) -> int:
    """Input indices as the bit mask that a model file's ``fourier_inputs`` keeps."""
    return sum(1 << int(i) for i in set(inputs))


def mask_inputs(mask: int) -> tuple[int, ...]:
    """The input indices of :func:`inputs_mask`."""
    return tuple(i for i in range(mask.bit_length()) if mask >> i & 1)


class QNetwork(nn.Module):
    """The paper's Q-network: ``obs_dim -> hidden -> hidden -> n_actions`` with ReLU.

    With ``dueling`` the last layer becomes two heads on the same trunk, a state value ``V(s)``
    and advantages ``A(s, a)``, joined as ``Q = V + A - mean_a A`` (Wang et al., 2016, "Dueling
    Network Architectures for Deep RL", eq. 9: the mean keeps V and A identifiable). The
    argmax of Q is the argmax of A.

    With ``fourier`` > 0 the observation first passes through :class:`FourierFeatures` of that
    many frequencies, of the inputs ``fourier_inputs`` (indices, or the bit mask that
    :meth:`architecture` keeps; default: all).
    """

    def __init__(
        self,
        obs_dim: int = 10,
        n_actions: int = 3,
        hidden: int = 256,
        dueling: bool = False,
        fourier: int = 0,
        fourier_inputs: Sequence[int] | int | None = None,
    ):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden, self.dueling = obs_dim, n_actions, hidden, bool(dueling)
        self.fourier = int(fourier)
        if isinstance(fourier_inputs, int):  # the bit mask that architecture() gives
            fourier_inputs = mask_inputs(fourier_inputs)
        self.features = FourierFeatures(obs_dim, self.fourier, fourier_inputs) if self.fourier else None
        inputs = self.features.out_dim if self.features is not None else obs_dim
        trunk: list[nn.Module] = [nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()]
        if self.dueling:
            self.net = nn.Sequential(*trunk)
            self.value = nn.Linear(hidden, 1)
            self.advantage = nn.Linear(hidden, n_actions)
        else:
            self.net = nn.Sequential(*trunk, nn.Linear(hidden, n_actions))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if self.features is not None:
            obs = self.features(obs)
        if not self.dueling:
            return self.net(obs)
        h = self.net(obs)
        advantage = self.advantage(h)
        return self.value(h) + advantage - advantage.mean(dim=1, keepdim=True)

    def architecture(self) -> dict[str, int]:
        """The sizes that rebuild this network: ``QNetwork(**net.architecture())``."""
        sizes = {"obs_dim": self.obs_dim, "n_actions": self.n_actions, "hidden": self.hidden}
        # only when set, so that a model file without them reads as it always did
        if self.dueling:
            sizes["dueling"] = 1
        if self.features is not None:
            sizes.update(fourier=self.fourier, fourier_inputs=self.features.inputs_mask())
        return sizes

    def greedy_layers(self) -> list[nn.Linear]:
        """The linear layers whose chain gives the argmax: the MLP's, or the trunk and the
        advantage head (V and the mean of A shift every action's Q alike)."""
        layers = [m for m in self.net if isinstance(m, nn.Linear)]
        return [*layers, self.advantage] if self.dueling else layers


class ConvQNetwork(nn.Module):
    """A small CNN for ``(height, width, 3)`` frames, then the MLP's hidden layer and head.

    The Atari DQN's encoder shape at half its width (Mnih et al., 2015): convolutions of 16, 32
    and 32 channels (kernels 8, 4, 3; strides 4, 2, 1) bring a 64x64 frame to 4x4x32 before one
    hidden layer. The first layer's 8-pixel kernel spans most of the object's 13-pixel sprite.
    Frames are stored as uint8, as the Atari DQN stores them, and scaled to [0, 1] here, on the
    network's device. The Double DQN update above the encoder is unchanged (through autograd).
    """

    def __init__(
        self, height: int, width: int, channels: int, n_actions: int = 3, hidden: int = 256, dueling: bool = False
    ):
        super().__init__()
        self.obs_shape = (height, width, channels)
        self.n_actions, self.hidden, self.dueling = n_actions, hidden, bool(dueling)
        self.encoder = nn.Sequential(
            nn.Conv2d(channels, 16, 8, stride=4), nn.ReLU(),
            nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
            nn.Flatten(),
        )  # fmt: skip
        with torch.no_grad():
            features = self.encoder(torch.zeros(1, channels, height, width)).shape[1]
        self.body = QNetwork(features, n_actions, hidden, dueling)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        # pixel values 0..255, as uint8 (the buffer's) or float; (B, H, W, C) -> (B, C, H, W),
        # contiguous: the permuted strides take a CPU convolution's slow path (~1.7x). The
        # transpose runs on the uint8 frame, a quarter of the float's bytes, and the scaling in
        # place (on a copy: never the caller's tensor): the same values, about 40% less time.
        x = obs.permute(0, 3, 1, 2).contiguous().to(torch.float32, copy=True).div_(255.0)
        return self.body(self.encoder(x))

    def architecture(self) -> dict[str, int]:
        height, width, channels = self.obs_shape
        sizes = {"height": height, "width": width, "channels": channels, "n_actions": self.n_actions}
        return {**sizes, "hidden": self.hidden, **({"dueling": 1} if self.dueling else {})}


class NetworkShape(TypedDict, total=False):
    """A network's shape as keyword arguments, each optional: the paper's MLP on v0 by default.

    ``obs_shape`` is a vector's ``(size,)`` or a frame's ``(height, width, channels)``, and
    overrides ``obs_dim``; ``fourier`` and ``fourier_inputs`` are :class:`QNetwork`'s, and a
    frame ignores them. :func:`architecture` fills in the defaults.
    """

    obs_dim: int
    obs_shape: tuple[int, ...] | None
    n_actions: int
    hidden: int
    dueling: bool
    fourier: int
    fourier_inputs: Sequence[int] | None


def architecture(**shape: Unpack[NetworkShape]) -> dict[str, int]:
    """The ``architecture`` dict (a model file's) of a network of ``shape``."""
    obs_shape = shape.get("obs_shape") or (shape.get("obs_dim", 10),)
    fourier, inputs = int(shape.get("fourier", 0)), shape.get("fourier_inputs")
    arch = {
        "n_actions": int(shape.get("n_actions", 3)),
        "hidden": int(shape.get("hidden", 256)),
        "dueling": int(bool(shape.get("dueling", False))),
        "fourier": fourier,
    }
    if fourier and inputs is not None:
        arch["fourier_inputs"] = inputs_mask(inputs)
    if len(obs_shape) == 1:
        arch["obs_dim"] = int(obs_shape[0])
    else:
        arch.update(zip(("height", "width", "channels"), map(int, obs_shape)))
    return arch


def build_network(architecture: dict[str, int]) -> QNetwork | ConvQNetwork:
    """The network that ``architecture`` (a model file's) describes: a CNN when it names a frame."""
    arch = {k: int(v) for k, v in architecture.items()}
    dueling = bool(arch.get("dueling", 0))
    if "height" in arch:
        frame = (arch["height"], arch["width"], arch["channels"])
        return ConvQNetwork(*frame, arch["n_actions"], arch["hidden"], dueling)
    inputs = arch.get("fourier_inputs")
    return QNetwork(arch["obs_dim"], arch["n_actions"], arch["hidden"], dueling, arch.get("fourier", 0), inputs)
