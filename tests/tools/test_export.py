"""``shapesort-export``: the ONNX graph of a greedy policy, run by the real onnxruntime, gives the
torch policy's actions; bad input is one line, exit 2, and leaves no file."""

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import onnx  # the test extra brings the export extra: a missing one fails here, not skips
import onnxruntime as ort
import pytest

import shapesort
from conftest import modules_loaded_by
from shapesort import make_env
from shapesort.cli import export as export_cli
from shapesort.errors import ExportError
from shapesort.evaluate import load_policy, model_env
from shapesort.tools.export import METADATA_KEYS, MIN_CHECK, export_policy, sample_observations

SIZE_ENV = "shapesort/ShapeSortSize-v0"


def session(path: Path):
    return ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])


def assert_same_actions(path: Path, model: Path, count: int = 5000, seed: int = 11) -> np.ndarray:
    """onnxruntime's actions on ``count`` observations of the model's env (drawn with a seed the
    export's own check did not use) equal the torch policy's; returns the observations."""
    policy, model_file = load_policy(model)
    env_id, kwargs, trials = model_env(model_file)
    env = make_env(env_id, max_trials=trials, **kwargs)
    obs = sample_observations(env, count, seed=seed)
    env.close()
    q, actions = session(path).run(["q_values", "action"], {"obs": obs})
    expected = policy(obs)
    assert actions.dtype == np.int64 and actions.shape == (count,)
    assert q.dtype == np.float32 and q.shape == (count, 3)
    assert np.array_equal(actions, expected)
    assert np.array_equal(actions, q.argmax(axis=1))
    assert len(np.unique(expected)) > 1 or len(np.unique(obs, axis=0)) > 100  # not one trivial input
    return obs


def nothing_written(folder: Path, before: set[str]) -> bool:
    return {p.name for p in folder.iterdir()} == before


# --------------------------------------------------------------------------- the graph
def test_the_exported_graph_gives_the_torch_policys_actions(trained_run, tmp_path):
    out = tmp_path / "policy.onnx"
    result = export_policy(trained_run.folder, out)
    assert result.out == out and out.is_file() and result.size_bytes == out.stat().st_size
    assert result.checked >= MIN_CHECK and result.model == trained_run.folder / "model.pt"
    assert [p.name for p in tmp_path.iterdir()] == ["policy.onnx"]  # no temp file left
    assert_same_actions(out, result.model)

    s = session(out)
    (inp,) = s.get_inputs()
    assert (inp.name, inp.type) == ("obs", "tensor(float)")
    assert isinstance(inp.shape[0], str) and inp.shape[1:] == [10]  # a dynamic batch axis
    assert [(o.name, o.type) for o in s.get_outputs()] == [("q_values", "tensor(float)"), ("action", "tensor(int64)")]
    for batch in (1, 7):
        q, a = s.run(None, {"obs": np.zeros((batch, 10), np.float32)})
        assert q.shape == (batch, 3) and a.shape == (batch,)


def test_the_graph_records_its_env_and_layout_in_its_metadata(trained_run, tmp_path):
    out = tmp_path / "policy.onnx"
    export_policy(trained_run.folder, out)
    model = onnx.load(str(out))
    onnx.checker.check_model(model)
    meta = {p.key: p.value for p in model.metadata_props}
    assert set(meta) == set(METADATA_KEYS)
    assert meta["env_id"] == "shapesort/ShapeSort-v0" and json.loads(meta["env_kwargs"]) == {}
    assert json.loads(meta["action_names"]) == ["left", "right", "drop"]
    assert json.loads(meta["observation_shape"]) == [10]
    assert "shape one-hot (circle, triangle, square, cross)" in meta["observation_layout"]
    assert "[9] x / 800" in meta["observation_layout"]
    assert meta["shapesort_version"] == shapesort.__version__
    assert session(out).get_modelmeta().custom_metadata_map["env_id"] == meta["env_id"]  # what a controller reads


