"""The DQN on pixels: what one update costs, what a frame buffer weighs, and the ladder's pixel seeds.

    python benchmarks/pixel_learner.py [--ladder FILE] [--save FILE]

Measures, on ShapeSortPixels-v0's 64x64 RGB frames: the Double DQN update at batch 64 of the CNN
with each frame encoder (``sprite``, the default, also through autograd instead of the
hand-derived update, and with hidden layers half as wide, then ``patch`` and ``atari``) and of
the MLP on vector observations, in the same process, interleaved
(the median of 5 rounds of 30 updates each); the FLOPs of one update (torch's FlopCounterMode: the
convolutions and matrix products, forward and backward) and the share of this machine's
single-thread sgemm speed that reaches; the bytes a transition takes in the buffer; and the size
and write time of the first checkpoint of a buffer that holds 10k and 50k frame transitions (random
bytes: the worst case). Then it tables the difficulty ladder's pixel rows, trained by
``benchmarks/ladder.py`` (``--ladder``: the ladder's saved rows, docs/data/ladder.json by default),
against the speed issue's targets: the default's update at most 7x the MLP's, and Pixels solved on
5 of 5 seeds in at most 1.2x the median env steps of the ``atari`` encoder's runs, and against the
learner issue's, at least 3 of 5 seeds at 90% of the best return within 300k env steps. Last, what
a solve costs in updates: each pixel arm's median env steps to the stop at this machine's update
cost, against the atari encoder's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _runs import print_table, save_rows, sgemm_gflops  # noqa: E402  (run as a script folder)
from ladder import NEAR_BEST, PIXELS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FRAME = (64, 64, 3)
TARGET_STEPS = 300_000
TARGET_SEEDS = 3  # of 5
TARGET_UPDATE_RATIO = 7.0  # the default CNN's update against the MLP's, at most
TARGET_STEPS_RATIO = 1.2  # the default's median env steps to solve against the atari encoder's, at most
#: The learners timed: (name, observation shape, the agent's network keywords).
LEARNERS = [("CNN, sprite encoder", FRAME, {"frame_encoder": "sprite"}),
            ("CNN, sprite encoder, through autograd", FRAME, {"frame_encoder": "sprite", "autograd": True}),
            ("CNN, sprite encoder, hidden 128", FRAME, {"frame_encoder": "sprite", "hidden": 128}),
            ("CNN, patch encoder", FRAME, {"frame_encoder": "patch"}),
            ("CNN, atari encoder", FRAME, {"frame_encoder": "atari"}), ("MLP on vectors", (10,), {})]  # fmt: skip
DEFAULT_LEARNER = LEARNERS[0][0]
#: The default's update through autograd, as every CNN updated before the hand-derived update
#: took convolutions (the ladder's pixel arms but the default ran that way)
AUTOGRAD_LEARNER = LEARNERS[1][0]
#: The ladder's pixel arms, each run at the default's update every second env step, and the
#: learner above that each trained: what a solve costs in updates, against the last's.
SOLVE_COSTS = [("default", DEFAULT_LEARNER), ("autograd-update", AUTOGRAD_LEARNER),
               ("sprite-encoder-hidden-128", "CNN, sprite encoder, hidden 128"),
               ("patch-encoder", "CNN, patch encoder"), ("atari-encoder", "CNN, atari encoder")]  # fmt: skip
UPDATE_EVERY = 2


def _agent_and_buffer(obs_shape: tuple[int, ...], network: dict):
    from shapesort.agent import DoubleDQNAgent
    from shapesort.common.replay import ReplayBuffer

    agent = DoubleDQNAgent(obs_shape=obs_shape, seed=0, **network)
    buffer = ReplayBuffer(capacity=1_000, obs_shape=obs_shape, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(1_000):
        obs = rng.integers(0, 256, obs_shape, dtype=np.uint8) if len(obs_shape) == 3 else rng.random(obs_shape)
        buffer.add(obs, int(rng.integers(3)), float(rng.normal()), obs, False, False, 0.9)
    return agent, buffer


def update_costs(rounds: int = 5, updates: int = 30) -> dict[str, tuple[float, float]]:
    """Each learner's (median ms, FLOPs) of one update at batch 64, timed in interleaved rounds."""
    from torch.utils.flop_counter import FlopCounterMode

    torch.set_num_threads(1)
    built = {name: _agent_and_buffer(shape, network) for name, shape, network in LEARNERS}
    flops = {}
    for name, (agent, buffer) in built.items():
        with FlopCounterMode(display=False) as counter:
            agent.update(buffer.sample(64))
        flops[name] = float(counter.get_total_flops())
    times: dict[str, list[float]] = {name: [] for name in built}
    for _ in range(rounds):
        for name, (agent, buffer) in built.items():
            start = time.perf_counter()
            for _ in range(updates):
                agent.update(buffer.sample(64))
            times[name].append((time.perf_counter() - start) / updates * 1e3)
    return {name: (statistics.median(times[name]), flops[name]) for name in built}


