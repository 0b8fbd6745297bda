"""The learner family: the sum tree and prioritized replay, the dueling head, and both inside
training runs (exact resume, fault fallback, n-step with trial cuts)."""

import numpy as np
import pytest
import torch
from test_manual_update import random_batch

from shapesort.agent import DoubleDQNAgent, QNetwork
from shapesort.common.features import mask_inputs
from shapesort.common.replay import NStepCollector
from shapesort.dqn.prioritized_replay import PrioritizedReplayBuffer, SumTree
from shapesort.evaluate import load_policy
from shapesort.files.checkpoint import read_checkpoint
from shapesort.files.segments import read_segment
from shapesort.train import train
from shapesort.training.config import TrainConfig
from test_resume import assert_same_run, straight_and_split


# ---------------------------------------------------------------- the sum tree
@pytest.mark.parametrize("capacity", [1, 5, 64, 1000])
def test_the_sum_tree_finds_the_leaf_of_every_prefix_sum(capacity):
    rng = np.random.default_rng(capacity)
    tree = SumTree(capacity)
    values = rng.random(capacity) * (rng.random(capacity) > 0.2)  # some zero leaves
    values[0] = max(values[0], 0.1)
    tree.set(np.arange(capacity), values)
    assert tree.total == pytest.approx(values.sum())
    prefix = rng.random(500) * values.sum()
    expected = np.searchsorted(np.cumsum(values), prefix, side="right")
    np.testing.assert_array_equal(tree.find(prefix), expected)


def test_priority_updates_refresh_every_ancestor_and_repeated_slots_take_the_last():
    tree = SumTree(8)
    tree.set(np.arange(8), np.ones(8))
    tree.set(np.array([3, 5, 3]), np.array([4.0, 0.0, 2.0]))
    assert tree.total == 8 - 1 - 1 + 2 + 0
    assert list(tree.get(np.array([3, 5]))) == [2.0, 0.0]
    tree.set_one(0, 5.0)
    assert tree.total == 12 and tree.nodes[2] == tree.nodes[4] + tree.nodes[5]


# ---------------------------------------------------------------- prioritized replay
def filled(capacity=8, alpha=1.0, **kw):
    buffer = PrioritizedReplayBuffer(capacity=capacity, obs_dim=2, seed=0, alpha=alpha, **kw)
    for i in range(capacity):
        buffer.add(np.full(2, i, np.float32), i % 3, float(i), np.zeros(2, np.float32), False, False, 0.9)
    return buffer


def test_a_sample_never_lands_on_an_empty_slot_while_the_buffer_fills(monkeypatch):
    # a prefix sum that rounds up to the tree's total descends to the last leaf; while the
    # buffer is not full that leaf is empty, and its priority 0 gives a weight of inf or nan
    buffer = PrioritizedReplayBuffer(capacity=8, obs_dim=2, seed=0)
    for i in range(3):
        buffer.add(np.full(2, i, np.float32), 0, 1.0, np.zeros(2, np.float32), False, False, 0.9)
    assert buffer.tree.find(np.array([buffer.tree.total]), buffer.size).tolist() == [2]

    class Top:  # every stratum's top: prefix sums at the total, the rounding's worst case
        def random(self, n):
            return np.ones(n)

    monkeypatch.setattr(buffer, "rng", Top())
    sample = buffer.sample_prioritized(4, beta=0.4)
    assert sample.indices.max() < 3 and torch.isfinite(sample.weights).all()


def test_sampling_frequencies_follow_the_priorities():
    """200k stratified draws over 8 slots with priorities 1..8 (alpha 0.6): each slot's count is
    within 5 binomial standard deviations of n P(i). A stratified sample varies less than
    independent draws, so the bound is loose on purpose; a sampler that ignores priorities, or
    applies alpha twice, misses it by far more (P(8) = 0.173 vs 0.125 uniform)."""
    buffer = filled(alpha=0.6, eps=1e-9)
    buffer.update_priorities(np.arange(8), np.arange(1.0, 9.0))
    counts = np.zeros(8)
    n = 0
    for _ in range(3125):
        idx = buffer.sample_prioritized(64, beta=0.4).indices
        np.add.at(counts, idx, 1)
        n += len(idx)
    p = np.arange(1.0, 9.0) ** 0.6
    p /= p.sum()
    assert np.all(np.abs(counts - n * p) < 5 * np.sqrt(n * p * (1 - p)))


