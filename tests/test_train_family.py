"""Training, evaluating and playing the env family: --env, --env-kwargs, the curriculum, and
a model that stays with its own env."""

import csv
import json

import pytest

import shapesort.training.run as run_mod
from shapesort.cli import eval as eval_cli
from shapesort.cli import train as train_cli
from shapesort.errors import ConfigError, TrainingError
from shapesort.files.checkpoint import read_checkpoint, read_model
from shapesort.train import train
from shapesort.training.config import TrainConfig
from shapesort.training.log import first_reaching

SIZE = "shapesort/ShapeSortSize-v0"


@pytest.fixture(scope="module")
def size_run(tmp_path_factory):
    """A small run on ShapeSortSize-v0 with a two-trial episode."""
    from conftest import TINY

    folder = tmp_path_factory.mktemp("size")
    config = TrainConfig.from_preset("default", checkpoint_dir=str(folder), env=SIZE, trials=2, episodes=3, **TINY)
    return folder, train(config)


def test_a_run_on_a_variant_records_its_env_everywhere(size_run):
    folder, result = size_run
    assert result.finished
    model = read_model(folder / "model.pt")
    assert (model.env_id, model.env_kwargs) == (SIZE, {"max_trials": 2})
    assert model.architecture["obs_dim"] == 14
    assert json.loads((folder / "config.json").read_text())["env"] == SIZE
    assert read_checkpoint(folder / "checkpoint.pt").config["env"] == SIZE


