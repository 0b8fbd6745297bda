"""Learning curves from metrics.csv: ``load_metrics`` and ``plot_runs``."""

import csv

import numpy as np
import pytest

from shapesort.errors import PlotError, ShapeSortError
from shapesort.tools.plot import load_metrics, plot_runs

PNG = b"\x89PNG\r\n\x1a\n"


def test_load_metrics_reads_every_column_of_a_run(trained_run):
    m = load_metrics(trained_run.folder)
    with open(trained_run.folder / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert set(m) == set(rows[0]) and all(len(column) == len(rows) == 3 for column in m.values())
    np.testing.assert_array_equal(m["episode"], [1, 2, 3])
    assert m["env_steps"][-1] == trained_run.result.env_steps
    assert np.array_equal(load_metrics(trained_run.folder / "metrics.csv")["return"], m["return"])


def test_blank_cells_are_nan(tmp_path):
    (tmp_path / "metrics.csv").write_text("episode,return,loss\n1,-10,\n2,20,0.5\n")
    m = load_metrics(tmp_path)
    assert np.isnan(m["loss"][0]) and m["loss"][1] == 0.5


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "no such file"),
        ("episode,return\n", "holds no episodes"),
        ("episode,return\n1,lots\n", "not a shapesort"),
        (b"\xff\xfe\x00\x01", "not a shapesort metrics file"),
    ],
)
def test_unusable_metrics_are_one_line_plot_errors(tmp_path, content, message):
    if isinstance(content, bytes):
        (tmp_path / "metrics.csv").write_bytes(content)
    elif content is not None:
        (tmp_path / "metrics.csv").write_text(content)
    with pytest.raises(PlotError, match=message) as err:
        load_metrics(tmp_path)
    assert isinstance(err.value, ShapeSortError) and "\n" not in str(err.value)
    assert str(tmp_path / "metrics.csv") in str(err.value)


def test_plot_runs_writes_a_png_for_one_and_several_runs(trained_run, tmp_path):
    one = plot_runs([trained_run.folder], tmp_path / "one.png")
    assert one == tmp_path / "one.png" and one.read_bytes()[:8] == PNG
    several = plot_runs([trained_run.folder] * 3, tmp_path / "sub" / "three.png", smooth=1, title="three")
    assert several.read_bytes()[:8] == PNG and several.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.rglob("*.png")) == ["one.png", "three.png"]


def test_one_run_named_alone_is_plotted_and_no_run_or_no_smoothing_window_is_refused(trained_run, tmp_path):
    # a folder named alone was read as a sequence of its letters ("o: no such file")
    assert plot_runs(trained_run.folder, tmp_path / "alone.png").read_bytes()[:8] == PNG
    assert plot_runs(str(trained_run.folder), tmp_path / "alone.png").read_bytes()[:8] == PNG
    for folders, smooth, words in (([], 10, "no run folder to plot"), ([trained_run.folder], 0, "smooth: expected")):
        with pytest.raises(PlotError, match=words):
            plot_runs(folders, tmp_path / "no.png", smooth=smooth)
    assert not (tmp_path / "no.png").exists()


@pytest.mark.parametrize("name", ["curve.txt", "curve", "."])
def test_an_out_that_names_no_image_format_is_refused_and_nothing_is_written(trained_run, tmp_path, name):
    out = tmp_path / "plots" / name
    (tmp_path / "plots").mkdir()
    with pytest.raises(PlotError, match=r"is no image file's name: end it in \.png \(or \.svg, \.pdf\)"):
        plot_runs([trained_run.folder], out)
    assert list((tmp_path / "plots").iterdir()) == []


def test_a_plot_is_written_whole_or_not_at_all_in_the_format_its_name_says(trained_run, tmp_path, monkeypatch):
    import matplotlib.figure

    svg = plot_runs([trained_run.folder], tmp_path / "curve.svg")
    assert svg.read_bytes().lstrip().startswith(b"<?xml")

    def cut_short(fig, fh, **kwargs):
        fh.write(PNG)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", cut_short)
    with pytest.raises(ShapeSortError, match="curve.png: could not be written .No space left on device"):
        plot_runs([trained_run.folder], tmp_path / "curve.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.svg"]  # no half file, no temp file


def test_an_out_under_a_file_is_a_one_line_plot_error(trained_run, tmp_path):
    (tmp_path / "a-file").write_text("")
    with pytest.raises(PlotError, match="a-file: cannot create the folder"):
        plot_runs([trained_run.folder], tmp_path / "a-file" / "curve.png")


def test_the_accuracy_panel_is_the_mean_over_every_stage_the_run_sorts_by(tmp_path):
    from shapesort.tools.plot import _sorting_accuracy

    (tmp_path / "metrics.csv").write_text(
        "episode,return,shape_accuracy,color_accuracy,size_accuracy,both_correct_rate\n1,5,1.0,0.5,0.0,0.0\n"
    )
    np.testing.assert_allclose(_sorting_accuracy(load_metrics(tmp_path), tmp_path), [0.5])  # not (1 + 0.5) / 2


def test_metrics_without_accuracy_columns_are_a_one_line_plot_error(tmp_path):
    (tmp_path / "metrics.csv").write_text("episode,env_steps,return\n1,5,3\n")
    with pytest.raises(PlotError, match="no episode, return or accuracy column"):
        plot_runs([tmp_path], tmp_path / "out.png")
    assert not (tmp_path / "out.png").exists()


def test_runs_of_tasks_with_other_best_returns_are_not_averaged(trained_run, tmp_path):
    import json
    import shutil

    size = tmp_path / "size"
    size.mkdir()
    shutil.copy(trained_run.folder / "metrics.csv", size / "metrics.csv")
    (size / "config.json").write_text(json.dumps({"env": "shapesort/ShapeSortSize-v1", "trials": 5}))
    with pytest.raises(PlotError, match=r"different best returns \(150, 200\): plot each task's runs apart"):
        plot_runs([trained_run.folder, size], tmp_path / "mixed.png")
    assert not (tmp_path / "mixed.png").exists()
