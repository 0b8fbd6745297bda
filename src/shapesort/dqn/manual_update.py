"""The Double DQN update of the paper's MLP, alone or behind a CNN, with a hand-derived backward pass.

The same math as :meth:`DoubleDQNAgent.update` through autograd, with less overhead: at batch
64 the network's matrix products are cheap, and most of autograd's update is per-op overhead
(building the graph, dispatching each op, the optimizer object's bookkeeping); docs/results.md
measures the difference. Here every buffer is allocated once, the policy net runs one forward pass over
``[obs; next_obs]``, the backward pass is written out for the three layers, and the Adam step is
torch's fused kernel, called on the optimizer's own state so that its ``state_dict`` stays the
one ``torch.optim.Adam`` writes.

For ``q = W3 relu(W2 relu(W1 x + b1) + b2) + b3`` and a loss on ``q[a] - y``:
``dq`` is zero except at the taken action, ``dW3 = dqᵀ h2``, ``dh2 = dq W3 ⊙ [h2 > 0]``,
``dW2 = dh2ᵀ h1``, ``dh1 = dh2 W2 ⊙ [h1 > 0]``, ``dW1 = dh1ᵀ x``, and each bias gradient is the
column sum of its layer's output gradient. The gradients match autograd's to float rounding
(``tests/dqn/test_manual_update.py`` checks both losses on random batches).

The dueling head, ``q = v(h2) + a(h2) - mean_a a(h2)``, is linear in ``h2``: one layer whose
weight is ``Wa - mean_rows(Wa) + Wv`` (and bias likewise). The update builds that layer from
the two heads, runs the MLP's passes through it, and splits its gradient back: ``dWa`` is the
layer's gradient minus its mean over actions, ``dWv`` its sum over actions.

Advantage learning (Bellemare et al., 2016) changes the targets alone: the target net then
runs over ``[obs; next_obs]`` too, and each target loses ``alpha`` times the target net's gap
at ``obs`` between the best action's value and the taken one's. The backward pass is the same.

A CNN (:class:`~shapesort.dqn.networks.ConvQNetwork`) is its convolutions and then this MLP:
:class:`~shapesort.dqn.manual_encoder.EncoderPasses` writes their features of ``[obs;
next_obs]`` where the MLP reads its input, and takes the first layer's ``dx = dh1 W1`` back
through them. An update of the sprite CNN spends most of its time in kernels either way, so
the saving is a smaller share than the MLP's (docs/results.md, the DQN on pixels).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from shapesort.dqn.manual_encoder import EncoderPasses, encoder_supported


def supports(net: nn.Module, optimizer: torch.optim.Optimizer, grad_clip: float | None) -> bool:
    """Whether :class:`ManualUpdate` covers this network and optimizer (else use autograd): a
    ``Sequential`` of exactly Linear, ReLU, Linear, ReLU, Linear, or its trunk with linear value
    and advantage heads, alone or as the ``body`` behind a CNN's ``encoder`` that
    :func:`~shapesort.dqn.manual_encoder.encoder_supported` covers; fused Adam; no clipping."""
    group = optimizer.param_groups[0]
    if hasattr(net, "encoder") and not encoder_supported(net):
        return False
    body = getattr(net, "body", net)
    kinds = [type(m) for m in getattr(body, "net", [])]
    mlp = kinds == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU, nn.Linear] and not getattr(body, "dueling", False)
    dueling = (
        kinds == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU]
        and getattr(body, "dueling", False)
        and isinstance(getattr(body, "value", None), nn.Linear)
        and isinstance(getattr(body, "advantage", None), nn.Linear)
    )
    return (
        (mlp or dueling)
        and grad_clip is None
        and isinstance(optimizer, torch.optim.Adam)
        and len(optimizer.param_groups) == 1
        and bool(group.get("fused"))
        and not group["amsgrad"]
        and not group["maximize"]
        and group["weight_decay"] == 0
    )


class ManualUpdate:
    """One Double DQN step on a policy net, without autograd; ``__call__`` returns the loss."""

    def __init__(
        self,
        policy_net: nn.Module,
        target_net: nn.Module,
        optimizer: torch.optim.Optimizer,
        loss: str,
        *,
        double: bool = True,
        advantage_learning: float = 0.0,
    ):
        self.double = double  # False: DQN's target, the target net's own max
        # alpha of advantage learning: the target net then runs over obs too (DoubleDQNAgent's docs)
        self.advantage_learning = advantage_learning
        self.loss = loss
        self.optimizer = optimizer
        # a fixed input encoding (FourierFeatures) runs before the first layer, outside the backward
        self.features = getattr(policy_net, "features", None)
        # a CNN's convolutions, whose features the first layer reads (manual_encoder.py)
        self.encoder = EncoderPasses(policy_net, target_net) if hasattr(policy_net, "encoder") else None
        # modules() order: the trunk's two layers, then the head (value, advantage when dueling)
        self.policy = [m for m in policy_net.modules() if isinstance(m, nn.Linear)]
        self.target = [m for m in target_net.modules() if isinstance(m, nn.Linear)]
        self.dueling = len(self.policy) == 4
        # the target net's joined dueling head, kept between syncs
        head = self.policy[-1]
        self._target_w = torch.empty_like(head.weight)
        self._target_b = torch.empty_like(head.bias)
        self._target_versions: tuple[int, ...] | None = None
        # the parameters in the policy net's own order: a CNN's convolutions, then the MLP's
        self.body_grads = [torch.zeros_like(p) for m in self.policy for p in (m.weight, m.bias)]
        self.params = [p for m in self.policy for p in (m.weight, m.bias)]
        self.grads = list(self.body_grads)
        if self.encoder is not None:
            self.params, self.grads = self.encoder.params + self.params, self.encoder.grads + self.grads
        # Views made once: the optimizer and load_state_dict change the weights in place.
        self.policy_t = [m.weight.t() for m in self.policy]
        self.target_t = [m.weight.t() for m in self.target]
        self._workspaces: dict[int, dict[str, torch.Tensor]] = {}
        # Adam's six step counters as views of one tensor, so that one add_ counts them all
        # (torch._foreach_add_ on 0-d CPU tensors goes one tensor at a time).
        self._steps = torch.zeros(len(self.params), dtype=torch.float32, device=self.params[0].device)
        self._step_views = list(self._steps.unbind())
        self._moments: tuple[list[torch.Tensor], list[torch.Tensor], list[torch.Tensor]] = ([], [], [])
        self.td_errors = torch.zeros(0)  # of the last weighted step
        self.adopt_optimizer_state()  # creates Adam's state now, as its first step would

    def adopt_optimizer_state(self) -> None:
        """Take Adam's ``exp_avg``, ``exp_avg_sq`` and ``step`` tensors from the optimizer, creating
        them as Adam's first step would. Call it again after ``optimizer.load_state_dict``, which
        replaces them (the agent's ``load_state_dict`` does)."""
        state = self.optimizer.state
        for i, p in enumerate(self.params):
            if not state[p]:
                state[p]["step"] = torch.zeros((), dtype=torch.float32, device=p.device)
                state[p]["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                state[p]["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            if state[p]["step"] is not self._step_views[i]:  # new, or replaced by load_state_dict
                self._step_views[i].copy_(state[p]["step"])
                state[p]["step"] = self._step_views[i]
        self._moments = (
            [state[p]["exp_avg"] for p in self.params],
            [state[p]["exp_avg_sq"] for p in self.params],
            [state[p]["step"] for p in self.params],
        )

    def _workspace(self, batch: int, like: torch.Tensor) -> dict[str, torch.Tensor]:
        ws = self._workspaces.get(batch)
        if ws is not None:
            return ws
        hidden1, hidden2 = self.policy[0].out_features, self.policy[1].out_features
        n_actions, obs_dim = self.policy[-1].out_features, self.policy[0].in_features
        target_rows = 2 * batch if self.advantage_learning else batch

        def new(*shape: int) -> torch.Tensor:
            return torch.empty(shape, dtype=torch.float32, device=like.device)

        ws = {
            "x": new(2 * batch, obs_dim),
            "h1": new(2 * batch, hidden1),
            "h2": new(2 * batch, hidden2),
            "q": new(2 * batch, n_actions),
            # the target net's passes: over next_obs, or over [obs; next_obs] with advantage learning
            "t1": new(target_rows, hidden1),
            "t2": new(target_rows, hidden2),
            "tq": new(target_rows, n_actions),
            "dq": new(batch, n_actions),
            "dh2": new(batch, hidden2),
            "dh1": new(batch, hidden1),
            # the dueling head as one layer, for each net, and its gradient
            "head_w": new(n_actions, hidden2),
            "head_b": new(n_actions),
            "head_gw": new(n_actions, hidden2),
            "head_gb": new(n_actions),
            "row_mean": new(1, hidden2),
            "mean": new(1),
        }
        if self.encoder is not None:  # the target net's features, and the gradient of the policy net's
            ws["tx"], ws["dx"] = new(target_rows, obs_dim), new(batch, obs_dim)
        # the obs half and the next_obs half of each [obs; next_obs] buffer, and the transposes
        for name in ("x", "h1", "h2", "q"):
            ws[name + "_obs"], ws[name + "_next"] = ws[name][:batch], ws[name][batch:]
        for name in ("dq", "dh2", "dh1"):
            ws[name + "_t"] = ws[name].t()
        self._workspaces[batch] = ws
        return ws

    @torch.no_grad()
    def __call__(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        terminated: torch.Tensor,
        discounts: torch.Tensor,
        weights: torch.Tensor | None = None,
    ) -> float:
        """One step; with ``weights``, each transition's loss is scaled by its weight (the mean
        of ``w_i l_i``, as prioritized replay asks) and ``td_errors`` keeps ``Q(s, a) - target``."""
        b = obs.shape[0]
        ws = self._workspace(b, obs)
        # ---- forward: the policy net over [obs; next_obs] at once, the target net over next_obs
        w1t, w2t = self.policy_t[:2]
        b1, b2 = self.policy[0].bias, self.policy[1].bias
        if self.dueling:  # the two heads joined into one layer, from this step's weights
            w3, b3 = self._join_heads(self.policy, ws["head_w"], ws["head_b"], ws)
            w3t = w3.t()
        else:
            (w3, b3), w3t = (self.policy[2].weight, self.policy[2].bias), self.policy_t[2]
        x, h1, h2, q = ws["x"], ws["h1"], ws["h2"], ws["q"]
        if self.encoder is not None:  # the convolutions' features of [obs; next_obs]
            self.encoder.policy_features(obs, next_obs, out=x)
        else:
            d = obs.shape[1]
            ws["x_obs"][:, :d].copy_(obs)
            ws["x_next"][:, :d].copy_(next_obs)
        if self.features is not None:  # the features of [obs; next_obs], in one pass
            self.features.encode_into(x)
        torch.relu_(torch.addmm(b1, x, w1t, out=h1))
        torch.relu_(torch.addmm(b2, h1, w2t, out=h2))
        torch.addmm(b3, h2, w3t, out=q)
        taken = actions.unsqueeze(1)
        targets = self._targets(ws, b, taken, rewards, terminated, discounts)
        error = ws["q_obs"].gather(1, taken).squeeze(1).sub_(targets)
        if weights is not None:
            self.td_errors = error.clone()
        if self.loss == "mse":
            per_sample = error.square()
            loss = per_sample.mean() if weights is None else per_sample.mul_(weights).mean()
            d_error = error.mul_(2.0 / b)
        else:  # smooth_l1 with beta 1 (torch's default): quadratic inside |e| < 1, linear outside
            per_sample = torch.nn.functional.smooth_l1_loss(error, torch.zeros_like(error), reduction="none")
            loss = per_sample.mean() if weights is None else per_sample.mul_(weights).mean()
            d_error = error.clamp_(-1.0, 1.0).div_(b)
        if weights is not None:
            d_error.mul_(weights)
        # ---- backward through the three layers, on the obs half only
        dq, dh2, dh1 = ws["dq"], ws["dh2"], ws["dh1"]
        h1_obs, h2_obs = ws["h1_obs"], ws["h2_obs"]
        gw1, gb1, gw2, gb2 = self.body_grads[:4]
        gw3, gb3 = (ws["head_gw"], ws["head_gb"]) if self.dueling else self.body_grads[4:]
        w2 = self.policy[1].weight
        dq.zero_().scatter_(1, taken, d_error.unsqueeze(1))
        torch.mm(ws["dq_t"], h2_obs, out=gw3)
        torch.sum(dq, dim=0, out=gb3)
        if self.dueling:
            self._split_head_gradient(ws)
        torch.ops.aten.threshold_backward.grad_input(torch.mm(dq, w3, out=dh2), h2_obs, 0, grad_input=dh2)
        torch.mm(ws["dh2_t"], h1_obs, out=gw2)
        torch.sum(dh2, dim=0, out=gb2)
        torch.ops.aten.threshold_backward.grad_input(torch.mm(dh2, w2, out=dh1), h1_obs, 0, grad_input=dh1)
        torch.mm(ws["dh1_t"], ws["x_obs"], out=gw1)
        torch.sum(dh1, dim=0, out=gb1)
        if self.encoder is not None:  # on through the first layer to the convolutions
            self.encoder.backward(torch.mm(dh1, self.policy[0].weight, out=ws["dx"]), ws["x_obs"])
        self._adam_step()
        return float(loss)

    def _targets(
        self,
        ws: dict[str, torch.Tensor],
        b: int,
        taken: torch.Tensor,
        rewards: torch.Tensor,
        terminated: torch.Tensor,
        discounts: torch.Tensor,
    ) -> torch.Tensor:
        """The TD targets, after the policy net's forward pass over ``[obs; next_obs]`` in ``ws``:
        the target net runs over next_obs (and over obs too with advantage learning)."""
        v1t, v2t = self.target_t[:2]
        c1, c2 = self.target[0].bias, self.target[1].bias
        v3, c3 = self._target_head(ws)
        rows, t_in = (2 * b, ws["x"]) if self.advantage_learning else (b, ws["x_next"])
        if self.encoder is not None:  # the target net's own convolutions
            t_in = self.encoder.target_features(rows, ws["tx"][:rows])
        t1, t2, tq = ws["t1"][:rows], ws["t2"][:rows], ws["tq"][:rows]
        torch.relu_(torch.addmm(c1, t_in, v1t, out=t1))
        torch.relu_(torch.addmm(c2, t1, v2t, out=t2))
        torch.addmm(c3, t2, v3.t(), out=tq)
        tq_next = tq[rows - b :]
        # Double DQN: the policy net picks the next action, the target net values it
        if self.double:
            next_q = tq_next.gather(1, ws["q_next"].argmax(dim=1, keepdim=True)).squeeze(1)
        else:
            next_q = tq_next.amax(dim=1)
        targets = torch.addcmul(rewards, discounts.masked_fill(terminated.bool(), 0.0), next_q)
        if self.advantage_learning:  # less alpha times the target net's action gap at obs
            here = tq[:b]
            targets.sub_(here.amax(dim=1).sub_(here.gather(1, taken).squeeze(1)), alpha=self.advantage_learning)
        return targets

    def _join_heads(
        self, layers: list[nn.Linear], weight: torch.Tensor, bias: torch.Tensor, ws: dict[str, torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The dueling heads of ``layers`` as one output layer, written into ``weight``, ``bias``."""
        value, advantage = layers[2], layers[3]
        torch.mean(advantage.weight, dim=0, keepdim=True, out=ws["row_mean"])
        torch.sub(advantage.weight, ws["row_mean"], out=weight).add_(value.weight)
        torch.mean(advantage.bias, dim=0, keepdim=True, out=ws["mean"])
        torch.sub(advantage.bias, ws["mean"], out=bias).add_(value.bias)
        return weight, bias

    def _target_head(self, ws: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """The target net's output layer, joined again only after a sync changed its weights
        (``load_state_dict`` copies in place, which bumps each tensor's version counter)."""
        if not self.dueling:
            return self.target[2].weight, self.target[2].bias
        versions = tuple(p._version for m in self.target[2:] for p in (m.weight, m.bias))
        if versions != self._target_versions:
            self._join_heads(self.target, self._target_w, self._target_b, ws)
            self._target_versions = versions
        return self._target_w, self._target_b

    def _split_head_gradient(self, ws: dict[str, torch.Tensor]) -> None:
        """The joined head's gradient, back to the value and advantage heads."""
        gwv, gbv, gwa, gba = self.body_grads[4:]
        gw, gb = ws["head_gw"], ws["head_gb"]
        torch.sum(gw, dim=0, keepdim=True, out=gwv)
        torch.sum(gb, dim=0, keepdim=True, out=gbv)
        torch.mean(gw, dim=0, keepdim=True, out=ws["row_mean"])
        torch.sub(gw, ws["row_mean"], out=gwa)
        torch.mean(gb, dim=0, keepdim=True, out=ws["mean"])
        torch.sub(gb, ws["mean"], out=gba)

    def _adam_step(self) -> None:
        group: dict[str, Any] = self.optimizer.param_groups[0]
        exp_avgs, exp_avg_sqs, steps = self._moments
        beta1, beta2 = group["betas"]
        self._steps.add_(1)
        torch._fused_adam_(
            self.params,
            self.grads,
            exp_avgs,
            exp_avg_sqs,
            [],
            steps,
            amsgrad=False,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=0.0,
            eps=group["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )
