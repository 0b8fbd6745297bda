"""A resumed run is the run it continues: its settings, its rows, its rounds, its solve."""

import csv
import json
import signal

import numpy as np
import torch

from conftest import wait_until
from shapesort.cli.train import main as train_main
from shapesort.env import ShapeSortEnv
from shapesort.files.checkpoint import read_checkpoint
from shapesort.files.segments import read_replay_buffer
from shapesort.train import TrainingRun, train


def rows(folder):
    with open(folder / "metrics.csv", newline="") as fh:
        return [{k: v for k, v in r.items() if k != "time"} for r in csv.DictReader(fh)]


def assert_same_run(a, b):
    """Same metrics rows (time aside), same weights, same counters."""
    assert rows(a) == rows(b)
    sa, sb = read_checkpoint(a / "checkpoint.pt"), read_checkpoint(b / "checkpoint.pt")
    for name, tensor in sa.agent["policy_net"].items():
        assert torch.equal(tensor, sb.agent["policy_net"][name]), name
    for field in ("episode", "env_steps", "best_return", "greedy_return", "solved_episode", "solved_env_steps"):
        va, vb = getattr(sa, field), getattr(sb, field)
        assert va == vb or (va != va and vb != vb), field  # NaN == NaN here
    if sa.buffer is not None or sb.buffer is not None:  # the same transitions, in the same slots
        ba, bb = read_replay_buffer(a, sa.buffer), read_replay_buffer(b, sb.buffer)
        assert (ba.pos, ba.size, ba.added, ba.rng.bit_generator.state) == (
            bb.pos,
            bb.size,
            bb.added,
            bb.rng.bit_generator.state,
        )
        for name in ba._fields:
            assert np.array_equal(getattr(ba, name)[: ba.size], getattr(bb, name)[: bb.size]), name


def straight_and_split(tmp_path, tiny, first, total, **kw):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(tiny(straight, episodes=total, **kw))
    train(tiny(split, episodes=first, **kw))
    train(tiny(split, episodes=total, **kw))
    return straight, split


def test_a_paper_run_resumed_with_the_suggested_command_keeps_its_preset(tmp_path, capsys):
    flags = ["--batch-size", "16", "--learning-starts", "16", "--no-progress", "--device", "cpu"]
    assert train_main(["--preset", "paper", "--episodes", "2", "--checkpoint-dir", str(tmp_path), *flags]) == 0
    # the command that an interrupted run prints: --episodes and --checkpoint-dir only
    assert train_main(["--episodes", "4", "--checkpoint-dir", str(tmp_path), *flags]) == 0
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["preset"] == "paper" and config["stop_at_return"] is None and config["episodes"] == 4
    assert config["gamma"] == 0.99 and config["target_sync_episodes"] == 10
    # a field given again on resume still wins over the checkpoint's
    assert train_main(["--episodes", "5", "--stop-at-return", "100", "--checkpoint-dir", str(tmp_path), *flags]) == 0
    assert json.loads((tmp_path / "config.json").read_text())["stop_at_return"] == 100.0


def test_lockstep_rounds_stay_whole_so_a_short_call_resumes_exactly(tmp_path, tiny):
    # 5 episodes in rounds of 2: the call plays three whole rounds, as an 8-episode run does
    straight, split = straight_and_split(tmp_path, tiny, 5, 8, seed=3, num_envs=2)
    assert_same_run(straight, split)
    assert [int(r["episode"]) for r in rows(straight)] == list(range(1, 9))


def test_greedy_evaluations_every_few_episodes_resume_exactly(tmp_path, tiny):
    straight, split = straight_and_split(tmp_path, tiny, 5, 8, seed=4, eval_every=3)
    assert_same_run(straight, split)
    greedy = [r["greedy_return"] for r in rows(straight)]
    assert greedy[:2] == ["", ""] and greedy[2] != "" and greedy[3:5] == [greedy[2]] * 2  # on schedule only