def test_a_size_v0_model_exports_with_its_own_input_shape(tiny, tmp_path):
    from shapesort.train import train

    result = train(tiny(tmp_path / "run", env=SIZE_ENV, episodes=2))
    out = tmp_path / "size.onnx"
    exported = export_policy(result.model_path, out)
    assert exported.env_id == SIZE_ENV and exported.input_shape == ["batch", 14]
    assert session(out).get_inputs()[0].shape[1:] == [14]
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert meta["env_id"] == SIZE_ENV and "size one-hot (small, medium, large, huge)" in meta["observation_layout"]
    obs = assert_same_actions(out, result.model_path, count=4096)
    fourier = train(tiny(tmp_path / "fourier", env=SIZE_ENV, episodes=2, fourier=4))
    export_policy(fourier.model_path, tmp_path / "fourier.onnx")  # the features are in the graph
    assert session(tmp_path / "fourier.onnx").get_inputs()[0].shape[1:] == [14]
    assert_same_actions(tmp_path / "fourier.onnx", fourier.model_path, count=4096)
    walked = obs[: 4096 - 4096 // 4]  # the episodes' part (the rest is observation_space.sample())
    assert set(np.unique(walked[:, 0])) == {0.0, 0.5, 1.0}  # every stage of the three was compared


def test_the_check_draws_valid_observations_from_every_stage():
    env = make_env("shapesort/ShapeSort-v0")
    obs = sample_observations(env, MIN_CHECK, seed=3)
    assert obs.shape == (MIN_CHECK, 10) and obs.dtype == np.float32
    assert all(env.observation_space.contains(o) for o in obs)
    walked = obs[: MIN_CHECK - MIN_CHECK // 4]
    assert set(np.unique(walked[:, 0])) == {0.0, 1.0}  # both stages
    assert walked[:, 9].min() < 0.2 and walked[:, 9].max() > 0.8  # walks that reach both sides
    assert np.array_equal(obs, sample_observations(env, MIN_CHECK, seed=3))  # one seed fixes them


def test_a_graph_whose_actions_differ_is_refused_and_nothing_is_written(trained_run, tmp_path, monkeypatch, capsys):
    """The check is real: a graph of a perturbed network fails it, and --out keeps what it held."""
    import torch

    from shapesort.tools import export

    real = export.to_onnx

    def perturbed(net, *args, **kwargs):
        wrong = type(net)(**net.architecture())
        wrong.load_state_dict(net.state_dict())
        with torch.no_grad():
            wrong.net[-1].bias.copy_(torch.tensor([0.0, 0.0, 1e6]))  # always "drop"
        return real(wrong, *args, **kwargs)

    monkeypatch.setattr(export, "to_onnx", perturbed)
    out = tmp_path / "policy.onnx"
    out.write_bytes(b"the previous export")
    with pytest.raises(ExportError, match="differs from the torch policy"):
        export_policy(trained_run.folder, out)
    assert export_cli.main(["--model", str(trained_run.folder / "model.pt"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shapesort-export: error:") and "\n" not in err and "not written" in err, err
    assert out.read_bytes() == b"the previous export" and [p.name for p in tmp_path.iterdir()] == ["policy.onnx"]


# --------------------------------------------------------------------------- the command
def test_the_cli_json_is_one_object_and_the_file_it_names(trained_run, tmp_path):
    out = tmp_path / "policy.onnx"
    argv = [sys.executable, "-m", "shapesort", "export", "--model", str(trained_run.folder), "--out", str(out)]
    done = subprocess.run([*argv, "--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.endswith("\n") and done.stdout.count("\n") == 1, done.stdout
    data = json.loads(done.stdout)
    assert data["out"] == str(out) and data["bytes"] == out.stat().st_size > 0
    assert data["input_name"] == "obs" and data["input_shape"] == ["batch", 10] and data["input_dtype"] == "float32"
    assert data["output_names"] == ["q_values", "action"]
    assert data["output_shapes"] == {"q_values": ["batch", 3], "action": ["batch"]}
    assert data["env"] == "shapesort/ShapeSort-v0" and data["checked_observations"] >= MIN_CHECK
    assert "Traceback" not in done.stderr and "Warning" not in done.stderr


def test_the_cli_text_report_names_the_file_and_the_check(trained_run, tmp_path, capsys):
    out = tmp_path / "policy.onnx"
    assert export_cli.main(["--model", str(trained_run.folder / "model.pt"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out}" in text and "obs float32 [batch, 10]" in text and "on 4096 observations" in text


@pytest.fixture
def unwritable_folder(tmp_path):
    """A folder in which no file can be made: read-only bits, or (as root, whom they do not
    stop) sysfs, which makes no regular files for anyone."""
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    for folder in (locked, Path("/sys")):
        try:
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError:
            yield folder
            break
    else:
        pytest.skip("no folder here refuses new files")
    locked.chmod(0o700)


@pytest.mark.parametrize("case", ["not a model", "not .onnx", "no --out", "unwritable", "no folder", "a folder"])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(case, trained_run, tmp_path, capsys, request):
    folder = tmp_path / "out"
    folder.mkdir()
    model, out = str(trained_run.folder), folder / "policy.onnx"
    if case == "not a model":
        model = str(tmp_path / "notes.txt")
        Path(model).write_text("a,b\n1,2\n")
    elif case == "not .onnx":
        out = folder / "policy.pt"
    elif case == "unwritable":
        folder = request.getfixturevalue("unwritable_folder")
        out = folder / "policy.onnx"
    elif case == "no folder":
        out = folder / "missing" / "policy.onnx"
    elif case == "a folder":
        out = folder / "also.onnx"
        out.mkdir()
    before = {p.name for p in folder.iterdir()}
    argv = ["--model", model] + ([] if case == "no --out" else ["--out", str(out)])
    assert export_cli.main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert captured.out == "" and err.startswith("shapesort-export: error:") and "\n" not in err, err
    expected = {
        "not a model": "not a shapesort model or checkpoint",
        "not .onnx": "must be a .onnx file",
        "no --out": "--out FILE is required",
        "unwritable": "cannot write in",
        "no folder": "no folder",
        "a folder": "is a folder",
    }[case]
    assert expected in err
    assert nothing_written(folder, before)


def test_bad_check_or_seed_in_python_is_an_export_error_and_writes_nothing(trained_run, tmp_path):
    for kwargs, words in (({"seed": -1}, "seed: expected an integer in [0, 2**63), got -1"),
                          ({"check": 1.5}, "check: expected an integer"), ({"seed": True}, "seed:")):  # fmt: skip
        with pytest.raises(ExportError, match=re.escape(words)):  # numpy's bare ValueError, for seed=-1
            export_policy(trained_run.folder, tmp_path / "p.onnx", **kwargs)
    assert not list(tmp_path.iterdir())


def test_a_hostile_model_file_is_refused_without_running_it(bad_kind, trained_run, bad_files, tmp_path, capfd):
    path = bad_files.make(bad_kind, trained_run.folder / "model.pt", tmp_path / "bad.pt")
    out = tmp_path / "policy.onnx"
    assert export_cli.main(["--model", str(path), "--out", str(out)]) == 2
    captured = capfd.readouterr()
    assert "PWNED" not in captured.out + captured.err and not bad_files.marker.exists()
    err = captured.err.strip()
    assert err.startswith("shapesort-export: error:") and str(path) in err and "\n" not in err, err
    assert not out.exists()


def test_missing_onnx_packages_name_the_extra(trained_run, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime now raises ImportError
    out = tmp_path / "policy.onnx"
    assert export_cli.main(["--model", str(trained_run.folder), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shapesort-export: error:") and "\n" not in err
    assert 'pip install -e ".[export]"' in err and "onnxruntime" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_the_export_help_loads_no_torch():
    code = "from shapesort.cli.export import build_parser\nbuild_parser().format_help()"
    assert modules_loaded_by(code, "torch", "onnx", "shapesort.training.options") == ["shapesort.training.options"]
    done = subprocess.run(
        [sys.executable, "-m", "shapesort", "export", "--help"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and "shapesort-export" in done.stdout and "--out FILE" in done.stdout


def test_a_pixel_model_exports_its_cnn_and_takes_frames_of_0_to_255(tiny, tmp_path):
    from shapesort.train import train

    pixels = "shapesort/ShapeSortPixels-v0"
    result = train(tiny(tmp_path / "run", env=pixels, trials=1, episodes=1, batch_size=8, learning_starts=8))
    out = tmp_path / "pixels.onnx"
    exported = export_policy(result.model_path, out)
    assert exported.env_id == pixels and exported.input_shape == ["batch", 64, 64, 3]
    obs = assert_same_actions(out, result.model_path, count=4096)
    assert obs.shape == (4096, 64, 64, 3) and obs.max() > 1  # raw pixel values, not scaled ones
