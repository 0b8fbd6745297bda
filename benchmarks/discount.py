"""Which discounts reward a perfect sort: the exact discounted optimum of each variant.

    python benchmarks/discount.py

For each vector variant and each gamma, the share of objects (from x = 400; from every start
with a queue, where an object starts where the last one was dropped) that the optimal policy
of the discounted return sorts right at every stage, from ``shapesort.rules.discounting``. Below 1.0,
no learner of that discounted return can learn a perfect sort, however long it trains: the
optimum drops some objects into a wrong bin on purpose. ``--gamma auto`` takes the smallest
gamma with 1.0. Exact, from the rules: no training, a few seconds.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from shapesort.rules.discounting import GAMMA_CHOICES, sorting_gamma, sorting_share  # noqa: E402
from shapesort.rules.task import task_of  # noqa: E402

VARIANTS = ["ShapeSort-v0", "ShapeSort6-v0", "ShapeSortQueue-v0", "ShapeSortSize-v0", "ShapeSortTexture-v0"]


def main() -> None:
    head = " | ".join(f"gamma {g}" for g in GAMMA_CHOICES)
    print(f"| variant | objects | {head} | --gamma auto |")
    print("|---|---|" + "---|" * len(GAMMA_CHOICES) + "---|")
    for name in VARIANTS:
        task = task_of(f"shapesort/{name}", {})
        shares = []
        for gamma in GAMMA_CHOICES:
            share = sorting_share(task, gamma)
            shares.append(f"{share:.3f}" + ("" if share == 1.0 else f" ({round((1 - share) * task.n_objects)} wrong)"))
        print(f"| {name} | {task.n_objects} | {' | '.join(shares)} | {sorting_gamma(task)} |")
    print("Share of objects whose discounted-optimal trial sorts every stage right ('wrong': objects it")
    print("drops into a wrong bin on purpose; with a queue, the share over every start position).")
    for name in VARIANTS:
        task = task_of(f"shapesort/{name}", {})
        wrong = round((1 - sorting_share(task, GAMMA_CHOICES[0])) * task.n_objects)
        if wrong:
            print(f"At gamma {GAMMA_CHOICES[0]}, {name}: {wrong} of {task.n_objects} objects sorted wrong on purpose.")


if __name__ == "__main__":
    main()