def checkpoint_cost(transitions: int) -> tuple[float, float]:
    """(MB, seconds) of the first checkpoint of a full frame buffer, which writes every row as
    replay segments, fsynced; the frames are random bytes, so nothing compresses (the worst
    case: a run's later checkpoints write only the rows added since the one before)."""
    from shapesort.common.replay import ReplayBuffer
    from shapesort.files.checkpoint import atomic_save
    from shapesort.files.segments import ReplaySegments

    buffer = ReplayBuffer(capacity=transitions, obs_shape=FRAME, seed=0)
    rng = np.random.default_rng(0)
    for rows in (buffer.obs, buffer.next_obs):
        for start in range(0, transitions, 1000):
            rows[start : start + 1000] = rng.integers(0, 256, rows[start : start + 1000].shape, dtype=np.uint8)
    buffer.size = buffer.added = transitions
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        atomic_save({"buffer": ReplaySegments(Path(folder)).save(buffer)}, Path(folder) / "checkpoint.pt")
        seconds = time.perf_counter() - start
        return sum(f.stat().st_size for f in Path(folder).rglob("*") if f.is_file()) / 1e6, seconds


def seed_rows(rows: list[dict]) -> tuple[list[list], int]:
    """The ladder's pixel runs, a row per seed, and how many reached 90% of the best return
    within the target's env steps."""
    out, reached = [], 0
    for r in sorted(rows, key=lambda r: r["seed"]):
        near = r.get("env_steps_to_near_best")
        reached += near is not None and near <= TARGET_STEPS
        out.append([
            r["seed"], f"{near:,}" if near is not None else "-",
            f"{r['solved_env_steps']:,}" if r.get("solved_env_steps") is not None else "-",
            f"{r['env_steps']:,}", f"{r['train_seconds']:.0f}", f"{r['greedy_return']:.1f} of {r['best_possible']:g}",
            f"{r['heldout_all_correct']:.2f}", f"{r['peak_rss_mb']:,.0f}",
        ])  # fmt: skip
    return out, reached


def solve_costs(saved: list[dict], costs: dict[str, tuple[float, float]]) -> dict[str, tuple[int, float, float]]:
    """Per arm of ``SOLVE_COSTS`` that solved every seed: (its seeds, median env steps to the
    stop, the seconds of the updates those take at this machine's update cost)."""
    out = {}
    for arm, learner in SOLVE_COSTS:
        runs = [r for r in saved if r["variant"] == PIXELS and r["learner"] == arm]
        if runs and all(r["stopped_by"] == "target" for r in runs):
            steps = statistics.median(r["env_steps"] for r in runs)
            out[arm] = (len(runs), steps, steps / UPDATE_EVERY * costs[learner][0] / 1e3)
    return out


def print_updates(costs: dict[str, tuple[float, float]], sgemm: float) -> None:
    """Each learner's update against the MLP's, with its FLOPs and share of this CPU's matrix speed."""
    mlp_ms = costs["MLP on vectors"][0]
    print(f"this machine's single-thread sgemm: {sgemm:.0f} GFLOP/s")
    update_rows = [
        [name, f"{ms:.2f} ms", f"{ms / mlp_ms:.1f}x", f"{flops / 1e6:,.0f}",
         f"{flops / (ms / 1e3) / (sgemm * 1e9):.0%}", f"{TARGET_STEPS / UPDATE_EVERY * ms / 1e3 / 60:.0f} min"]
        for name, (ms, flops) in costs.items()
    ]  # fmt: skip
    headers = ["update at batch 64", "median of 5 rounds", "against the MLP's", "MFLOP an update",
               "share of sgemm speed", f"300k env steps at an update every {UPDATE_EVERY}: updates alone"]  # fmt: skip
    print_table(headers, update_rows, blank=False)  # one block, from the sgemm line on: results.md shows it
    default_ratio = costs[DEFAULT_LEARNER][0] / mlp_ms
    print(f"the default CNN's update: {default_ratio:.1f}x the MLP's (the target: at most {TARGET_UPDATE_RATIO:g}x)")
    hand_derived = costs[DEFAULT_LEARNER][0] / costs[AUTOGRAD_LEARNER][0]
    print(f"the default CNN's hand-derived update: {hand_derived:.2f}x the same update through autograd")


