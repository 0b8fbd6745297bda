"""The command-line tools: ``shapesort-train``, ``-eval``, ``-play``, ``-plot``, ``-export`` and ``-sweep``.

One convention for all six (train, eval, play, plot, export, sweep):
- results and summaries go to stdout; progress bars, warnings and errors go to stderr;
- ``--json`` prints exactly one JSON object on stdout, and nothing else there;
- a user mistake is one line, ``PROG: error: MESSAGE``, on stderr, and exit code 2;
- Ctrl-C exits 130.

Each tool's options are a dataclass of :func:`shapesort.training.options.setting` fields, and its parser
is built from them by one loop (:func:`shapesort.training.options.add_options`).
"""

from __future__ import annotations

import argparse
import atexit
import gc
import json
import math
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, NoReturn

from shapesort.errors import ShapeSortError


class _OneLineErrors(argparse.ArgumentParser):
    """argparse, with a bad flag as one line and exit 2, as every other user mistake: argparse's
    own error prints the whole usage first, dozens of lines for shapesort-train."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parser(prog: str, description: str) -> argparse.ArgumentParser:
    return _OneLineErrors(prog=prog, description=description)


@contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off while a block imports torch or matplotlib, and
    what the block made frozen after it.

    Those imports leave some 200k long-lived objects and next to no garbage. Left on, the
    collector walks the growing heap again and again while they load, and again in training's
    first full collections. Frozen, they are never walked again: Python's
    ``gc.freeze`` docs give this disable, freeze, enable order. Training runs with the
    collector on.
    """
    was_enabled = gc.isenabled()
    gc.collect()  # so that no garbage from before the block is frozen below
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()  # the imports' objects live as long as the process: never walk them again
        if was_enabled:
            gc.enable()


def _skip_the_last_collections() -> None:
    # As the interpreter exits it clears every module and runs the collector over what is
    # left: with torch loaded, about 0.5 s of a command's wall time. The collector ignores
    # frozen objects (gc.freeze), and a process that is ending has nothing to reclaim.
    gc.freeze()


def run(prog: str, body: Callable[[], int]) -> int:
    """``body()``, with every shapesort error as one line and exit 2, and Ctrl-C as exit 130."""
    atexit.unregister(_skip_the_last_collections)  # once, however often a test calls main()
    atexit.register(_skip_the_last_collections)
    try:
        return body()
    except ShapeSortError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (| head): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python's docs: SIGPIPE
        return 141


def print_json(data: dict[str, Any]) -> None:
    """One JSON object on one line; NaN and infinities (no evaluation yet) become null."""
    clean = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in data.items()}
    print(json.dumps(clean, allow_nan=False))
