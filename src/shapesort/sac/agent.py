"""Soft Actor-Critic with automatic entropy tuning, written from scratch in PyTorch (Haarnoja et
al., 2018, "Soft Actor-Critic Algorithms and Applications", algorithm 1).

One update, on a batch of transitions:

1. the soft target ``y = r + discount * (1 - terminal) * (min(Q1', Q2')(s', a') - alpha log pi(a'|s'))``,
   with ``a'`` drawn from the current policy at ``s'`` and the target critics (section 4.2);
2. each critic's regression onto ``y`` (equation 5);
3. the actor's loss ``alpha log pi(a|s) - min(Q1, Q2)(s, a)`` through a reparameterised ``a``
   (equation 7);
4. the temperature's loss ``-log(alpha) (log pi(a|s) + target_entropy)`` (equation 18), with
   the target entropy ``-action_dim`` (section 5);
5. the target critics' Polyak step, ``tau`` toward the critics.

``discount`` is per transition (``gamma ** n`` for an n-step return), and a time-limit
truncation is not terminal: it bootstraps. The agent knows nothing of the env.

It has the trainer's agent interface, as the Double DQN has it (``act``, ``act_batch``,
``greedy_actions``, ``update(batch)``, ``set_learning_rate``, ``state_dict``), so one loop drives
both. SAC explores by sampling its policy: it has no epsilon (0) and no target sync (the Polyak
step is part of the update).

With ``random_steps`` > 0, the first that many sampled actions are not the policy's: each is
uniform in the box and held for a number of steps drawn from a zeta distribution (exponent 2,
at most ``HOLD_STEPS``), as in Dabney, Ostrovski and Barreto (2021), "Temporally-Extended
epsilon-Greedy Exploration", and cut short where the trainer calls ``end_holds`` (at the end of
each trial). An action held for several steps travels where independent noise only wanders, so
the replay holds trips to far states before the policy acts; updates run from the start as usual.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from shapesort.common.replay import Batch
from shapesort.sac.networks import SquashedGaussianActor, TwinCritic

#: The longest hold of a random warm-up action, in steps.
HOLD_STEPS = 100
#: The cumulative zeta(2) distribution over 1..HOLD_STEPS steps (P(n) proportional to n^-2).
_HOLD_CDF = torch.cumsum(torch.arange(1, HOLD_STEPS + 1, dtype=torch.float64) ** -2.0, 0)
_HOLD_CDF /= _HOLD_CDF[-1].clone()


def soft_target(
    next_q1: torch.Tensor,
    next_q2: torch.Tensor,
    next_log_prob: torch.Tensor,
    rewards: torch.Tensor,
    discounts: torch.Tensor,
    terminal: torch.Tensor,
    alpha: float | torch.Tensor,
) -> torch.Tensor:
    """The critics' regression target (step 1 above), for a batch."""
    soft_value = torch.minimum(next_q1, next_q2) - alpha * next_log_prob
    return rewards + discounts * (1.0 - terminal.float()) * soft_value


