"""The training config: presets, flags, config files, --help, and one-line errors per field."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from shapesort.cli.train import config_from_args, load_config_file, main
from shapesort.errors import ConfigError, ShapeSortError, TrainingError
from shapesort.rules.task import task_of
from shapesort.train import resumed_config
from shapesort.training.auto_values import AUTO_EPISODES
from shapesort.training.config import CURRICULUM_SCHEDULE, FIXED_ON_RESUME, PRESETS, TrainConfig

#: The learner's fields, which a resumed run may not change (the old train.LEARNER_FIELDS).
LEARNER = {
    "seed", "trials", "algo", "tau", "target_entropy", "random_steps", "preset", "num_envs", "lr", "lr_end_factor",
    "lr_decay_steps", "lr_tail_factor",
    "lr_tail_steps", "gamma", "hidden",
    "batch_size", "buffer_size", "eps_start",
    "eps_decay", "eps_min", "target_sync_episodes", "target_sync_steps", "double", "advantage_learning", "n_step",
    "updates_per_step",
    "learning_starts", "loss", "trial_end_terminal", "update_every", "autograd",
    "fourier", "frame_encoder", "dueling", "per", "per_alpha", "per_beta_start", "per_beta_steps", "per_eps",
}  # fmt: skip


def error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if "error:" in line]


def test_a_preset_named_in_python_without_its_values_is_refused():
    # TrainConfig(preset="paper") trained the default learner, and its config.json said "paper"
    with pytest.raises(ConfigError, match=r"preset 'paper': none of its values is set.*from_preset\('paper'"):
        TrainConfig(preset="paper")
    assert TrainConfig.from_preset("paper", lr=2e-3).gamma == 0.99  # an override keeps the rest
    assert TrainConfig(preset="paper", **PRESETS["paper"]).lr == 1e-3  # a saved paper config, re-made
    assert TrainConfig(buffer_size=16, batch_size=16).buffer_size == 16  # one batch fits


def test_numpy_values_are_taken_as_pythons(tmp_path):
    # a notebook's sweep: np.int64 episodes were refused, and np.int64 env kwargs passed the checks
    # and then failed writing config.json (int64 is not JSON serializable)
    config = TrainConfig(episodes=np.int64(3), lr=np.float32(0.5), dueling=np.bool_(True), seed=np.uint64(2**63),
                         env_kwargs={"n_bins": np.int64(5), "attributes": [np.str_("shape")]})  # fmt: skip
    assert (config.episodes, config.lr, config.dueling, config.seed) == (3, 0.5, True, 2**63)
    assert [type(v) for v in (config.episodes, config.lr, config.dueling, config.seed)] == [int, float, bool, int]
    assert json.loads(json.dumps(config.to_dict()))["env_kwargs"] == {"n_bins": 5, "attributes": ["shape"]}
    with pytest.raises(ConfigError, match="episodes: expected a positive integer or auto, got 2.5"):
        TrainConfig(episodes=np.float64(2.5))


def test_paper_preset_is_the_papers_values():
    cfg = TrainConfig.from_preset("paper")
    assert (cfg.lr, cfg.gamma, cfg.batch_size, cfg.buffer_size) == (1e-3, 0.99, 64, 50_000)
    assert (cfg.eps_start, cfg.eps_decay, cfg.eps_min) == (1.0, 0.98, 0.05)
    assert (cfg.target_sync_episodes, cfg.target_sync_steps, cfg.n_step) == (10, 0, 1)
    assert cfg.loss == "mse" and not cfg.trial_end_terminal and cfg.stop_at_return is None
    assert cfg.stop_at_steps_ratio is None  # the paper stops on nothing
    assert cfg.fourier == 0 and cfg.lr_end_factor == cfg.lr_tail_factor == 1.0  # raw inputs, a constant rate
    assert cfg.update_every == 1 and TrainConfig().update_every == 2  # the paper updates every env step
    assert set(PRESETS["paper"]) - {"stop_at_return", "stop_at_steps_ratio", "episodes"} <= set(FIXED_ON_RESUME)


def test_the_auto_buffer_keeps_200k_vector_transitions_and_50k_frames(tiny, tmp_path):
    from shapesort.training.run import TrainingRun

    assert TrainConfig().buffer_size == "auto"
    assert TrainConfig().replay_capacity((10,)) == 200_000
    assert TrainConfig().replay_capacity((64, 64, 3)) == 50_000  # 24.6 kB a frame transition
    assert TrainConfig(buffer_size=1000).replay_capacity((64, 64, 3)) == 1000
    assert config_from_args(["--buffer-size", "auto"])[0].buffer_size == "auto"
    assert config_from_args(["--buffer-size", "3000"])[0].buffer_size == 3000
    for env, capacity in (("shapesort/ShapeSortTexture-v0", 200_000), ("shapesort/ShapeSortPixels-v0", 50_000)):
        config = tiny(tmp_path / env[10:], env=env, buffer_size="auto")
        with TrainingRun(config, config.task, tmp_path, start_time=0.0) as run:
            assert run.buffer.capacity == capacity
    # a run from before 'auto' wrote its 50,000, and resumes with it
    saved = TrainConfig(buffer_size=50_000).to_dict()
    assert resumed_config(saved, TrainConfig(), explicit=set()).buffer_size == 50_000
    with pytest.raises(TrainingError, match="--buffer-size auto [(]checkpoint: 50000[)]"):
        resumed_config(saved, TrainConfig(), {"buffer_size"})
    # the same number, said as 'auto' or as the number it is, resumes: vectors 200,000, frames 50,000
    auto = TrainConfig(buffer_size="auto").to_dict()
    assert resumed_config(auto, TrainConfig(buffer_size=200_000), {"buffer_size"}).buffer_size == "auto"
    pixels = TrainConfig(env="shapesort/ShapeSortPixels-v0", buffer_size="auto").to_dict()
    assert resumed_config(pixels, TrainConfig(buffer_size=50_000), {"buffer_size"}).buffer_size == "auto"
    with pytest.raises(TrainingError, match="--buffer-size 200000"):
        resumed_config(pixels, TrainConfig(buffer_size=200_000), {"buffer_size"})


def test_the_fields_fixed_on_resume_are_the_learners():
    assert set(FIXED_ON_RESUME) == LEARNER | {"env", "env_kwargs", "curriculum", *CURRICULUM_SCHEDULE}


def test_a_run_from_before_the_lr_tail_holds_its_rate_after_the_first_anneal(tmp_path):
    saved = TrainConfig(env="shapesort/ShapeSortTexture-v0").to_dict()
    del saved["lr_tail_factor"]  # as a run before the field wrote it
    resumed = resumed_config(saved, TrainConfig(), explicit=set())
    assert resumed.lr_tail_factor == 1.0 and resumed.learning_rate(400_000) == resumed.learning_rate(150_000)
    with pytest.raises(TrainingError, match="--lr-tail-factor 0.1 [(]checkpoint: 1.0[)]"):
        resumed_config(saved, TrainConfig(), {"lr_tail_factor"})


def test_a_run_from_before_update_every_2_keeps_an_update_every_step():
    written = TrainConfig(update_every=1).to_dict()  # as the runs of the default before wrote it
    assert resumed_config(written, TrainConfig(), explicit=set()).update_every == 1
    before_the_field = {k: v for k, v in written.items() if k != "update_every"}  # as 0.1.0 wrote it
    assert resumed_config(before_the_field, TrainConfig(), explicit=set()).update_every == 1
    with pytest.raises(TrainingError, match="--update-every 2 [(]checkpoint: 1[)]"):
        resumed_config(written, TrainConfig(), {"update_every"})


def test_a_run_from_before_the_lr_anneal_keeps_its_constant_rate(tmp_path):
    saved = TrainConfig(lr_end_factor=1.0).to_dict()
    del saved["lr_end_factor"]  # as 0.1.0 wrote it
    assert resumed_config(saved, TrainConfig(), explicit=set()).lr_end_factor == 1.0
    assert resumed_config(saved, TrainConfig(lr_end_factor=1.0), {"lr_end_factor"}).lr_end_factor == 1.0
    with pytest.raises(TrainingError, match="--lr-end-factor 0.5 [(]checkpoint: 1.0[)]"):
        resumed_config(saved, TrainConfig(lr_end_factor=0.5), {"lr_end_factor"})
    old_run = tmp_path / "config.json"
    old_run.write_text(json.dumps({**saved, "shapesort_version": "0.1.0"}))
    assert load_config_file(old_run)["lr_end_factor"] == 1.0  # the run's config.json reruns that run
    by_hand = tmp_path / "mine.json"
    by_hand.write_text(json.dumps({"lr": 1e-3}))
    assert load_config_file(by_hand) == {"lr": 1e-3}  # a hand-written file takes today's defaults


def test_threads_auto_gives_vectors_two_threads_frames_one_and_never_more_than_the_cpus(monkeypatch, tiny, tmp_path):
    from shapesort.training import auto_values
    from shapesort.training.run import TrainingRun

    monkeypatch.setattr(auto_values.os, "sched_getaffinity", lambda pid: {0, 1, 2, 3}, raising=False)
    assert TrainConfig().threads == "auto" and TrainConfig().torch_threads == 2
    assert TrainConfig(env="shapesort/ShapeSortContinuous-v1").torch_threads == 2
    assert TrainConfig(env="shapesort/ShapeSortPixels-v0").torch_threads == 1
    assert (
        TrainConfig(threads=3).torch_threads == 3
        and TrainConfig(env="shapesort/ShapeSortPixels-v0", threads=2).torch_threads == 2
    )
    monkeypatch.setattr(auto_values.os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert TrainConfig().torch_threads == 1  # a process confined to one CPU
    assert config_from_args(["--threads", "auto"])[0].threads == "auto"
    assert config_from_args(["--threads", "2"])[0].threads == 2
    before = torch.get_num_threads()
    try:
        config = tiny(tmp_path, threads=3)
        with TrainingRun(config, config.task, tmp_path, start_time=0.0):
            assert torch.get_num_threads() == 3  # what the run computes with
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize(
    "env, frequencies",
    [("ShapeSort-v0", 4), ("ShapeSort6-v0", 4), ("ShapeSortSize-v0", 4), ("ShapeSortQueue-v0", 4)]
    + [("ShapeSortTexture-v0", 8), ("ShapeSortPixels-v0", 4)],
)
def test_fourier_auto_gives_a_four_stage_task_eight_frequencies(env, frequencies):
    assert TrainConfig(env=f"shapesort/{env}").fourier_frequencies == frequencies
    assert TrainConfig(env=f"shapesort/{env}", fourier=6).fourier_frequencies == 6
    assert config_from_args(["--fourier", "auto"])[0].fourier == "auto"
    assert config_from_args(["--fourier", "2"])[0].fourier == 2


def test_a_saved_fourier_resumes_under_auto_where_auto_gives_the_same():
    texture = "shapesort/ShapeSortTexture-v0"
    v0_run, texture_run = TrainConfig(fourier=4).to_dict(), TrainConfig(env=texture, fourier=4).to_dict()
    # auto is 4 in v0: the same learner, even when every field counts as given (the API)
    everything = set(TrainConfig().to_dict())
    assert resumed_config(v0_run, TrainConfig(), explicit=everything).fourier == 4
    # Texture's run from before auto gave it 8 keeps its 4, and refuses an auto that asks for 8
    assert resumed_config(texture_run, TrainConfig(env=texture), explicit=set()).fourier_frequencies == 4
    with pytest.raises(TrainingError, match="--fourier auto [(]checkpoint: 4[)]"):
        resumed_config(texture_run, TrainConfig(env=texture), explicit={"fourier"})


def test_a_run_from_before_the_fourier_features_keeps_its_raw_inputs(tmp_path):
    saved = TrainConfig(fourier=0).to_dict()
    del saved["fourier"]  # as a run before the field wrote it
    assert TrainConfig().fourier == "auto" and TrainConfig().fourier_frequencies == 4
    assert resumed_config(saved, TrainConfig(), explicit=set()).fourier == 0
    with pytest.raises(TrainingError, match="--fourier 4 [(]checkpoint: 0[)]"):
        resumed_config(saved, TrainConfig(fourier=4), {"fourier"})
    old_run = tmp_path / "config.json"
    old_run.write_text(json.dumps({**saved, "shapesort_version": "0.1.0"}))
    assert load_config_file(old_run)["fourier"] == 0


def test_flags_override_the_preset():
    cfg, explicit = config_from_args(["--preset", "paper", "--gamma", "0.95", "--episodes", "7"])
    assert (cfg.gamma, cfg.episodes, cfg.target_sync_episodes) == (0.95, 7, 10)
    assert explicit == {"preset", "gamma", "episodes"}
    cfg, _ = config_from_args(["--stop-at-return", "none", "--no-trial-end-terminal"])
    assert cfg.stop_at_return is None and cfg.trial_end_terminal is False


def test_bool_options_come_in_on_and_off_pairs():
    cfg, explicit = config_from_args(["--no-checkpoint-buffer", "--tensorboard", "--no-progress", "--fresh"])
    assert (cfg.checkpoint_buffer, cfg.tensorboard, cfg.progress, cfg.fresh) == (False, True, False, True)
    assert explicit == {"checkpoint_buffer", "tensorboard", "progress", "fresh"}
    cfg, _ = config_from_args(["--checkpoint-buffer", "--no-tensorboard", "--progress", "--no-fresh"])
    assert (cfg.checkpoint_buffer, cfg.tensorboard, cfg.progress, cfg.fresh) == (True, False, True, False)


def test_config_file_reruns_a_run_and_flags_override_it(trained_run, tmp_path):
    saved = json.loads((trained_run.folder / "config.json").read_text())
    cfg, explicit = config_from_args(["--config", str(trained_run.folder / "config.json"), "--episodes", "9"])
    assert cfg.episodes == 9 and cfg.batch_size == saved["batch_size"] == 16
    assert cfg.to_dict() == {**{k: v for k, v in saved.items() if k != "shapesort_version"}, "episodes": 9}
    assert "batch_size" in explicit
    toml = tmp_path / "c.toml"
    toml.write_text('preset = "paper"\nseed = 4\n')
    cfg, _ = config_from_args(["--config", str(toml)])
    assert (cfg.preset, cfg.seed, cfg.gamma) == ("paper", 4, 0.99)


@pytest.mark.parametrize(
    "name, content, message",
    [("c.json", '{"gama": 0.9}', "unknown field"), ("c.json", "{oops", "not valid JSON"),
     ("c.yaml", "lr: 0.1\n", "not valid JSON (a config is JSON, or TOML in a .toml file)"),
     ("c.json", '{"checkpoint_dir": ""}', "checkpoint_dir: expected a string that is not blank, got ''"),
     ("c.json", '{"lr": 0.1, "batch_size": 8, "lr": 0.2}', "not valid JSON (a config is JSON, or TOML in a "
                                                          ".toml file): the key 'lr' is given twice")],
)  # fmt: skip
def test_bad_config_files_are_argparse_errors(tmp_path, capsys, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(SystemExit) as exc:
        config_from_args(["--config", str(path)])
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_help_shows_field_docs_and_paper_values(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "--target-sync-episodes" in out and "paper preset: 10" in out and "discount factor" in out


def test_a_bad_value_in_python_names_the_field_the_value_and_what_was_expected():
    with pytest.raises(ConfigError, match=r"^gamma: expected a number in \(0, 1\] or auto, got 'high'$"):
        TrainConfig(gamma="high")
    with pytest.raises(ConfigError, match=r"^episodes: expected a positive integer or auto, got -3$"):
        TrainConfig.from_preset("paper", episodes=-3)
    assert issubclass(ConfigError, ValueError) and issubclass(ConfigError, ShapeSortError)


def test_a_bad_value_in_a_config_file_is_one_line_naming_the_field(tmp_path, capsys):
    path = tmp_path / "c.json"
    path.write_text('{"gamma": "high"}')
    with pytest.raises(ConfigError, match=r"gamma: expected a number in \(0, 1\] or auto, got 'high'"):
        load_config_file(path)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["--config", str(path), "--checkpoint-dir", str(out)])
    assert exc.value.code == 2
    captured = capsys.readouterr()
    (line,) = error_lines(captured.err)
    assert line == captured.err.strip().splitlines()[-1] and "Traceback" not in captured.err
    assert line.startswith("shapesort-train: error:") and str(path) in line
    assert "gamma" in line and "'high'" in line and "expected a number in (0, 1]" in line
    assert captured.out == "" and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json"]


def test_a_bad_value_in_a_flag_is_one_line_naming_the_field(tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["--gamma", "high", "--checkpoint-dir", str(out)])
    assert exc.value.code == 2
    captured = capsys.readouterr()
    (line,) = error_lines(captured.err)
    assert line == captured.err.strip().splitlines()[-1] and "Traceback" not in captured.err
    assert line.startswith("shapesort-train: error:")
    assert "--gamma" in line and "'high'" in line and "expected a number in (0, 1]" in line
    assert captured.out == "" and not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"target_sync_episodes": 0, "target_sync_steps": 0}, "target_sync_episodes and target_sync_steps"),
        ({"eps_min": 0.5, "eps_start": 0.2}, "eps_min: expected at most eps_start"),
        # a buffer that never holds a batch: no update, ever, and no word of it
        ({"buffer_size": 32}, "buffer_size 32: below batch_size 64, nothing is learned"),
        ({"buffer_size": 8, "batch_size": 16}, "buffer_size 8: below batch_size 16"),
    ],
)
def test_fields_that_clash_are_one_error_naming_them(overrides, message, capsys):
    with pytest.raises(ConfigError, match=message):
        TrainConfig(**overrides)
    argv = [f"--{k.replace('_', '-')}={v}" for k, v in overrides.items()]
    with pytest.raises(SystemExit) as exc:
        config_from_args(argv)
    assert exc.value.code == 2
    (line,) = error_lines(capsys.readouterr().err)
    assert message in line


def test_a_file_says_none_as_the_string_none_and_refuses_numbers_that_are_not_finite(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('stop_at_return = "none"\nmax_env_steps = "None"\n')  # TOML has no null
    assert load_config_file(toml) == {"stop_at_return": None, "max_env_steps": None}
    toml.write_text('episodes = "none"\n')  # a field that takes no none still refuses it
    with pytest.raises(ConfigError, match="episodes: expected a positive integer or auto, got 'none'"):
        load_config_file(toml)
    toml.write_text("lr = inf\n")
    with pytest.raises(ConfigError, match="lr: expected a number > 0, got inf"):
        load_config_file(toml)
    bad = tmp_path / "c.json"
    for text, field in (('{"lr": 1e999}', "lr"), ('{"episodes": 1e999}', "episodes"), ('{"gamma": NaN}', "gamma")):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=f"{field}: expected"):
            load_config_file(bad)
    bad.write_text('{"episodes": ' + "9" * 400 + "}")
    too_long = r"episodes: expected a positive integer or auto, got 9+\.\.\.9+ \(400 characters\)"
    with pytest.raises(ConfigError, match=too_long):
        load_config_file(bad)
    bad.write_text('{"max_env_steps": "off"}')  # a wrong word for an optional field says how to write none
    with pytest.raises(ConfigError, match='none is the string "none"'):
        load_config_file(bad)
    with pytest.raises(ConfigError, match="lr: expected a number > 0, got inf"):
        TrainConfig(lr=float("inf"))


def test_episodes_auto_follows_the_ladders_runs():
    """Twice the episodes of the slowest default seed to the stop, rounded up to 500s; for an
    unsolved rung, twice its cap's episodes at the shortest paths. A row that counted the episodes
    it played gives them (SAC's do: its paths settle long after its return is the best); older rows
    give the first episode at the best greedy return, at or before their stop."""
    rows = json.loads((Path(__file__).parents[2] / "docs" / "data" / "ladder.json").read_text())
    for env, budget in AUTO_EPISODES.items():
        learner = "sac" if "Continuous" in env else "default"  # the ladder's arm for the rung
        runs = [r for r in rows if r["env"] == env and r["learner"] == learner]
        assert len(runs) == 5, env
        stops = [r.get("episodes_played", r["solved_episode"]) for r in runs if r["stopped_by"] == "target"]
        solved = stops or [r["solved_episode"] for r in runs if r["solved_episode"]]
        need = 2 * max(solved) if solved else 2 * runs[0]["cap"] / (5 * task_of(env).optimal_steps_per_trial())
        assert budget == max(500, math.ceil(need / 500) * 500), env
    assert TrainConfig().episode_budget == 500  # v0's: the README's command is unchanged
    assert TrainConfig(env="shapesort/ShapeSortTexture-v0").episode_budget == 5_500
    assert TrainConfig(env="shapesort/ShapeSortTexture-v1").episode_budget == 1_000  # it solves, with the bit
    assert TrainConfig(env="shapesort/ShapeSortTexture-v0", env_kwargs={"n_bins": 3}).episode_budget == 500
    # kwargs that make another id's task take that id's budget: the bit of the trial's drops so
    # far turns a -v0 into its -v1, and the bit turned off a -v1 into its -v0
    texture, shown, hidden = "shapesort/ShapeSortTexture-v0", {"show_trial_right": True}, {"show_trial_right": False}
    assert TrainConfig(env=texture, env_kwargs=shown).episode_budget == 1_000
    assert TrainConfig(env="shapesort/ShapeSortTexture-v1", env_kwargs=hidden).episode_budget == 5_500
    assert TrainConfig(env=texture, env_kwargs=hidden).episode_budget == 5_500
    assert TrainConfig(env="shapesort/ShapeSort-v0", env_kwargs=shown).episode_budget == 500  # no id is v0 with it
    assert TrainConfig(episodes=7).episode_budget == 7


@pytest.mark.parametrize("env", ["shapesort/ShapeSort-v0", "shapesort/ShapeSortPixels-v0"])
def test_autograd_takes_the_update_off_the_hand_derived_path(tmp_path, tiny, env):
    from shapesort.training.run import TrainingRun

    for autograd in (False, True):
        config = tiny(tmp_path / str(autograd), env=env, autograd=autograd)
        with TrainingRun(config, config.task, tmp_path / str(autograd), start_time=0.0) as run:
            assert (run.agent.manual_update is None) == autograd


def test_a_config_from_before_the_autograd_field_resumes_on_the_path_it_was_trained_on():
    pixels = TrainConfig(env="shapesort/ShapeSortPixels-v0").to_dict()
    vectors = TrainConfig().to_dict()
    for saved in (pixels, vectors):
        del saved["autograd"]  # as a run before the field wrote it: the CNN through autograd, the MLP not
    assert resumed_config(pixels, TrainConfig(env="shapesort/ShapeSortPixels-v0"), explicit=set()).autograd
    assert not resumed_config(vectors, TrainConfig(), explicit=set()).autograd
    with pytest.raises(TrainingError, match="--no-autograd [(]checkpoint: --autograd[)]"):
        resumed_config(pixels, TrainConfig(env="shapesort/ShapeSortPixels-v0"), {"autograd"})
    # a run that wrote the field resumes with it
    written = TrainConfig(env="shapesort/ShapeSortPixels-v0").to_dict()
    assert not resumed_config(written, TrainConfig(env="shapesort/ShapeSortPixels-v0"), explicit=set()).autograd


def test_the_frame_encoder_flag_offers_the_networks_encoders_and_their_default():
    """The config cannot import the networks (torch would load for --help), so it spells the
    encoders out: they must stay the networks' own."""
    from dataclasses import fields

    from shapesort.dqn.networks import DEFAULT_FRAME_ENCODER, FRAME_ENCODERS

    field = next(f for f in fields(TrainConfig) if f.name == "frame_encoder")
    assert set(field.metadata["choices"]) == set(FRAME_ENCODERS)
    assert field.default == DEFAULT_FRAME_ENCODER
