import numpy as np
import pytest
import torch

from conftest import modules_loaded_by
from shapesort.agent import DoubleDQNAgent, QNetwork, resolve_device
from shapesort.common.replay import Batch, NStepCollector, ReplayBuffer


def test_qnetwork_is_the_papers_mlp():
    net = QNetwork()
    shapes = [tuple(p.shape) for p in net.parameters()]
    assert shapes == [(256, 10), (256,), (256, 256), (256,), (3, 256), (3,)]
    assert net(torch.zeros(5, 10)).shape == (5, 3)
    assert sum(isinstance(m, torch.nn.ReLU) for m in net.modules()) == 2


def test_buffer_wraps_around_and_keeps_terminated_apart_from_truncated():
    buf = ReplayBuffer(capacity=5, obs_dim=2, seed=0)
    for i in range(7):
        buf.add([i, i], i % 3, float(i), [i + 1, i + 1], terminated=i == 5, truncated=i == 6, discount=0.9)
    assert len(buf) == 5 and buf.pos == 2
    # slots 0 and 1 were overwritten by transitions 5 and 6
    assert buf.rewards.tolist() == [5, 6, 2, 3, 4]
    assert buf.obs[:, 0].tolist() == [5, 6, 2, 3, 4]
    assert buf.next_obs[0].tolist() == [6, 6]
    assert buf.terminated.tolist() == [1, 0, 0, 0, 0]
    assert buf.truncated.tolist() == [0, 1, 0, 0, 0]
    assert buf.obs.dtype == np.float32 and buf.actions.dtype == np.int64


def test_buffer_samples_reproducibly_from_its_own_generator():
    def draw(seed):
        buf = ReplayBuffer(capacity=100, obs_dim=1, seed=seed)
        for i in range(100):
            buf.add([i], 0, i, [i], False, False, 0.9)
        np.random.seed(123)  # the global generator must not matter
        return buf.sample(8).rewards.tolist()

    assert draw(1) == draw(1)
    assert draw(1) != draw(2)
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(capacity=3, obs_dim=1).sample(2)


def test_buffer_state_round_trip():
    buf = ReplayBuffer(capacity=4, obs_dim=2, seed=3)
    for i in range(6):
        buf.add([i, 0], 1, i, [0, i], i == 2, False, 0.81)
    copy = ReplayBuffer(capacity=4, obs_dim=2, seed=99)
    copy.load_state_dict(buf.state_dict())
    for name in ReplayBuffer._fields:
        np.testing.assert_array_equal(getattr(copy, name), getattr(buf, name))
    assert (copy.pos, copy.size) == (buf.pos, buf.size)
    assert copy.sample(5).rewards.tolist() == buf.sample(5).rewards.tolist()


def _constant_net(bias):
    """A Q-network whose output is ``bias`` for every input."""
    net = QNetwork()
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.net[-1].bias.copy_(torch.tensor(bias))
    return net


def test_buffer_state_shares_the_buffers_rows_and_saves_only_the_filled_ones(tmp_path):
    # a copy of a frame buffer's rows doubled a pixel run's peak memory at every checkpoint
    frames = ReplayBuffer(capacity=400, obs_shape=(64, 64, 3), seed=0)
    frame = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    for i in range(100):
        frames.add(frame, i % 3, 1.0, frame, False, False, 0.9)
    state = frames.state_dict()
    assert np.shares_memory(state["obs"].numpy(), frames.obs) and state["obs"].shape[0] == 100
    torch.save(state, tmp_path / "buffer.pt")
    assert (tmp_path / "buffer.pt").stat().st_size < 2.2 * 100 * frame.nbytes  # 100 rows, not 400
    restored = ReplayBuffer(capacity=400, obs_shape=(64, 64, 3), seed=1)
    restored.load_state_dict(torch.load(tmp_path / "buffer.pt", weights_only=True))
    assert np.array_equal(restored.obs[:100], frames.obs[:100]) and restored.size == 100


