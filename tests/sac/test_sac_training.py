"""SAC through the trainer: ``shapesort-train`` picks it for continuous actions, a resume is exact,
the files it writes evaluate and export, and a wrong choice is one line, exit 2."""

import csv
import json
import re
import signal

import numpy as np
import onnxruntime as ort
import pytest
import torch

from conftest import wait_for_episode
from shapesort import make_env
from shapesort.cli.train import main as train_main
from shapesort.errors import CheckpointError, ConfigError
from shapesort.evaluate import evaluate, load_policy
from shapesort.files.checkpoint import read_checkpoint, read_latest_checkpoint, read_model
from shapesort.files.segments import read_replay_buffer
from shapesort.tools.export import export_policy, sample_observations
from shapesort.train import train
from shapesort.training.config import TrainConfig

CONTINUOUS = "shapesort/ShapeSortContinuous-v0"


def sac(tiny, folder, **overrides):
    return tiny(folder, env=CONTINUOUS, hidden=32, **overrides)


def rows(folder):
    with open(folder / "metrics.csv", newline="") as fh:
        return [{k: v for k, v in r.items() if k != "time"} for r in csv.DictReader(fh)]


def test_auto_picks_sac_for_continuous_actions_and_the_dqn_elsewhere():
    assert TrainConfig(env=CONTINUOUS).learner == "sac"
    assert TrainConfig().learner == "dqn" and TrainConfig(env="shapesort/ShapeSortPixels-v0").learner == "dqn"
    assert TrainConfig(env="shapesort/ShapeSort-v0", env_kwargs={"continuous": True}).learner == "sac"
    # an actor has no Q-table to measure against Q*
    assert TrainConfig(env=CONTINUOUS).values_interval == 0


@pytest.mark.parametrize(
    "fields, words",
    [
        ({"env": CONTINUOUS, "algo": "dqn"}, "takes continuous actions: --algo sac"),
        ({"algo": "sac"}, "takes Discrete(3) actions: --algo dqn"),
        ({"env": CONTINUOUS, "per": True, "dueling": True}, "algo sac: --per, --dueling: the DQN's alone$"),
        ({"env": CONTINUOUS, "loss": "huber", "double": False}, "--loss, --no-double: the DQN's alone"),
        ({"env": CONTINUOUS, "n_step": 3}, "--n-step: the DQN's alone"),
        ({"env": CONTINUOUS, "values_every": 100}, "--values-every: the DQN's alone"),
        ({"env": CONTINUOUS, "autograd": True}, "--autograd: the DQN's alone"),
        (
            {"env": "shapesort/ShapeSortPixels-v0", "env_kwargs": {"continuous": True}},
            "pixels: the DQN's alone; SAC takes vector observations",
        ),
        ({"tau": 0.05}, "--tau: SAC's alone"),
        ({"random_steps": 0}, "--random-steps: SAC's alone"),
        ({"tau": 0.05, "target_entropy": -1.0}, "--tau, --target-entropy: SAC's alone"),
        ({"env": CONTINUOUS, "target_entropy": 1.5}, "target_entropy: expected at most 2 log 2"),
    ],
)
def test_a_learner_that_cannot_play_the_env_is_refused(fields, words):
    with pytest.raises(ConfigError, match=re.escape(words.removesuffix("$")) + "$" * words.endswith("$")):
        TrainConfig(**fields)


