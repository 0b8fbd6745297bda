"""What a training run reports as it goes: ``metrics.csv``, TensorBoard, and the progress bar.

The trainer hands each finished round here; nothing here feeds back into training.
"""

from __future__ import annotations

import csv
import itertools
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from shapesort.errors import TrainingError
from shapesort.files.atomic import atomic_write
from shapesort.files.names import METRICS_NAME, TENSORBOARD_DIR

if TYPE_CHECKING:
    from shapesort.training.config import TrainConfig
    from shapesort.training.trial_table import ValueAccuracy

#: One row per episode. ``return``, the accuracies, ``steps`` and ``truncated`` (1 when the time
#: limit cut the episode) are the episode's own; ``epsilon`` is the exploration rate it was
#: played with. ``env_steps``, ``loss`` (the mean over the round's updates), ``greedy_return``
#: (the latest greedy evaluation, blank before the first), ``greedy_steps`` (that evaluation's
#: expected steps per trial, blank while a trial loops; the shortest possible is 14.375 in v0) and
#: ``time`` (training seconds so far) are taken at the end of the episode's round; with one
#: env, a round is one episode. ``both_correct_rate`` is the share of trials with every stage
#: right, in every variant (v0's name). A variant that sorts by more attributes than shape and
#: color adds one ``<attribute>_accuracy`` column for each, after ``color_accuracy``. A
#: curriculum run adds ``episode_level``, after ``epsilon``: the level the episode was played at
#: (a lower one for ``--curriculum-mix``'s share), and ``level``, after ``greedy_steps``: the level
#: its greedy evaluation was played at. Only rows at the top level measure the whole task
#: (:func:`first_reaching`).
#: ``q_bias``, ``q_abs_error`` and ``argmax_agreement`` come next: the greedy evaluation's
#: network against the exact optimal values (:class:`~shapesort.training.trial_table.ValueAccuracy`),
#: blank where none is exact (a queue, or a run without the trial cut).
METRICS_COLUMNS = (
    "episode",
    "env_steps",
    "return",
    "shape_accuracy",
    "color_accuracy",
    "both_correct_rate",
    "steps",
    "truncated",
    "epsilon",
    "loss",
    "greedy_return",
    "greedy_steps",
    "time",
)


def print_to_stderr(message: str) -> None:
    """The default ``log`` of a run: one line on stderr, where the commands keep their progress."""
    print(message, file=sys.stderr)


#: The value error columns, after the greedy evaluation's.
VALUE_COLUMNS = ("q_bias", "q_abs_error", "argmax_agreement")


def metrics_columns(
    extra_attributes: Sequence[str], *, level: bool = False, values: bool = True, episode_level: bool | None = None
) -> tuple[str, ...]:
    """metrics.csv's header: v0's columns, an accuracy for each attribute sorted by beyond
    shape and color, with ``level`` (a curriculum run) each episode's level and the greedy
    evaluation's, and with ``values`` its value error. A run begun before a column existed goes
    on without it (``values=False``, or ``episode_level=False`` for a curriculum's)."""
    at = METRICS_COLUMNS.index("color_accuracy") + 1
    columns = METRICS_COLUMNS[:at] + tuple(f"{a}_accuracy" for a in extra_attributes) + METRICS_COLUMNS[at:]
    played = level if episode_level is None else episode_level
    at = columns.index("epsilon") + 1
    columns = (*columns[:at], *(["episode_level"] if played else []), *columns[at:])
    at = columns.index("greedy_steps") + 1
    return (*columns[:at], *(["level"] if level else []), *(VALUE_COLUMNS if values else ()), *columns[at:])


class EpisodeRecord(NamedTuple):
    """One finished training episode."""

    number: int  # 1-based, over the whole run
    episode_return: float
    steps: int
    truncated: bool  # cut by the time limit (an episode that ended with its last drop is not)
    epsilon: float  # the exploration rate the episode was played with
    info: dict[str, Any]  # the env's info after the episode's last step
    level: int | None = None  # the curriculum level it was played at (None without a curriculum)


class RoundSummary(NamedTuple):
    """A round's episodes and the learner's state after them."""

    episodes: list[EpisodeRecord]
    env_steps: int
    epsilon: float
    learning_rate: float  # Adam's step size for the next round (--lr-end-factor anneals it)
    losses: list[float]
    greedy_return: float  # NaN when no greedy evaluation has run yet
    greedy_steps: float  # expected steps per greedy trial: NaN before the first, inf while one loops
    elapsed: float  # training seconds so far, over every call
    seconds: float  # this round's wall time
    greedy_level: int | None = None  # the curriculum level the greedy evaluation played
    values: ValueAccuracy | None = None  # its network against Q*, where Q* is exact
    learner: dict[str, float] = {}  # the learner's own figures after its last update (SAC: alpha and its losses)


