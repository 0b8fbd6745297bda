"""``python -m shapesort {train,eval,play,plot}``: the console scripts, without installing them."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"train": "shapesort.train", "eval": "shapesort.evaluate", "play": "shapesort.play",
                "plot": "shapesort.plot"}
    if not argv or argv[0] not in commands:
        choices = ",".join(commands)
        print(f"usage: python -m shapesort {{{choices}}} [options]\n"
              f"python -m shapesort: error: expected one of {choices}", file=sys.stderr)
        return 2
    import importlib

    module = importlib.import_module(commands[argv[0]])
    return module.main(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
