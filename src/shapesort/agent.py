"""A from-scratch Double DQN (seed paper, sections V and VI) in PyTorch.

- :class:`QNetwork`: the paper's MLP, 10 -> 256 -> 256 -> 3 with ReLU.
- :class:`DoubleDQNAgent`: epsilon-greedy acting and the Double DQN update, in which the
  policy net picks the next action and the target net evaluates it (paper, eq. in VI).

Nothing here knows about the env beyond the sizes of its spaces.
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Iterable
from typing import Any

if sys.version_info >= (3, 11):
    from typing import Unpack
else:  # PEP 692's Unpack for **kwargs came to typing in 3.11
    from typing_extensions import Unpack

import numpy as np
import torch
from torch import nn

from shapesort.common.replay import Batch
from shapesort.dqn.manual_update import ManualUpdate, supports
from shapesort.dqn.networks import ConvQNetwork, FourierFeatures, NetworkShape, QNetwork, architecture, build_network
from shapesort.sac.networks import SquashedGaussianActor, build_actor

__all__ = [
    "ConvQNetwork",
    "DoubleDQNAgent",
    "GreedyPolicy",
    "QNetwork",
    "argmax_actions",
    "build_network",
    "build_policy_network",
    "q_values",
    "resolve_device",
]


@torch.no_grad()
def _forward(net: nn.Module, obs: np.ndarray, device: torch.device) -> torch.Tensor:
    """``net`` on ``obs``, a batch or a single observation (vectors as float32; frames stay
    uint8 and the network scales them on the device)."""
    obs = np.asarray(obs)
    shape = tuple(getattr(net, "obs_shape", (obs.shape[-1],)))
    x = torch.as_tensor(obs if obs.dtype == np.uint8 else obs.astype(np.float32, copy=False), device=device)
    return net(x.reshape(-1, *shape))


def argmax_actions(net: nn.Module, obs: np.ndarray, device: torch.device) -> np.ndarray:
    """The argmax action of ``net`` for each observation of ``obs``."""
    return _forward(net, obs, device).argmax(dim=1).cpu().numpy()


def q_values(net: nn.Module, obs: np.ndarray, device: torch.device) -> np.ndarray:
    """``(batch, n_actions)``: the action values of ``net`` for each observation of ``obs``."""
    return _forward(net, obs, device).cpu().numpy().astype(np.float64)


def _adam(params: Iterable[nn.Parameter], lr: float) -> torch.optim.Optimizer:
    """Adam, fused where this torch supports it: one kernel for the whole step, with the same
    math (a small net's step is mostly per-op overhead)."""
    _skip_dynamo_import()
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=lr)


def _skip_dynamo_import() -> None:
    """Keep torch.optim from importing torch._dynamo, a large import, to no end.

    torch.optim marks a few Optimizer methods (state_dict, load_state_dict, zero_grad,
    add_param_group) as not to be compiled with torch._disable_dynamo, whose wrapper imports
    torch._dynamo on its first call and caches the result on the plain function as
    ``__dynamo_disable`` (torch/_compile.py). Nothing here is compiled, so while dynamo is not
    loaded, the plain function is cached as its own disabled form and the import never
    happens. A process that has imported dynamo before keeps torch's behaviour untouched.
    """
    if "torch._dynamo" in sys.modules:
        return
    for name in ("state_dict", "load_state_dict", "zero_grad", "add_param_group"):
        plain = getattr(getattr(torch.optim.Optimizer, name, None), "__wrapped__", None)
        if plain is not None and getattr(plain, "__dynamo_disable", None) is None:
            setattr(plain, "__dynamo_disable", plain)


