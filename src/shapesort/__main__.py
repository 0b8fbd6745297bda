"""``python -m shapesort {train,eval,play,plot,export,sweep}``: the console scripts, without installing them."""

from __future__ import annotations

import importlib
import sys

COMMANDS = {name: f"shapesort.cli.{name}" for name in ("train", "eval", "play", "plot", "export", "sweep")}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        choices = ",".join(COMMANDS)
        print(
            f"usage: python -m shapesort {{{choices}}} [options]\n"
            f"python -m shapesort: error: expected one of {choices}",
            file=sys.stderr,
        )
        return 2
    module = importlib.import_module(COMMANDS[argv[0]])
    return int(module.main(argv[1:]))


if __name__ == "__main__":
    sys.exit(main())
