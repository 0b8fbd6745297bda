"""A model file records the env it was trained on, and eval plays that env by default."""

import json

import torch

from shapesort.cli.eval import main as eval_main
from shapesort.files.checkpoint import read_model
from shapesort.registration import ENV_ID
from shapesort.train import train


def test_a_model_records_its_env_and_eval_defaults_to_its_trials(tmp_path, tiny, capsys):
    train(tiny(tmp_path, episodes=2, trials=2))
    model = read_model(tmp_path / "model.pt")
    assert (model.env_id, model.env_kwargs) == (ENV_ID, {"max_trials": 2})
    assert eval_main(["--model", str(tmp_path / "model.pt"), "--episodes", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["env"], data["trials"]) == (ENV_ID, 2)
    # a flag still wins
    assert eval_main(["--model", str(tmp_path / "model.pt"), "--episodes", "1", "--trials", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["trials"] == 3


def test_a_0_1_0_model_without_env_fields_gets_the_v0_env_and_its_trials(tmp_path, tiny):
    train(tiny(tmp_path, episodes=1, trials=4))
    data = torch.load(tmp_path / "model.pt", weights_only=True)
    del data["env_id"], data["env_kwargs"]
    torch.save(data, tmp_path / "old.pt")
    model = read_model(tmp_path / "old.pt")
    assert (model.env_id, model.env_kwargs) == (ENV_ID, {"max_trials": 4})
    checkpoint_as_model = read_model(tmp_path / "checkpoint.pt")
    assert checkpoint_as_model.env_kwargs == {"max_trials": 4}


def test_a_checkpoint_plays_the_env_and_kwargs_its_run_trains_on(tmp_path, tiny, capsys):
    # an interrupted run leaves only checkpoint.pt: eval and export must read its env from it
    size = "shapesort/ShapeSortSize-v0"
    train(tiny(tmp_path / "size", env=size, episodes=2, trials=3))
    model = read_model(tmp_path / "size" / "checkpoint.pt")
    assert (model.env_id, model.env_kwargs) == (size, {"max_trials": 3})
    for name in ("model.pt", "best.pt"):
        (tmp_path / "size" / name).unlink(missing_ok=True)
    assert eval_main(["--model", str(tmp_path / "size"), "--episodes", "1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["env"], data["trials"]) == (size, 3)
    kwargs = {"attributes": ["color", "shape"]}
    train(tiny(tmp_path / "swapped", env_kwargs=kwargs, episodes=1))
    model = read_model(tmp_path / "swapped" / "checkpoint.pt")
    assert model.env_kwargs == {**kwargs, "max_trials": tiny(tmp_path).trials}
