"""The package's errors: one base class, so that a caller can catch every shapesort error.

Each message is one line that names what is wrong (a file, a field, a value); the command-line
tools print it as ``PROG: error: MESSAGE`` and exit 2.
"""

from __future__ import annotations

import gymnasium.error


class ShapeSortError(Exception):
    """The base of every error that shapesort raises on purpose."""


class InvalidAction(ShapeSortError, gymnasium.error.InvalidAction, ValueError):
    """An action that is not one of the integers 0 (left), 1 (right), 2 (drop).

    Also a Gymnasium ``InvalidAction`` (and a ``ValueError``), so that code written against
    Gymnasium's errors catches it.
    """


class ResetNeeded(ShapeSortError, gymnasium.error.ResetNeeded):
    """A vector env's sub-env stepped or read before its reset (``gymnasium.error.ResetNeeded`` too)."""


class EnvOptionError(ShapeSortError, ValueError):
    """An env keyword argument, ``--env-kwargs`` value or reset option that the env family lacks."""


class DisplayUnavailable(ShapeSortError, RuntimeError):
    """``render_mode="human"`` was asked for on a machine with no display."""


class ConfigError(ShapeSortError, ValueError):
    """A config field, from a flag or a file, of the wrong type or out of its range."""


class KeyGivenTwice(ConfigError):
    """A JSON object (a config file, ``--env-kwargs``) with a key given twice: JSON keeps the
    last, so a setting typed twice with two values would be half ignored."""


class CheckpointError(ShapeSortError):
    """A file that cannot be used as a shapesort checkpoint or model."""


class TrainingError(ShapeSortError):
    """A training run that cannot start: a folder, a device, or flags that clash with a checkpoint."""


class RecordingError(ShapeSortError):
    """A recording that cannot be made."""


class PlotError(ShapeSortError):
    """A run folder without usable metrics."""


class SweepError(ShapeSortError):
    """A sweep that cannot run: its grid, its folder, or its Ray cluster."""


class ExportError(ShapeSortError):
    """A policy that cannot be exported: a missing package, a bad output path, or a graph whose
    actions differ from the torch policy's."""


def one_line(err: BaseException, limit: int = 120) -> str:
    """The first line of an exception's message (or its type), short enough for one error line."""
    text = str(err).strip()
    reason = text.splitlines()[0] if text else type(err).__name__
    return reason if len(reason) <= limit else reason[: limit - 3] + "..."