def test_raising_the_stop_target_on_resume_drops_the_old_solve(tmp_path, tiny):
    first = train(tiny(tmp_path, episodes=5, stop_at_return=-1000.0))  # any greedy return solves this
    assert first.stopped_by == "target" and first.solved_episode == 1
    again = train(tiny(tmp_path, episodes=3, stop_at_return=1e9))  # capped at 150: far out of reach
    assert again.solved_episode is None and again.solved_env_steps is None
    # lowering it again finds the first row that reaches it, from metrics.csv
    low = train(tiny(tmp_path, episodes=3, stop_at_return=-1000.0))
    assert low.solved_episode == 1 and low.stopped_by == "target"


def test_envs_of_one_run_never_replay_another_seeds_object_stream(tiny, tmp_path):
    config = tiny(tmp_path, num_envs=3, seed=0)
    with TrainingRun(config, config.task, tmp_path, start_time=0.0) as run:
        seeds = run.env_seeds
    assert seeds[0] == 0 and len(set(seeds)) == 3  # env 0 keeps the run's seed: one-env runs are unchanged

    def stream(seed):  # the env's only source of objects
        env = ShapeSortEnv()
        env.reset(seed=seed)
        return env.np_random.integers(16, size=50).tolist()

    # env i of seed 0 used to reset with seed i: the stream of env 0 of seed i
    for i in (1, 2):
        assert stream(seeds[i]) != stream(i)
    assert stream(seeds[1]) != stream(seeds[2])


def test_a_run_killed_in_its_first_round_leaves_a_header_and_resumes(tmp_path, tiny_flags, spawn_training):
    # 40 trials make the first episode long: the kill lands inside it
    proc = spawn_training(tmp_path, "--trials", "40", episodes=3)
    # the episode-0 checkpoint is written as the first round begins
    wait_until(lambda: (tmp_path / "checkpoint.pt").exists(), proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert read_checkpoint(tmp_path / "checkpoint.pt").episode == 0
    assert (tmp_path / "metrics.csv").read_text().startswith("episode,env_steps,return")
    flags = [f for f in tiny_flags if f != "--no-progress"] + ["--no-progress"]
    assert train_main(["--episodes", "1", "--trials", "40", "--checkpoint-dir", str(tmp_path), *flags]) == 0
    assert [r["episode"] for r in rows(tmp_path)] == ["1"]


def test_a_metrics_file_that_lost_its_header_gets_it_back_on_resume(tmp_path, tiny):
    train(tiny(tmp_path, episodes=2))
    path = tmp_path / "metrics.csv"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[1:]))  # the header gone, as a killed 0.1.0 run could leave it
    train(tiny(tmp_path, episodes=3))
    assert [r["episode"] for r in rows(tmp_path)] == ["1", "2", "3"]


def test_metrics_rows_log_the_epsilon_each_episode_was_played_with(tmp_path, tiny):
    train(tiny(tmp_path, episodes=3, eps_decay=0.5))
    assert [float(r["epsilon"]) for r in rows(tmp_path)] == [1.0, 0.5, 0.25]


def test_an_episode_whose_last_drop_comes_on_the_final_allowed_step_is_not_truncated(tmp_path, tiny, monkeypatch):
    import shapesort.agent as agent_mod

    # 98 moves, then the shape drop and the color drop: the last drop is step 100 of 100
    script = iter([0, 1] * 49 + [2, 2] + [0] * 100 + [2, 2] * 100)
    monkeypatch.setattr(agent_mod.DoubleDQNAgent, "act", lambda self, obs: next(script))
    train(tiny(tmp_path, episodes=2, trials=1))
    first, second = rows(tmp_path)
    assert first["steps"] == "100" and first["truncated"] == "0"  # terminated on the last step
    assert second["steps"] == "100" and second["truncated"] == "1"  # 100 moves: cut by the limit
