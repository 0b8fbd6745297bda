"""Where the time goes: a training step's parts, acting with cold caches, and a whole command.

    python benchmarks/where_time_goes.py [--steps 6000] [--repeats 3]

- A step: ``train()`` as throughput.py runs it (a fixed epsilon of 0.05, one torch thread),
  with a timer around each part of the loop. Each timer adds about a microsecond to the call it
  wraps, and "the rest" is the loop's own code.
- Cold caches: a few calls alone, with warm caches, after 8 MB has been streamed through them,
  and right after one update: a greedy action and an env step, which the loop makes between
  two updates, and the smallest numpy call. The update's data (two nets' weights, the
  gradients and Adam's two moments, about 1.5 MB in v0, and the batch's activations) and
  torch's code leave little of the loop's own code and data in the core's 2 MB L2 cache.
- A command: ``shapesort-train --seed 0`` in a fresh process, split at the call to ``train()``,
  its return, the end of the closing plot, and the process's exit.

Prints medians over the repeats.
"""

from __future__ import annotations

import functools
import itertools
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict

import numpy as np
import torch
from _runs import print_sgemm  # noqa: E402  (run as a script folder)
from throughput import filled_buffer, loop_config, timing_args  # noqa: E402  (run as a script folder)

from shapesort.agent import DoubleDQNAgent
from shapesort.common import replay
from shapesort.env import ShapeSortEnv
from shapesort.rules.spec import LEFT, RIGHT
from shapesort.rules.task import task_of
from shapesort.train import train
from shapesort.training import run as training_run
from shapesort.training.config import TrainConfig

#: (owner, method, label) of the loop's parts; the update and the sampling are inside _learn
PARTS = [
    (DoubleDQNAgent, "update", "the update (hand-derived backward)"),
    (replay.ReplayBuffer, "sample", "sampling a batch of 64"),
    (DoubleDQNAgent, "act", "acting (epsilon-greedy)"),
    (training_run.TrainingRun, "_evaluate_greedy", "the greedy trial table, once a round"),
    (ShapeSortEnv, "step", "the env step"),
    (replay.NStepCollector, "add", "a transition into the buffer"),
    (DoubleDQNAgent, "sync_target", "the target sync"),
    (training_run.TrainingRun, "checkpoint", "checkpoints"),
]


def _timed(seconds: defaultdict, label: str, method):
    @functools.wraps(method)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            seconds[label] += time.perf_counter() - start

    return wrapper


def step_parts(steps: int) -> dict[str, float]:
    """Microseconds per env step of each part of one train() run, and of the whole run."""
    seconds: defaultdict = defaultdict(float)
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in PARTS]
    for (owner, name, label), (_, _, method) in zip(PARTS, originals):
        setattr(owner, name, _timed(seconds, label, method))
    try:
        with tempfile.TemporaryDirectory() as folder:
            result = train(loop_config(steps, folder))
    finally:
        for owner, name, method in originals:
            setattr(owner, name, method)
    per_step = {label: seconds[label] / result.env_steps * 1e6 for _, _, label in PARTS}
    per_step["the rest"] = result.wall_seconds / result.env_steps * 1e6 - sum(per_step.values())
    per_step["a whole step"] = result.wall_seconds / result.env_steps * 1e6
    return per_step