class RunLog:
    """Appends a round to ``metrics.csv``, TensorBoard and the progress bar.

    ``metrics_rows`` is the row count that the checkpoint saw, or None for a fresh run: rows
    written after it (an episode logged but not checkpointed) are dropped, so that a resumed
    log continues the one an uninterrupted run would have written. ``env_steps`` and
    ``episode`` are where the run stands: TensorBoard and the progress bar go on from there.
    """

    def __init__(
        self,
        folder: Path,
        config: TrainConfig,
        attributes: tuple[str, ...],
        *,
        metrics_rows: int | None,
        env_steps: int,
        episode: int,
    ):
        self.trials = config.trials
        self.extra_attributes = [a for a in attributes if a not in ("shape", "color")]
        self.columns = metrics_columns(self.extra_attributes, level=config.curriculum)
        path = Path(folder) / METRICS_NAME
        lines = None if metrics_rows is None else _read_lines(path)
        header = (tuple(next(csv.reader(lines[:1]), ())) or None) if lines else None
        if header == METRICS_COLUMNS:
            # a run begun before the per-attribute columns existed goes on in its own layout
            self.columns, self.extra_attributes = METRICS_COLUMNS, []
        elif header is not None and header in [
            metrics_columns(self.extra_attributes, level=lv, values=v, episode_level=False)
            for lv in (False, True)
            for v in (False, True)
        ]:
            # so does one begun before the value columns, the level column or the episode's level
            self.columns = header
        if lines is None:
            path.unlink(missing_ok=True)
        else:
            _truncate(path, lines, metrics_rows or 0, self.columns)

        new = not path.exists()
        self._file = open(path, "a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(self.columns)
            self._file.flush()  # a run killed in its first round must leave the header behind
        self._tb = _tensorboard_writer(Path(folder), env_steps) if config.tensorboard else None
        self._bar = _progress_bar(config.episode_budget, episode) if config.progress else None

    def write_round(self, summary: RoundSummary) -> None:
        """The round's rows in metrics.csv, flushed before the checkpoint is written."""
        t, values = self.trials, summary.values
        shared = {
            "env_steps": summary.env_steps,
            "loss": round(float(np.mean(summary.losses)), 6) if summary.losses else "",
            "greedy_return": "" if np.isnan(summary.greedy_return) else summary.greedy_return,
            "greedy_steps": "" if not np.isfinite(summary.greedy_steps) else round(summary.greedy_steps, 4),
            "level": summary.greedy_level if summary.greedy_level is not None else "",
            **{name: "" if values is None else round(getattr(values, name), 6) for name in VALUE_COLUMNS},
            "time": round(summary.elapsed, 3),
        }
        for ep in summary.episodes:
            info = ep.info
            row = {
                **shared,
                "episode": ep.number,
                "return": ep.episode_return,
                "shape_accuracy": info.get("shape_correct", 0) / t,
                "color_accuracy": info.get("color_correct", 0) / t,
                **{f"{a}_accuracy": info.get(f"{a}_correct", 0) / t for a in self.extra_attributes},
                "both_correct_rate": _all_correct(info) / t,
                "steps": ep.steps,
                "truncated": int(ep.truncated),
                "epsilon": round(ep.epsilon, 6),
                "episode_level": "" if ep.level is None else ep.level,
            }
            self._writer.writerow([row[name] for name in self.columns])
        self._file.flush()

    def show_round(self, summary: RoundSummary) -> None:
        """TensorBoard and the progress bar, once the round is checkpointed."""
        returns = [ep.episode_return for ep in summary.episodes]
        infos = [ep.info for ep in summary.episodes]
        if self._tb is not None:
            _log_tensorboard(self._tb, summary, float(np.mean(returns)), infos, self.trials, self.extra_attributes)
        if self._bar is not None:
            right, drops = (sum(counts) for counts in zip(*(_drops(i) for i in infos)))
            self._bar.update(len(infos))
            self._bar.set_postfix(
                ret=f"{np.mean(returns):.0f}",
                acc=f"{right / (drops * self.trials):.0%}",
                greedy=f"{summary.greedy_return:.0f}",
                steps=f"{summary.greedy_steps:.1f}",
                eps=f"{summary.epsilon:.2f}",
                refresh=False,
            )

    def close(self) -> None:
        self._file.close()
        if self._tb is not None:
            self._tb.close()
        if self._bar is not None:
            self._bar.close()


def _read_lines(path: Path) -> list[str]:
    """The lines of a resumed run's ``metrics.csv`` (none where it is missing)."""
    try:
        with open(path, newline="") as fh:
            return fh.read().splitlines(keepends=True)
    except FileNotFoundError:
        return []
    except UnicodeDecodeError:
        raise TrainingError(f"{path}: is not a shapesort metrics file (not text); {_MOVE_IT}") from None


_MOVE_IT = "move it away to resume without its rows"


def _truncate(path: Path, lines: list[str], rows: int, columns: Sequence[str]) -> None:
    """Keep the header and the first ``rows`` rows (and write the header if it is missing).
    Raises ``TrainingError``, with the file as it was, where a kept row is not one of these
    columns' numbers: a run must not go on writing after rows that no reader can parse."""
    header = ",".join(columns) + "\r\n"  # csv.writer's line ending
    body = lines[1:] if lines and lines[0].startswith(columns[0] + ",") else lines
    keep = [header, *body[:rows]]
    for number, row in enumerate(csv.reader(keep[1:]), start=2):
        if len(row) != len(columns) or not all(_is_number(cell) for cell in row):
            raise TrainingError(f"{path}: row {number} is not a shapesort metrics row; {_MOVE_IT}")
    if lines and keep != lines:
        text = "".join(keep).encode()
        atomic_write(path, lambda fh: fh.write(text))


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return cell == ""  # a blank: no greedy evaluation yet, or no value measured
    return True


def first_reaching(folder: Path, rows: int, target: float, level: int | None = None) -> tuple[int, int] | None:
    """``(episode, env_steps)`` of the first of ``rows`` metrics rows whose greedy return reached
    ``target``, or None. With ``level`` (a curriculum run's top level), only rows whose greedy
    evaluation played that level count: a return at an easier level says nothing of the task."""
    with open(Path(folder) / METRICS_NAME, newline="") as fh:
        for row in itertools.islice(csv.DictReader(fh), rows):
            if level is not None and row.get("level") != str(level):
                continue
            if row["greedy_return"] and float(row["greedy_return"]) >= target:
                return int(row["episode"]), int(row["env_steps"])
    return None


def require_tensorboard() -> None:
    """Fail before anything is written, not after the first checkpoint."""
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        from shapesort.errors import TrainingError

        raise TrainingError(
            "--tensorboard needs the tensorboard package: pip install tensorboard "
            "(from a clone: pip install -e '.[tensorboard]')"
        ) from None


def _tensorboard_writer(folder: Path, global_step: int) -> Any:
    from torch.utils.tensorboard import SummaryWriter

    # purge_step drops the events that a killed run logged after its last checkpoint (those at
    # the checkpoint's own step were logged after it was saved, and stay), so that a resumed
    # run continues the same curves (TensorBoard's SummaryWriter documentation: purge_step).
    return SummaryWriter(log_dir=str(folder / TENSORBOARD_DIR), purge_step=global_step + 1 if global_step else None)


def _log_tensorboard(
    tb: Any, summary: RoundSummary, mean_return: float, infos: Sequence[dict], trials: int, extra: Sequence[str]
) -> None:
    """One point per round (per episode with one env), against the global env step."""
    step = summary.env_steps
    tb.add_scalar("train/return", mean_return, step)
    for attribute in ("shape", "color", *extra):
        accuracy = np.mean([i.get(f"{attribute}_correct", 0) for i in infos]) / trials
        tb.add_scalar(f"train/{attribute}_accuracy", accuracy, step)
    tb.add_scalar("train/epsilon", summary.epsilon, step)
    tb.add_scalar("train/learning_rate", summary.learning_rate, step)  # as SB3 logs it
    if summary.losses:
        tb.add_scalar("train/loss", float(np.mean(summary.losses)), step)
    if not np.isnan(summary.greedy_return):
        tb.add_scalar("eval/greedy_return", summary.greedy_return, step)
    if np.isfinite(summary.greedy_steps):
        tb.add_scalar("eval/greedy_steps_per_trial", summary.greedy_steps, step)
    if summary.values is not None:  # the greedy network against Q*
        for name, value in summary.values._asdict().items():
            tb.add_scalar(f"eval/{name}", value, step)
    for name, value in summary.learner.items():  # SAC's alpha (SB3's ent_coef) and its losses
        tb.add_scalar(f"train/{name}", value, step)
    if summary.seconds > 0:
        tb.add_scalar("perf/steps_per_second", sum(ep.steps for ep in summary.episodes) / summary.seconds, step)


def _progress_bar(total: int, initial: int) -> Any:
    from tqdm import tqdm

    # disable=None: a bar on a terminal, none when stderr is a file or a pipe (CI logs)
    return tqdm(
        total=total, initial=initial, unit="ep", desc="train", dynamic_ncols=True, file=sys.stderr, disable=None
    )


def _all_correct(info: dict[str, Any]) -> int:
    """Trials with every stage right: ``both_correct`` with two stages, ``all_correct`` else."""
    return int(info["both_correct"] if "both_correct" in info else info["all_correct"])


def _drops(info: dict[str, Any]) -> tuple[int, int]:
    """Right drops in the episode, and the stages of one trial (one ``<attribute>_correct`` each)."""
    counts = [v for k, v in info.items() if k.endswith("_correct") and k not in ("both_correct", "all_correct")]
    return sum(counts), len(counts)
