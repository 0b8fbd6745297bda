"""Fourier features of an observation's scalars: the input encoding of the DQN's MLP and of SAC's networks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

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