def test_weights_correct_for_the_sampling_probability():
    buffer = filled(alpha=1.0, eps=1e-9)
    buffer.update_priorities(np.arange(8), np.arange(1.0, 9.0))
    sample = buffer.sample_prioritized(64, beta=1.0)
    probs = (sample.indices + 1) / 36.0
    expected = (8 * probs) ** -1.0
    np.testing.assert_allclose(sample.weights.numpy(), expected / expected.max(), rtol=1e-6)
    assert sample.weights.max() == 1.0
    # the batch is the sampled slots' transitions
    np.testing.assert_array_equal(sample.batch.obs[:, 0].numpy(), sample.indices)


def test_new_transitions_enter_at_the_largest_priority_and_overwrite_the_ring():
    buffer = filled(capacity=4, alpha=1.0, eps=0.0)
    buffer.update_priorities(np.array([0, 1, 2, 3]), np.array([0.5, 9.0, 0.5, 0.5]))
    buffer.add(np.zeros(2, np.float32), 0, 0.0, np.zeros(2, np.float32), False, False, 0.9)  # slot 0 again
    assert buffer.pos == 1 and len(buffer) == 4
    assert list(buffer.tree.get(np.arange(4))) == [9.0, 9.0, 0.5, 0.5]
    assert buffer.tree.total == 19.0


def test_the_buffer_state_round_trips_exactly():
    buffer = filled(capacity=16, alpha=0.6)
    buffer.update_priorities(np.arange(8), np.linspace(0.1, 3, 8))
    copy = PrioritizedReplayBuffer(capacity=16, obs_dim=2, seed=99, alpha=0.6)
    copy.load_state_dict(buffer.state_dict())
    a, b = buffer.sample_prioritized(32, 0.5), copy.sample_prioritized(32, 0.5)
    np.testing.assert_array_equal(a.indices, b.indices)
    assert torch.equal(a.weights, b.weights) and copy.max_priority == buffer.max_priority
    with pytest.raises(ValueError, match="no priorities"):
        copy.load_state_dict({k: v for k, v in buffer.state_dict().items() if k != "priorities"})


def test_n_step_returns_reach_a_prioritized_buffer_and_stop_at_trial_cuts():
    buffer = PrioritizedReplayBuffer(capacity=10, obs_dim=1, seed=0)
    collector = NStepCollector(buffer, n=3, gamma=0.5)
    obs = [np.array([i], np.float32) for i in range(6)]
    collector.add(obs[0], 0, 0.0, obs[1], False, False)
    collector.add(obs[1], 0, 0.0, obs[2], False, False)
    collector.add(obs[2], 2, 10.0, obs[3], True, False)  # a trial ends: no bootstrap past it
    assert len(buffer) == 3 and list(buffer.rewards[:3]) == [2.5, 5.0, 10.0]
    assert list(buffer.terminated[:3]) == [1.0, 1.0, 1.0]
    assert buffer.tree.total == pytest.approx(3 * buffer.max_priority**buffer.alpha)


# ---------------------------------------------------------------- weighted updates and the dueling head
@pytest.mark.parametrize("dueling", [False, True])
@pytest.mark.parametrize("loss", ["mse", "huber"])
def test_weighted_updates_match_autograd_and_report_td_errors(loss, dueling):
    torch.manual_seed(0)
    reference = DoubleDQNAgent(loss=loss, gamma=0.9, dueling=dueling, seed=0, autograd=True)
    manual = DoubleDQNAgent(loss=loss, gamma=0.9, dueling=dueling, seed=0)
    assert manual.manual_update is not None
    manual.policy_net.load_state_dict(reference.policy_net.state_dict())
    manual.target_net.load_state_dict(reference.target_net.state_dict())
    generator = torch.Generator().manual_seed(3)
    for _ in range(3):
        batch = random_batch(generator, 32)
        weights = torch.rand(32, generator=generator)
        assert manual.update(batch, weights) == pytest.approx(reference.update(batch, weights), rel=1e-5)
        np.testing.assert_allclose(manual.last_td_errors, reference.last_td_errors, rtol=1e-4, atol=1e-5)
        for a, b in zip(reference.policy_net.parameters(), manual.policy_net.parameters()):
            torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-5)
    # a weight of 0 leaves a transition out of the step altogether
    lone = DoubleDQNAgent(loss=loss, seed=1, autograd=True)
    before = [p.clone() for p in lone.policy_net.parameters()]
    lone.update(random_batch(generator, 4), torch.zeros(4))
    assert all(torch.equal(a, b) for a, b in zip(before, lone.policy_net.parameters()))


