"""The README's figures: one block, written from docs/data, so the README and results.md agree.

    python benchmarks/readme_figures.py           # rewrite the block in README.md
    python benchmarks/readme_figures.py --check   # exit 1 if the block differs from docs/data

The block sits between the two markers below; nothing else in the README carries a measured
figure. ``benchmarks/results.py`` rewrites it with docs/results.md, and a test regenerates it
from the committed data and checks that the README holds exactly that.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"
README = ROOT / "README.md"
START = "<!-- figures: written by benchmarks/readme_figures.py from docs/data; do not edit by hand -->"
END = "<!-- end of figures -->"


def _grab(text: str, pattern: str) -> float:
    found = re.search(pattern, text)
    if found is None:
        raise ValueError(f"no match for {pattern!r} in the saved output")
    return float(found.group(1).replace(",", ""))


def first_command(data: Path) -> str:
    """The README's first command (`shapesort-train --seed S`), over the saved seeds."""
    rows = [r for r in json.loads((data / "time_to_solve.json").read_text()) if r["preset"] == "default"]
    solved = sum(r["stopped_by"] == "target" for r in rows)
    seconds = statistics.median(r["process_seconds"] for r in rows)
    steps = statistics.median(r["env_steps"] for r in rows)
    return (
        f"- `shapesort-train --seed S` stops on a perfect, near-shortest policy for {solved} of {len(rows)} "
        f"seeds, after a median of {steps:,.0f} env steps and {seconds:.1f} s for the whole command."
    )


def speed(data: Path) -> str:
    """The training loop's speed, as ratios measured in one run (machines differ in seconds)."""
    text = (data / "throughput.txt").read_text()
    sb3 = _grab(text, r"shapesort / SB3: ([0-9.]+)x")
    update = _grab(text, r"hand-derived / autograd update: ([0-9.]+)x")
    return (
        f"- The training loop runs {sb3:.2f}x as many env steps a second as Stable-Baselines3's DQN in the "
        f"same run, and its hand-derived update is {update:.2f}x autograd's."
    )


def ladder(data: Path) -> list[str]:
    """Every rung with the learner the plain command picks, then SAC's and SB3's baselines: seeds
    solved, the IQM env steps and seconds to the stop with 95% intervals, the held-out all-correct
    rate (benchmarks/whole_ladder.py)."""
    from whole_ladder import LEARNER_NAMES, RUNGS, rungs  # noqa: E402  (run as a script folder)

    rows = json.loads((data / "ladder.json").read_text())
    lines = [
        "| id | learner | seeds solved | IQM env steps to the stop [95%] | IQM seconds to the stop [95%] "
        "| held-out all-correct |",
        "|---|---|---|---|---|---|",
    ]
    for r in rungs(rows, json.loads((data / "sb3_baselines.json").read_text())):
        cells = [f"`{r['id']}`", r["learner"], r["solved"], r["env_steps"], r["seconds"], r["heldout"]]
        lines.append(f"| {' | '.join(cells)} |")
    for variant, learner in RUNGS:  # a rung whose runs are not saved yet says so
        if not any((r["variant"], r["learner"]) == (variant, learner) for r in rows):
            lines.append(f"| `shapesort/{variant}` | {LEARNER_NAMES[learner]}, not yet on the ladder | - | - | - | - |")
    return lines


def block(data: Path = DATA) -> str:
    """The whole block, markers included."""
    body = [first_command(data), speed(data), "", *ladder(data)]
    return "\n".join([START, *body, END])


def with_block(readme: str, data: Path = DATA) -> str:
    """``readme`` with its block replaced by the one that ``data`` gives."""
    start, end = readme.find(START), readme.find(END)
    if start < 0 or end < start:
        raise ValueError("README.md has no figures block (its two markers)")
    return readme[:start] + block(data) + readme[end + len(END) :]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if README.md's block is stale")
    args = p.parse_args()
    text = README.read_text()
    new = with_block(text)
    if args.check:
        if new != text:
            print("README.md: the figures block differs from docs/data; run python benchmarks/readme_figures.py")
            return 1
        return 0
    README.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
