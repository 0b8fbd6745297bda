"""The hand-derived Double DQN update: autograd's gradients, Adam's state, exact resume."""

import copy

import numpy as np
import pytest
import torch
from torch import nn

from shapesort.agent import DoubleDQNAgent, QNetwork
from shapesort.common.replay import Batch
from shapesort.dqn.manual_encoder import EncoderPasses, input_gradient, scatters_input_gradient
from shapesort.dqn.manual_update import ManualUpdate, supports
from shapesort.dqn.networks import FRAME_ENCODERS, architecture, build_network, frame_encoder


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread, as the trainer runs: a matrix product's rounding depends on how its
    threads split it (on a busy machine the math library may use fewer), and Adam's first steps
    turn the rounding of a near-zero gradient into a weight step of up to the learning rate."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def random_batch(generator: torch.Generator, size: int) -> Batch:
    return Batch(
        obs=torch.rand(size, 10, generator=generator),
        actions=torch.randint(0, 3, (size,), generator=generator),
        rewards=torch.randn(size, generator=generator) * 10,
        next_obs=torch.rand(size, 10, generator=generator),
        terminated=(torch.rand(size, generator=generator) < 0.3).float(),
        discounts=torch.full((size,), 0.9) ** torch.randint(1, 4, (size,), generator=generator),
    )


def twin_agents(
    loss: str,
    hidden: int = 256,
    dueling: bool = False,
    fourier: int = 0,
    double: bool = True,
    advantage_learning: float = 0.0,
) -> tuple[DoubleDQNAgent, DoubleDQNAgent]:
    """An autograd agent and a manual-update agent with the same nets (the target net apart)."""
    torch.manual_seed(0)
    # with Fourier features, of two inputs as the trainer encodes a task's scalars
    nets = {"hidden": hidden, "dueling": dueling, "fourier": fourier, "fourier_inputs": (0, 9) if fourier else None}
    learner = {"loss": loss, "gamma": 0.9, "double": double, "advantage_learning": advantage_learning}
    reference = DoubleDQNAgent(**learner, **nets, seed=0, autograd=True)
    with torch.no_grad():
        for p in reference.target_net.parameters():
            p.add_(torch.randn_like(p) * 0.05)
    manual = DoubleDQNAgent(**learner, **nets, seed=0)
    manual.policy_net.load_state_dict(reference.policy_net.state_dict())
    manual.target_net.load_state_dict(reference.target_net.state_dict())
    return reference, manual


@pytest.mark.parametrize("loss", ["mse", "huber"])
@pytest.mark.parametrize("dueling", [False, True])
@pytest.mark.parametrize(
    "size, hidden, fourier",
    [(64, 256, 0), (16, 256, 0), (7, 256, 0), (64, 512, 0), (16, 40, 0), (64, 256, 4), (7, 40, 1)],
)
def test_gradients_and_losses_match_autograd_on_random_batches(loss, size, hidden, dueling, fourier):
    reference, manual = twin_agents(loss, hidden, dueling, fourier)
    assert reference.manual_update is None and manual.manual_update is not None
    generator = torch.Generator().manual_seed(size)
    for _ in range(4):
        batch = random_batch(generator, size)
        expected = reference.update(batch)
        got = manual.update(batch)
        assert got == pytest.approx(expected, rel=1e-5, abs=1e-6)
        for param, grad in zip(reference.policy_net.parameters(), manual.manual_update.grads):
            torch.testing.assert_close(grad, param.grad, rtol=1e-4, atol=1e-6)
        # the same Adam step on the same gradients: the weights stay together
        for a, b in zip(reference.policy_net.parameters(), manual.policy_net.parameters()):
            torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-5)
    assert manual.updates == reference.updates == 4