def cold_calls(calls: int = 1000) -> dict[str, tuple[float, float, float]]:
    """Microseconds of each call with warm caches, after 8 MB was streamed through them, and
    right after one update."""
    default = TrainConfig()
    scalars = task_of(default.env).scalar_inputs
    agent = DoubleDQNAgent(seed=0, gamma=0.9, fourier=default.fourier_frequencies, fourier_inputs=scalars)
    buffer = filled_buffer()
    batch = buffer.sample(64)  # one batch again and again: the update's arithmetic, not its sampling
    env = ShapeSortEnv()
    obs = env.reset(seed=0)[0]
    moves = itertools.cycle((RIGHT, LEFT))  # x stays within a bin's width of the start
    four = np.ones(4, dtype=np.float32)
    stream = np.ones(2_000_000, dtype=np.float32)
    tried = {
        "one greedy action": lambda: agent.greedy_action(obs),
        "a numpy add of 4 numbers (the smallest numpy call)": lambda: np.add(four, 1.0),
        "one env step (a move, right and left in turn)": lambda: env.step(next(moves)),
    }
    before = {"warm": lambda: None, "streamed": stream.sum, "updated": lambda: agent.update(batch)}
    result = {}
    for label, call in tried.items():
        times = []
        for prepare in before.values():
            total = 0.0
            for _ in range(calls):
                prepare()
                start = time.perf_counter()
                call()
                total += time.perf_counter() - start
            times.append(total / calls * 1e6)
        result[label] = (times[0], times[1], times[2])
    return result


_CHILD = r"""
import json, sys, time
stamps = {}
import shapesort.cli.train as cli
def stamped(name, function):
    def wrapper(*args, **kwargs):
        stamps.setdefault(name + " called", time.time())
        try:
            return function(*args, **kwargs)
        finally:
            stamps[name + " returned"] = time.time()
    return wrapper
import sys, shapesort.train, shapesort.tools.plot
train_module = sys.modules["shapesort.train"]  # shapesort.train is the function
train_module.train = stamped("train", train_module.train)
shapesort.tools.plot.plot_runs = stamped("plot", shapesort.tools.plot.plot_runs)
import atexit
atexit.register(lambda: print(json.dumps(stamps), flush=True))  # registered before main's: runs after it
code = cli.main(sys.argv[1:])
"""


def command_phases() -> dict[str, float]:
    """Seconds of each phase of one ``shapesort-train --seed 0`` (a fresh process)."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.time()
        out = subprocess.run([sys.executable, "-c", _CHILD, "--seed", "0", "--checkpoint-dir", folder, "--no-progress"],
                             capture_output=True, text=True, check=True)  # fmt: skip
        end = time.time()
    stamps = json.loads(out.stdout.strip().splitlines()[-1])
    return {
        "launch to train() (the imports)": stamps["train called"] - start,
        "train()": stamps["train returned"] - stamps["train called"],
        "the closing plot (matplotlib's import included)": stamps["plot returned"] - stamps["plot called"],
        "the rest, and the interpreter's exit": end - stamps["plot returned"],
        "the whole command": end - start,
    }


def main() -> None:
    args = timing_args(__doc__, "env steps of each timed train() run")
    torch.set_flush_denormal(True)  # as train() runs
    step_parts(500)  # warm-up: imports and first-call costs
    runs = [step_parts(args.steps) for _ in range(args.repeats)]
    print(f"torch {torch.__version__}, 1 thread, {args.steps} env steps per run, median of {args.repeats} runs")
    print_table(["part of a training step", "us per env step"], runs, lambda median: f"{median():.1f}")
    cold = [cold_calls() for _ in range(args.repeats)]
    print("One call between two updates, alone:")
    columns = ["call", "warm caches (us)", "after 8 MB through the caches (us)", "right after an update (us)"]
    print_table(columns, cold, lambda median: " | ".join(f"{median(k):.1f}" for k in range(3)))
    phases = [command_phases() for _ in range(args.repeats)]
    print("A whole command, from the parent's clock and stamps taken in the child:")
    print_table(["phase of `shapesort-train --seed 0`", "seconds"], phases, lambda median: f"{median():.2f}")


def print_table(columns: list[str], runs: list[dict], cells) -> None:
    """A Markdown table with a row for each label of ``runs[0]``; ``cells(median)`` writes a row's
    cells, where ``median(k)`` is the median over runs of the label's value (its ``k``-th, if a tuple)."""
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for label in runs[0]:

        def median(k=None, label=label):
            return statistics.median(r[label] if k is None else r[label][k] for r in runs)

        print(f"| {label} | {cells(median)} |")


if __name__ == "__main__":
    main()
    print_sgemm()