def resolve_device(device: str | torch.device) -> torch.device:
    """``auto`` picks CUDA when present, else CPU; a CUDA device (``cuda``, ``cuda:1``) without a
    GPU is an error, and so is any device but the CPU and CUDA (a ``ValueError`` each)."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        chosen = torch.device(device)
    except (RuntimeError, TypeError):  # torch's words for a name it lacks
        chosen = None
    if chosen is None or chosen.type not in ("cpu", "cuda"):
        raise ValueError(f"device must be auto, cpu or cuda, got {device!r}")
    if chosen.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {str(device)!r} was asked for, but PyTorch sees no CUDA GPU")
    return chosen


class DoubleDQNAgent:
    """Double DQN with epsilon-greedy exploration.

    All arguments are keyword-only. The defaults are the paper's values (section VI).

    Args:
        network: the networks' shape, :class:`~shapesort.dqn.networks.NetworkShape`'s keywords:
            ``obs_dim`` or ``obs_shape`` and ``n_actions`` (the sizes of the env's spaces),
            ``hidden`` (the paper: 256), ``dueling`` (value and advantage heads), and
            ``fourier`` with ``fourier_inputs`` (the paper: no input encoding).
        lr: Adam learning rate (paper: 1e-3). Lower is steadier but slower.
        gamma: discount (paper: 0.99). Higher looks further ahead, but shrinks the gaps
            between the values of neighbouring moves to about 1 - gamma of the value,
            which is what lets the paper's values settle into move loops (the docs' training
            page: how the default learner differs from the paper).
        loss: ``"mse"`` (the paper) or ``"huber"`` (robust to large TD errors).
        eps_start, eps_decay, eps_min: epsilon starts at ``eps_start`` and is multiplied
            by ``eps_decay`` after every episode, down to ``eps_min`` (paper: 1.0, 0.98,
            0.05). A faster decay exploits sooner and risks settling on a poor policy.
        grad_clip: max gradient norm, or None for no clipping (paper: none).
        double: Double DQN targets, in which the policy net picks the next action and the
            target net values it (the paper; van Hasselt, Guez and Silver, 2016). ``False``
            bootstraps from the target net's own max, as DQN does (Mnih et al., 2015).
        advantage_learning: ``alpha`` of Bellemare et al.'s advantage learning (2016, eq. 4):
            each target less ``alpha`` times the target net's gap between the best action's
            value and the taken one's at the state acted in. It widens the gap between the
            best action and the rest, so that small errors of the network flip fewer greedy
            choices; the greedy policy is still optimal, but the values of the other actions
            are no longer Q* (0, the default: plain targets).
        device: ``torch.device`` for both networks.
        seed: seeds the exploration Generator (the networks draw from torch's global
            generator, which the trainer seeds once).
        autograd: ``True`` always updates through autograd. By default the update of this
            MLP (with or without the dueling head), alone or behind the CNN's convolutions, uses
            :mod:`shapesort.dqn.manual_update`, the same math with a hand-derived backward pass
            and less per-op overhead; gradient clipping uses autograd.
    """

    def __init__(
        self,
        *,
        lr: float = 1e-3,
        gamma: float = 0.99,
        loss: str = "mse",
        eps_start: float = 1.0,
        eps_decay: float = 0.98,
        eps_min: float = 0.05,
        grad_clip: float | None = None,
        double: bool = True,
        advantage_learning: float = 0.0,
        device: torch.device | str = "cpu",
        seed: int | None = None,
        autograd: bool = False,
        **network: Unpack[NetworkShape],
    ):
        if loss not in ("mse", "huber"):
            raise ValueError(f"loss must be 'mse' or 'huber', got {loss!r}")
        if not 0.0 <= advantage_learning < 1.0:
            raise ValueError(f"advantage_learning must be in [0, 1), got {advantage_learning!r}")
        self.advantage_learning = float(advantage_learning)
        self.device = torch.device(device)
        self.gamma = gamma
        self.loss_name = loss
        self.eps_decay, self.eps_min = eps_decay, eps_min
        self.epsilon = eps_start
        self.grad_clip, self.double = grad_clip, double
        arch = architecture(**network)
        self.n_actions = arch["n_actions"]
        self.policy_net, self.target_net = build_network(arch), build_network(arch)
        self.policy_net.to(self.device)
        self.target_net.to(self.device)
        self.target_net.load_state_dict(self.policy_net.state_dict())
        self.target_net.requires_grad_(False)
        self.optimizer = _adam(self.policy_net.parameters(), lr)
        self.manual_update: ManualUpdate | None = None
        if not autograd and supports(self.policy_net, self.optimizer, grad_clip):
            self.manual_update = ManualUpdate(
                self.policy_net, self.target_net, self.optimizer, loss, double=double,
                advantage_learning=self.advantage_learning,
            )  # fmt: skip
        self.rng = np.random.default_rng(seed)
        self.updates = 0
        self.last_td_errors = np.zeros(0, dtype=np.float32)  # of the last weighted update
        # Acting on one observation through torch is mostly call overhead, about as much as
        # the rest of the step outside the update; a numpy forward over zero-copy views of the
        # CPU weights avoids most of it (benchmarks/throughput.py measures both). The optimizer
        # and load_state_dict update parameters in place, so the views never go stale.
        self._numpy_layers = None
        features = getattr(self.policy_net, "features", None)
        self._numpy_features = features.encode_numpy if isinstance(features, FourierFeatures) else None
        if self.device.type == "cpu" and isinstance(self.policy_net, QNetwork):
            self._numpy_layers = [
                (m.weight.detach().numpy(), m.bias.detach().numpy()) for m in self.policy_net.greedy_layers()
            ]

    # ------------------------------------------------------------------ acting
    def greedy_actions(self, obs: np.ndarray) -> np.ndarray:
        """The argmax action for each row of ``obs`` (a (B, obs_dim) or (obs_dim,) array)."""
        return argmax_actions(self.policy_net, obs, self.device)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """``(batch, n_actions)``: the policy net's action values for each row of ``obs``."""
        return q_values(self.policy_net, obs, self.device)

    def greedy_action(self, obs: np.ndarray) -> int:
        """The argmax action for one observation."""
        if self._numpy_layers is None:
            return int(self.greedy_actions(obs)[0])
        h = np.asarray(obs, dtype=np.float32)
        if self._numpy_features is not None:
            h = self._numpy_features(h)
        last = len(self._numpy_layers) - 1
        for i, (weight, bias) in enumerate(self._numpy_layers):
            h = weight @ h + bias
            if i < last:
                h = np.maximum(h, 0.0)
        return int(h.argmax())

    def act(self, obs: np.ndarray) -> int:
        """Epsilon-greedy action for one observation."""
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.n_actions))
        return self.greedy_action(obs)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Epsilon-greedy actions for a batch of observations, with one forward pass."""
        greedy = self.greedy_actions(obs)
        explore = self.rng.random(len(greedy)) < self.epsilon
        random_actions = self.rng.integers(self.n_actions, size=len(greedy))
        return np.where(explore, random_actions, greedy)

    def set_learning_rate(self, lr: float) -> None:
        """The Adam step size from the next update on (both update paths read it at every step)."""
        self.optimizer.param_groups[0]["lr"] = lr

    def decay_epsilon(self) -> None:
        """Once per episode (paper: epsilon <- max(eps_min, epsilon * decay))."""
        self.epsilon = max(self.eps_min, self.epsilon * self.eps_decay)

    def end_holds(self, row: int) -> None:
        """Epsilon-greedy holds no action from one step to the next: nothing to end."""

    def sync_target(self) -> None:
        self.target_net.load_state_dict(self.policy_net.state_dict())

    # ------------------------------------------------------------------ learning
    def td_targets(self, batch: Batch) -> torch.Tensor:
        """Double DQN targets ``r + discount * (1 - terminated) * Q_target(s', argmax_a Q_policy(s', a))``;
        without ``double``, DQN's ``r + discount * (1 - terminated) * max_a Q_target(s', a)``.

        With ``advantage_learning`` alpha, each less ``alpha * (max_b Q_target(s, b) - Q_target(s, a))``.
        ``truncated`` plays no part: a time-limit cut is bootstrapped through.
        """
        with torch.no_grad():
            target_q = self.target_net(batch.next_obs)
            if self.double:
                next_actions = self.policy_net(batch.next_obs).argmax(dim=1, keepdim=True)
                next_q = target_q.gather(1, next_actions).squeeze(1)
            else:
                next_q = target_q.max(dim=1).values
            targets = batch.rewards + batch.discounts * (1.0 - batch.terminated) * next_q
            if self.advantage_learning:
                here = self.target_net(batch.obs)
                gap = here.max(dim=1).values - here.gather(1, batch.actions.unsqueeze(1)).squeeze(1)
                targets = targets - self.advantage_learning * gap
            return targets

    def update(self, batch: Batch, weights: torch.Tensor | None = None) -> float:
        """One gradient step on a minibatch; returns the loss.

        ``weights`` (prioritized replay's importance-sampling weights) scale each transition's
        loss; the batch's TD errors ``Q(s, a) - target`` are then kept in ``last_td_errors``.
        """
        self.updates += 1
        if self.manual_update is not None:
            b = batch
            value = self.manual_update(b.obs, b.actions, b.rewards, b.next_obs, b.terminated, b.discounts, weights)
            if weights is not None:
                self.last_td_errors = self.manual_update.td_errors.numpy(force=True).copy()
            return value
        targets = self.td_targets(batch)
        q = self.policy_net(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        if self.loss_name == "mse":
            losses = nn.functional.mse_loss(q, targets, reduction="none")
        else:
            losses = nn.functional.smooth_l1_loss(q, targets, reduction="none")
        loss = losses.mean() if weights is None else (losses * weights).mean()
        if weights is not None:
            self.last_td_errors = (q - targets).detach().cpu().numpy()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.grad_clip is not None:
            nn.utils.clip_grad_norm_(self.policy_net.parameters(), self.grad_clip)
        self.optimizer.step()
        return float(loss.detach())

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        return {
            "policy_net": self.policy_net.state_dict(),
            "target_net": self.target_net.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "epsilon": float(self.epsilon),
            "updates": int(self.updates),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy_net.load_state_dict(state["policy_net"])
        self.target_net.load_state_dict(state["target_net"])
        # Optimizer.load_state_dict keeps references to same-device tensors; copy them so
        # that the agent never shares moment estimates with the dict it was loaded from.
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))
        if self.manual_update is not None:
            self.manual_update.adopt_optimizer_state()
        self.epsilon = float(state["epsilon"])
        self.updates = int(state["updates"])
        self.rng.bit_generator.state = state["rng"]


def build_policy_network(architecture: dict[str, int]) -> QNetwork | ConvQNetwork | SquashedGaussianActor:
    """The network a model file describes: SAC's actor where it names ``action_dim``, else a Q-network."""
    return build_actor(architecture) if "action_dim" in architecture else build_network(architecture)


class GreedyPolicy:
    """The greedy policy of a model's network: ``policy(obs_batch) -> actions``. A Q-network's is
    its argmax; SAC's actor's is its squashed mean action, ``(batch, action_dim)`` float32.

    Evaluation uses this, with no exploration and no learning (paper, section V).
    """

    def __init__(self, net: QNetwork | ConvQNetwork | SquashedGaussianActor, device: torch.device | str = "cpu"):
        self.device = torch.device(device)
        self.net = net
        self.continuous = isinstance(net, SquashedGaussianActor)
        net.to(self.device).eval()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if isinstance(self.net, SquashedGaussianActor):
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device).reshape(-1, self.net.obs_dim)
            with torch.no_grad():
                return self.net.deterministic(x).cpu().numpy()
        return argmax_actions(self.net, obs, self.device)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """``(batch, n_actions)``: the network's action values, as float64 (a Q-network's alone)."""
        if isinstance(self.net, SquashedGaussianActor):
            raise TypeError("an actor has no action values")
        return q_values(self.net, obs, self.device)
