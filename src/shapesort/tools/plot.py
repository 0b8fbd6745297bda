"""Learning curves from ``metrics.csv``: the API behind ``shapesort-plot DIR [DIR ...]``.

matplotlib runs headless (the Agg backend); nothing here opens a window.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shapesort.errors import PlotError, one_line
from shapesort.files.atomic import atomic_write
from shapesort.files.names import METRICS_NAME
from shapesort.rules.spec import DEFAULT_TRIALS, ENV_ID, VARIANTS
from shapesort.rules.task import task_of


def load_metrics(folder: Path) -> dict[str, np.ndarray]:
    """The columns of ``folder/metrics.csv`` as float arrays (blank cells are NaN)."""
    path = Path(folder)
    if path.is_dir():
        path = path / METRICS_NAME
    if not path.is_file():
        raise PlotError(f"{path}: no such file (train into this folder first)")
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (UnicodeDecodeError, csv.Error) as err:
        raise PlotError(f"{path}: is not a shapesort metrics file ({one_line(err, 60)})") from None
    if not rows:
        raise PlotError(f"{path}: holds no episodes yet")
    try:
        return {key: np.array([float(r[key]) if r[key] not in ("", None) else np.nan for r in rows]) for key in rows[0]}
    except ValueError as err:
        raise PlotError(f"{path}: is not a shapesort metrics file ({err})") from None


def run_best_return(folder: Path) -> float:
    """The best episode return of the env a run trained on, from its config.json (v0's 150
    for a folder without one, as 0.1.0's runs)."""
    import json

    try:
        config = json.loads((Path(folder) / "config.json").read_text())
        env_id = config.get("env", ENV_ID)
        env_id = env_id if env_id in VARIANTS else ENV_ID
        return task_of(env_id, config.get("env_kwargs") or {}).best_return(int(config.get("trials", DEFAULT_TRIALS)))
    except (OSError, ValueError, TypeError, AttributeError):
        return task_of(ENV_ID).best_return()


def bootstrap_ci(
    samples: np.ndarray, *, level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile bootstrap interval of the mean over axis 0 (runs) at each column."""
    samples = np.asarray(samples, dtype=float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(samples), size=(resamples, len(samples)))
    means = samples[idx].mean(axis=1)  # (resamples, columns)
    alpha = (1 - level) / 2
    return np.quantile(means, alpha, axis=0), np.quantile(means, 1 - alpha, axis=0)


def on_grid(runs: list[dict[str, np.ndarray]], x: str, y: str, points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Resample each run's ``y`` against ``x`` onto one grid, carrying the last value forward.

    Runs that stopped early (at the target) keep their final score, which is what their saved
    model scores from then on.
    """
    end = max(run[x][-1] for run in runs)
    grid = np.linspace(0, end, points)
    values = []
    for run in runs:
        xs, ys = run[x], run[y]
        keep = ~np.isnan(ys)
        xs, ys = xs[keep], ys[keep]
        pos = np.searchsorted(xs, grid, side="right") - 1
        values.append(np.where(pos >= 0, ys[np.clip(pos, 0, None)], np.nan))
    return grid, np.array(values)


def draw_band(ax: Any, x: np.ndarray, values: np.ndarray, *, color: str, label: str) -> None:
    """The mean over runs of ``values`` (runs x points) against ``x`` on ``ax``, with its 95%
    bootstrap band."""
    lo, hi = bootstrap_ci(values)
    ax.plot(x, values.mean(axis=0), color=color, lw=2, label=label)
    ax.fill_between(x, lo, hi, color=color, alpha=0.25)


def _smooth(y: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(y) < window:
        return y
    kernel = np.ones(window) / window
    padded = np.concatenate([np.full(window - 1, y[0]), y])
    return np.convolve(padded, kernel, mode="valid")


def _save(fig: Any, out: Path) -> Path:
    """``fig`` into ``out``, whole or not at all (atomic_write), in the format its suffix names."""
    import matplotlib.pyplot as plt

    out = Path(out)
    try:
        image_format = out.suffix.lower().removeprefix(".")
        if out.is_dir() or image_format not in fig.canvas.get_supported_filetypes():
            raise PlotError(f"{out}: is no image file's name: end it in .png (or .svg, .pdf)")
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise PlotError(f"{out.parent}: cannot create the folder ({err.strerror or err})") from None
        fig.tight_layout()
        atomic_write(out, lambda fh: fig.savefig(fh, format=image_format, dpi=100))
    finally:
        plt.close(fig)
    return out


def _sorting_accuracy(run: dict[str, np.ndarray], folder: Path) -> np.ndarray:
    """The mean over the run's stages of each episode's accuracy (shape and color in v0, size and
    texture too where the variant sorts by them)."""
    stages = [column for name, column in run.items() if name.endswith("_accuracy")]
    if not stages or "return" not in run or "episode" not in run:
        raise PlotError(f"{folder}: is not a shapesort run's metrics (no episode, return or accuracy column)")
    return np.mean(stages, axis=0)


def plot_runs(folders: Sequence[Path], out: Path, *, smooth: int = 10, title: str | None = None) -> Path:
    """Return and accuracy against episodes; several runs overlaid with their mean and a band.
    The runs must share a best return: a mean of returns on different scales says nothing (the
    greedy curves over each run's best, :func:`plot_greedy_curves`, compare other tasks)."""
    if isinstance(folders, (str, os.PathLike)):  # one run, named alone: not a sequence of its letters
        folders = [Path(folders)]
    if not folders:
        raise PlotError("no run folder to plot: name one or more")
    if not isinstance(smooth, int) or isinstance(smooth, bool) or smooth < 1:
        raise PlotError(f"smooth: expected a positive integer (1: no smoothing), got {smooth!r}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [load_metrics(f) for f in folders]
    accuracy = [_sorting_accuracy(run, folder) for run, folder in zip(runs, folders)]
    bests = sorted({run_best_return(f) for f in folders})
    if len(bests) > 1:
        raise PlotError(
            f"these runs play tasks of different best returns ({', '.join(f'{b:g}' for b in bests)}): "
            "plot each task's runs apart"
        )
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    best = bests[0]
    panels = [("return", "episode return", (-best, best + 5)), ("accuracy", "sorting accuracy, all stages", (0, 1.02))]
    for ax, (key, label, ylim) in zip(axes, panels):
        curves = []
        for folder, run, right in zip(folders, runs, accuracy):
            y = run["return"] if key == "return" else right
            y = _smooth(y, smooth)
            curves.append((run["episode"], y))
            ax.plot(
                run["episode"],
                y,
                lw=0.8,
                alpha=0.35 if len(runs) > 1 else 0.9,
                label=Path(folder).name if len(runs) <= 6 else None,
            )
        if key == "return" and "greedy_return" in runs[0]:
            for run in runs:
                ax.plot(run["episode"], run["greedy_return"], lw=0.8, ls=":", color="black", alpha=0.5)
        if len(runs) > 1:
            length = min(len(c[1]) for c in curves)
            stack = np.array([c[1][:length] for c in curves])
            mean, std = stack.mean(axis=0), stack.std(axis=0)
            episodes = curves[0][0][:length]
            ax.plot(episodes, mean, lw=2, color="C3", label=f"mean of {len(runs)}")
            ax.fill_between(episodes, mean - std, mean + std, color="C3", alpha=0.2, label="±1 std")
        ax.set_xlabel("episode")
        ax.set_ylabel(label + (f" (moving mean of {smooth})" if smooth > 1 else ""))
        ax.set_ylim(*ylim)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    axes[0].set_title("training return (ε-greedy); dotted: greedy evaluation")
    axes[1].set_title("accuracy per episode")
    if title:
        fig.suptitle(title)
    return _save(fig, out)


def plot_greedy_curves(
    groups: dict[str, Sequence[Path]],
    out: Path,
    *,
    x: str = "env_steps",
    title: str = "greedy return (mean and 95% bootstrap interval over seeds)",
    normalize: bool = False,
) -> Path:
    """Greedy return against env steps for groups of runs, each with a 95% bootstrap band;
    ``normalize`` divides each run's by its env's best return (for groups of other variants)."""
    runs = {label: [load_metrics(f) for f in folders] for label, folders in groups.items()}
    if normalize:
        for label, folders in groups.items():
            for folder, run in zip(folders, runs[label]):
                run["greedy_return"] = run["greedy_return"] / run_best_return(folder)
    best = 1.0 if normalize else max(run_best_return(f) for folders in groups.values() for f in folders)
    return plot_greedy_runs(runs, out, x=x, title=title, best=best, normalized=normalize)


def plot_greedy_runs(
    groups: dict[str, list[dict[str, np.ndarray]]],
    out: Path,
    *,
    x: str = "env_steps",
    title: str,
    best: float,
    normalized: bool,
) -> Path:
    """Greedy return against ``x`` for groups of runs, each run a dict of columns as
    :func:`load_metrics` reads them, with a 95% bootstrap band per group and a dashed line at
    ``best`` (1 where ``normalized``: the returns are over each env's best)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, (label, runs) in enumerate(groups.items()):
        grid, values = on_grid(runs, x, "greedy_return")
        ok = ~np.isnan(values).any(axis=0)
        draw_band(ax, grid[ok], values[:, ok], color=f"C{i}", label=f"{label} ({len(runs)} seeds)")
    ax.axhline(best, color="black", lw=0.8, ls="--")
    ax.set_xlabel(x.replace("_", " "))
    ax.set_ylabel("greedy return / the best possible" if normalized else f"greedy return (best {best:g})")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    return _save(fig, out)
