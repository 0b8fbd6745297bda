"""The CNN's convolutions in the hand-derived update: their forward and backward passes, with no graph.

:class:`~shapesort.dqn.manual_update.ManualUpdate` writes the MLP's backward pass out; a
:class:`~shapesort.dqn.networks.ConvQNetwork` puts convolutions in front of that MLP, whose
features its first layer reads. Here the convolutions run on torch's own kernels, ``conv2d``
forward and ``aten.convolution_backward``, the op that autograd's backward of a convolution
calls (but for one input gradient, below), so no graph is built and no optimizer object steps.

For ``z_k = conv(a_{k-1}, W_k) + b_k`` and ``a_k = relu(z_k)``, with ``a_0`` the frame scaled
to [0, 1]: the MLP's backward pass gives ``dx``, the gradient of the flattened ``a_K``; then
``dz_k = da_k ⊙ [a_k > 0]``, and ``convolution_backward(dz_k, a_{k-1}, W_k)`` gives ``dW_k``,
``db_k`` and, above the first layer, ``da_{k-1}``. The frame takes no gradient.

Three rewrites of the same math, each to float rounding (``tests/dqn/test_manual_update.py``):

- **The scaling is in the first layer's weights.** ``conv(x / 255, W) = conv(x, W / 255)``, so
  the frames are converted to float and never divided; the first layer's weight gradient,
  taken against the unscaled frame, is then divided by 255 (a few hundred numbers, not a
  batch of frames).
- **Both nets read next_obs in one pass.** The policy net's layers and the target net's, side
  by side: the first as one convolution with both nets' filters, the others as a convolution
  of two groups, each net's channels its own group. The policy net alone reads obs, whose
  activations the backward pass needs (the target net reads obs too with advantage learning).
- **The sprite encoder's second layer takes its input gradient as a matrix product** (kernel
  3, stride 2, 8 filters: :func:`scatters_input_gradient`). ``dz``'s channels times the
  weight give each output position's kernel-sized patch of gradient; the patches are added
  back where they came from, a few strided adds, since the taps of neighbouring positions
  overlap in one row and column alone. ``convolution_backward`` keeps
  the other layers (the patch and atari encoders'), where its own pass measured faster.
"""

from __future__ import annotations

import math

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


def scatters_input_gradient(conv: nn.Conv2d) -> bool:
    """Whether :func:`input_gradient` takes ``conv``'s input gradient: a square kernel wider
    than its stride but short of twice it (3 and 2 in the sprite encoder's second layer), and
    8 filters at most; ``convolution_backward`` measured faster at the patch encoder's 16."""
    (kh, kw), (sh, sw) = conv.kernel_size, conv.stride
    return kh == kw and sh == sw and sh < kh < 2 * sh and conv.out_channels <= 8


def input_gradient(dz: torch.Tensor, weight: torch.Tensor, stride: int, height: int, width: int) -> torch.Tensor:
    """The gradient of a convolution's input (``height`` x ``width``, no padding) from ``dz``
    (B, out channels, H', W'): each output position's patch of gradient, ``dz``'s channels
    times ``weight`` in one matrix product, added back in place. Returned channels-last."""
    b, out_channels, oh, ow = dz.shape
    _, channels, kh, kw = weight.shape
    s = stride
    # (B H' W', out) times (out, kernel rows, kernel columns, in): dz read channels-last
    rows_of_dz = dz.permute(0, 2, 3, 1).reshape(-1, out_channels)
    patches = torch.mm(rows_of_dz, weight.permute(0, 2, 3, 1).reshape(out_channels, -1)).view(
        b, oh, ow, kh, kw, channels
    )
    dx = dz.new_empty((b, height, width, channels))
    covers = kh >= s and kw >= s  # the first taps reach each row and column below s H', s W' once
    if covers:  # then the rest alone starts at zero: rows and columns that only later taps reach, or none
        dx[:, s * oh :].zero_()
        dx[:, : s * oh, s * ow :].zero_()
    else:
        dx.zero_()
    # a tap t = s q + r lands on input row s (o + q) + r: one strided view for each q, its r's inside
    strides = (height * width * channels, s * width * channels, width * channels, s * channels, channels, 1)
    for qi in range(math.ceil(kh / s)):
        for qj in range(math.ceil(kw / s)):
            rows, columns = min(s, kh - s * qi), min(s, kw - s * qj)
            offset = dx.storage_offset() + (s * qi * width + s * qj) * channels
            target = dx.as_strided((b, oh, rows, ow, columns, channels), strides, offset)
            source = patches[:, :, :, s * qi : s * qi + rows, s * qj : s * qj + columns].permute(0, 1, 3, 2, 4, 5)
            if covers and qi == qj == 0:
                target.copy_(source)
            else:
                target.add_(source)
    return dx.permute(0, 3, 1, 2)