def test_the_dueling_head_joins_value_and_mean_subtracted_advantages():
    net = QNetwork(obs_dim=10, n_actions=3, hidden=16, dueling=True)
    obs = torch.rand(5, 10)
    h = net.net(obs)
    value, advantage = net.value(h), net.advantage(h)
    torch.testing.assert_close(net(obs), value + advantage - advantage.mean(dim=1, keepdim=True))
    torch.testing.assert_close(net(obs).mean(dim=1, keepdim=True), value)  # identifiable: mean Q is V
    assert net.architecture() == {"obs_dim": 10, "n_actions": 3, "hidden": 16, "dueling": 1}


def _through_the_modules(net: QNetwork, x: torch.Tensor) -> torch.Tensor:
    """``net``'s forward with each layer called as a module, as it ran before its forward
    called their ops directly."""
    h = x if net.features is None else net.features(x)
    if not net.dueling:
        return net.net(h)
    h = net.net(h)
    advantage = net.advantage(h)
    return net.value(h) + advantage - advantage.mean(dim=1, keepdim=True)


@pytest.mark.parametrize("dueling", [False, True])
@pytest.mark.parametrize("fourier", [0, 8])
def test_a_batch_of_greedy_actions_comes_from_the_nets_own_values_bit_for_bit(fourier, dueling):
    """QNetwork's forward calls its layers' ops without their modules: the same values, to the
    bit, before and after updates (the trial table, which decides when a run stops, reads them)."""
    agent = DoubleDQNAgent(fourier=fourier, fourier_inputs=(0, 9), dueling=dueling, seed=0)
    generator, rng = torch.Generator().manual_seed(0), np.random.default_rng(0)
    for round_ in range(3):
        for rows in (1, 16, 300):
            obs = rng.random((rows, 10)).astype(np.float32)
            with torch.no_grad():
                want = _through_the_modules(agent.policy_net, torch.from_numpy(obs))
                assert torch.equal(agent.policy_net(torch.from_numpy(obs)), want), (round_, rows)
            np.testing.assert_array_equal(agent.greedy_actions(obs), want.argmax(dim=1).numpy())
        np.testing.assert_array_equal(agent.greedy_actions(obs[0]), agent.greedy_actions(obs[:1]))
        for _ in range(20):
            agent.update(random_batch(generator, 64))


def test_a_dueling_agent_acts_greedily_through_numpy_as_through_torch():
    agent = DoubleDQNAgent(dueling=True, seed=0)
    assert agent.manual_update is not None  # the hand-derived update joins the two heads into one layer
    obs = np.random.default_rng(0).random((200, 10)).astype(np.float32)
    np.testing.assert_array_equal([agent.greedy_action(o) for o in obs], agent.greedy_actions(obs))


# ---------------------------------------------------------------- Fourier features of the inputs
def test_fourier_features_are_the_inputs_then_sines_then_cosines():
    from shapesort.common.features import FourierFeatures

    features = FourierFeatures(3, 2)
    obs = torch.tensor([[0.0, 0.25, 1.0]])
    out = features(obs)
    angles = torch.tensor([0.0, 0.0, 0.25, 0.5, 1.0, 2.0]) * torch.pi  # input-major: (x_i, k) in order
    torch.testing.assert_close(out, torch.cat([obs[0], angles.sin(), angles.cos()])[None])
    assert features.out_dim == 15 and not features.state_dict()  # fixed: nothing to learn or to save
    written = torch.full((4, 15), float("nan"))
    batch = torch.rand(4, 3)
    written[:, :3] = batch
    features.encode_into(written)  # the features of the observations already in the first columns
    assert torch.equal(written, features(batch))  # the hand-derived update's copy is the same bits
    np.testing.assert_allclose(features.encode_numpy(batch[0].numpy()), features(batch[:1])[0].numpy(), atol=1e-6)
    scalars = FourierFeatures(3, 2, inputs=[2, 0])  # a task's scalars only: the one-hots pass as they are
    assert scalars.inputs == (0, 2) and scalars.out_dim == 3 + 2 * 2 * 2
    angles = torch.tensor([0.0, 0.0, 1.0, 2.0]) * torch.pi
    torch.testing.assert_close(scalars(obs), torch.cat([obs[0], angles.sin(), angles.cos()])[None])
    written[:, :3] = batch
    scalars.encode_into(written[:, :11])
    assert torch.equal(written[:, :11], scalars(batch))
    with pytest.raises(ValueError, match="inputs: expected indices in 0..2"):
        FourierFeatures(3, 2, inputs=[3])


