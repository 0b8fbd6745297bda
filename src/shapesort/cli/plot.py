"""``shapesort-plot``: learning curves (return and accuracy against episodes) from run folders."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from shapesort.cli import parser, print_json, run
from shapesort.settings import add_options, at_least, check_fields, parse_options, setting

PROG = "shapesort-plot"


@dataclass
class PlotOptions:
    folders: list[Path] = setting(
        [], "training folders (each with a metrics.csv)", type=Path, positional=True, metavar="FOLDER"
    )
    out: Path | None = setting(
        None,
        "PNG to write (none: FOLDER/learning_curve.png for one folder, curves.png for several)",
        type=Path,
        optional=True,
        metavar="PNG",
    )
    smooth: int = setting(10, "moving-mean window in episodes (1: none)", type=int, bounds=at_least(1))
    title: str | None = setting(None, "a title over both panels", type=str, optional=True)
    json: bool = setting(False, "print exactly one JSON object (the PNG written) on stdout", type=bool)

    def __post_init__(self) -> None:
        check_fields(self)


def _plot(opts: PlotOptions) -> int:
    from shapesort.plot import plot_runs

    folders = opts.folders
    out = opts.out or (folders[0] / "learning_curve.png" if len(folders) == 1 else Path("curves.png"))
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


if __name__ == "__main__":
    sys.exit(main())
