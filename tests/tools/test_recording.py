"""Recording the greedy agent to a GIF (``shapesort-eval --record``), and its errors."""

import sys

import numpy as np
import pytest
from PIL import Image

from shapesort.cli.eval import main
from shapesort.errors import RecordingError, ShapeSortError
from shapesort.evaluate import evaluate
from shapesort.rules.baselines import oracle_policy
from shapesort.tools.recording import check_recording, write_video


def test_eval_records_a_small_gif(trained_run, tmp_path, capsys):
    out = tmp_path / "agent.gif"
    argv = ["--model", str(trained_run.folder / "model.pt"), "--episodes", "2", "--trials", "1", "--record", str(out)]
    assert main(argv) == 0
    with Image.open(out) as gif:
        assert gif.n_frames > 10 and gif.size == (400, 300)
    assert out.stat().st_size < 3_000_000
    assert "recorded 1 episode" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["agent.gif"]  # no temp file left


@pytest.mark.parametrize(
    "target, message",
    [("agent.avi", ".gif or .mp4"), ("no/dir/agent.gif", "does not exist"),
     ("made.gif", "made.gif: is a folder; name the file to write"), ("a-file/agent.gif", "a-file is not a folder")],
)  # fmt: skip
def test_eval_record_bad_targets_fail_at_start(trained_run, tmp_path, capsys, target, message):
    made = {"made.gif": lambda p: p.mkdir(), "a-file/agent.gif": lambda p: p.parent.write_text("")}
    made.get(target, lambda p: None)(tmp_path / target)
    before = sorted(tmp_path.iterdir())
    assert main(["--model", str(trained_run.folder / "model.pt"), "--record", str(tmp_path / target)]) == 2
    err = capsys.readouterr().err
    assert message in err and "evaluating" not in err and err.count("\n") == 1  # before any episode
    assert sorted(tmp_path.iterdir()) == before


def test_a_bad_recording_is_the_one_line_when_the_model_is_a_run_folder(trained_run, tmp_path, capsys):
    # the folder's note ("evaluating .../model.pt") came first: two lines for one mistake
    assert main(["--model", str(trained_run.folder), "--record", str(tmp_path / "no" / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err


def test_eval_record_without_imageio_names_the_pip_command(trained_run, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio", None)  # import imageio now raises ImportError
    assert main(["--model", str(trained_run.folder / "model.pt"), "--record", str(tmp_path / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert "pip install imageio" in err and err.count("\n") == 1


def test_an_mp4_without_imageio_ffmpeg_names_the_pip_command(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(RecordingError, match="pip install imageio-ffmpeg"):
        check_recording(tmp_path / "a.mp4")
    check_recording(tmp_path / "a.gif")  # a GIF needs imageio alone


def test_recording_a_human_window_is_refused(trained_run, tmp_path, capsys):
    argv = ["--model", str(trained_run.folder / "model.pt"), "--render", "human", "--record", str(tmp_path / "a.gif")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("shapesort-eval: error: --record") and err.count("\n") == 1
    assert not (tmp_path / "a.gif").exists()


def test_a_recording_keeps_each_frame_at_its_own_size_as_it_comes(trained_run, tmp_path, monkeypatch):
    """Each frame is shrunk to the GIF's size as it arrives: a long evaluation holds a quarter
    of its full-size frames, not all of them until the end."""
    import shapesort.tools.recording as recording

    kept = []
    real_write = recording.write_video
    monkeypatch.setattr(
        recording, "write_video", lambda frames, path, **kw: (kept.extend(frames), real_write(frames, path, **kw))
    )
    argv = [
        "--model",
        str(trained_run.folder / "model.pt"),
        "--episodes",
        "1",
        "--trials",
        "1",
        "--record",
        str(tmp_path / "a.gif"),
    ]
    assert main(argv) == 0
    assert kept and all(frame.shape == (300, 400, 3) for frame in kept)  # the window's 600x800, halved
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.size == (400, 300)


def test_write_video_writes_a_downscaled_gif(tmp_path):
    frames = []
    evaluate(oracle_policy, episodes=1, seed=0, max_trials=1, render_mode="rgb_array", on_frame=frames.append)
    path = write_video(frames, tmp_path / "oracle.gif", scale=0.25)
    assert path == tmp_path / "oracle.gif"
    with Image.open(path) as gif:
        assert gif.n_frames == len(frames) and gif.size == (200, 150)


def test_write_video_into_a_missing_folder_is_a_recording_error(tmp_path):
    frame = np.zeros((600, 800, 3), dtype=np.uint8)
    with pytest.raises(RecordingError, match="could not be written") as err:
        write_video([frame, frame], tmp_path / "missing" / "a.gif")
    assert isinstance(err.value, ShapeSortError) and "\n" not in str(err.value)


def test_record_episodes_without_record_is_refused(trained_run, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["--model", str(trained_run.folder / "model.pt"), "--record-episodes", "3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shapesort-eval: error: --record-episodes") and "--record OUT" in err
    assert err.count("\n") == 1 and not list(tmp_path.iterdir())
