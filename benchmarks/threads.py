"""Torch threads: whether a run at 2 takes the path it takes at 1, and in how much time.

    python benchmarks/threads.py [--seeds 0,1] [--steps 12000] [--save FILE] [--from-json FILE]

``--threads auto`` (shapesort-train's default) gives a vector net 2 threads and frames 1. This
checks that choice: each id's default learner trains ``--steps`` env steps (a third of them
for SAC, the queue and the pixels, whose steps cost more) at ``--threads 1`` and at
``--threads 2``, one run after the other in fresh processes (each count first on every other
seed), into ``runs/threads/<id>/t<threads>/seed<k>``. A row per
(id, seed) says whether the two runs ended on the same weights (the policy network's tensors,
bit for bit) and at the same env step, and the ratio of their ``train()`` seconds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
from pathlib import Path

from _runs import add_rows_arguments, at_root, print_table, run_training, save_rows, saved_so_far, seed_list, sgemm_line

from shapesort.rules.spec import VARIANTS
from shapesort.training.auto_values import observes_frames

RUNS = Path(__file__).resolve().parents[1] / "runs" / "threads"
#: id -> the share of --steps it trains (SAC's, the CNN's and the queue's env steps cost several of the MLP's)
IDS = {
    "shapesort/ShapeSort-v0": 1.0,
    "shapesort/ShapeSort6-v1": 1.0,
    "shapesort/ShapeSortSize-v1": 1.0,
    "shapesort/ShapeSortTexture-v1": 1.0,
    "shapesort/ShapeSortQueue-v0": 1 / 3,
    "shapesort/ShapeSortContinuous-v1": 1 / 3,
    "shapesort/ShapeSortPixels-v0": 1 / 3,
}


def weights_digest(model: Path) -> str:
    """A digest of the model file's network tensors, bit for bit (names and values)."""
    from shapesort.files.checkpoint import read_model

    state = read_model(model).policy_net
    digest = hashlib.sha256()
    for name in sorted(state):
        digest.update(name.encode())
        digest.update(state[name].numpy().tobytes())
    return digest.hexdigest()[:16]


def measure(seeds: list[int], steps: int, save: Path | None) -> list[dict]:
    rows = saved_so_far(save)
    done = {(r["env"], r["seed"], r["threads"]) for r in rows}
    for env, share in IDS.items():
        for k, seed in enumerate(seeds):
            for threads in (1, 2) if k % 2 == 0 else (2, 1):  # in turn first: a drifting machine weighs on both
                if (env, seed, threads) in done:
                    continue
                folder = RUNS / env.split("/")[1] / f"t{threads}" / f"seed{seed}"
                row = run_training(folder, threads=threads, env=env, seed=seed, episodes=10**6,
                                   max_env_steps=max(500, int(steps * share)))  # fmt: skip
                row.update(env=env, seed=seed, threads=threads, weights=weights_digest(at_root(row["model_path"])))
                rows.append(row)
                save_rows(save, rows)
                print(f"{env} seed {seed} at {threads} thread(s): {row['env_steps']} env steps, "
                      f"{row['train_seconds']:.1f} s, weights {row['weights']}", flush=True)  # fmt: skip
    return rows


def table(rows: list[dict]) -> None:
    pairs = {}
    for r in rows:
        pairs.setdefault((r["env"], r["seed"]), {})[r["threads"]] = r
    lines, same_by_kind, ratios = [], {"vectors": [], "frames": []}, {"vectors": [], "frames": []}
    for (env, seed), by in pairs.items():
        if set(by) != {1, 2}:
            continue
        one, two = by[1], by[2]
        same = one["weights"] == two["weights"] and one["env_steps"] == two["env_steps"]
        kind = "frames" if observes_frames(VARIANTS[env]) else "vectors"
        ratio = two["train_seconds"] / one["train_seconds"]
        same_by_kind[kind].append(same)
        ratios[kind].append(ratio)
        lines.append([f"`{env}`", seed, f"{one['env_steps']:,}", "yes" if same else "no",
                      f"{one['train_seconds']:.1f}", f"{two['train_seconds']:.1f}", f"{ratio:.2f}x"])  # fmt: skip
    print_table(["id", "seed", "env steps", "same weights at 2 threads", "train s, 1 thread", "train s, 2 threads",
                 "2 / 1"], lines)  # fmt: skip
    for kind in ("vectors", "frames"):
        if ratios[kind]:
            print(f"{kind}: the same weights on {sum(same_by_kind[kind])} of {len(same_by_kind[kind])} pairs; "
                  f"2 threads take a median {statistics.median(ratios[kind]):.2f}x the seconds of 1")  # fmt: skip
    print(sgemm_line(rows))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seed_list, default=[0, 1], metavar="LIST")
    p.add_argument("--steps", type=int, default=12_000, help="env steps of a vector DQN run (others: a third)")
    add_rows_arguments(p)
    args = p.parse_args()
    rows = json.loads(args.from_json.read_text()) if args.from_json else measure(args.seeds, args.steps, args.save)
    table(rows)


if __name__ == "__main__":
    main()