@pytest.mark.parametrize("dueling", [False, True])
def test_dqns_target_matches_autograd_and_differs_from_double_dqns(dueling):
    (reference, manual), (double, _) = (
        twin_agents("mse", dueling=dueling, double=False),
        twin_agents("mse", dueling=dueling),
    )
    generator = torch.Generator().manual_seed(3)
    batch = random_batch(generator, 64)
    assert not torch.allclose(reference.td_targets(batch), double.td_targets(batch))  # the max differs
    assert manual.update(batch) == pytest.approx(reference.update(batch), rel=1e-5)
    for param, grad in zip(reference.policy_net.parameters(), manual.manual_update.grads):
        torch.testing.assert_close(grad, param.grad, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("dueling", [False, True])
@pytest.mark.parametrize("double", [False, True])
def test_advantage_learnings_targets_lose_alpha_times_the_action_gap_and_both_paths_agree(dueling, double):
    (reference, manual), (plain, _) = (
        twin_agents("mse", dueling=dueling, double=double, advantage_learning=0.9),
        twin_agents("mse", dueling=dueling, double=double),
    )
    generator = torch.Generator().manual_seed(5)
    batch = random_batch(generator, 64)
    with torch.no_grad():
        here = reference.target_net(batch.obs)
    gap = here.max(dim=1).values - here.gather(1, batch.actions.unsqueeze(1)).squeeze(1)
    assert (gap > 0).sum() > 32  # most taken actions are not the target net's best
    torch.testing.assert_close(reference.td_targets(batch), plain.td_targets(batch) - 0.9 * gap)
    for _ in range(3):
        assert manual.update(batch) == pytest.approx(reference.update(batch), rel=1e-5)
        for param, grad in zip(reference.policy_net.parameters(), manual.manual_update.grads):
            torch.testing.assert_close(grad, param.grad, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("alpha", [-0.1, 1.0, float("nan")])
def test_advantage_learnings_alpha_outside_0_to_1_is_refused(alpha):
    with pytest.raises(ValueError, match="advantage_learning must be in"):
        DoubleDQNAgent(advantage_learning=alpha)


def test_the_optimizer_state_is_adams_own_and_loads_either_way():
    reference, manual = twin_agents("mse")
    generator = torch.Generator().manual_seed(1)
    for _ in range(3):
        batch = random_batch(generator, 32)
        reference.update(batch)
        manual.update(batch)
    ours, theirs = manual.optimizer.state_dict(), reference.optimizer.state_dict()
    assert ours["param_groups"] == theirs["param_groups"]
    for i, state in theirs["state"].items():
        assert set(ours["state"][i]) == set(state) and float(ours["state"][i]["step"]) == 3.0
        torch.testing.assert_close(ours["state"][i]["exp_avg"], state["exp_avg"], rtol=1e-4, atol=1e-7)
    # an autograd agent continues from the manual agent's state, and the other way round
    other = DoubleDQNAgent(gamma=0.9, seed=0, autograd=True)
    other.load_state_dict(manual.state_dict())
    back = DoubleDQNAgent(gamma=0.9, seed=0)
    back.load_state_dict(reference.state_dict())
    batch = random_batch(generator, 32)
    assert other.update(batch) == pytest.approx(back.update(batch), rel=1e-3)


def test_a_restored_agent_continues_bit_for_bit():
    torch.manual_seed(3)
    agent = DoubleDQNAgent(gamma=0.9, seed=0)
    generator = torch.Generator().manual_seed(2)
    batches = [random_batch(generator, 64) for _ in range(6)]
    for batch in batches[:3]:
        agent.update(batch)
    saved = copy.deepcopy(agent.state_dict())
    restored = DoubleDQNAgent(gamma=0.9, seed=1)
    restored.load_state_dict(saved)
    for batch in batches[3:]:
        assert agent.update(batch) == restored.update(batch)
    for a, b in zip(agent.policy_net.parameters(), restored.policy_net.parameters()):
        assert torch.equal(a, b)
    for state in (agent.optimizer.state_dict(), restored.optimizer.state_dict()):
        assert all(float(s["step"]) == 6.0 for s in state["state"].values())


def test_the_path_is_chosen_automatically():
    assert DoubleDQNAgent().manual_update is not None
    assert DoubleDQNAgent(autograd=True).manual_update is None
    assert DoubleDQNAgent(grad_clip=1.0).manual_update is None  # clipping: autograd
    net = QNetwork()
    adam = torch.optim.Adam(net.parameters(), fused=True)
    assert supports(net, adam, None)
    assert not supports(net, torch.optim.SGD(net.parameters(), lr=0.1), None)
    assert not supports(net, torch.optim.Adam(net.parameters(), fused=True, weight_decay=0.1), None)
    deeper = QNetwork()
    deeper.net = nn.Sequential(*deeper.net, nn.ReLU(), nn.Linear(3, 3))  # another shape: autograd
    assert not supports(deeper, torch.optim.Adam(deeper.parameters(), fused=True), None)
    assert DoubleDQNAgent(dueling=True).manual_update is not None  # the dueling head too
    assert DoubleDQNAgent(dueling=True, autograd=True).manual_update is None


def test_target_net_syncs_are_seen_by_the_manual_update():
    agent = DoubleDQNAgent(gamma=0.9, seed=0)
    batch = random_batch(torch.Generator().manual_seed(5), 64)
    with torch.no_grad():
        for p in agent.policy_net.parameters():
            p.add_(0.1)
    agent.sync_target()  # load_state_dict copies in place: the update's cached views stay valid
    assert isinstance(agent.manual_update, ManualUpdate)
    for m, t in zip(agent.manual_update.target, agent.target_net.net[::2]):
        assert m.weight.data_ptr() == t.weight.data_ptr()
    expected = DoubleDQNAgent(gamma=0.9, seed=0, autograd=True)
    expected.policy_net.load_state_dict(agent.policy_net.state_dict())
    expected.target_net.load_state_dict(agent.target_net.state_dict())
    assert agent.update(batch) == pytest.approx(expected.update(batch), rel=1e-5)


def test_a_dueling_target_head_is_joined_again_after_each_sync():
    agent = DoubleDQNAgent(gamma=0.9, dueling=True, seed=0)
    expected = DoubleDQNAgent(gamma=0.9, dueling=True, seed=0, autograd=True)
    generator = torch.Generator().manual_seed(6)
    for step in range(3):
        expected.policy_net.load_state_dict(agent.policy_net.state_dict())
        expected.target_net.load_state_dict(agent.target_net.state_dict())
        batch = random_batch(generator, 32)
        assert agent.update(batch) == pytest.approx(expected.update(batch), rel=1e-5)
        with torch.no_grad():  # move the policy away from the target, then sync the target to it
            for p in agent.policy_net.parameters():
                p.add_(0.05 * (step + 1))
        agent.sync_target()


FRAME = (64, 64, 3)


def random_frame_batch(generator: torch.Generator, size: int) -> Batch:
    """Frames as the buffer keeps them, uint8, with the rest of ``random_batch``."""
    batch = random_batch(generator, size)

    def frames() -> torch.Tensor:
        return torch.randint(0, 256, (size, *FRAME), generator=generator, dtype=torch.uint8)

    return batch._replace(obs=frames(), next_obs=frames())


@pytest.mark.parametrize("encoder", ["sprite", "patch", "atari"])
@pytest.mark.parametrize(
    "learner", [{"loss": "mse"}, {"loss": "huber", "dueling": True}, {"loss": "mse", "advantage_learning": 0.5}],
    ids=["mse", "huber-dueling", "advantage-learning"],
)  # fmt: skip
def test_a_cnns_gradients_and_losses_match_autograd(encoder, learner):
    torch.manual_seed(0)
    kwargs = {"obs_shape": FRAME, "frame_encoder": encoder, "gamma": 0.9, "seed": 0, **learner}
    reference = DoubleDQNAgent(**kwargs, autograd=True)
    with torch.no_grad():
        for p in reference.target_net.parameters():
            p.add_(torch.randn_like(p) * 0.05)
    manual = DoubleDQNAgent(**kwargs)
    assert reference.manual_update is None and manual.manual_update is not None
    manual.policy_net.load_state_dict(reference.policy_net.state_dict())
    manual.target_net.load_state_dict(reference.target_net.state_dict())
    generator = torch.Generator().manual_seed(7)
    # Adam's step is lr * m / (sqrt(v) + eps): about lr * sign(g) for any gradient well above
    # eps. So where a gradient is within rounding of zero but not exactly zero in both (the
    # frame's scaling sits in the first layer's weights here, which rounds the features
    # differently), the two steps may differ by up to lr. Those few weights are held to that
    # bound; all the others match closely.
    settled = {name: torch.ones_like(p, dtype=torch.bool) for name, p in reference.policy_net.named_parameters()}
    for step in range(3):
        batch = random_frame_batch(generator, 12)
        # prioritized replay's weights on the last step: each transition's loss scaled
        weights = torch.rand(12, generator=generator) + 0.5 if step == 2 else None
        assert manual.update(batch, weights) == pytest.approx(reference.update(batch, weights), rel=1e-5)
        named = list(reference.policy_net.named_parameters())
        assert len(named) == len(manual.manual_update.grads)
        assert any(name.startswith("encoder.") for name, _ in named)  # the convolutions are trained too
        for (name, param), grad in zip(named, manual.manual_update.grads):
            torch.testing.assert_close(grad, param.grad, rtol=1e-4, atol=1e-6, msg=name)
            near_zero = torch.minimum(grad.abs(), param.grad.abs()) <= 1e-6  # the atol above
            settled[name] &= ~near_zero | (grad == param.grad)
        for (name, a), b in zip(named, manual.policy_net.parameters()):
            torch.testing.assert_close(b[settled[name]], a[settled[name]], rtol=1e-4, atol=1e-5, msg=name)
            assert (b - a).abs().max() <= 1e-3 * (step + 1), name  # lr, each step
        # a few in each tensor: most gradients are far from zero, or exactly zero in both (a unit
        # the batch leaves dark); measured, at most about 7% of one (the atari encoder's second layer)
        for name, held in settled.items():
            assert int((~held).sum()) <= 0.1 * held.numel(), name
    np.testing.assert_allclose(manual.last_td_errors, reference.last_td_errors, rtol=1e-4, atol=1e-5)


def test_a_cnn_agent_takes_the_hand_derived_update_and_other_encoders_autograd():
    assert DoubleDQNAgent(obs_shape=FRAME).manual_update is not None
    assert DoubleDQNAgent(obs_shape=FRAME, autograd=True).manual_update is None
    net = build_network(architecture(obs_shape=FRAME))
    assert supports(net, torch.optim.Adam(net.parameters(), fused=True), None)
    padded = build_network(architecture(obs_shape=FRAME))
    padded.encoder[0] = nn.Conv2d(3, 8, 4, stride=4, padding=1)  # another convolution: autograd
    assert not supports(padded, torch.optim.Adam(padded.parameters(), fused=True), None)
    pooled = build_network(architecture(obs_shape=FRAME))
    pooled.encoder = nn.Sequential(*pooled.encoder[:-1], nn.MaxPool2d(2), nn.Flatten())
    assert not supports(pooled, torch.optim.Adam(pooled.parameters(), fused=True), None)


def test_a_restored_cnn_agent_continues_bit_for_bit():
    torch.manual_seed(4)
    agent = DoubleDQNAgent(obs_shape=FRAME, gamma=0.9, seed=0)
    generator = torch.Generator().manual_seed(8)
    batches = [random_frame_batch(generator, 8) for _ in range(4)]
    for batch in batches[:2]:
        agent.update(batch)
    restored = DoubleDQNAgent(obs_shape=FRAME, gamma=0.9, seed=1)
    restored.load_state_dict(copy.deepcopy(agent.state_dict()))
    for batch in batches[2:]:
        assert agent.update(batch) == restored.update(batch)
    for a, b in zip(agent.policy_net.parameters(), restored.policy_net.parameters()):
        assert torch.equal(a, b)


@pytest.mark.parametrize(
    ("channels", "filters", "kernel", "stride", "size"),
    [(8, 8, 3, 2, (16, 16)), (16, 16, 3, 2, (16, 16)), (16, 32, 4, 2, (15, 15)), (32, 32, 3, 1, (6, 6)),
     (3, 4, 2, 4, (9, 9)), (2, 3, 5, 2, (12, 12)), (4, 5, 3, 2, (11, 8))],
    ids=["sprite-second", "patch-second", "atari-second", "atari-third", "kernel-below-stride", "kernel-5-stride-2",
         "not-square"],
)  # fmt: skip
def test_the_scattered_input_gradient_is_convolution_backwards(channels, filters, kernel, stride, size):
    generator = torch.Generator().manual_seed(channels + kernel)
    below = torch.rand(5, channels, *size, generator=generator)
    weight = torch.randn(filters, channels, kernel, kernel, generator=generator)
    dz = torch.randn_like(torch.nn.functional.conv2d(below, weight, stride=stride))
    expected = torch.ops.aten.convolution_backward(
        dz, below, weight, None, [stride, stride], [0, 0], [1, 1], False, [0, 0], 1, [True, False, False]
    )[0]  # fmt: skip
    got = input_gradient(dz, weight, stride, *size)
    assert got.shape == expected.shape
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5)


def test_only_the_sprite_encoders_second_layer_scatters_its_input_gradient():
    chosen = {name: [scatters_input_gradient(m) for m in frame_encoder(name, 3) if isinstance(m, nn.Conv2d)]
              for name in FRAME_ENCODERS}  # fmt: skip
    assert chosen == {"atari": [False, False, False], "patch": [False, False], "sprite": [False, True]}


@pytest.mark.parametrize("encoder", FRAME_ENCODERS)
def test_the_convolutions_passes_make_every_tensor_on_the_networks_device(encoder):
    """No GPU here: on torch's meta device (shapes, no data) any tensor made on the CPU by
    default, beside the networks' own, stops a pass with a device error, as it would on CUDA."""
    with torch.device("meta"):
        policy, target = (build_network(architecture(obs_shape=FRAME, frame_encoder=encoder)) for _ in range(2))
    passes = EncoderPasses(policy, target)
    features = policy.body.net[0].in_features
    frames = torch.empty((4, *FRAME), dtype=torch.uint8, device="meta")
    x = torch.empty(8, features, device="meta")
    with torch.no_grad():
        passes.policy_features(frames, frames, out=x)
        passes.target_features(8, torch.empty(8, features, device="meta"))  # over obs too, as advantage learning asks
        passes.backward(torch.empty(4, features, device="meta"), x[:4])
    assert all(grad.device.type == "meta" for grad in passes.grads)


@pytest.mark.parametrize("learner", [{}, {"dueling": True, "advantage_learning": 0.5}], ids=["default", "dueling-al"])
@pytest.mark.parametrize("obs_shape", [FRAME, (10,)], ids=["frames", "vectors"])
def test_a_whole_update_runs_on_the_networks_device(obs_shape, learner):
    """The MLP's passes, the convolutions' and the Adam step, on the meta device: the step runs
    to its end, where reading the loss as a number is the one thing a meta tensor refuses."""
    agent = DoubleDQNAgent(obs_shape=obs_shape, device="meta", **learner)
    assert agent.manual_update is not None
    dtype = torch.uint8 if len(obs_shape) == 3 else torch.float32
    obs = torch.empty((4, *obs_shape), dtype=dtype, device="meta")
    actions = torch.zeros(4, dtype=torch.int64, device="meta")
    rewards, terminated, discounts = (torch.empty(4, device="meta") for _ in range(3))
    with pytest.raises(RuntimeError, match=r"item\(\) cannot be called on meta tensors"):
        agent.manual_update(obs, actions, rewards, obs, terminated, discounts)
    assert agent.manual_update._steps.device.type == "meta"