class EncoderPasses:
    """The convolutions of a policy net and its target net, by hand: see the module's docs.

    Each update calls :meth:`policy_features` first: :meth:`target_features` and
    :meth:`backward` read what it kept."""

    def __init__(self, policy_net: nn.Module, target_net: nn.Module):
        self.policy = _convolutions(policy_net)
        self.target = _convolutions(target_net)
        # as ConvQNetwork.forward: a contiguous frame, or the channels-last view of (B, H, W, C) as it is
        self.contiguous = bool(getattr(policy_net, "reads_contiguous", False))
        self.params = [p for m in self.policy for p in (m.weight, _bias(m))]
        self.grads = [torch.zeros_like(p) for p in self.params]
        # Both nets' layers side by side, for the frames that both read (next_obs): the first as
        # one convolution of twice the filters, the others as two groups. The first layer's
        # weights carry the 1/255 of the scaling, so the frames are converted but never divided.
        self._joined = [
            (c.weight.new_empty((2 * c.out_channels, *c.weight.shape[1:])), c.weight.new_empty(2 * c.out_channels))
            for c in self.policy
        ]
        # each net's half of them, views made once: _join_weights writes the buffers in place
        self._policy_layers = [
            (w[: c.out_channels], bias[: c.out_channels]) for (w, bias), c in zip(self._joined, self.policy)
        ]
        self._target_layers = [
            (w[c.out_channels :], bias[c.out_channels :]) for (w, bias), c in zip(self._joined, self.policy)
        ]
        # the layers whose input gradient input_gradient takes (none for the first: the frame takes none)
        self._scatters = [k > 0 and scatters_input_gradient(c) for k, c in enumerate(self.policy)]
        self._frames: dict[int, torch.Tensor] = {}
        self._inputs = torch.zeros(0)  # the unscaled [obs; next_obs], as the convolutions read them
        self._activations: list[torch.Tensor] = []  # the policy net's a_1 .. a_K over obs
        self._next = torch.zeros(0)  # both nets' a_K over next_obs, the policy's channels first

    def _join_weights(self) -> None:
        for k, (p, t, (weight, bias)) in enumerate(zip(self.policy, self.target, self._joined)):
            torch.cat([p.weight, t.weight], out=weight)
            torch.cat([_bias(p), _bias(t)], out=bias)
            if k == 0:
                weight.div_(255.0)

    def _forward(
        self, a: torch.Tensor, layers: list[tuple[torch.Tensor, torch.Tensor]], groups: int
    ) -> list[torch.Tensor]:
        """Each layer's activations over ``a``, from ``layers``' (weight, bias); above the first,
        ``groups`` nets side by side."""
        activations = []
        for k, ((weight, bias), conv) in enumerate(zip(layers, self.policy)):
            a = torch.relu_(F.conv2d(a, weight, bias, conv.stride, groups=groups if k else 1))
            activations.append(a)
        return activations

    def policy_features(self, obs: torch.Tensor, next_obs: torch.Tensor, out: torch.Tensor) -> None:
        """Write the policy net's features of ``[obs; next_obs]`` (uint8 or float frames of
        pixel values 0..255, (B, H, W, C)) into ``out`` (2B, features), keeping what the
        backward pass and :meth:`target_features` read."""
        b = obs.shape[0]
        frames = self._frames.get(b)
        if frames is None:
            frames = self._frames[b] = torch.empty((2 * b, *obs.shape[1:]), dtype=torch.float32, device=out.device)
        frames[:b].copy_(obs)
        frames[b:].copy_(next_obs)
        inputs = frames.permute(0, 3, 1, 2)
        self._inputs = inputs.contiguous() if self.contiguous else inputs
        self._join_weights()
        # the policy net alone over obs, whose activations the backward pass reads
        self._activations = self._forward(self._inputs[:b], self._policy_layers, groups=1)
        self._next = self._forward(self._inputs[b:], self._joined, groups=2)[-1]
        channels = self._next.shape[1] // 2
        out[:b].view(self._activations[-1].shape).copy_(self._activations[-1])  # the flatten, in C, H, W order
        out[b:].view(self._activations[-1].shape).copy_(self._next[:, :channels])

    def target_features(self, rows: int, out: torch.Tensor) -> torch.Tensor:
        """The target net's features of the last ``rows`` frames that :meth:`policy_features`
        read (next_obs, or all of them), written into ``out`` and returned."""
        b = self._next.shape[0]
        channels = self._next.shape[1] // 2
        out[rows - b :].view(b, channels, *self._next.shape[2:]).copy_(self._next[:, channels:])
        if rows > b:  # advantage learning: the target net over obs too, its half of the joined layers
            a = self._forward(self._inputs[:b], self._target_layers, groups=1)[-1]
            out[:b].view(a.shape).copy_(a)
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
            below = self._activations[k - 1] if k else self._inputs[:b]
            scatter = self._scatters[k]
            grad_input, grad_weight, grad_bias = torch.ops.aten.convolution_backward(
                dz, below, conv.weight, [conv.out_channels], list(conv.stride), [0, 0], [1, 1], False, [0, 0], 1,
                [k > 0 and not scatter, True, True],
            )  # fmt: skip
            if scatter:
                grad_input = input_gradient(dz, conv.weight, conv.stride[0], *below.shape[2:])
            if k:
                self.grads[2 * k].copy_(grad_weight)
            else:  # the first layer read the unscaled frame: its weight's gradient is 255 times too big
                torch.div(grad_weight, 255.0, out=self.grads[0])
            self.grads[2 * k + 1].copy_(grad_bias)
            if k:
                dz = torch.ops.aten.threshold_backward(grad_input, below, 0)
