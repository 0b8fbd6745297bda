"""What seeing the next objects is worth on a queue: the shortest steps per trial of three planners.

    python benchmarks/queue_paths.py [--episodes 2000]

Each queue variant's random episodes (5 objects, drawn uniformly, the same ones for every
planner) are sorted right by: each trial's shortest path from where it starts, dropping at the
nearest point of the bin (myopic); a planner that also weighs the next k objects (the k a
queue shows); and the episode's optimum, every object known in advance
(``shapesort.rules.planning``). Exact, from the rules: no learner, no timing.
"""

from __future__ import annotations

import argparse

from _runs import print_table

from shapesort.rules.planning import planner_steps
from shapesort.rules.task import SortTask

TASKS = {
    "ShapeSortQueue-v0 (queue=2)": SortTask(queue=2),
    "queue=4": SortTask(queue=4),
    "n_bins=6, queue=2": SortTask(n_bins=6, queue=2),
    "shape, color, size, queue=2": SortTask(("shape", "color", "size"), queue=2),
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=2000)
    args = p.parse_args()
    rows = []
    for name, task in TASKS.items():
        steps = planner_steps(task, 5, args.episodes, [0, task.queue, None])
        myopic, ahead, best = steps[0], steps[task.queue], steps[None]
        rows.append([name, f"{task.optimal_steps_per_trial():.3f}", f"{myopic:.3f}", f"{ahead:.3f}", f"{best:.3f}",
                     f"{(myopic - best) / myopic:.1%}"])  # fmt: skip
    print(f"\n{args.episodes} random episodes of 5 objects per variant; steps per trial, every drop right")
    headers = ["variant", "from x = 400 (no queue)", "myopic", "seeing the queue", "all-knowing",
               "saved by seeing ahead"]  # fmt: skip
    print_table(headers, rows, blank=False)


if __name__ == "__main__":
    main()