def test_double_dqn_target_by_hand():
    agent = DoubleDQNAgent(gamma=0.9)
    # the policy net prefers action 1; the target net values actions [5, 2, 7]
    agent.policy_net.load_state_dict(_constant_net([0.0, 1.0, 0.0]).state_dict())
    agent.target_net.load_state_dict(_constant_net([5.0, 2.0, 7.0]).state_dict())
    batch = Batch(
        obs=torch.zeros(4, 10),
        actions=torch.tensor([0, 1, 2, 0]),
        rewards=torch.tensor([1.0, -10.0, 10.0, 0.0]),
        next_obs=torch.zeros(4, 10),
        terminated=torch.tensor([0.0, 1.0, 0.0, 0.0]),  # row 2 was truncated: not terminated
        discounts=torch.tensor([0.9, 0.9, 0.9, 0.729]),
    )
    # Double DQN: the target net evaluates the policy net's argmax (action 1, value 2),
    # not its own max (7). Terminated: no bootstrap. Truncated: bootstrap as usual.
    expected = [1 + 0.9 * 2, -10.0, 10 + 0.9 * 2, 0 + 0.729 * 2]
    np.testing.assert_allclose(agent.td_targets(batch).numpy(), expected, rtol=1e-6)
    # DQN (--no-double): the target net's own max, 7, whatever the policy net prefers
    agent.double = False
    np.testing.assert_allclose(
        agent.td_targets(batch).numpy(), [1 + 0.9 * 7, -10.0, 10 + 0.9 * 7, 0.729 * 7], rtol=1e-6
    )


def test_a_truncated_transition_is_bootstrapped_through_and_a_terminal_one_is_not():
    # the buffer keeps the truncated flag, but a batch has none: the update never reads it
    assert "truncated" not in Batch._fields
    agent = DoubleDQNAgent(gamma=0.9)
    agent.policy_net.load_state_dict(_constant_net([0.0, 1.0, 0.0]).state_dict())
    agent.target_net.load_state_dict(_constant_net([5.0, 2.0, 7.0]).state_dict())
    buf = ReplayBuffer(capacity=2, obs_dim=10, seed=0)
    buf.add(np.zeros(10), 0, 1.0, np.zeros(10), terminated=False, truncated=True, discount=0.9)
    buf.add(np.zeros(10), 0, 3.0, np.zeros(10), terminated=True, truncated=False, discount=0.9)
    assert buf.truncated.tolist() == [1, 0]
    batch = buf.sample(64)
    targets = agent.td_targets(batch).numpy()
    np.testing.assert_allclose(targets[batch.rewards.numpy() == 1.0], 1 + 0.9 * 2, rtol=1e-6)
    np.testing.assert_allclose(targets[batch.rewards.numpy() == 3.0], 3.0, rtol=1e-6)
    assert (batch.rewards.numpy() == 1.0).any() and (batch.rewards.numpy() == 3.0).any()


def test_update_moves_q_towards_the_target():
    torch.manual_seed(0)
    agent = DoubleDQNAgent(gamma=0.9, lr=1e-2)
    batch = Batch(
        torch.eye(10)[:4],
        torch.tensor([0, 1, 2, 0]),
        torch.full((4,), 10.0),
        torch.eye(10)[:4],
        torch.ones(4),
        torch.full((4,), 0.9),
    )
    first = agent.update(batch)
    for _ in range(50):
        last = agent.update(batch)
    assert last < first * 0.1
    assert agent.updates == 51


