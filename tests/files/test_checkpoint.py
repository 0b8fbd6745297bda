"""The file formats: atomic writes, round trips through the writers and readers, and one-line
errors that name the file and the field for a file that lacks one or holds the wrong type."""

import dataclasses
import shutil

import pytest
import torch

import shapesort
from conftest import assert_same
from shapesort.agent import QNetwork
from shapesort.errors import CheckpointError, ShapeSortError
from shapesort.files.atomic import atomic_write
from shapesort.files.checkpoint import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_NAME,
    FORMAT_VERSION,
    MODEL_FORMAT,
    PREVIOUS_NAME,
    ModelFile,
    TrainingState,
    atomic_save,
    read_checkpoint,
    read_latest_checkpoint,
    read_model,
    safe_load,
    write_checkpoint,
    write_model,
)  # fmt: skip
from shapesort.files.torch_files import CHECKPOINT_VERSION

MODEL_FIELDS = [f.name for f in dataclasses.fields(ModelFile)]
REQUIRED_MODEL_FIELDS = [
    f.name
    for f in dataclasses.fields(ModelFile)
    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
]
STATE_FIELDS = [f.name for f in dataclasses.fields(TrainingState)]
#: the fields that 0.1.0's checkpoints hold; those added since have defaults
REQUIRED_STATE_FIELDS = [f.name for f in dataclasses.fields(TrainingState) if f.default is dataclasses.MISSING]


