"""The hand-written SAC: its density, its target, its temperature, its determinism, and that it
learns a continuous action."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from shapesort.common.replay import Batch
from shapesort.sac.agent import HOLD_STEPS, SACAgent, soft_target
from shapesort.sac.networks import squashed_log_prob


def test_the_squashed_density_is_the_change_of_variables_of_the_gaussian():
    torch.manual_seed(0)
    mean, log_std = torch.randn(256, 2), torch.randn(256, 2).clamp(-2, 1)
    pre_tanh = mean + log_std.exp() * torch.randn(256, 2)
    reference = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()])
    expected = reference.log_prob(torch.tanh(pre_tanh).clamp(-1 + 1e-6, 1 - 1e-6)).sum(-1)
    ok = torch.tanh(pre_tanh).abs().max(-1).values < 0.999  # where float32's tanh is not yet 1
    assert torch.allclose(squashed_log_prob(pre_tanh, mean, log_std)[ok], expected[ok], atol=1e-3)
    # far out in the tail it stays finite where tanh rounds to 1
    assert torch.isfinite(squashed_log_prob(torch.tensor([[30.0]]), torch.zeros(1, 1), torch.zeros(1, 1))).all()


def test_the_soft_target_by_hand():
    target = soft_target(
        next_q1=torch.tensor([2.0, 5.0]), next_q2=torch.tensor([3.0, 4.0]), next_log_prob=torch.tensor([-1.0, 0.5]),
        rewards=torch.tensor([1.0, -1.0]), discounts=torch.tensor([0.9, 0.81]), terminal=torch.tensor([False, True]),
        alpha=0.2,
    )  # fmt: skip
    # 1 + 0.9 (min(2, 3) - 0.2 * -1) = 1 + 0.9 * 2.2; a terminal transition keeps its reward alone
    assert target.tolist() == pytest.approx([1 + 0.9 * 2.2, -1.0])


def _batch(n: int = 64, seed: int = 0) -> Batch:
    """Random transitions, as the replay buffer gives them."""
    g = torch.Generator().manual_seed(seed)
    obs, actions, rewards = (
        torch.randn(n, 3, generator=g),
        torch.rand(n, 2, generator=g) * 2 - 1,
        torch.randn(n, generator=g),
    )
    return Batch(obs, actions, rewards, obs.flip(0), torch.zeros(n), torch.full((n,), 0.9))


def test_the_temperature_falls_while_the_policy_is_more_random_than_its_target():
    agent = SACAgent(3, 2, hidden=32, initial_alpha=1.0, seed=0)
    # a fresh policy's entropy is far above -2 (the target for two action dimensions): alpha falls
    for _ in range(20):
        agent.update(_batch())
    assert agent.alpha < 1.0
    eager = SACAgent(3, 2, hidden=32, initial_alpha=1.0, target_entropy=50.0, seed=0)
    for _ in range(20):  # a target above any entropy it has: alpha rises
        eager.update(_batch())
    assert eager.alpha > 1.0


def test_the_target_critics_follow_by_polyak_steps():
    agent = SACAgent(3, 2, hidden=16, tau=0.25, seed=0)
    before = [p.clone() for p in agent.critic_target.parameters()]
    agent.update(_batch())
    for old, target, online in zip(before, agent.critic_target.parameters(), agent.critic.parameters()):
        assert torch.allclose(target, 0.75 * old + 0.25 * online, atol=1e-6)


def test_a_state_dict_resumes_the_same_updates_and_actions(tmp_path):
    a, b = SACAgent(3, 2, hidden=32, seed=1, target_entropy=-3.0), SACAgent(3, 2, hidden=32, seed=2)
    for _ in range(5):
        a.update(_batch())
    torch.save(a.state_dict(), tmp_path / "sac.pt")
    b.load_state_dict(torch.load(tmp_path / "sac.pt", weights_only=True))
    assert b.target_entropy == -3.0  # the target it was tuned to, whatever the new agent's
    for agent in (a, b):
        agent.update(_batch(seed=3))
    obs = np.random.default_rng(0).normal(size=(4, 3))
    assert np.array_equal(a.act(obs), b.act(obs)) and np.array_equal(a.act(obs, True), b.act(obs, True))
    assert SACAgent(3, 2, seed=7).act(obs, True).tolist() == SACAgent(3, 2, seed=7).act(obs, True).tolist()
    kept = a.state_dict()  # a snapshot: later updates leave it alone
    before = [t.clone() for t in kept["actor"].values()]
    a.update(_batch(seed=4))
    assert all(torch.equal(x, y) for x, y in zip(before, kept["actor"].values()))
    with pytest.raises(ValueError, match="1-D"):
        a.update(_batch()._replace(rewards=torch.zeros(64, 1)))
    with pytest.raises(ValueError, match="weights"):
        a.update(_batch(), torch.ones(64))


def _holds(actions: np.ndarray) -> list[int]:
    """The lengths of the runs of one repeated action in a sequence of actions."""
    changes = np.flatnonzero(np.any(actions[1:] != actions[:-1], axis=1)) + 1
    return np.diff(np.concatenate([[0], changes, [len(actions)]])).tolist()


def test_the_warm_up_holds_uniform_random_actions_for_zeta_drawn_steps_then_the_policy_acts():
    agent = SACAgent(3, 2, hidden=32, seed=0, random_steps=20_000)
    obs = np.random.default_rng(1).normal(size=(20_000, 3)).astype(np.float32)
    warm = np.stack([agent.act(o) for o in obs])
    assert agent.random_acted == 20_000 and np.all(np.abs(warm) <= 1.0)
    held = _holds(warm)[:-1]  # the last may have been cut short by the end of the warm-up
    assert max(held) <= HOLD_STEPS and 1 < np.mean(held) < 10
    # zeta(2) over 1..100: P(1) = 1 / sum(n^-2) = 0.61, P(2) = 0.15
    assert abs(held.count(1) / len(held) - 0.61) < 0.03 and abs(held.count(2) / len(held) - 0.15) < 0.03
    starts = warm[np.cumsum([0] + held[:-1])]  # one action per hold: uniform over the box
    assert abs(starts.mean()) < 0.05 and abs((starts**2).mean() - 1 / 3) < 0.03
    policy = np.stack([agent.act(o) for o in obs[:200]])  # past the warm-up: samples, never held
    assert max(_holds(policy)) == 1
    assert np.array_equal(agent.act(obs[:4], deterministic=True), agent.act(obs[:4], deterministic=True))


def test_end_holds_draws_the_rows_next_warm_up_action_fresh_and_leaves_the_others_held():
    agent = SACAgent(3, 2, hidden=32, seed=2, random_steps=10_000)
    obs = np.zeros((2, 3), dtype=np.float32)
    agent.end_holds(0)  # before any hold: nothing to end, and nothing breaks
    first = agent.act(obs)
    agent.hold_left[:] = 50  # both rows mid-hold
    agent.end_holds(1)
    agent.end_holds(7)  # a row the batch does not have
    second = agent.act(obs)
    assert np.array_equal(second[0], first[0]) and not np.array_equal(second[1], first[1])
    assert agent.hold_left.tolist()[0] == 49 and 0 <= agent.hold_left.tolist()[1] < HOLD_STEPS


def test_a_state_dict_taken_mid_hold_resumes_the_same_warm_up(tmp_path):
    a, b = SACAgent(3, 2, hidden=32, seed=5, random_steps=1000), SACAgent(3, 2, hidden=32, seed=6, random_steps=1000)
    obs = np.zeros((2, 3), dtype=np.float32)
    for _ in range(37):  # a batch of two rows: each keeps its own hold
        a.act(obs)
    torch.save(a.state_dict(), tmp_path / "sac.pt")
    b.load_state_dict(torch.load(tmp_path / "sac.pt", weights_only=True))
    rest_a = np.stack([a.act(obs) for _ in range(200)])
    rest_b = np.stack([b.act(obs) for _ in range(200)])
    assert np.array_equal(rest_a, rest_b) and a.random_acted == 2 * 237
    assert not np.array_equal(rest_a[:, 0], rest_a[:, 1])  # the rows hold different actions
    old = a.state_dict()
    for name in ("random_acted", "held", "hold_left"):  # a checkpoint from before the warm-up
        del old[name]
    c = SACAgent(3, 2, hidden=32, seed=5, random_steps=1000)
    c.load_state_dict(old)
    assert c.random_acted == 1000  # played as it was: no warm-up
    for bad in (7, torch.zeros(2, 3), torch.zeros(2)):  # a file's held actions that fit no agent here
        with pytest.raises(ValueError, match="held actions do not fit"):
            c.load_state_dict({**a.state_dict(), "held": bad})


def test_it_learns_the_best_action_of_a_continuous_bandit():
    """Reward -(a0 - 0.5)^2 - (a1 + 0.3)^2, one step per episode: the mean action must find (0.5, -0.3)."""
    agent = SACAgent(1, 2, hidden=32, lr=3e-3, initial_alpha=0.1, seed=0)
    obs = torch.ones(128, 1)
    for _ in range(400):
        actions = torch.as_tensor(agent.act(obs.numpy()))
        rewards = -((actions[:, 0] - 0.5) ** 2) - (actions[:, 1] + 0.3) ** 2
        agent.update(Batch(obs, actions, rewards, obs, torch.ones(128), torch.ones(128)))
    best = agent.act(np.ones((1, 1), dtype=np.float32), deterministic=True)[0]
    assert abs(best[0] - 0.5) < 0.1 and abs(best[1] + 0.3) < 0.1, best
    assert math.isfinite(agent.alpha) and agent.updates == 400