def test_nstep_collector_sums_rewards_and_flushes_at_the_end():
    buf = ReplayBuffer(capacity=10, obs_dim=1)
    col = NStepCollector(buf, n=3, gamma=0.5)
    col.add([0], 0, 1.0, [1], False, False)
    col.add([1], 1, 2.0, [2], False, False)
    assert len(buf) == 0
    col.add([2], 2, 4.0, [3], False, False)
    # obs 0: 1 + 0.5*2 + 0.25*4 = 3, bootstrapped from obs 3 with gamma**3
    assert (buf.rewards[0], buf.next_obs[0, 0], buf.discounts[0]) == (3.0, 3.0, 0.125)
    col.add([3], 0, 8.0, [4], True, False)  # terminal: flush the rest
    assert len(buf) == 4 and not col.pending
    assert buf.rewards[1:4].tolist() == [2 + 0.5 * 4 + 0.25 * 8, 4 + 0.5 * 8, 8]
    assert buf.terminated[1:4].tolist() == [1, 1, 1]
    assert buf.next_obs[1:4, 0].tolist() == [4, 4, 4]
    col.add([5], 0, 1.0, [6], False, False)
    col.add([6], 0, 1.0, [7], False, True)  # truncated: flush, still bootstrapping
    assert buf.terminated[4:6].tolist() == [0, 0] and buf.truncated[4:6].tolist() == [1, 1]
    assert buf.discounts[4:6].tolist() == [0.25, 0.5]


def test_epsilon_decays_per_call_to_a_floor():
    agent = DoubleDQNAgent(eps_start=1.0, eps_decay=0.5, eps_min=0.2)
    values = []
    for _ in range(4):
        agent.decay_epsilon()
        values.append(agent.epsilon)
    assert values == [0.5, 0.25, 0.2, 0.2]


def test_act_explores_with_epsilon_and_is_greedy_without():
    agent = DoubleDQNAgent(eps_start=0.0, seed=0)
    agent.policy_net.load_state_dict(_constant_net([0.0, 0.0, 1.0]).state_dict())
    obs = np.zeros(10, dtype=np.float32)
    assert {agent.act(obs) for _ in range(20)} == {2}
    agent.epsilon = 1.0
    assert {agent.act(obs) for _ in range(200)} == {0, 1, 2}
    batch = agent.act_batch(np.zeros((300, 10), dtype=np.float32))
    assert set(batch.tolist()) == {0, 1, 2}


def test_agent_state_round_trip_restores_everything():
    torch.manual_seed(0)
    a = DoubleDQNAgent(seed=1)
    batch = Batch(
        torch.rand(8, 10),
        torch.randint(0, 3, (8,)),
        torch.rand(8),
        torch.rand(8, 10),
        torch.zeros(8),
        torch.full((8,), 0.99),
    )
    a.update(batch)
    a.decay_epsilon()
    b = DoubleDQNAgent(seed=2)
    b.load_state_dict(a.state_dict())
    assert b.epsilon == a.epsilon and b.updates == 1
    assert b.rng.random() == a.rng.random()
    a.update(batch)
    b.update(batch)
    for pa, pb in zip(a.policy_net.parameters(), b.policy_net.parameters()):
        assert torch.equal(pa, pb)


def test_device_choice():
    assert resolve_device("cpu").type == "cpu"
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="device"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA"):
            resolve_device("cuda")


def test_single_observation_acting_matches_the_network_after_updates_and_loads():
    torch.manual_seed(0)
    agent = DoubleDQNAgent(seed=0)
    obs = np.random.default_rng(0).random((64, 10), dtype=np.float32)
    batch = Batch(
        torch.from_numpy(obs),
        torch.zeros(64, dtype=torch.int64),
        torch.full((64,), 30.0),
        torch.from_numpy(obs),
        torch.ones(64),
        torch.full((64,), 0.9),
    )

    def agree():
        q = agent.policy_net(torch.from_numpy(obs)).detach().numpy()
        return all(agent.greedy_action(o) == int(q[i].argmax()) for i, o in enumerate(obs))

    assert agree()
    for _ in range(20):
        agent.update(batch)  # in-place optimizer steps
    assert agree()
    other = DoubleDQNAgent(seed=1)
    agent.load_state_dict(other.state_dict())
    assert agree()


def test_building_and_checkpointing_an_agent_does_not_import_torch_dynamo():
    """torch.optim would import torch._dynamo (over a second) only to mark methods uncompiled."""
    code = "from shapesort.agent import DoubleDQNAgent\na = DoubleDQNAgent()\na.load_state_dict(a.state_dict())"
    assert modules_loaded_by(code, "torch", "torch._dynamo") == ["torch"]