def test_eval_defaults_to_the_models_own_env(size_run, capsys):
    folder, _ = size_run
    assert eval_cli.main(["--model", str(folder), "--episodes", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["env"] == SIZE and data["trials"] == 2 and data["best_return"] == 80
    assert {"shape_accuracy", "color_accuracy", "size_accuracy", "all_correct_rate"} <= set(data)
    assert len(data["size_confusion"]) == 4


def test_eval_on_an_env_with_other_spaces_refuses_in_one_line_naming_both(size_run, capsys):
    folder, _ = size_run
    assert eval_cli.main(["--model", str(folder / "model.pt"), "--env", "shapesort/ShapeSort-v0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "ShapeSortSize-v0" in err and "ShapeSort-v0 has observations of shape (10,)" in err
    assert "takes 14 observations" in err


def test_eval_on_another_env_with_the_same_spaces_runs_and_says_so(size_run, capsys):
    folder, _ = size_run  # ShapeSort6-v0's observations are 14 long too
    assert eval_cli.main(["--model", str(folder), "--env", "shapesort/ShapeSort6-v0", "--episodes", "1"]) == 0
    assert "trained on shapesort/ShapeSortSize-v0" in capsys.readouterr().err


def test_the_stop_target_is_the_variants_best_return():
    assert TrainConfig(env=SIZE).stop_target == 200
    assert TrainConfig(env="shapesort/ShapeSortTexture-v0", trials=2).stop_target == 100
    assert TrainConfig(env=SIZE, stop_at_return=120.0).stop_target == 120
    assert TrainConfig(stop_at_return=None).stop_target is None


def test_a_learner_that_cannot_play_the_env_is_refused_before_a_folder_exists(tmp_path, tiny):
    # refused with the config, before a folder is made: a sweep refuses the grid before Ray starts
    with pytest.raises(ConfigError, match="takes continuous actions: --algo sac"):
        tiny(tmp_path, env="shapesort/ShapeSortContinuous-v0", algo="dqn", episodes=1)
    with pytest.raises(ConfigError, match="takes continuous actions: --algo sac"):
        tiny(tmp_path, env_kwargs={"continuous": True}, algo="dqn")
    assert not (tmp_path / "checkpoint.pt").exists()


def test_env_kwargs_reach_the_env(tmp_path, tiny):
    result = train(tiny(tmp_path, env_kwargs={"n_bins": 5}, episodes=2))
    model = read_model(result.model_path)
    assert model.env_kwargs == {"n_bins": 5, "max_trials": 5} and model.architecture["obs_dim"] == 12


def test_a_curriculum_climbs_one_level_at_a_time_and_resumes_at_its_level(tmp_path, tiny, monkeypatch):
    """A stand-in greedy score reaches each level's best at once: the run climbs 1, 2, 3 and
    only then counts as solved; a resumed run starts at the checkpoint's level."""
    levels = []

    def perfect(policy, env_id, env_kwargs, trials, level=None):
        levels.append(level)
        return (10 * (3 if level is None else level) + 10) * trials, 5.0

    monkeypatch.setattr(run_mod, "greedy_score", perfect)
    said = []
    config = tiny(tmp_path, env=SIZE, curriculum=True, episodes=2, stop_at_return="best")
    first = train(config, log=said.append)
    assert levels == [1, 2, None] and first.solved_episode is None  # model.pt is scored at the top
    assert first.greedy_return == 200
    assert read_checkpoint(tmp_path / "checkpoint.pt").level == 3
    assert any("curriculum: level 2 of 3" in line for line in said)
    again = train(tiny(tmp_path, env=SIZE, curriculum=True, episodes=4, stop_at_return="best"), log=said.append)
    assert levels[3] == 3 and again.stopped_by == "target" and again.solved_episode == 3


def test_a_curriculum_is_a_learner_setting_that_a_resume_keeps(tmp_path, tiny):
    train(tiny(tmp_path, env=SIZE, curriculum=True, episodes=1))
    with pytest.raises(TrainingError, match="--curriculum"):
        train(tiny(tmp_path, env=SIZE, curriculum=False, episodes=2))


def test_stop_at_return_takes_best_from_a_file_too(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"stop_at_return": "best", "env": SIZE}))
    from shapesort.cli.train import load_config_file

    assert load_config_file(path) == {"stop_at_return": "best", "env": SIZE}
    path.write_text(json.dumps({"stop_at_return": "most"}))
    with pytest.raises(ConfigError, match="stop_at_return: expected a number, best or none, got 'most'"):
        load_config_file(path)


def test_plots_draw_the_best_return_of_the_runs_own_env(size_run, tmp_path):
    from shapesort.tools.plot import plot_greedy_curves, run_best_return

    folder, _ = size_run
    assert run_best_return(folder) == 80  # 2 trials of 3 stages
    assert run_best_return(tmp_path) == 150  # no config.json: a 0.1.0 folder is v0's
    out = plot_greedy_curves({"size": [folder]}, tmp_path / "c.png", normalize=True)
    assert out.stat().st_size > 0


def test_gamma_auto_is_worked_out_from_the_envs_rules(tmp_path, tiny, monkeypatch):
    from shapesort.cli.train import config_from_args

    assert TrainConfig().gamma == "auto" and TrainConfig().discount == 0.9  # v0: as before
    assert TrainConfig(env=SIZE).discount == 0.95
    assert TrainConfig(env="shapesort/ShapeSortTexture-v0").discount == 0.97
    assert TrainConfig(env=SIZE, gamma=0.5).discount == 0.5
    cfg, explicit = config_from_args(["--gamma", "auto", "--env", SIZE])
    assert cfg.gamma == "auto" and "gamma" in explicit
    # the learner and the n-step collector get the worked-out value; the config keeps 'auto'
    made = {}
    real = run_mod.DoubleDQNAgent

    def spy(**kwargs):
        made.update(kwargs)
        return real(**kwargs)

    monkeypatch.setattr(run_mod, "DoubleDQNAgent", spy)
    result = train(tiny(tmp_path, env=SIZE, episodes=1, n_step=2))
    assert made["gamma"] == 0.95
    assert read_checkpoint(tmp_path / "checkpoint.pt").config["gamma"] == "auto"
    assert read_model(result.model_path).config["gamma"] == "auto"


def test_fourier_auto_builds_texture_a_network_of_eight_frequencies(tmp_path, tiny):
    result = train(tiny(tmp_path, env="shapesort/ShapeSortTexture-v0", episodes=1))
    model = read_model(result.model_path)
    # 18 inputs, and sin and cos of 8 frequencies of its two scalars
    assert model.architecture["fourier"] == 8 and model.policy_net["net.0.weight"].shape[1] == 18 + 2 * 8 * 2
    assert model.config["fourier"] == "auto"


def test_hidden_sets_the_width_a_model_and_a_resume_keep(tmp_path, tiny):
    result = train(tiny(tmp_path, hidden=48, episodes=1))
    model = read_model(result.model_path)
    assert model.architecture["hidden"] == 48 and model.policy_net["net.0.weight"].shape == (48, 10 + 2 * 4 * 2)
    with pytest.raises(TrainingError, match="--hidden 64 [(]checkpoint: 48[)]"):
        train(tiny(tmp_path, hidden=64, episodes=2), explicit={"hidden"})


def test_a_gamma_too_short_for_the_env_gets_a_warning_and_auto_none(tmp_path, tiny):
    lines = []
    train(tiny(tmp_path / "short", env=SIZE, gamma=0.9, episodes=1), log=lines.append)
    warning = [line for line in lines if line.startswith("warning: at gamma 0.9")]
    assert len(warning) == 1 and "95.3%" in warning[0] and "--gamma auto would use 0.95" in warning[0]
    lines.clear()
    train(tiny(tmp_path / "auto", env=SIZE, episodes=1), log=lines.append)
    train(tiny(tmp_path / "v0", gamma=0.9, episodes=1), log=lines.append)
    assert not [line for line in lines if "warning: at gamma" in line]


def test_metrics_has_an_accuracy_column_for_each_attribute_beyond_shape_and_color(tmp_path, tiny, monkeypatch):
    import csv

    from shapesort.training.log import METRICS_COLUMNS, VALUE_COLUMNS, RunLog

    infos: list[dict] = []
    write_round = RunLog.write_round
    monkeypatch.setattr(
        RunLog, "write_round", lambda self, s: (infos.extend(e.info for e in s.episodes), write_round(self, s))
    )
    train(tiny(tmp_path, env="shapesort/ShapeSortTexture-v0", trials=4, episodes=6))
    with open(tmp_path / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    at = header.index("color_accuracy")
    assert header[at + 1 : at + 3] == ["size_accuracy", "texture_accuracy"]
    assert [c for c in header if c not in ("size_accuracy", "texture_accuracy", *VALUE_COLUMNS)] == list(
        METRICS_COLUMNS
    )
    assert len(rows) == len(infos) == 6
    for row, info in zip(rows, infos):
        for attribute in ("shape", "color", "size", "texture"):
            assert float(row[f"{attribute}_accuracy"]) == info[f"{attribute}_correct"] / 4
    # a run begun before these columns existed resumes in its own layout
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    keep = [i for i, c in enumerate(header) if c in METRICS_COLUMNS]
    old = [",".join(line.split(",")[i] for i in keep) for line in lines]
    (tmp_path / "metrics.csv").write_text("\r\n".join(old) + "\r\n")
    train(tiny(tmp_path, env="shapesort/ShapeSortTexture-v0", trials=4, episodes=8), explicit={"episodes"})
    with open(tmp_path / "metrics.csv", newline="") as fh:
        table = list(csv.reader(fh))
    assert table[0] == list(METRICS_COLUMNS) and len(table) == 9
    assert all(len(r) == len(METRICS_COLUMNS) for r in table)


def test_v0s_metrics_columns_keep_their_order_and_add_the_value_error_before_the_time(tmp_path, tiny):
    from shapesort.training.log import METRICS_COLUMNS, VALUE_COLUMNS

    train(tiny(tmp_path, episodes=1))
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert header == [*METRICS_COLUMNS[:-1], *VALUE_COLUMNS, "time"]


def test_a_resumed_curriculum_run_stops_only_on_returns_at_its_top_level(tmp_path, tiny):
    # held at level 1 (a threshold of 1.0 needs a perfect level), its greedy returns there are
    # easy; a resume with a low target must not stop on them, nor write model.pt at level 1
    held = dict(curriculum=True, curriculum_threshold=1.0, eval_every=1)
    train(tiny(tmp_path, episodes=12, **held))
    with open(tmp_path / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {row["level"] for row in rows if row["greedy_return"]} == {"1"}
    assert max(float(row["greedy_return"]) for row in rows if row["greedy_return"]) >= -50
    result = train(tiny(tmp_path, episodes=16, stop_at_return=-50.0, **held))
    assert result.stopped_by == "episodes" and result.solved_episode is None
    assert first_reaching(tmp_path, 16, -50.0, level=2) is None
    assert first_reaching(tmp_path, 16, -50.0) is not None  # what the old reading counted


def test_the_summary_names_best_pt_only_when_it_was_written(tmp_path, tiny_flags, capsys):
    # a curriculum run that never reached its top level has no best policy on the whole task
    argv = ["--episodes", "3", "--checkpoint-dir", str(tmp_path), *tiny_flags]
    assert train_cli.main([*argv, "--curriculum", "--curriculum-threshold", "1.0"]) == 0
    out = capsys.readouterr().out
    assert not (tmp_path / "best.pt").exists() and "best.pt" not in out and "model.pt" in out