def print_memory() -> tuple[int, dict[int, tuple[float, float]]]:
    """A frame transition's bytes and the first checkpoints' sizes and times; returns them."""
    per_transition = 2 * int(np.prod(FRAME)) + 8 + 4 * 4  # obs and next_obs uint8, then the scalars
    checkpoints = {n: checkpoint_cost(n) for n in (10_000, 50_000)}
    rows = [
        ["bytes a frame transition takes", f"{per_transition:,}"],
        *([f"first checkpoint of {n:,} random frame transitions", f"{mb:,.0f} MB, written in {s:.1f} s"]
          for n, (mb, s) in checkpoints.items()),
    ]  # fmt: skip
    print_table(["figure", "measured"], rows, blank=False)
    return per_transition, checkpoints


def print_ladder_runs(saved: list[dict], solves: dict[str, tuple[int, float, float]]) -> tuple[int, float | None]:
    """The default's pixel runs seed by seed, against the targets; returns the seeds that reached
    near the best and the default's env steps to solve over the atari encoder's (None unless
    both solved every seed)."""
    ladder = [r for r in saved if r["variant"] == PIXELS and r["learner"] == "default"]
    both = "default" in solves and "atari-encoder" in solves
    steps_ratio = solves["default"][1] / solves["atari-encoder"][1] if both else None
    runs, reached = seed_rows(ladder)
    headers = ["seed", f"env steps to {NEAR_BEST:.0%} of the best", "env steps to solve", "env steps to the stop",
               "seconds", "final greedy return", "held-out all-correct rate", "peak RSS (MB)"]  # fmt: skip
    print("The ladder's pixel runs (the default learner), seed by seed:")
    print_table(headers, runs, blank=False)
    print(
        f"{reached} of {len(ladder)} seeds reached {NEAR_BEST:.0%} of the best greedy return within "
        f"{TARGET_STEPS:,} env steps (the target: {TARGET_SEEDS} of 5)."
    )
    if steps_ratio is not None:
        print(f"the default's median env steps to solve: {steps_ratio:.2f}x the atari encoder's "
              f"(the target: 5 of 5 solved, at most {TARGET_STEPS_RATIO:g}x)")  # fmt: skip
    return reached, steps_ratio


def print_solve_costs(costs: dict[str, tuple[float, float]], solves: dict[str, tuple[int, float, float]]) -> None:
    """What each ladder arm's solve costs in updates, against the atari encoder's."""
    print(f"What a solve costs in updates (the median env steps to the stop, an update every {UPDATE_EVERY}):")
    base = solves.get(SOLVE_COSTS[-1][0], (0, 0.0, float("nan")))[2]
    rows = []
    for arm, learner in SOLVE_COSTS:
        if arm in solves:
            n, steps, seconds = solves[arm]
            rows.append([arm, f"{n}/{n}", f"{steps:,.0f}", f"{costs[learner][0]:.2f} ms", f"{seconds:.0f} s",
                         f"{seconds / base:.2f}x"])  # fmt: skip
    print_table(["ladder arm", "solved", "median env steps to the stop", "update at batch 64", "updates' seconds",
                 "against the atari encoder's"], rows, blank=False)  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ladder", type=Path, default=ROOT / "docs" / "data" / "ladder.json", metavar="FILE",
                   help="the ladder's saved rows, whose pixel runs are tabled")  # fmt: skip
    p.add_argument("--save", type=Path, default=None, metavar="FILE", help="also save the figures as JSON to FILE")
    args = p.parse_args()
    sgemm = sgemm_gflops()
    costs = update_costs()
    print_updates(costs, sgemm)
    per_transition, checkpoints = print_memory()
    saved = json.loads(args.ladder.read_text())
    solves = solve_costs(saved, costs)
    reached, steps_ratio = print_ladder_runs(saved, solves)
    print_solve_costs(costs, solves)
    figures = {"sgemm_gflops": sgemm, "updates": {name: {"ms": ms, "flops": f} for name, (ms, f) in costs.items()},
               "bytes_per_transition": per_transition, "checkpoints": {str(n): c for n, c in checkpoints.items()},
               "seeds_near_best": reached, "steps_ratio": steps_ratio,
               "solve_seconds": {arm: seconds for arm, (_, _, seconds) in solves.items()}}  # fmt: skip
    save_rows(args.save, [figures])


if __name__ == "__main__":
    main()
