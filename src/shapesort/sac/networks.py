"""Soft Actor-Critic's networks for vector observations and actions in [-1, 1]^d: a squashed
Gaussian actor and twin Q critics (Haarnoja et al., 2018, "Soft Actor-Critic Algorithms and
Applications", section 5 and appendix C). They know nothing of the env."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from shapesort.common.features import FourierFeatures, mask_inputs

#: The actor's log standard deviation is clamped to this range, as SB3's SAC clamps it: below,
#: the density's gradients blow up; above, the squashed action is noise at the box's edges.
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


def mlp(inputs: int, outputs: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, outputs))  # fmt: skip


def squashed_log_prob(pre_tanh: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """The log density of ``tanh(u)`` for ``u ~ Normal(mean, exp(log_std))``, summed over the
    action's dimensions: the Gaussian's, less ``log(1 - tanh(u)^2)`` (the change of variables,
    the paper's appendix C), written as ``2 (log 2 - u - softplus(-2u))``, which stays finite
    where ``tanh(u)`` rounds to 1."""
    gaussian = -0.5 * ((pre_tanh - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    correction = 2.0 * (math.log(2.0) - pre_tanh - F.softplus(-2.0 * pre_tanh))
    return (gaussian - correction).sum(dim=-1)


def encoder(obs_dim: int, fourier: int, inputs: Sequence[int] | int | None) -> FourierFeatures | None:
    """The networks' input encoding: Fourier features of ``inputs`` (indices or a bit mask), or none."""
    if not fourier:
        return None
    return FourierFeatures(obs_dim, fourier, mask_inputs(inputs) if isinstance(inputs, int) else inputs)


class _EncodedNetwork(nn.Module):
    """What the actor and the critics share: their sizes, and the optional Fourier features of
    the observation that their first layer reads (``encode``)."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: int = 256,
        fourier: int = 0,
        fourier_inputs: Sequence[int] | int | None = None,
    ):
        super().__init__()
        self.obs_dim, self.action_dim, self.hidden, self.fourier = obs_dim, action_dim, hidden, int(fourier)
        self.features = encoder(obs_dim, self.fourier, fourier_inputs)
        self.encoded_dim = obs_dim if self.features is None else self.features.out_dim
        self.build_heads()

    def build_heads(self) -> None:
        """The layers after the encoding, built once the sizes are set."""
        raise NotImplementedError

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        return obs if self.features is None else self.features(obs)


class SquashedGaussianActor(_EncodedNetwork):
    """``obs -> (mean, log_std)`` of a Gaussian over pre-squash actions; actions are its tanh.

    With ``fourier`` > 0 the observation first passes through Fourier features of the inputs
    ``fourier_inputs``, as the DQN's MLP does: the values turn sharply at every bin edge along x."""

    def build_heads(self) -> None:
        self.net = mlp(self.encoded_dim, 2 * self.action_dim, self.hidden)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.net(self.encode(obs)).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised action (gradients flow through it) and its log density; ``generator``
        is a CPU one, whatever the device."""
        mean, log_std = self(obs)
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype).to(mean.device)  # a CPU stream
        pre_tanh = mean + log_std.exp() * noise
        return torch.tanh(pre_tanh), squashed_log_prob(pre_tanh, mean, log_std)

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        """The mean action, squashed: what evaluation and an exported policy play."""
        return torch.tanh(self(obs)[0])

    def architecture(self) -> dict[str, int]:
        """The sizes a model file keeps: ``action_dim`` (where a Q-network has ``n_actions``)
        marks an actor."""
        sizes = {"obs_dim": self.obs_dim, "action_dim": self.action_dim, "hidden": self.hidden}
        if self.features is not None:
            sizes.update(fourier=self.fourier, fourier_inputs=self.features.inputs_mask())
        return sizes


def build_actor(architecture: dict[str, int]) -> SquashedGaussianActor:
    """The actor that ``architecture`` (a model file's) describes."""
    arch = {k: int(v) for k, v in architecture.items()}
    unknown = set(arch) - {"obs_dim", "action_dim", "hidden", "fourier", "fourier_inputs"}
    if unknown:
        raise ValueError(f"an actor has no {', '.join(sorted(unknown))}")
    fourier = (arch.get("fourier", 0), arch.get("fourier_inputs"))
    return SquashedGaussianActor(arch["obs_dim"], arch["action_dim"], arch["hidden"], *fourier)


class TwinCritic(_EncodedNetwork):
    """Two independent ``(obs, action) -> Q`` networks; SAC's targets take their minimum, which
    counters the overestimation of a single critic (Fujimoto et al., 2018, TD3)."""

    def build_heads(self) -> None:
        inputs = self.encoded_dim + self.action_dim
        self.q1, self.q2 = mlp(inputs, 1, self.hidden), mlp(inputs, 1, self.hidden)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([self.encode(obs), action], dim=-1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)
