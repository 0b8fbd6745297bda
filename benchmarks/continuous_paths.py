"""What the path bound asks of a squashed actor on ShapeSortContinuous-v0, exact from the rules.

    python benchmarks/continuous_paths.py [--from-json docs/data/ladder.json]

A continuous move carries the object ``move * 20`` px, with ``move`` in [-1, 1]; a
squashed-Gaussian actor's deterministic action, ``tanh(mean)``, reaches 1 only as its mean
grows without bound (in float32, past about 9), which the entropy term resists. If its largest
moves are a fraction ``m`` of the box, a trip of ``d`` px takes ``ceil(d / (20 m))`` moves at
best, and bins are half-open (``x`` in ``[200 b, 200 b + 200)``, the last one closed), so the
fewest steps of a trial grow above the grid's 14.375 as ``m`` falls. The table gives them for a
few ``m``, against the stop's bound of 1.05x the shortest; then, from the ladder's SAC rows (each
target entropy's), the shortest greedy paths each seed had while its greedy return was the best.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from fractions import Fraction
from pathlib import Path

from _runs import print_table  # noqa: E402  (run as a script folder)

ROOT = Path(__file__).resolve().parents[1]
ENV = "shapesort/ShapeSortContinuous-v0"
FRACTIONS = (1.0, 0.99, 0.95, 0.9, 0.85, 0.8)
STOP_RATIO = 1.05


#: How far inside a bin's open edge a point counts: below any step the actor's moves can tell.
INSIDE = Fraction(1, 10**9)


def moves_into(x: Fraction, low: Fraction, high: Fraction, step: Fraction) -> int:
    """The fewest moves of at most ``step`` px from ``x`` to a point of the bin ``[low, high]``
    (its open edge already taken ``INSIDE`` in by the caller)."""
    if x < low:
        return math.ceil((low - x) / step)
    return math.ceil((x - high) / step) if x > high else 0


def shortest_trial(values: tuple[int, ...], fraction: float, start: int = 400) -> int:
    """The fewest steps (moves and drops) that sort an object of ``values`` right at both stages
    with moves of at most ``fraction`` of the box, from ``start``: every count of first-stage
    moves that reaches the first bin, each ending at the point of that bin nearest the second."""
    from shapesort.rules.spec import BIN_WIDTH, MOVE_PX, WIDTH

    step, x = MOVE_PX * Fraction(str(fraction)), Fraction(start)

    def inside(b: int) -> tuple[Fraction, Fraction]:  # [200 b, 200 b + 200), the last bin closed
        high = Fraction((b + 1) * BIN_WIDTH)
        return Fraction(b * BIN_WIDTH), high if high == WIDTH else high - INSIDE

    (low0, high0), (low1, high1) = inside(values[0]), inside(values[1])
    first, best = moves_into(x, low0, high0, step), math.inf
    for n0 in range(first, first + 12):  # more first-stage moves can end nearer the second bin
        reach_low, reach_high = max(low0, x - n0 * step), min(high0, x + n0 * step)
        if reach_low > reach_high:
            continue
        y = min(max(low1, reach_low), reach_high)  # the reachable point nearest the second bin
        best = min(best, n0 + moves_into(y, low1, high1, step))
    return int(best) + 2


def fraction_rows() -> list[list]:
    from shapesort.rules.task import task_of

    task = task_of(ENV)
    grid = task.optimal_steps_per_trial()
    rows = []
    for fraction in FRACTIONS:
        mean = sum(shortest_trial(v, fraction) for v in task.objects()) / task.n_objects
        within = "yes" if mean <= STOP_RATIO * grid else "no"
        rows.append([f"{fraction:g}", f"{mean:.4f}", f"{mean / grid:.3f}", within])
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from-json", type=Path, default=ROOT / "docs" / "data" / "ladder.json")
    args = p.parse_args()
    headers = ["largest move (share of the box)", "fewest steps a trial", "against the grid's",
               "within the stop's 1.05x"]  # fmt: skip
    fractions = fraction_rows()
    print_table(headers, fractions)
    for a, b in itertools.pairwise(fractions):
        if a[3] == "yes" and b[3] == "no":
            print(f"A largest move of {a[0]} of the box meets the stop's bound, {b[0]} does not.")
    rows = [r for r in json.loads(args.from_json.read_text()) if r["variant"] == "ShapeSortContinuous-v0"]
    # every SAC arm's seeds, the default's first: they differ in the target entropy alone
    sac = sorted((r for r in rows if "best_paths" in r), key=lambda r: (r["learner"] != "sac", r["learner"], r["seed"]))
    if sac:
        from shapesort.rules.task import task_of

        grid = task_of(ENV).optimal_steps_per_trial()
        print_table(
            [
                "learner",
                "seed",
                "stop",
                "env steps to the best greedy return",
                "greedy evaluations at the best",
                "shortest greedy steps a trial there",
                "against the grid's",
            ],  # fmt: skip
            [
                [
                    r["learner"],
                    r["seed"],
                    r["stopped_by"],
                    f"{r['env_steps_to_best']:,}",
                    r["evaluations_at_best"],
                    f"{r['best_paths']:.4f}",
                    f"{r['best_paths'] / grid:.3f}",
                ]  # fmt: skip
                for r in sac
            ],
        )


if __name__ == "__main__":
    main()