def test_numpy_encodings_of_one_observation_are_kept_read_only_and_bounded(monkeypatch):
    from shapesort.common import features as networks

    features = networks.FourierFeatures(3, 2, inputs=[2])
    rows = np.random.default_rng(0).random((5, 3)).astype(np.float32)
    first = features.encode_numpy(rows[0])
    assert features.encode_numpy(rows[0].copy()) is first and not first.flags.writeable
    monkeypatch.setattr(networks, "NUMPY_ENCODINGS_KEPT", 2)
    kept = [features.encode_numpy(row) for row in rows]
    assert len(features._np_encoded) == 2  # the rest are computed, not kept
    fresh = networks.FourierFeatures(3, 2, inputs=[2])
    for row, encoded in zip(rows, kept):
        np.testing.assert_array_equal(encoded, fresh.encode_numpy(row))
        np.testing.assert_allclose(encoded, fresh(torch.from_numpy(row)[None])[0].numpy(), atol=1e-6)


def test_a_fourier_agent_acts_alike_through_numpy_and_torch_and_rebuilds_from_its_architecture():
    from shapesort.dqn.networks import build_network

    agent = DoubleDQNAgent(obs_dim=18, fourier=4, fourier_inputs=(0, 17), dueling=True, seed=0)
    assert agent.manual_update is not None and agent.policy_net.net[0].in_features == 18 + 2 * 4 * 2
    obs = np.random.default_rng(0).random((300, 18)).astype(np.float32)
    through_torch = agent.greedy_actions(obs)
    np.testing.assert_array_equal([agent.greedy_action(o) for o in obs], through_torch)
    np.testing.assert_array_equal([agent.greedy_action(o) for o in obs], through_torch)  # the encodings kept
    arch = agent.policy_net.architecture()
    assert arch == {
        "obs_dim": 18,
        "n_actions": 3,
        "hidden": 256,
        "dueling": 1,
        "fourier": 4,
        "fourier_inputs": 1 | 1 << 17,
    }
    rebuilt = build_network(arch)
    rebuilt.load_state_dict(agent.policy_net.state_dict())
    x = torch.from_numpy(obs)
    assert torch.equal(rebuilt(x), agent.policy_net(x))
    assert "fourier" not in QNetwork(10).architecture()  # a model file without it reads as before


# ---------------------------------------------------------------- inside training runs
@pytest.mark.parametrize(
    "learner", [{"per": True}, {"dueling": True}, {"per": True, "dueling": True, "n_step": 3}, {"fourier": 4}], ids=str
)
def test_a_resumed_run_of_each_learner_matches_an_uninterrupted_one(tmp_path, tiny, learner):
    straight, split = straight_and_split(tmp_path, tiny, 3, 6, **learner)
    assert_same_run(straight, split)
    state = read_checkpoint(split / "checkpoint.pt")
    assert ("priorities" in state.buffer) == bool(learner.get("per"))
    policy, model = load_policy(split / "model.pt")
    assert bool(model.architecture.get("dueling")) == bool(learner.get("dueling"))
    assert model.architecture["fourier"] == learner.get("fourier", TrainConfig().fourier_frequencies) == 4
    assert mask_inputs(model.architecture["fourier_inputs"]) == (0, 9)  # v0's scalars: the stage and x


