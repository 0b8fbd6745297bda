"""The command-line tools: ``shapesort-train``, ``-eval``, ``-play``, ``-plot``, ``-export`` and ``-sweep``.

One convention for all six (train, eval, play, plot, export, sweep):
- results and summaries go to stdout; progress bars, warnings and errors go to stderr;
- ``--json`` prints exactly one JSON object on stdout, and nothing else there;
- a user mistake is one line, ``PROG: error: MESSAGE``, on stderr, and exit code 2;
- Ctrl-C exits 130.

Each tool's options are a dataclass of :func:`shapesort.settings.setting` fields, and its parser
is built from them by one loop (:func:`shapesort.settings.add_options`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from typing import Any

from shapesort.errors import ShapeSortError


def parser(prog: str, description: str) -> argparse.ArgumentParser:
    return argparse.ArgumentParser(prog=prog, description=description)


def run(prog: str, body: Callable[[], int]) -> int:
    """``body()``, with every shapesort error as one line and exit 2, and Ctrl-C as exit 130."""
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
