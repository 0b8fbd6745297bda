"""How well the Q-network can hold the answer: fit it to the exact optimal Q-values, supervised.

    python benchmarks/fit_bound.py [--steps 40000] [--widths 256,512] [--fourier 0,4] [--variants A,B] [--gamma G]
                                   [--save FILE] [--from-json FILE]

A DQN learns Q from its own bootstrapped targets, from the transitions its exploration finds. This
removes both: the targets are the exact discounted optimum (``shapesort.rules.discounting``, at each
variant's ``--gamma auto``), over every (stage, object, x) state of a trial, sampled uniformly in
batches of 64 with Adam at the default's lr (2e-3, annealed to 0 on a cosine). What this fit
cannot reach within a number of updates, the DQN cannot either with as many. The greedy policy of
the fitted network is scored by the exact trial table: the share of objects it sorts perfectly,
the share of its trials that loop, and its expected return over the best. ``--fourier`` fits
with the raw inputs (0) and with Fourier features of the stage and x (the default's 4).

On the queue (``--variants ShapeSortQueue-v0``) the targets are the same trial values (with the
trial cut, the default, a trial's value does not depend on the objects queued behind it), and
every sampled state shows a random queue, as many slots filled as at a random trial of five.
Its greedy policy is scored by playing each object's trial by the rules from every grid point
x, with the trainer's 8 random queues each (``shapesort.rules.queue_trials``): in a queue a
trial starts where the last object was dropped.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from shapesort.dqn.networks import QNetwork  # noqa: E402
from shapesort.rules.discounting import sorting_gamma, trial_q_values  # noqa: E402
from shapesort.rules.queue_trials import play_cases, queue_cases, random_queues  # noqa: E402
from shapesort.rules.spec import MOVE_PX, VARIANTS, WIDTH  # noqa: E402
from shapesort.rules.task import task_of  # noqa: E402
from shapesort.training.trial_table import greedy_trial_table  # noqa: E402

NAMES = ["ShapeSort-v0", "ShapeSortSize-v0", "ShapeSortTexture-v0"]


def queue_score(policy, task) -> dict[str, float]:
    """Every object's trial from every grid point, with the trainer's random queues, played by the
    rules: the share sorted right at every stage, and the share that loop."""
    trials = play_cases(policy, task, None, queue_cases(task, list(range(WIDTH // MOVE_PX + 1))))
    return {
        "perfect": float((trials.returns == task.trial_best_return()).mean()),
        "loops": float(trials.unfinished.mean()),
    }


def fit(name: str, width: int, steps: int, fourier: int = 0, checks: int = 4, gamma: float | None = None) -> dict:
    torch.manual_seed(0)
    env_id = f"shapesort/{name}"
    task = task_of(env_id, {})
    gamma = sorting_gamma(task) if gamma is None else gamma
    q = trial_q_values(task, gamma)  # (stages, objects, 41, 3)
    grid = q.shape[2]
    states = np.repeat(task.stage_rows[:, :, None, :], grid, axis=2).copy()
    states[..., task.x_index] = np.arange(grid) * MOVE_PX / WIDTH
    x = torch.tensor(states.reshape(-1, task.obs_dim))
    rng = np.random.default_rng(0)
    if task.queue:  # the argmax is checked with a random queue at every state
        x[:, task.queue_slice] = torch.from_numpy(random_queues(task, len(x), rng))
    y = torch.tensor(q.reshape(-1, 3), dtype=torch.float32)
    net = QNetwork(task.obs_dim, 3, hidden=width, fourier=fourier, fourier_inputs=task.scalar_inputs)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)

    def policy(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return net(torch.as_tensor(obs)).argmax(1).numpy()

    rows, start = [], time.perf_counter()
    for step in range(1, steps + 1):
        batch = torch.randint(len(x), (64,))
        inputs = x[batch]
        if task.queue:  # x[batch] is a copy
            inputs[:, task.queue_slice] = torch.from_numpy(random_queues(task, 64, rng))
        loss = ((net(inputs) - y[batch]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % (steps // checks) == 0:
            score = _score(policy, task, env_id)
            with torch.no_grad():
                agree = float((net(x).argmax(1) == y.argmax(1)).float().mean())
            rows.append(
                {
                    "variant": name,
                    "width": width,
                    "fourier": fourier,
                    "gamma": gamma,
                    "updates": step,
                    "argmax_agreement": agree,
                    **score,
                    "seconds": time.perf_counter() - start,
                }
            )
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    return {"rows": rows}


def _score(policy, task, env_id: str) -> dict[str, float]:
    """The fitted greedy policy's share of objects sorted perfectly, of trials that loop, and
    its expected return over the best (a queue: the share of trials sorted right)."""
    if task.queue:
        return {**queue_score(policy, task), "return_share": None}  # the share of trials, not of a return
    table = greedy_trial_table(policy, VARIANTS[env_id])
    return {
        "perfect": float((table.returns == table.trial_best).mean()),
        "loops": float(table.unfinished.mean()),
        "return_share": table.expected_return() / task.best_return(),
    }


def _share(share: float | None) -> str:
    return "-" if share is None else f"{share:.2f}"


def _inputs(fourier: int) -> str:
    return f"Fourier {fourier}" if fourier else "raw"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=40_000)
    p.add_argument("--widths", default="256,512")
    p.add_argument("--variants", default=",".join(NAMES))
    p.add_argument("--fourier", default="0,4", help="Fourier frequencies of the scalars to fit with (0: raw inputs)")
    p.add_argument(
        "--gamma", type=float, default=None, help="fit at this discount (default: each variant's --gamma auto)"
    )
    p.add_argument("--save", type=Path)
    p.add_argument("--from-json", type=Path)
    args = p.parse_args()
    torch.set_num_threads(1)
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
    else:
        rows = []
        for name in args.variants.split(","):
            for fourier in (int(k) for k in args.fourier.split(",")):
                for width in (int(w) for w in args.widths.split(",")):
                    if (name == "ShapeSort-v0" or fourier) and width != 256:
                        continue  # v0 is the control, and the features are tried at the default's width
                    rows += fit(name, width, args.steps, fourier, gamma=args.gamma)["rows"]
        if args.save:
            args.save.write_text(json.dumps(rows, indent=1) + "\n")
    print("| variant | gamma | inputs | hidden width | updates | argmax agrees with Q* | objects sorted perfectly "
          "| trials that loop | greedy return / best |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['variant']} | {r['gamma']} | {_inputs(r.get('fourier', 0))} | {r['width']} | {r['updates']:,} "
            f"| {r['argmax_agreement']:.3f} "
            f"| {r['perfect']:.3f} | {r['loops']:.3f} | {_share(r['return_share'])} |"
        )


if __name__ == "__main__":
    main()