def test_a_truncated_prioritized_checkpoint_falls_back_to_the_previous_one(tmp_path, tiny):
    said = []
    train(tiny(tmp_path, episodes=3, per=True), log=said.append)
    data = (tmp_path / "checkpoint.pt").read_bytes()
    (tmp_path / "checkpoint.pt").write_bytes(data[: len(data) // 2])
    result = train(tiny(tmp_path, episodes=4, per=True), log=said.append)
    assert result.finished and result.episodes == 4
    assert any("previous checkpoint" in line for line in said)
    assert "priorities" in read_checkpoint(tmp_path / "checkpoint.pt").buffer


# ---------------------------------------------------------------- the CNN for pixel observations
PIXELS = "shapesort/ShapeSortPixels-v0"


def test_frames_stay_uint8_in_the_buffer_and_the_cnn_scales_them():
    from shapesort.common.replay import ReplayBuffer
    from shapesort.dqn.networks import ConvQNetwork

    buffer = ReplayBuffer(capacity=8, obs_shape=(64, 64, 3), seed=0)
    frame = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    buffer.add(frame, 1, 0.0, frame, False, False, 0.9)
    batch = buffer.sample(4)
    assert batch.obs.dtype == torch.uint8 and batch.obs.shape == (4, 64, 64, 3)
    assert buffer.obs.nbytes + buffer.next_obs.nbytes == 8 * 2 * 64 * 64 * 3  # 24,576 bytes a transition
    net = ConvQNetwork(64, 64, 3)
    as_float = torch.from_numpy(frame[None].astype(np.float32))  # 0..255 as floats, as the ONNX graph takes
    kept = as_float.clone()
    assert torch.equal(net(batch.obs[:1]), net(as_float))  # the same values, whatever the dtype
    assert torch.equal(as_float, kept)  # the in-place scaling works on a copy, never the input
    assert not torch.equal(net(as_float), net(as_float / 255.0))  # the network does the scaling


def test_a_pixel_run_trains_a_cnn_resumes_exactly_and_evaluates(tmp_path, tiny):
    kw = {"env": PIXELS, "trials": 1, "batch_size": 8, "learning_starts": 8, "buffer_size": 200}
    straight, split = straight_and_split(tmp_path, tiny, 2, 4, **kw)
    assert_same_run(straight, split)
    policy, model = load_policy(split / "model.pt")
    assert model.architecture["height"] == 64 and model.architecture["channels"] == 3
    assert model.architecture["frame_encoder"] == 2  # the default, sprite
    assert "fourier" not in model.architecture  # the default's Fourier features are for vectors
    from shapesort.evaluate import evaluate

    metrics = evaluate(policy, env_id=PIXELS, episodes=2, max_trials=1)
    assert metrics.episodes == 2 and -20 <= metrics.mean_return <= 30
    state = read_checkpoint(split / "checkpoint.pt")
    assert tuple(state.buffer["obs_shape"]) == (64, 64, 3)
    rows = read_segment(split / "buffer", state.buffer["segments"][-1])  # frames are kept as bytes
    assert rows["obs"].dtype == np.uint8 and rows["obs"].shape[1:] == (64, 64, 3)


@pytest.mark.parametrize("encoder", ["sprite", "patch", "atari"])
def test_each_frame_encoder_round_trips_through_its_architecture(encoder):
    from shapesort.dqn.networks import ConvQNetwork, build_network

    net = ConvQNetwork(64, 64, 3, encoder=encoder)
    rebuilt = build_network(net.architecture())
    assert rebuilt.encoder_name == encoder
    rebuilt.load_state_dict(net.state_dict())  # the same layers, every weight in place
    frame = torch.randint(0, 256, (2, 64, 64, 3), dtype=torch.uint8)
    assert torch.equal(rebuilt(frame), net(frame))
    convs = [m for m in net.encoder if isinstance(m, torch.nn.Conv2d)]
    kernels = {"sprite": [(4, 8), (3, 8)], "patch": [(4, 16), (3, 16)], "atari": [(8, 16), (4, 32), (3, 32)]}
    assert [(c.kernel_size[0], c.out_channels) for c in convs] == kernels[encoder]


def test_a_frame_architecture_from_before_the_choice_is_the_atari_encoder_and_a_bad_code_is_refused():
    from shapesort.dqn.networks import ConvQNetwork, build_network

    old = {k: v for k, v in ConvQNetwork(64, 64, 3, encoder="atari").architecture().items()}
    assert "frame_encoder" not in old  # what files written before the choice hold
    assert build_network(old).encoder_name == "atari"
    with pytest.raises(ValueError, match="frame_encoder must be 0..2, got 5"):
        build_network({**old, "frame_encoder": 5})


def test_the_frame_encoder_reaches_a_pixel_run_and_a_run_from_before_it_keeps_the_atari_one(tmp_path, tiny):
    from shapesort.errors import ConfigError
    from shapesort.train import resumed_config

    kw = {"env": PIXELS, "trials": 1, "batch_size": 8, "learning_starts": 8, "buffer_size": 200, "episodes": 1}
    train(tiny(tmp_path / "atari", frame_encoder="atari", **kw))
    _, model = load_policy(tmp_path / "atari" / "model.pt")
    assert "frame_encoder" not in model.architecture  # atari: written as files before the choice
    saved = TrainConfig(env=PIXELS).to_dict()
    del saved["frame_encoder"]
    assert resumed_config(saved, TrainConfig(env=PIXELS), explicit=set()).frame_encoder == "atari"
    with pytest.raises(ConfigError, match="--frame-encoder atari: frames' alone"):
        TrainConfig(frame_encoder="atari")


# ---------------------------------------------------------------- the learning-rate schedule
def test_the_learning_rate_anneals_linearly_to_its_end_factor_and_then_holds():
    config = TrainConfig(lr=2e-3, lr_end_factor=0.1, lr_decay_steps=1000, lr_tail_factor=1.0)
    assert [config.learning_rate(t) for t in (0, 500, 1000, 5000)] == pytest.approx([2e-3, 1.1e-3, 2e-4, 2e-4])
    # the tail anneals on from the first anneal's end, by its own factor and steps, then holds
    tail = TrainConfig(lr=2e-3, lr_end_factor=0.1, lr_decay_steps=1000, lr_tail_factor=0.1, lr_tail_steps=2000)
    times = (0, 500, 1000, 2000, 3000, 9000)
    assert [tail.learning_rate(t) for t in times] == pytest.approx([2e-3, 1.1e-3, 2e-4, 1.1e-4, 2e-5, 2e-5])
    # up to the end of the first anneal the tail changes nothing, bit for bit
    default = TrainConfig()
    assert default.lr_tail_factor == 0.1 and default.lr_decay_steps == 150_000
    no_tail = TrainConfig(lr_tail_factor=1.0)
    assert all(default.learning_rate(t) == no_tail.learning_rate(t) for t in range(0, 150_001, 997))
    assert default.learning_rate(300_000) == pytest.approx(no_tail.learning_rate(300_000) / 10)
    assert TrainConfig(lr=2e-3, lr_end_factor=1.0).learning_rate(10**9) == 2e-3  # a factor of 1: constant
    assert TrainConfig.from_preset("paper").learning_rate(10**9) == 1e-3  # the paper's lr is constant


@pytest.mark.parametrize("autograd", [False, True], ids=["hand-derived", "autograd"])
def test_an_annealed_run_steps_with_the_scheduled_rate_and_resumes_exactly(tmp_path, tiny, monkeypatch, autograd):
    import shapesort.training.run as run_mod

    if autograd:  # the autograd path, as for networks the hand-derived update does not cover
        monkeypatch.setattr(run_mod.DoubleDQNAgent, "__init__", _forcing_autograd(run_mod.DoubleDQNAgent.__init__))
    # the first anneal over 200 env steps, and its tail at once after them
    kw = {"lr_end_factor": 0.25, "lr_decay_steps": 200, "lr_tail_factor": 0.5, "lr_tail_steps": 1}
    straight, split = straight_and_split(tmp_path, tiny, 3, 6, **kw)
    assert_same_run(straight, split)
    state = read_checkpoint(split / "checkpoint.pt")
    config = TrainConfig(**state.config)
    assert state.agent["optimizer"]["param_groups"][0]["lr"] == config.learning_rate(state.env_steps)
    assert state.env_steps > 201 and config.learning_rate(state.env_steps) == pytest.approx(0.125 * config.lr)
    # the rate reaches the weights: the same run at a constant rate ends elsewhere
    constant = tmp_path / "constant"
    train(tiny(constant, episodes=6, lr_end_factor=1.0))
    weights = read_checkpoint(constant / "checkpoint.pt").agent["policy_net"]
    assert any(not torch.equal(w, state.agent["policy_net"][k]) for k, w in weights.items())


def _forcing_autograd(init):
    def wrapped(self, *args, **kwargs):
        init(self, *args, **{**kwargs, "autograd": True})

    return wrapped