def test_atomic_save_never_leaves_a_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "x.pt"
    atomic_save({"format": "shapesort-model", "version": 1, "a": 1}, target)

    def crash(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", crash)
    with pytest.raises(KeyboardInterrupt):
        atomic_save({"a": 2}, target)
    monkeypatch.undo()
    assert safe_load(target, expected_format="shapesort-model")["a"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["x.pt"]


def test_a_write_that_fails_half_way_keeps_the_old_file_and_no_temp_file(tmp_path):
    target = tmp_path / "x.bin"
    atomic_write(target, lambda fh: fh.write(b"old"))

    def half(fh):
        fh.write(b"new, but")
        raise OSError(28, "No space left on device")

    with pytest.raises(CheckpointError, match="x.bin: could not be written .No space left on device"):
        atomic_write(target, half)
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["x.bin"]


def test_a_model_file_round_trips(tmp_path):
    net = QNetwork(hidden=32)
    model = ModelFile(
        architecture=net.architecture(), policy_net=net.state_dict(), config={"seed": 4, "gamma": 0.9},
        episode=12, greedy_return=87.5, shapesort_version=shapesort.__version__,
    )  # fmt: skip
    write_model(tmp_path / "m.pt", model)
    back = read_model(tmp_path / "m.pt")
    assert isinstance(back, ModelFile)
    assert_same(back, model)
    raw = safe_load(tmp_path / "m.pt", expected_format=MODEL_FORMAT)
    assert raw["format"] == MODEL_FORMAT and raw["version"] == FORMAT_VERSION


def test_a_training_state_round_trips_and_rotates(trained_run, tmp_path):
    saved = read_checkpoint(trained_run.folder / CHECKPOINT_NAME)
    assert isinstance(saved, TrainingState) and saved.episode == 3
    write_checkpoint(tmp_path, saved)
    back = read_checkpoint(tmp_path / CHECKPOINT_NAME)
    assert_same(back, saved)
    assert not (tmp_path / PREVIOUS_NAME).exists()  # nothing to keep yet
    later = dataclasses.replace(saved, episode=4)
    write_checkpoint(tmp_path, later)
    assert read_checkpoint(tmp_path / CHECKPOINT_NAME).episode == 4
    assert read_checkpoint(tmp_path / PREVIOUS_NAME).episode == 3
    write_checkpoint(tmp_path, dataclasses.replace(saved, episode=5), rotate=False)
    assert read_checkpoint(tmp_path / CHECKPOINT_NAME).episode == 5
    assert read_checkpoint(tmp_path / PREVIOUS_NAME).episode == 3
    raw = safe_load(tmp_path / CHECKPOINT_NAME, expected_format=CHECKPOINT_FORMAT)
    assert raw["format"] == CHECKPOINT_FORMAT and raw["version"] == CHECKPOINT_VERSION


def test_read_model_reads_a_checkpoints_policy(trained_run):
    saved = read_checkpoint(trained_run.folder / CHECKPOINT_NAME)
    model = read_model(trained_run.folder / CHECKPOINT_NAME)
    assert isinstance(model, ModelFile)
    assert_same(model.policy_net, saved.agent["policy_net"])
    assert (model.architecture, model.episode, model.config) == (saved.architecture, 3, saved.config)
    # after the last round the checkpoint and model.pt hold the same policy
    assert_same(read_model(trained_run.folder / "model.pt").policy_net, model.policy_net)


def test_read_latest_checkpoint_falls_back_to_the_previous_one(trained_run, tmp_path):
    messages = []
    assert read_latest_checkpoint(tmp_path, messages.append) == (None, False)
    for name in (CHECKPOINT_NAME, PREVIOUS_NAME):
        shutil.copy(trained_run.folder / name, tmp_path / name)
    shutil.copytree(trained_run.folder / "buffer", tmp_path / "buffer")  # the replay segments they name
    state, from_previous = read_latest_checkpoint(tmp_path, messages.append)
    assert (state.episode, from_previous, messages) == (3, False, [])
    (tmp_path / CHECKPOINT_NAME).write_bytes(b"garbage")
    state, from_previous = read_latest_checkpoint(tmp_path, messages.append)
    assert (state.episode, from_previous) == (2, True)
    (message,) = messages
    assert "previous checkpoint" in message and PREVIOUS_NAME in message and "\n" not in message
    (tmp_path / PREVIOUS_NAME).write_bytes(b"garbage too")
    with pytest.raises(CheckpointError, match=CHECKPOINT_NAME):  # the newer file's problem
        read_latest_checkpoint(tmp_path, messages.append)


def _raw(path):
    return torch.load(path, map_location="cpu", weights_only=True)


def _assert_one_line_naming(err, path, field):
    message = str(err.value)
    assert isinstance(err.value, ShapeSortError)
    assert "\n" not in message and message.startswith(f"{path}:") and repr(field) in message


@pytest.mark.parametrize("field", REQUIRED_MODEL_FIELDS)
def test_a_model_file_without_a_field_names_the_file_and_the_field(field, trained_run, tmp_path):
    data = _raw(trained_run.folder / "model.pt")
    del data[field]
    torch.save(data, tmp_path / "model.pt")
    with pytest.raises(CheckpointError) as err:
        read_model(tmp_path / "model.pt")
    _assert_one_line_naming(err, tmp_path / "model.pt", field)
    assert "holds no" in str(err.value)


def test_a_checkpoint_of_0_1_0_without_the_path_fields_reads_with_their_defaults(trained_run, tmp_path):
    data = _raw(trained_run.folder / CHECKPOINT_NAME)
    for name in set(STATE_FIELDS) - set(REQUIRED_STATE_FIELDS):
        del data[name]
    torch.save(data, tmp_path / CHECKPOINT_NAME)
    state = read_checkpoint(tmp_path / CHECKPOINT_NAME)
    assert state.greedy_steps != state.greedy_steps and state.episode == data["episode"]  # NaN: not known


@pytest.mark.parametrize("field", MODEL_FIELDS)
def test_a_model_file_with_a_field_of_the_wrong_type_names_the_file_and_the_field(field, trained_run, tmp_path):
    data = _raw(trained_run.folder / "model.pt")
    data[field] = 7 if field in ("shapesort_version", "env_id") else "seven"
    torch.save(data, tmp_path / "model.pt")
    with pytest.raises(CheckpointError) as err:
        read_model(tmp_path / "model.pt")
    _assert_one_line_naming(err, tmp_path / "model.pt", field)
    assert ("is a int" if field in ("shapesort_version", "env_id") else "is a str") in str(err.value)


@pytest.mark.parametrize("field", REQUIRED_STATE_FIELDS)
def test_a_checkpoint_without_a_field_names_the_file_and_the_field(field, trained_run, tmp_path):
    data = _raw(trained_run.folder / CHECKPOINT_NAME)
    del data[field]
    torch.save(data, tmp_path / CHECKPOINT_NAME)
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(tmp_path / CHECKPOINT_NAME)
    _assert_one_line_naming(err, tmp_path / CHECKPOINT_NAME, field)
    assert "holds no" in str(err.value)


@pytest.mark.parametrize("field", STATE_FIELDS)
def test_a_checkpoint_with_a_field_of_the_wrong_type_names_the_file_and_the_field(field, trained_run, tmp_path):
    data = _raw(trained_run.folder / CHECKPOINT_NAME)
    data[field] = 7 if field == "shapesort_version" else "seven"
    torch.save(data, tmp_path / CHECKPOINT_NAME)
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(tmp_path / CHECKPOINT_NAME)
    _assert_one_line_naming(err, tmp_path / CHECKPOINT_NAME, field)


@pytest.mark.parametrize("field", ["episode", "env_steps", "metrics_rows"])
def test_a_bool_is_not_a_count(field, trained_run, tmp_path):
    data = _raw(trained_run.folder / CHECKPOINT_NAME)
    data[field] = True
    torch.save(data, tmp_path / CHECKPOINT_NAME)
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(tmp_path / CHECKPOINT_NAME)
    _assert_one_line_naming(err, tmp_path / CHECKPOINT_NAME, field)


@pytest.mark.parametrize("kind", ["empty", "truncated", "random", "pickle", "directory", "version", "format"])
@pytest.mark.parametrize("reader", [read_model, read_checkpoint])
def test_hostile_files_are_one_line_errors_naming_the_file(kind, reader, trained_run, bad_files, tmp_path, capfd):
    path = bad_files.make(kind, trained_run.folder / CHECKPOINT_NAME, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError) as err:
        reader(path)
    message = str(err.value)
    assert message.startswith(f"{path}:") and "\n" not in message and bad_files.reasons[kind] in message
    assert not bad_files.marker.exists() and "PWNED" not in "".join(capfd.readouterr())


@pytest.mark.parametrize("reader", [read_model, read_checkpoint])
def test_a_missing_file_is_one_line(reader, tmp_path):
    with pytest.raises(CheckpointError, match="nope.pt: no such file$"):
        reader(tmp_path / "nope.pt")


def test_a_model_file_is_not_a_checkpoint(trained_run):
    with pytest.raises(CheckpointError, match="model.pt: not a shapesort checkpoint file$"):
        read_checkpoint(trained_run.folder / "model.pt")


def test_the_hostile_pickle_really_runs_code_when_loaded_unsafely(trained_run, bad_files, tmp_path, capfd):
    """The check of the test above: an unsafe load of that file does run its code."""
    import pickle

    path = bad_files.make("pickle", trained_run.folder / CHECKPOINT_NAME, tmp_path / "bad.pt")
    pickle.loads(path.read_bytes())  # what torch.load(weights_only=False) would do
    assert bad_files.marker.exists() and "PWNED" in capfd.readouterr().out
