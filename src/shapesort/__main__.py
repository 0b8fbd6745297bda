"""``python -m shapesort {train,eval,play,plot,export,sweep}``: the console scripts, without installing them."""

from __future__ import annotations

import importlib
import sys

COMMANDS = {name: f"shapesort.cli.{name}" for name in ("train", "eval", "play", "plot", "export", "sweep")}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    choices = ",".join(COMMANDS)
    if argv and argv[0] in ("-h", "--help"):
        print(f"usage: python -m shapesort {{{choices}}} [options]\n\nthe console scripts, without installing them;")
        print("each command's options: python -m shapesort COMMAND --help")
        return 0
    if not argv or argv[0] not in COMMANDS:
        hint = "see python -m shapesort --help"
        print(f"python -m shapesort: error: expected one of {choices} ({hint})", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[argv[0]])
    return int(module.main(argv[1:]))


if __name__ == "__main__":
    sys.exit(main())
