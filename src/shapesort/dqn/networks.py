"""The Q-networks: the paper's MLP (with an optional dueling head) and a CNN for frames.

:func:`build_network` rebuilds either from the ``architecture()`` dict that model files keep.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TypedDict

import torch
import torch.nn.functional as F
from torch import nn

if sys.version_info >= (3, 11):
    from typing import Unpack
else:  # PEP 692's Unpack for **kwargs came to typing in 3.11
    from typing_extensions import Unpack

from shapesort.common.features import FourierFeatures, inputs_mask, mask_inputs

__all__ = [
    "FRAME_ENCODERS", "ConvQNetwork", "FourierFeatures", "NetworkShape", "QNetwork", "architecture", "build_network",
]  # fmt: skip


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
        # The layers' own ops, called without their modules' calls, which were about a third of
        # a small batch's forward (the greedy trial table's, every round): the same values.
        h = obs if self.features is None else self.features.forward(obs)
        for layer in self.net:
            h = F.linear(h, layer.weight, layer.bias) if isinstance(layer, nn.Linear) else torch.relu(h)
        if not self.dueling:
            return h
        advantage = F.linear(h, self.advantage.weight, self.advantage.bias)
        return F.linear(h, self.value.weight, self.value.bias) + advantage - advantage.mean(dim=1, keepdim=True)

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


#: The CNN's frame encoders, by the code a model file keeps as ``frame_encoder`` (a file without
#: it predates the choice, and holds the first).
FRAME_ENCODERS = ("atari", "patch", "sprite")
DEFAULT_FRAME_ENCODER = "sprite"


def frame_encoder(name: str, channels: int) -> nn.Sequential:
    """The convolutions that bring a frame to the features the hidden layer reads.

    - ``atari``: the Atari DQN's encoder at half its width (Mnih et al., 2015): 16, 32 and 32
      channels, kernels 8, 4 and 3, strides 4, 2 and 1; a 64x64 frame becomes 4x4x32. About
      2.7 MFLOP a frame forward.
    - ``patch``: 16 filters on each 4x4 patch (kernel 4, stride 4, as a vision transformer cuts
      its patches, Dosovitskiy et al., 2021), then 16 filters of 3x3 patches at stride 2; a 64x64
      frame becomes 7x7x16. About 1.2 MFLOP, most of it in the hidden layer. These frames are
      flat-colored sprites on a plain ground: a 3x3 window of patches spans a sprite, which is
      all that the second layer must tell apart, and no layer pools, so x survives as where a
      feature fires.
    - ``sprite``: ``patch`` at half its filters, 8 on each 4x4 patch and 8 on each 3x3 window of
      patches; a 64x64 frame becomes 7x7x8, which the hidden layer reads at half the patch
      encoder's cost. About 0.6 MFLOP a frame, the hidden layers included.
    """
    if name == "atari":
        layers = [nn.Conv2d(channels, 16, 8, stride=4), nn.ReLU(), nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(),
                  nn.Conv2d(32, 32, 3, stride=1), nn.ReLU()]  # fmt: skip
    elif name == "patch":
        layers = [nn.Conv2d(channels, 16, 4, stride=4), nn.ReLU(), nn.Conv2d(16, 16, 3, stride=2), nn.ReLU()]
    elif name == "sprite":
        layers = [nn.Conv2d(channels, 8, 4, stride=4), nn.ReLU(), nn.Conv2d(8, 8, 3, stride=2), nn.ReLU()]
    else:
        raise ValueError(f"frame_encoder must be one of {', '.join(FRAME_ENCODERS)}, got {name!r}")
    return nn.Sequential(*layers, nn.Flatten())


def _encoder_entry(name: str) -> dict[str, int]:
    """A frame encoder's entry in an ``architecture`` dict: its code, unwritten for ``atari`` (0),
    as in the files written before the choice."""
    code = FRAME_ENCODERS.index(name)
    return {"frame_encoder": code} if code else {}


class ConvQNetwork(nn.Module):
    """A small CNN for ``(height, width, 3)`` frames, then the MLP's hidden layer and head.

    ``encoder`` names the convolutions (:func:`frame_encoder`). Frames are stored as uint8, as
    the Atari DQN stores them, and scaled to [0, 1] here, on the network's device. The Double
    DQN update is the MLP's, carried back through the convolutions
    (:mod:`shapesort.dqn.manual_encoder`, or autograd).
    """

    def __init__(
        self,
        height: int,
        width: int,
        channels: int,
        n_actions: int = 3,
        hidden: int = 256,
        dueling: bool = False,
        encoder: str = DEFAULT_FRAME_ENCODER,
    ):
        super().__init__()
        self.obs_shape = (height, width, channels)
        self.n_actions, self.hidden, self.dueling, self.encoder_name = n_actions, hidden, bool(dueling), encoder
        self.encoder = frame_encoder(encoder, channels)
        # the atari encoder's first convolution takes the permuted strides' slow path (forward's comment)
        self.reads_contiguous = encoder == "atari"
        with torch.no_grad():
            features = self.encoder(torch.zeros(1, channels, height, width)).shape[1]
        self.body = QNetwork(features, n_actions, hidden, dueling)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        # pixel values 0..255, as uint8 (the buffer's) or float; (B, H, W, C) -> (B, C, H, W).
        # The permuted view of a (B, H, W, C) frame is already laid out channels-last, which the
        # patch and sprite encoders' convolutions take as it is, with no transposing copy, and
        # with the same values as from a contiguous copy. The atari encoder's first convolution
        # took the permuted strides' slow path (~1.7x), so it transposes the uint8 frame (a
        # quarter of the float's bytes) first, as runs from before the patch encoder did. The
        # scaling works in place, on a copy: never the caller's tensor.
        x = obs.permute(0, 3, 1, 2)
        x = x.contiguous() if self.reads_contiguous else x
        return self.body(self.encoder(x.to(torch.float32, copy=True).div_(255.0)))

    def architecture(self) -> dict[str, int]:
        height, width, channels = self.obs_shape
        sizes = {"height": height, "width": width, "channels": channels, "n_actions": self.n_actions}
        sizes.update(_encoder_entry(self.encoder_name))
        return {**sizes, "hidden": self.hidden, **({"dueling": 1} if self.dueling else {})}


class NetworkShape(TypedDict, total=False):
    """A network's shape as keyword arguments, each optional: the paper's MLP on v0 by default.

    ``obs_shape`` is a vector's ``(size,)`` or a frame's ``(height, width, channels)``, and
    overrides ``obs_dim``; ``fourier`` and ``fourier_inputs`` are :class:`QNetwork`'s, and a
    frame ignores them; ``frame_encoder`` is :class:`ConvQNetwork`'s, and a vector ignores it.
    :func:`architecture` fills in the defaults.
    """

    obs_dim: int
    obs_shape: tuple[int, ...] | None
    n_actions: int
    hidden: int
    dueling: bool
    fourier: int
    fourier_inputs: Sequence[int] | None
    frame_encoder: str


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
        arch.update(_encoder_entry(shape.get("frame_encoder", DEFAULT_FRAME_ENCODER)))
    return arch


def build_network(architecture: dict[str, int]) -> QNetwork | ConvQNetwork:
    """The network that ``architecture`` (a model file's) describes: a CNN when it names a frame."""
    arch = {k: int(v) for k, v in architecture.items()}
    dueling = bool(arch.get("dueling", 0))
    if "height" in arch:
        frame = (arch["height"], arch["width"], arch["channels"])
        code = arch.get("frame_encoder", 0)
        if not 0 <= code < len(FRAME_ENCODERS):
            raise ValueError(f"frame_encoder must be 0..{len(FRAME_ENCODERS) - 1}, got {code}")
        return ConvQNetwork(*frame, arch["n_actions"], arch["hidden"], dueling, FRAME_ENCODERS[code])
    inputs = arch.get("fourier_inputs")
    return QNetwork(arch["obs_dim"], arch["n_actions"], arch["hidden"], dueling, arch.get("fourier", 0), inputs)
