"""The CNN's convolutions in the hand-derived update: their forward and backward passes, with no graph.

:class:`~shapesort.dqn.manual_update.ManualUpdate` writes the MLP's backward pass out; a
:class:`~shapesort.dqn.networks.ConvQNetwork` puts convolutions in front of that MLP, whose
features its first layer reads. Here the convolutions run on torch's own kernels, ``conv2d``
forward and ``aten.convolution_backward``, the op that autograd's backward of a convolution
calls, so no graph is built and no optimizer object steps.

For ``z_k = conv(a_{k-1}, W_k) + b_k`` and ``a_k = relu(z_k)``, with ``a_0`` the frame scaled
to [0, 1]: the MLP's backward pass gives ``dx``, the gradient of the flattened ``a_K``; then
``dz_k = da_k ⊙ [a_k > 0]``, and ``convolution_backward(dz_k, a_{k-1}, W_k)`` gives ``dW_k``,
``db_k`` and, above the first layer, ``da_{k-1}``. The frame takes no gradient.

As in the MLP's update, the policy net's convolutions run once over ``[obs; next_obs]``, and
the target net's over ``next_obs`` (both halves with advantage learning) from the same scaled
frames: each frame of the batch is converted to float once.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def encoder_supported(net: nn.Module) -> bool:
    """Whether ``net`` is a CNN whose encoder these passes cover: convolutions with bias and no
    padding, dilation or groups, each followed by a ReLU, then a flatten."""
    encoder = getattr(net, "encoder", None)
    if not isinstance(encoder, nn.Sequential) or len(encoder) < 3 or not isinstance(encoder[-1], nn.Flatten):
        return False
    pairs = list(encoder)[:-1]
    if len(pairs) % 2:
        return False
    for conv, relu in zip(pairs[::2], pairs[1::2]):
        if type(conv) is not nn.Conv2d or type(relu) is not nn.ReLU or conv.bias is None:
            return False
        plain = conv.padding == (0, 0) and conv.dilation == (1, 1) and conv.groups == 1
        if not plain or conv.padding_mode != "zeros":
            return False
    return True


def _convolutions(net: nn.Module) -> list[nn.Conv2d]:
    encoder = net.get_submodule("encoder")
    return [m for m in encoder.children() if isinstance(m, nn.Conv2d)]


def _bias(conv: nn.Conv2d) -> torch.Tensor:
    if conv.bias is None:  # encoder_supported refuses such a network
        raise ValueError("a convolution without a bias")
    return conv.bias


class EncoderPasses:
    """The convolutions of a policy net and its target net, by hand: see the module's docs."""

    def __init__(self, policy_net: nn.Module, target_net: nn.Module):
        self.policy = _convolutions(policy_net)
        self.target = _convolutions(target_net)
        # as ConvQNetwork.forward: a contiguous frame, or the channels-last view of (B, H, W, C) as it is
        self.contiguous = bool(getattr(policy_net, "reads_contiguous", False))
        self.params = [p for m in self.policy for p in (m.weight, _bias(m))]
        self.grads = [torch.zeros_like(p) for p in self.params]
        self._frames: dict[int, torch.Tensor] = {}
        self._inputs = torch.zeros(0)  # the policy net's scaled [obs; next_obs], as it read them
        self._activations: list[torch.Tensor] = []  # a_1 .. a_K over [obs; next_obs]

    def policy_features(self, obs: torch.Tensor, next_obs: torch.Tensor, out: torch.Tensor) -> None:
        """Write the policy net's features of ``[obs; next_obs]`` (uint8 or float frames of
        pixel values 0..255, (B, H, W, C)) into ``out`` (2B, features), keeping what the
        backward pass reads."""
        b = obs.shape[0]
        frames = self._frames.get(b)
        if frames is None:
            frames = self._frames[b] = torch.empty((2 * b, *obs.shape[1:]), dtype=torch.float32, device=out.device)
        frames[:b].copy_(obs)
        frames[b:].copy_(next_obs)
        frames.div_(255.0)
        inputs = frames.permute(0, 3, 1, 2)
        self._inputs = inputs.contiguous() if self.contiguous else inputs
        self._activations = []
        a = self._inputs
        for conv in self.policy:
            a = torch.relu_(F.conv2d(a, conv.weight, conv.bias, conv.stride))
            self._activations.append(a)
        out.view(a.shape).copy_(a)  # the flatten: (2B, C, H, W) in C, H, W order

    def target_features(self, rows: int, out: torch.Tensor) -> torch.Tensor:
        """The target net's features of the last ``rows`` frames that :meth:`policy_features`
        scaled (next_obs, or all of them), written into ``out`` and returned."""
        a = self._inputs[self._inputs.shape[0] - rows :]
        for conv in self.target:
            a = torch.relu_(F.conv2d(a, conv.weight, conv.bias, conv.stride))
        out.view(a.shape).copy_(a)
        return out

    def backward(self, dx: torch.Tensor, features: torch.Tensor) -> None:
        """The convolutions' gradients, into ``grads``, from ``dx``: the gradient of the obs
        half's ``features`` (the first B rows that the last :meth:`policy_features` wrote)."""
        b = dx.shape[0]
        # a_K's ReLU mask, read from its flattened copy: both (B, features) and contiguous,
        # where a_K itself is laid out channels-last (a strided pass, several times slower)
        dz = torch.ops.aten.threshold_backward(dx, features, 0).view(b, *self._activations[-1].shape[1:])
        for k in range(len(self.policy) - 1, -1, -1):
            conv = self.policy[k]
            below = self._activations[k - 1][:b] if k else self._inputs[:b]
            grad_input, grad_weight, grad_bias = torch.ops.aten.convolution_backward(
                dz, below, conv.weight, [conv.out_channels], list(conv.stride), [0, 0], [1, 1], False, [0, 0], 1,
                [k > 0, True, True],
            )  # fmt: skip
            self.grads[2 * k].copy_(grad_weight)
            self.grads[2 * k + 1].copy_(grad_bias)
            if k:
                dz = torch.ops.aten.threshold_backward(grad_input, below, 0)
