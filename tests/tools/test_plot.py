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
    ],
)
def test_unusable_metrics_are_one_line_plot_errors(tmp_path, content, message):
    if content is not None:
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