def test_the_cli_refuses_a_wrong_algo_as_a_usage_error_exit_2_and_writes_nothing(tmp_path, capsys):
    folder = tmp_path / "run"
    with pytest.raises(SystemExit) as stop:
        train_main(["--env", CONTINUOUS, "--algo", "dqn", "--checkpoint-dir", str(folder), "--no-progress"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("shapesort-train: error: algo dqn:") and "--algo sac" in err
    assert not folder.exists()


def test_a_sac_run_writes_an_actor_that_evaluates_and_logs_its_rounds(tmp_path, tiny):
    result = train(sac(tiny, tmp_path, episodes=2))
    assert result.episodes == 2
    model = read_model(tmp_path / "model.pt")
    assert model.architecture == {
        "obs_dim": 10,
        "action_dim": 2,
        "hidden": 32,
        "fourier": 4,
        "fourier_inputs": 1 | 1 << 9,
    }
    state = read_checkpoint(tmp_path / "checkpoint.pt")
    assert {"actor", "critic", "critic_target", "log_alpha"} <= set(state.agent)
    buffer = read_replay_buffer(tmp_path, state.buffer)
    assert buffer.actions.dtype == np.float32 and buffer.actions.shape[1:] == (2,)
    assert np.abs(buffer.actions[: buffer.size]).max() <= 1.0  # the squashed actions, as played
    logged = rows(tmp_path)
    assert len(logged) == 2 and all(r["epsilon"] == "0.0" and r["q_bias"] == "" for r in logged)
    policy, _ = load_policy(tmp_path / "model.pt")
    actions = policy(np.zeros((3, 10), dtype=np.float32))
    assert actions.shape == (3, 2) and actions.dtype == np.float32
    metrics = evaluate(policy, episodes=2, env_id=CONTINUOUS)
    assert metrics.episodes == 2 and metrics.mean_steps_per_trial > 0.0
    with pytest.raises(TypeError, match="no action values"):
        policy.q_values(np.zeros((1, 10), dtype=np.float32))


def test_no_warm_up_hold_crosses_the_end_of_a_trial(tmp_path, tiny):
    """A held drop would spend the next trial's drops where its object appears: the trainer ends
    every hold at a trial's end, so the first warm-up action of each trial is a fresh draw."""
    train(sac(tiny, tmp_path, episodes=6, seed=3, random_steps=5_000))
    state = read_checkpoint(tmp_path / "checkpoint.pt")
    buffer = read_replay_buffer(tmp_path, state.buffer)
    actions, ends = buffer.actions[: buffer.size], buffer.terminated[: buffer.size - 1] > 0
    assert state.agent["random_acted"] == buffer.size < 5_000  # every action stored was a warm-up's
    repeats = np.all(actions[1:] == actions[:-1], axis=1)
    assert ends.sum() >= 10 and repeats[~ends].sum() > 20  # trials, and holds within them
    assert not repeats[ends].any()


@pytest.mark.parametrize("random_steps", [0, 80])  # the policy alone; a warm-up that spans the resume
def test_an_interrupted_sac_run_resumes_exactly(tmp_path, tiny, random_steps):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(sac(tiny, straight, episodes=3, seed=4, random_steps=random_steps))
    assert read_checkpoint(straight / "checkpoint.pt").env_steps > random_steps
    train(sac(tiny, split, episodes=1, seed=4, random_steps=random_steps))
    if random_steps:
        assert read_checkpoint(split / "checkpoint.pt").agent["random_acted"] < random_steps
    train(sac(tiny, split, episodes=3, seed=4, random_steps=random_steps))
    assert rows(straight) == rows(split)
    a, b = read_checkpoint(straight / "checkpoint.pt"), read_checkpoint(split / "checkpoint.pt")
    for part in ("actor", "critic", "critic_target"):
        for name, tensor in a.agent[part].items():
            assert torch.equal(tensor, b.agent[part][name]), (part, name)
    assert torch.equal(a.agent["log_alpha"], b.agent["log_alpha"]) and a.env_steps == b.env_steps


def test_target_entropy_reaches_the_temperatures_tuning(tmp_path, tiny):
    from shapesort.training.run import _learner

    def built(config):
        return _learner(config, config.task, (10,), (2,), torch.device("cpu"), 0)

    assert built(sac(tiny, tmp_path)).target_entropy == -4.0  # auto: twice minus the actions' dimension
    assert built(sac(tiny, tmp_path, target_entropy=-0.5)).target_entropy == -0.5


def test_a_resume_keeps_the_runs_learner_and_refuses_another(tmp_path, tiny, capsys):
    train(sac(tiny, tmp_path, episodes=1))
    flags = ["--checkpoint-dir", str(tmp_path), "--no-progress", "--device", "cpu"]
    assert train_main(["--episodes", "2", *flags]) == 0  # the plain resume command
    assert json.loads((tmp_path / "config.json").read_text())["env"] == CONTINUOUS
    assert read_checkpoint(tmp_path / "checkpoint.pt").episode == 2
    assert train_main(["--episodes", "3", "--algo", "sac", *flags]) == 0  # what auto chose, checked on the run's env
    capsys.readouterr()
    assert train_main(["--episodes", "4", "--tau", "0.5", *flags]) == 2
    assert "--tau 0.5 (checkpoint: 0.005)" in capsys.readouterr().err
    assert train_main(["--episodes", "4", "--target-entropy", "-1", *flags]) == 2
    assert "--target-entropy -1.0 (checkpoint: auto)" in capsys.readouterr().err


def test_a_sac_model_exports_an_actor_that_onnxruntime_runs_the_same(tmp_path, tiny):
    train(sac(tiny, tmp_path, episodes=1))
    result = export_policy(tmp_path / "model.pt", tmp_path / "policy.onnx")
    assert result.output_names == ["action"] and result.summary()["output_shapes"] == {"action": ["batch", 2]}
    env = make_env(CONTINUOUS)
    obs = sample_observations(env, 4096, seed=5)
    env.close()
    session = ort.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    assert session.get_outputs()[0].shape == ["batch", 2]  # the graph's own, as the summary says
    (actions,) = session.run(["action"], {"obs": obs})
    policy, _ = load_policy(tmp_path / "model.pt")
    assert actions.shape == (4096, 2) and np.abs(actions - policy(obs)).max() <= 1e-5
    walked = obs[: 4096 - 4096 // 4]  # the states the random walks met: both ends of x, and every stage
    assert walked[:, 9].min() < 0.1 and walked[:, 9].max() > 0.9 and set(np.unique(walked[:, 0])) == {0.0, 1.0}


def test_a_sac_run_killed_with_kill_9_resumes_from_its_last_checkpoint(tmp_path, tiny, spawn_training):
    proc = spawn_training(tmp_path, "--env", CONTINUOUS, "--hidden", "32", "--buffer-size", "400")
    wait_for_episode(tmp_path, 2, proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    state, _ = read_latest_checkpoint(tmp_path, log=lambda m: None)
    assert state is not None and state.episode >= 1
    done = state.episode
    result = train(sac(tiny, tmp_path, episodes=done + 1, seed=state.config["seed"]))
    assert result.episodes == done + 1
    assert len((tmp_path / "metrics.csv").read_text().splitlines()) == done + 2


@pytest.mark.parametrize("source", ["model.pt", "checkpoint.pt"])
def test_a_hostile_sac_file_is_refused_in_one_line_without_running_it(
    bad_path_kind, source, tmp_path, tiny, bad_files, capfd
):
    run = tmp_path / "run"
    train(sac(tiny, run, episodes=1))
    path = bad_files.make(bad_path_kind, run / source, tmp_path / "bad.pt")
    bad_files.assert_policy_refused(bad_path_kind, path, "does not hold a matching actor", capfd)


def test_an_actor_whose_weights_do_not_fit_its_sizes_is_refused(tmp_path, tiny):
    train(sac(tiny, tmp_path, episodes=1))
    data = torch.load(tmp_path / "model.pt", weights_only=True)
    data["architecture"] = {**data["architecture"], "hidden": 64}
    torch.save(data, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="does not hold a matching actor"):
        load_policy(tmp_path / "bad.pt")


def test_sigterm_checkpoints_a_sac_run_that_then_resumes(tmp_path, tiny, spawn_training):
    proc = spawn_training(tmp_path, "--env", CONTINUOUS, "--hidden", "32", "--buffer-size", "400")
    wait_for_episode(tmp_path, 1, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "resume with: shapesort-train" in err and "Traceback" not in err
    done = read_checkpoint(tmp_path / "checkpoint.pt").episode
    assert train(sac(tiny, tmp_path, episodes=done + 1, seed=1)).episodes == done + 1


def test_tensorboard_shows_the_temperature_and_the_losses_as_sb3_logs_them(tmp_path, tiny):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train(sac(tiny, tmp_path, episodes=2, tensorboard=True))
    acc = EventAccumulator(str(tmp_path / "tensorboard"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/alpha", "train/critic_loss", "train/actor_loss", "train/alpha_loss", "eval/greedy_return"} <= tags
    assert all(e.value > 0 for e in acc.Scalars("train/alpha"))


def test_naming_the_learner_that_auto_chose_resumes_and_another_is_refused():
    from shapesort.errors import TrainingError
    from shapesort.train import resumed_config

    old_dqn = {k: v for k, v in TrainConfig().to_dict().items() if k not in ("algo", "tau")}  # before --algo existed
    assert resumed_config(old_dqn, TrainConfig(algo="dqn"), {"algo"}).learner == "dqn"
    saved_sac = TrainConfig(env=CONTINUOUS).to_dict()
    assert resumed_config(saved_sac, TrainConfig(env=CONTINUOUS, algo="sac"), {"algo"}).learner == "sac"
    with pytest.raises(TrainingError, match="--algo dqn"):
        resumed_config(saved_sac, TrainConfig(algo="dqn"), {"algo"})