class SACAgent:
    """SAC for ``obs_dim`` vector observations and ``action_dim`` actions in [-1, 1]; with
    ``fourier`` > 0 every network reads Fourier features of the inputs ``fourier_inputs``."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        *,
        hidden: int = 256,
        lr: float = 3e-4,
        tau: float = 0.005,
        initial_alpha: float = 1.0,
        target_entropy: float | None = None,
        device: torch.device | str = "cpu",
        seed: int = 0,
        fourier: int = 0,
        fourier_inputs: Sequence[int] | None = None,
        random_steps: int = 0,
    ):
        self.device = torch.device(device)
        self.tau = float(tau)
        self.target_entropy = -float(action_dim) if target_entropy is None else float(target_entropy)
        cuda = list(range(torch.cuda.device_count())) if torch.cuda.is_available() else []
        weights_seed, noise_seed = (int(s) for s in np.random.SeedSequence(seed).generate_state(2))
        with torch.random.fork_rng(devices=cuda):  # the initial weights, from the seed alone: no RNG moves
            torch.manual_seed(weights_seed)
            shape = (obs_dim, action_dim, hidden, fourier, fourier_inputs)
            self.actor = SquashedGaussianActor(*shape).to(self.device)
            self.critic = TwinCritic(*shape).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(float(np.log(initial_alpha)), device=self.device, requires_grad=True)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=lr)
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=lr)
        # the policy's own noise stream: acting and updating draw from it, nothing else does. On the
        # CPU whatever the device, so that a run resumes on another device (a CUDA generator's state
        # is not a CPU one's)
        self.generator = torch.Generator().manual_seed(noise_seed)
        self.updates = 0
        # the warm-up's random actions: how many were played, and each batch row's held action
        # with the steps left on it (rows keep their holds by position)
        self.random_steps, self.random_acted = int(random_steps), 0
        self.held, self.hold_left = torch.zeros(0, action_dim), torch.zeros(0, dtype=torch.int64)
        self.epsilon = 0.0  # the trainer logs it; SAC explores by its policy's entropy
        self.last_losses: dict[str, float] = {}

    @property
    def policy_net(self) -> SquashedGaussianActor:
        """The network that a model file keeps and an export runs: the actor."""
        return self.actor

    @property
    def alpha(self) -> float:
        return self.log_alpha.exp().item()

    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Actions for a batch of observations (or one): a sample, or the squashed mean."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        single = x.ndim == 1
        with torch.no_grad():
            batch = x.unsqueeze(0) if single else x
            if deterministic:
                actions = self.actor.deterministic(batch)
            elif self.random_acted < self.random_steps:
                actions = self._held_random_actions(batch.shape[0])
            else:
                actions = self.actor.sample(batch, self.generator)[0]
        out = actions.cpu().numpy()
        return out[0] if single else out

    def _held_random_actions(self, rows: int) -> torch.Tensor:
        """The warm-up's actions for ``rows`` rows: each row's held action, and a fresh uniform
        one, with a fresh zeta-drawn hold, where a row's hold has run out."""
        if rows != self.held.shape[0]:  # the batch shrank or grew: rows keep their holds by position
            extra = max(rows - self.held.shape[0], 0)
            self.held = torch.cat([self.held[:rows], torch.zeros(extra, self.held.shape[1])])
            self.hold_left = torch.cat([self.hold_left[:rows], torch.zeros(extra, dtype=torch.int64)])
        fresh = self.hold_left <= 0
        count = int(fresh.sum())
        if count:
            self.held[fresh] = torch.rand((count, self.held.shape[1]), generator=self.generator) * 2 - 1
            u = torch.rand(count, generator=self.generator, dtype=torch.float64)
            self.hold_left[fresh] = torch.searchsorted(_HOLD_CDF, u) + 1
        self.hold_left -= 1
        self.random_acted += rows
        return self.held.clone()

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Sampled actions for a batch of observations, one forward pass."""
        return self.act(obs)

    def greedy_actions(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic policy (the squashed mean) for a batch: what evaluation scores."""
        return self.act(np.asarray(obs).reshape(-1, self.actor.obs_dim), deterministic=True)

    def decay_epsilon(self) -> None:
        """No epsilon: the temperature's own update sets how much it explores."""

    def end_holds(self, row: int) -> None:
        """Let batch row ``row``'s held warm-up action run out: its next is drawn fresh. The
        trainer calls it where that row's trial or episode ended, so a hold never crosses into
        the next task: a held drop would otherwise spend the next trials' drops at once."""
        if row < self.hold_left.shape[0]:
            self.hold_left[row] = 0

    def sync_target(self) -> None:
        """No hard sync: every update moves the target critics by ``tau``."""

    def set_learning_rate(self, lr: float) -> None:
        """The Adam step size of the actor, the critics and the temperature, from the next update on."""
        for optimizer in (self.actor_optimizer, self.critic_optimizer, self.alpha_optimizer):
            optimizer.param_groups[0]["lr"] = lr

    def update(self, batch: Batch, weights: torch.Tensor | None = None) -> float:
        """One SAC update on a batch; returns the critics' loss (``last_losses`` holds every loss
        and the temperature after it). ``rewards``, ``discounts`` and ``terminated`` are
        ``(batch,)``: a column would broadcast the target. No importance weights: the trainer
        refuses prioritized replay for SAC."""
        if weights is not None:
            raise ValueError("SAC takes no importance-sampling weights")
        obs, actions, rewards, next_obs = batch.obs, batch.actions, batch.rewards, batch.next_obs
        discounts, terminal = batch.discounts, batch.terminated
        if not rewards.ndim == discounts.ndim == terminal.ndim == 1:
            raise ValueError(f"rewards, discounts and terminal must be 1-D, got {tuple(rewards.shape)}")
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_actions, next_log_prob = self.actor.sample(next_obs, self.generator)
            next_q1, next_q2 = self.critic_target(next_obs, next_actions)
            target = soft_target(next_q1, next_q2, next_log_prob, rewards, discounts, terminal, alpha)
        q1, q2 = self.critic(obs, actions)
        critic_loss = 0.5 * (((q1 - target) ** 2).mean() + ((q2 - target) ** 2).mean())
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optimizer.step()

        new_actions, log_prob = self.actor.sample(obs, self.generator)
        self.critic.requires_grad_(False)  # the actor's loss moves the actor alone
        actor_loss = (alpha * log_prob - torch.minimum(*self.critic(obs, new_actions))).mean()
        self.critic.requires_grad_(True)
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optimizer.step()

        alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        self.alpha_optimizer.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_optimizer.step()

        with torch.no_grad():
            for target_p, p in zip(self.critic_target.parameters(), self.critic.parameters()):
                target_p.lerp_(p, self.tau)
        self.updates += 1
        losses = {"critic_loss": critic_loss, "actor_loss": actor_loss, "alpha_loss": alpha_loss}
        self.last_losses = {**{name: loss.item() for name, loss in losses.items()}, "alpha": self.alpha}
        return self.last_losses["critic_loss"]

    def state_dict(self) -> dict[str, Any]:
        """Tensors and plain data only: it loads with ``torch.load(..., weights_only=True)``. A
        copy: later updates do not change it."""
        return copy.deepcopy(
            {
                "actor": self.actor.state_dict(),
                "critic": self.critic.state_dict(),
                "critic_target": self.critic_target.state_dict(),
                "log_alpha": self.log_alpha.detach().clone(),
                "target_entropy": float(self.target_entropy),
                "actor_optimizer": self.actor_optimizer.state_dict(),
                "critic_optimizer": self.critic_optimizer.state_dict(),
                "alpha_optimizer": self.alpha_optimizer.state_dict(),
                "generator": self.generator.get_state(),
                "updates": int(self.updates),
                "random_acted": int(self.random_acted),
                "held": self.held,
                "hold_left": self.hold_left,
            }
        )

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        # copies: the agent never shares moment estimates with the dict it was loaded from
        self.actor_optimizer.load_state_dict(copy.deepcopy(state["actor_optimizer"]))
        self.critic_optimizer.load_state_dict(copy.deepcopy(state["critic_optimizer"]))
        self.alpha_optimizer.load_state_dict(copy.deepcopy(state["alpha_optimizer"]))
        self.generator.set_state(state["generator"])
        self.updates = int(state["updates"])
        # the target the temperature was tuned to: a config's 'auto' may resolve otherwise later
        self.target_entropy = float(state.get("target_entropy", self.target_entropy))
        # a checkpoint from before the warm-up existed ran without one
        self.random_acted = int(state.get("random_acted", self.random_steps))
        held, left = state.get("held", self.held[:0]), state.get("hold_left", self.hold_left[:0])
        fits = isinstance(held, torch.Tensor) and isinstance(left, torch.Tensor) and held.ndim == 2
        if not (fits and held.shape[1] == self.held.shape[1] and tuple(left.shape) == tuple(held.shape[:1])):
            raise ValueError("the warm-up's held actions do not fit this agent's actions")
        self.held, self.hold_left = held.float().clone(), left.long().clone()
