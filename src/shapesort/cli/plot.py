"""``shapesort-plot``: learning curves (return and accuracy against episodes) from run folders."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from shapesort.cli import collector_paused, parser, print_json, run
from shapesort.files.names import CURVE_NAME, METRICS_NAME
from shapesort.training.options import add_options, at_least, options, parse_options, setting

PROG = "shapesort-plot"


@options
class PlotOptions:
    """The options of shapesort-plot; the docstring under each is its --help."""

    folders: list[Path] = setting([], Path, positional=True, metavar="FOLDER")
    """training folders (each with a metrics.csv), or their metrics.csv files"""
    out: Path | None = setting(None, Path, optional=True, metavar="PNG")
    """image to write, .png (or .svg, .pdf); none: FOLDER/learning_curve.png for one folder, curves.png for several"""
    smooth: int = setting(10, int, at_least(1))
    """moving-mean window in episodes (1: none)"""
    title: str | None = setting(None, str, optional=True)
    """a title over both panels"""
    json: bool = setting(False, bool)
    """print exactly one JSON object (the PNG written) on stdout"""


def _plot(opts: PlotOptions) -> int:
    from shapesort.tools.plot import plot_runs

    folders = [f.parent if f.name == METRICS_NAME and f.is_file() else f for f in opts.folders]  # a run's own csv
    out = opts.out or (folders[0] / CURVE_NAME if len(folders) == 1 else Path("curves.png"))
    with collector_paused():  # matplotlib's import
        written = plot_runs(folders, out, smooth=opts.smooth, title=opts.title)
    if opts.json:
        print_json({"png": str(written), "runs": [str(f) for f in folders]})
    else:
        print(written)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = parser(PROG, "Plot learning curves (return and accuracy against episodes) from training folders.")
    add_options(p, PlotOptions)
    opts, _ = parse_options(PlotOptions, p, argv)
    return run(PROG, lambda: _plot(opts))
