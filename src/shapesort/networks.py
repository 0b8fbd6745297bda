"""The Q-networks: the paper's MLP (with an optional dueling head) and a CNN for frames.

:func:`build_network` rebuilds either from the ``architecture()`` dict that model files keep.
"""

from __future__ import annotations

import torch
from torch import nn


class QNetwork(nn.Module):
    """The paper's Q-network: ``obs_dim -> hidden -> hidden -> n_actions`` with ReLU.

    With ``dueling`` the last layer becomes two heads on the same trunk, a state value ``V(s)``
    and advantages ``A(s, a)``, joined as ``Q = V + A - mean_a A`` (Wang et al., 2016, "Dueling
    Network Architectures for Deep RL", eq. 9: the mean keeps V and A identifiable). The
    argmax of Q is the argmax of A.
    """

    def __init__(self, obs_dim: int = 10, n_actions: int = 3, hidden: int = 256, dueling: bool = False):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden, self.dueling = obs_dim, n_actions, hidden, bool(dueling)
        trunk: list[nn.Module] = [nn.Linear(obs_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()]
        if self.dueling:
            self.net = nn.Sequential(*trunk)
            self.value = nn.Linear(hidden, 1)
            self.advantage = nn.Linear(hidden, n_actions)
        else:
            self.net = nn.Sequential(*trunk, nn.Linear(hidden, n_actions))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if not self.dueling:
            return self.net(obs)
        h = self.net(obs)
        advantage = self.advantage(h)
        return self.value(h) + advantage - advantage.mean(dim=1, keepdim=True)

    def architecture(self) -> dict[str, int]:
        """The sizes that rebuild this network: ``QNetwork(**net.architecture())``."""
        sizes = {"obs_dim": self.obs_dim, "n_actions": self.n_actions, "hidden": self.hidden}
        return {**sizes, "dueling": 1} if self.dueling else sizes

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
        # contiguous: the permuted strides take a CPU convolution's slow path (~1.7x)
        x = obs.permute(0, 3, 1, 2).to(torch.float32).contiguous() / 255.0
        return self.body(self.encoder(x))

    def architecture(self) -> dict[str, int]:
        height, width, channels = self.obs_shape
        sizes = {"height": height, "width": width, "channels": channels, "n_actions": self.n_actions}
        return {**sizes, "hidden": self.hidden, **({"dueling": 1} if self.dueling else {})}


def build_network(architecture: dict[str, int]) -> QNetwork | ConvQNetwork:
    """The network that ``architecture`` (a model file's) describes: a CNN when it names a frame."""
    arch = {k: int(v) for k, v in architecture.items()}
    dueling = bool(arch.get("dueling", 0))
    if "height" in arch:
        frame = (arch["height"], arch["width"], arch["channels"])
        return ConvQNetwork(*frame, arch["n_actions"], arch["hidden"], dueling)
    return QNetwork(arch["obs_dim"], arch["n_actions"], arch["hidden"], dueling)
