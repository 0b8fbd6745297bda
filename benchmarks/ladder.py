"""The difficulty ladder: the default learner on each variant of the env family, over seeds.

    python benchmarks/ladder.py [--seeds 5] [--cap 200000] [--save FILE] [--from-json FILE]

Each (variant, learner, seed) trains in a fresh process, one after another, into
``runs/ladder/<variant>/<learner>/seed<k>``. A run stops at the variant's best greedy return
(with paths within 1.05x the shortest, except with a queue) or at ``--cap`` env steps. The
held-out ``shapesort-eval --episodes 100`` of each final model gives the all-correct rate.
Continuous actions, which the DQN cannot take, are the in-package SAC's rung (capped at 300k
env steps), listed as pending until its runs are here. With
``--save FILE`` each run is saved as it ends, and the runs already in FILE are not run again.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

from _runs import (  # noqa: E402  (run as a script folder)
    add_rows_arguments,
    at_root,
    print_table,
    run_training,
    save_rows,
    saved_so_far,
    seed_list,
    sgemm_line,
    source_env,
    steps_to_stop,
)

from shapesort.rules.spec import SUPERSEDED

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "ladder"
VARIANTS = ("ShapeSort-v0", "ShapeSort6-v0", "ShapeSortSize-v0", "ShapeSortQueue-v0", "ShapeSortTexture-v0")
QUEUE = "ShapeSortQueue-v0"
#: How the raw-input rows ran: 0.1.0's network inputs, and the paper's 50k buffer.
RAW = {"fourier": 0, "buffer_size": 50_000}
#: How Texture's older rows ran: before ``--fourier auto`` gave a four-stage task 8 frequencies,
#: and before the learning rate's tail (``--lr-tail-factor``) annealed on after 150k env steps.
#: Only Texture changed: every other variant keeps 4 frequencies, and its runs end by 150k.
TEXTURE_BEFORE = {"fourier": 4, "lr_tail_factor": 1.0}
VARIANTS_WITHOUT_QUEUE = tuple(v for v in VARIANTS if v != QUEUE)
#: The ids that superseded 6, Size and Texture: each ends its observation with the bit of the
#: ``trial-right-shown`` arm, on by default. The arms below ran on the -v0 ids they superseded.
SHOWN = ("ShapeSort6-v1", "ShapeSortSize-v1", "ShapeSortTexture-v1")
VARIANTS_FOR_LR_END = ("ShapeSort-v0", "ShapeSort6-v0", "ShapeSortTexture-v0")


def _texture_before(variant: str) -> dict:
    return TEXTURE_BEFORE if variant == "ShapeSortTexture-v0" else {}


#: How every row but the default's ran: with an update every env step, before the default took
#: ``--update-every 2`` (benchmarks/tune_default.py). ``every-step`` is that default.
EVERY_STEP = {"update_every": 1}

#: (variant, learner name, extra training settings over EVERY_STEP)
_AT_EVERY_STEP = [
    *((variant, "every-step", {}) for variant in VARIANTS),
    # the default before its Fourier features (--fourier 4) and its 200k buffer: the network
    # reads x / 800 raw
    *((variant, "raw-inputs", RAW) for variant in VARIANTS),
    # and before its learning-rate anneal too: the greedy policy swings between rounds
    ("ShapeSortSize-v0", "raw-constant-lr", {**RAW, "lr_end_factor": 1.0}),
    ("ShapeSortTexture-v0", "raw-constant-lr", {**RAW, "lr_end_factor": 1.0}),
    # the default before its 200k buffer (--buffer-size auto): the same runs below 50k env steps
    *((v, "buffer-50k", {"buffer_size": 50_000, **_texture_before(v)}) for v in VARIANTS[2:]),
    # probes of what might solve Texture: more frequencies, and a learning rate that anneals lower
    *((v, "fourier-8", {"fourier": 8}) for v in ("ShapeSort-v0", "ShapeSortSize-v0")),
    ("ShapeSortTexture-v0", "fourier-8", {**TEXTURE_BEFORE, "fourier": 8}),
    *((v, "lr-end-0.03", {"lr_end_factor": 0.03, **_texture_before(v)}) for v in VARIANTS_FOR_LR_END),
    # the Texture runs with 4 frequencies plateau from about 200k env steps, at the floor of 2e-4:
    # here the anneal runs on to 2e-5 at 300k, and the last 100k steps hold that
    ("ShapeSortTexture-v0", "lr-2e-5-at-300k", {**TEXTURE_BEFORE, "lr_end_factor": 0.01, "lr_decay_steps": 300_000}),
    # Texture's default before --fourier auto and the learning rate's tail
    ("ShapeSortTexture-v0", "fourier-4-no-tail", TEXTURE_BEFORE),
    # Texture's few misses are objects whose right sort leads a wrong drop by the least: the
    # dueling head learns the state's value apart from the actions' small differences
    # (Wang et al., 2016, section 3)
    ("ShapeSortTexture-v0", "dueling", {"dueling": True}),
]
#: Frames: the default's CNN alone, since an update costs over ten times the MLP's here (the
#: DQN on pixels, in benchmarks/pixel_learner.py, tables these rows against the learner issue's target).
PIXELS = "ShapeSortPixels-v0"
#: How every pixel row but the default's ran: through autograd, before the hand-derived update
#: took the CNN (``--autograd`` runs them again bit for bit, as the default's from then).
AUTOGRAD = {"autograd": True}
#: (variant, learner name, extra training settings): today's default, then the rows at EVERY_STEP
ARMS = [
    *((v, "default", {}) for v in (*VARIANTS, PIXELS, *SHOWN)),
    *((v, name, {**EVERY_STEP, **x}) for v, name, x in _AT_EVERY_STEP),
    # the default's CNNs before the sprite encoder (the atari encoder is the pixel learner's
    # steps-to-solve baseline), and the sprite encoder with the hidden layers at half width too.
    # The autograd-update rows below ran as --frame-encoder sprite --hidden 256 before the sprite
    # encoder became the default: the same run, weights and config bit for bit.
    (PIXELS, "atari-encoder", {"frame_encoder": "atari", **AUTOGRAD}),
    (PIXELS, "patch-encoder", {"frame_encoder": "patch", **AUTOGRAD}),
    (PIXELS, "sprite-encoder-hidden-128", {"hidden": 128, **AUTOGRAD}),
    # the default on two torch threads: its convolutions sum in another order than at one, so the
    # runs take other paths; what that costs or saves in env steps to the stop (docs: torch threads)
    (PIXELS, "two-threads", {"threads": 2, **AUTOGRAD}),
    # the default through autograd, as its pixel rows ran before the hand-derived update took the
    # CNN: the same math to float rounding, so against the default, what rounding alone does to
    # a path, and the base that the other pixel arms ran beside
    (PIXELS, "autograd-update", AUTOGRAD),
    # the queue's objects start where the last was dropped, so the trial cut's reason (the next
    # object does not depend on anything the agent did) does not hold there
    (QUEUE, "no-trial-cut", {"trial_end_terminal": False}),
    # half the default's updates again: what an update every 4 env steps, which cuts v0's median
    # seconds to the stop (the tuning section's second round), costs every rung in env steps
    *((v, "update-every-4", {"update_every": 4}) for v in VARIANTS),
    (PIXELS, "update-every-4", {"update_every": 4, **AUTOGRAD}),
    # the MLP's hidden layers at half width: the update's 256x256 layer is most of its FLOPs, so
    # an update costs about a third as much; what it costs in env steps to the stop
    *((v, "hidden-128", {"hidden": 128}) for v in VARIANTS),
    # prioritized replay (Schaul et al., 2016): Texture's runs reach 0.9 of the best return about
    # halfway to their stop, and the rest goes to the few objects they still sort wrong, whose
    # transitions uniform replay draws as rarely as any other
    ("ShapeSortTexture-v0", "per", {"per": True}),
    (PIXELS, "per", {"per": True, **AUTOGRAD}),
    # advantage learning (Bellemare et al., 2016, at their alpha): widens the gaps between the best
    # move and the rest, where Texture's late misses are moves whose values nearly tie
    ("ShapeSortTexture-v0", "advantage-learning-0.9", {"advantage_learning": 0.9}),
    # the default with half as many env steps again (--cap 600000): its runs are the default's
    # to 400k, bit for bit, and then go on at the rate's floor
    ("ShapeSortTexture-v0", "default-600k", {}),
    # the observation with the queue's last input, 1 while the trial's drops were all right: without
    # it the state after a wrong drop reads as the same state reached with every drop right, whose
    # value counts the bonus, so a wrong drop before a long walk can look worth more than the walk
    *((v, "trial-right-shown", {"env_kwargs": {"show_trial_right": True}}) for v in VARIANTS_WITHOUT_QUEUE),
]
#: The curriculum's schedule on the default learner, one lever at a time from its default (a
#: level's greedy return at 0.9 of its best moves it up): a lower threshold, a budget of 20k env
#: steps a level, and that budget with a quarter of the episodes replaying earlier levels.
CURRICULUM_SCHEDULES = [
    ("curriculum", {"curriculum": True}),
    ("curriculum-0.5", {"curriculum": True, "curriculum_threshold": 0.5}),
    ("curriculum-budget-20k", {"curriculum": True, "curriculum_level_steps": 20_000}),
    ("curriculum-budget-20k-mix-0.25", {"curriculum": True, "curriculum_level_steps": 20_000, "curriculum_mix": 0.25}),
]
ARMS += [(v, name, x) for v in ("ShapeSortSize-v0", "ShapeSortTexture-v0") for name, x in CURRICULUM_SCHEDULES]
#: Continuous actions: the in-package SAC, with its default target entropy (auto: -4, whose
#: mean actions come nearer the box's edge: full moves), -3 between it and the paper's -2 (the
#: default before), and two higher ones, which keep it exploring longer; the issue's budget for
#: it is 300k env steps.
CONTINUOUS = "ShapeSortContinuous-v0"
CONTINUOUS_SHOWN = "ShapeSortContinuous-v1"  # the id that superseded it, with the bit shown
SAC_ENTROPIES = (-3.0, -2.0, -1.0, 0.0)
#: The target-entropy arms ran with the warm-up before it doubled (20k env steps of held random
#: actions), and ``sac-random-20k`` is the default before: its failed seed stalled on objects whose
#: far bin the warm-up's trips left unvalued (moves there worth about 0 to the critic, a drop a wrong one).
WARM_UP_BEFORE = {"random_steps": 20_000}
ARMS += [
    (CONTINUOUS, "sac", {}),
    (CONTINUOUS_SHOWN, "sac", {}),
    # the bit of the trial's drops so far in the observation, as on the discrete rungs above
    (CONTINUOUS, "sac-trial-right-shown", {"env_kwargs": {"show_trial_right": True}}),
    (CONTINUOUS, "sac-random-20k", WARM_UP_BEFORE),
    *((CONTINUOUS, f"sac-entropy{h:+g}", {"target_entropy": h, **WARM_UP_BEFORE}) for h in SAC_ENTROPIES),
]
#: Rows kept from before a change that no flag undoes: tabled beside today's, never run again.
#: ``*-bonus-hidden``: the queue before its observation showed whether the trial's drops were all
#: right (ShapeSortEnv's docstring says why it does); ``sac-holds-across-trials``: SAC before its
#: warm-up holds ended with their trial.
#: ``*-replay-kept``: a curriculum before its replay skipped the transitions with which a lower
#: level ended its trials (``Curriculum.skip_stale_trial_ends`` says why); the raw one ran at
#: EVERY_STEP, the others on the default. ``default-another-machine``: the default's rows before
#: these rows recorded their commit and pace, from a machine on which the same code takes other
#: paths (a product's float rounding differs between CPUs, and a run branches on it).
RECORDED = [
    *((v, "default-another-machine") for v in VARIANTS if v != QUEUE),
    *((QUEUE, f"{name}-bonus-hidden") for name in ("default", "every-step", "raw-inputs", "buffer-50k")),
    (CONTINUOUS, "sac-holds-across-trials"),
    *((v, "raw-curriculum-replay-kept") for v in ("ShapeSortSize-v0", "ShapeSortTexture-v0")),
    *(("ShapeSortTexture-v0", f"{name}-replay-kept") for name in ("curriculum", "curriculum-budget-20k")),
]
ARMS += [(variant, learner, None) for variant, learner in RECORDED]
CAPS = {CONTINUOUS: 300_000, CONTINUOUS_SHOWN: 300_000, PIXELS: 300_000}  # the learner issue's budgets
#: the -v1 defaults at the caps of their -v0's default rows, with which SAME_RUNS lines them up
CAPS.update({"ShapeSort6-v1": 150_000, "ShapeSortSize-v1": 150_000, "ShapeSortTexture-v1": 400_000})
#: Rungs without a run here yet, and why: a row each until their runs are saved.
PENDING = {v: "continuous actions: the in-package SAC, not yet run here" for v in (CONTINUOUS, CONTINUOUS_SHOWN)}
CAP = 200_000
#: The share of the best return that the learner issue's pixel target asks a seed to reach.
NEAR_BEST = 0.9


def heldout(model: Path, source: Path | None = None) -> dict:
    """``shapesort-eval --episodes 100`` of ``model``, by the version that trained it (``source``:
    an exported ``src/``; None: this checkout's)."""
    command = [sys.executable, "-m", "shapesort", "eval", "--model", str(model), "--episodes", "100", "--json"]
    out = subprocess.run(command, capture_output=True, text=True, check=True, env=source_env(source))
    return json.loads(out.stdout)


def checkout_commit() -> str:
    """This checkout's commit, marked ``+changes`` where its ``src/`` differs from it: what a row ran."""

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout

    changed = git("status", "--porcelain", "--", "src").strip()
    return git("rev-parse", "--short", "HEAD").strip() + ("+changes" if changed else "")


def env_steps_reaching(folder: Path, episodes: int, greedy_return: float) -> int | None:
    """The env steps at the first greedy evaluation of the run in ``folder`` that scored at least
    ``greedy_return``, or None if none did."""
    from shapesort.training.log import first_reaching

    reached = first_reaching(folder, episodes, greedy_return)
    return None if reached is None else reached[1]


def scored(
    row: dict, variant: str, learner: str, seed: int, cap: int, extra: dict, source: tuple[Path, str] | None = None
) -> dict:
    """A run's row as the ladder keeps it: with the held-out evaluation (by the version that
    trained it: ``source``, an exported ``src/`` and its commit, or this checkout), the env steps
    to near the best, the episodes played, and the commit it ran."""
    folder = at_root(row["folder"])
    evaluation = heldout(at_root(row["model_path"]), source[0] if source else None)
    row.update(
        variant=variant,
        learner=learner,
        seed=seed,
        cap=cap,
        best_possible=evaluation["best_return"],
        env_steps_to_near_best=env_steps_reaching(folder, row["episodes"], NEAR_BEST * evaluation["best_return"]),
        heldout_return=evaluation["mean_return"],
        heldout_all_correct=evaluation["all_correct_rate"],
    )
    row["episodes_played"] = episodes_played(folder)  # to the stop or the cap: --episodes auto's measure
    row["greedy_curve"] = greedy_curve(folder, row["episodes"])  # the run folder may not travel with the row
    if variant in (CONTINUOUS, CONTINUOUS_SHOWN):  # how soon SAC's greedy return was the best, and its paths then
        row.update(best_reached(folder, row["episodes"], evaluation["best_return"]))
    if extra.get("curriculum"):  # kept with the row: the run folder may not travel with it
        row["final_level"] = _final_level(variant, learner, seed)
        row["level_starts"] = level_starts(folder, row["episodes"])
    row["commit"] = source[1] if source else checkout_commit()
    return row


def run_seed(
    variant: str, learner: str, extra: dict, seed: int, cap: int, folder: Path, source: tuple[Path, str] | None = None
) -> dict:
    """One ladder run into ``folder``, trained (by ``source``'s version, an exported ``src/`` and
    its commit, or this checkout's) and scored, with a line saying how it ended."""
    row = run_training(folder, source=source[0] if source else None, env=f"shapesort/{variant}", seed=seed,
                       episodes=100_000, max_env_steps=cap, **extra)  # fmt: skip
    row = scored(row, variant, learner, seed, cap, extra, source)
    solved = row["stopped_by"] == "target"
    print(
        f"{variant:20} {learner:10} seed {seed}: {'solved' if solved else 'NOT solved'} at "
        f"{row['env_steps']} env steps, {row['train_seconds']:.1f} s, greedy {row['greedy_return']:.1f} "
        f"of {row['best_possible']:g}, held-out all-correct {row['heldout_all_correct']:.2f} ({row['commit']})",
        flush=True,
    )
    return row


def measure(variant: str, learner: str, extra: dict, seeds: list[int], cap: int, rows: list[dict], save) -> None:
    """Train and score each seed not yet in ``rows``, saving the rows after every run."""
    for seed in seeds:
        if any((r["variant"], r["learner"], r["seed"]) == (variant, learner, seed) for r in rows):
            continue
        rows.append(run_seed(variant, learner, extra, seed, cap, RUNS / variant / learner / f"seed{seed}"))
        save(rows)


def arm_cells(arm: list[dict]) -> dict:
    """An arm's cells as the table prints them: the runs that reached the stop, their median env
    steps to it (None if none did), and the median final greedy return and held-out all-correct
    rate over every seed."""
    solved = [r for r in arm if r["stopped_by"] == "target"]
    return {
        "solved": solved,
        "steps": f"{statistics.median(r['env_steps'] for r in solved):,.0f}" if solved else None,
        "greedy": f"{statistics.median(r['greedy_return'] for r in arm):.1f}",
        "heldout": f"{statistics.median(r['heldout_all_correct'] for r in arm):.2f}",
    }


def table(rows: list[dict]) -> list[list]:
    out = []
    for variant, learner, _ in ARMS:
        arm = [r for r in rows if r["variant"] == variant and r["learner"] == learner]
        if not arm:
            continue
        cells = arm_cells(arm)
        out.append(
            [
                variant,
                learner,
                f"{len(cells['solved'])}/{len(arm)}",
                cells["steps"] or "-",
                f"{statistics.median(r['train_seconds'] for r in cells['solved']):.0f}" if cells["solved"] else "-",
                f"{cells['greedy']} of {arm[0]['best_possible']:g}",
                cells["heldout"],
                f"{arm[0]['cap']:,}",
            ]
        )
    for variant, why in PENDING.items():
        if not any(r["variant"] == variant for r in rows):
            out.append([variant, "pending", "-", "-", "-", why, "-", "-"])
    return out


def figures(rows: list[dict]) -> dict[str, str]:
    """The table's cells by name, for prose that quotes them (docs/results.md's template):
    ``"<short> <learner> <what>"``, where short is the variant without ``ShapeSort`` and ``-v0``
    (``v0`` for ShapeSort-v0) and what is ``solved``, ``steps``, ``greedy`` or ``heldout``, as the
    table gives them; and ``"<short> <learner> seed<S> greedy"`` and ``heldout`` for one run."""
    out = {}
    for variant, learner, _ in ARMS:
        arm = [r for r in rows if r["variant"] == variant and r["learner"] == learner]
        if not arm:
            continue
        key = f"{variant.removeprefix('ShapeSort').removesuffix('-v0') or 'v0'} {learner}"
        cells = arm_cells(arm)
        out[f"{key} solved"] = f"{len(cells['solved'])} of {len(arm)}"
        if cells["steps"] is not None:
            out[f"{key} steps"] = cells["steps"]
        out[f"{key} greedy"], out[f"{key} heldout"] = cells["greedy"], cells["heldout"]
        for r in arm:
            out[f"{key} seed{r['seed']} greedy"] = f"{r['greedy_return']:.1f}"
            out[f"{key} seed{r['seed']} heldout"] = f"{r['heldout_all_correct']:.2f}"
    return out


def _greedy_rows(folder: Path, episodes: int):
    """The first ``episodes`` metrics rows of the run in ``folder`` that carry a greedy return."""
    import csv
    import itertools

    with open(folder / "metrics.csv", newline="") as fh:
        yield from (m for m in itertools.islice(csv.DictReader(fh), episodes) if m["greedy_return"])


def greedy_curve(folder: Path, episodes: int) -> dict[str, list[float]]:
    """The env steps and greedy return of each greedy evaluation of the run in ``folder`` (its
    first ``episodes``), as the columns ``shapesort.tools.plot.load_metrics`` reads: the ladder's
    figure draws them from the saved rows. Returns are rounded to 3 decimals, far finer than a
    figure shows."""
    rows = list(_greedy_rows(folder, episodes))
    return {"env_steps": [int(m["env_steps"]) for m in rows],
            "greedy_return": [round(float(m["greedy_return"]), 3) for m in rows]}  # fmt: skip


def episodes_played(folder: Path) -> int:
    """The episodes the run in ``folder`` played: its metrics rows."""
    with open(folder / "metrics.csv", newline="") as fh:
        return sum(1 for _ in fh) - 1  # the header


def best_reached(folder: Path, episodes: int, best: float) -> dict:
    """The env steps of the first greedy evaluation at ``best``, how many reached it, and the
    shortest greedy steps a trial among them (benchmarks/continuous_paths.py tables them)."""
    at = [(int(m["env_steps"]), float(m["greedy_steps"])) for m in _greedy_rows(folder, episodes)
          if float(m["greedy_return"]) >= best]  # fmt: skip
    if not at:
        return {}
    return {"env_steps_to_best": at[0][0], "evaluations_at_best": len(at), "best_paths": min(s for _, s in at)}


def level_starts(folder: Path, episodes: int) -> list[int]:
    """The env steps at which a curriculum run in ``folder`` moved up to each level past the
    first: those of the last greedy evaluation at the level below (the one that moved it)."""
    last_at = {int(m["level"]): int(m["env_steps"]) for m in _greedy_rows(folder, episodes) if m.get("level")}
    return [last_at[level] for level in sorted(last_at)[:-1]]


def _final_level(variant: str, learner: str, seed: int, row: dict | None = None) -> str:
    """The curriculum level a run ended at, as "k of S": saved in its row, else read from its
    last checkpoint ("?" without either)."""
    if row is not None and "final_level" in row:
        return str(row["final_level"])
    from shapesort.errors import CheckpointError
    from shapesort.files.checkpoint import read_checkpoint
    from shapesort.registration import task_of

    try:
        level = read_checkpoint(RUNS / variant / learner / f"seed{seed}" / "checkpoint.pt").level
    except (OSError, CheckpointError):
        return "?"
    return f"{level} of {task_of(f'shapesort/{variant}').stages}"


def curriculum_effect(
    rows: list[dict], base: str = "raw-inputs", with_it: str = "raw-curriculum-replay-kept"
) -> list[str]:
    """A line per variant run both ways: the curriculum's solved seeds and median final greedy
    return against the same learner's without it."""
    lines = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        arms = {a: [r for r in rows if r["variant"] == variant and r["learner"] == a] for a in (base, with_it)}
        if not all(arms.values()):
            continue
        solved = {a: sum(r["stopped_by"] == "target" for r in arm) for a, arm in arms.items()}
        final = {a: statistics.median(r["greedy_return"] for r in arm) for a, arm in arms.items()}
        levels = [_final_level(variant, with_it, r["seed"], r) for r in arms[with_it]]
        lines.append(
            f"{variant}: {with_it} {solved[with_it]}/{len(arms[with_it])} solved with a median final greedy "
            f"return of {final[with_it]:.1f}, against {solved[base]}/{len(arms[base])} and {final[base]:.1f} for "
            f"{base} ({final[with_it] - final[base]:+.1f}); the level each curriculum run had reached at its "
            f"end: {', '.join(levels)}."
        )
    return lines


#: (variant, arm, the arm it is compared with): the lines under the table
COMPARISONS = [
    # v0, 6 and Size solve 5/5 either way: the table shows their env steps and seconds. The
    # every-step rows ran on the machine of the default-another-machine rows
    ("ShapeSortTexture-v0", "default-another-machine", "every-step"),
    ("ShapeSortQueue-v0", "default", "default-bonus-hidden"),
    ("ShapeSortQueue-v0", "no-trial-cut", "default"),
    ("ShapeSortQueue-v0", "default-bonus-hidden", "every-step-bonus-hidden"),
    ("ShapeSortTexture-v0", "every-step", "fourier-4-no-tail"),
    ("ShapeSortTexture-v0", "fourier-8", "fourier-4-no-tail"),
    ("ShapeSortTexture-v0", "lr-2e-5-at-300k", "fourier-4-no-tail"),
    ("ShapeSortTexture-v0", "dueling", "every-step"),
    *((v, "update-every-4", "default") for v in VARIANTS),
    (PIXELS, "update-every-4", "autograd-update"),  # the default as the arm ran, through autograd
    ("ShapeSortTexture-v0", "default", "default-another-machine"),
    *(("ShapeSortTexture-v0", arm, "default") for arm in ("advantage-learning-0.9", "hidden-128", "per")),
    *((v, "trial-right-shown", "default") for v in VARIANTS_WITHOUT_QUEUE),
]
#: (variant, arm, base): arms that solve where the default does, seed against seed in env steps
STEP_COMPARISONS = [
    *((v, "hidden-128", "default") for v in VARIANTS[:4]),
    # the pixel arms ran through autograd, as the default did then
    *((PIXELS, arm, "autograd-update") for arm in ("per", "two-threads", "update-every-4")),
    (PIXELS, "autograd-update", "default"),
    *((v, "update-every-4", "default") for v in VARIANTS[:4]),
    *((v, "trial-right-shown", "default") for v in VARIANTS_WITHOUT_QUEUE[:3]),
    (CONTINUOUS, "sac-trial-right-shown", "sac"),
]


#: each newest variant's earlier version, as the registry has them
SUPERSEDED_BY = {new.split("/")[1]: old.split("/")[1] for old, new in SUPERSEDED.items()}
#: ((variant, arm), (variant, arm)): the same runs by two names, a -v1 id's default and its -v0
#: with the bit asked for, which should take the same path to the stop, seed for seed
SAME_RUNS = [
    *(((v1, "default"), (SUPERSEDED_BY[v1], "trial-right-shown")) for v1 in SHOWN),
    ((CONTINUOUS_SHOWN, "sac"), (SUPERSEDED_BY[CONTINUOUS_SHOWN], "sac-trial-right-shown")),
]


def same_paths(rows: list[dict]) -> list[str]:
    """A line per pair of SAME_RUNS that both ran: on how many of the seeds both ran the two
    stopped at the same env step with the same final greedy return."""
    lines = []
    for one, other in SAME_RUNS:
        runs = [{r["seed"]: r for r in rows if (r["variant"], r["learner"]) == arm} for arm in (one, other)]
        both = sorted(set(runs[0]) & set(runs[1]))
        if both:
            same = sum(
                (a["env_steps"], a["greedy_return"]) == (b["env_steps"], b["greedy_return"])
                for a, b in ((runs[0][s], runs[1][s]) for s in both)
            )
            lines.append(f"{one[0]} {one[1]} took the path of {other[0]} {other[1]} on {same} of the {len(both)} "
                         "seeds both ran (the same env step at the stop and final greedy return).")  # fmt: skip
    return lines


def arm_effects(rows: list[dict]) -> list[str]:
    """A line per comparison: each arm's solved seeds, median final greedy return and median
    held-out all-correct rate, and how many of the seeds both ran ended higher than the other's."""
    lines = []
    for variant, arm, base in COMPARISONS:
        runs = {a: {r["seed"]: r for r in rows if r["variant"] == variant and r["learner"] == a} for a in (arm, base)}
        if not all(runs.values()):
            continue
        both = sorted(set(runs[arm]) & set(runs[base]))
        higher = sum(runs[arm][s]["greedy_return"] > runs[base][s]["greedy_return"] for s in both)
        lines.append(
            f"{variant}: {arm} {_summary(list(runs[arm].values()))}; {base} {_summary(list(runs[base].values()))}; "
            f"{arm} ended higher on {higher} of the {len(both)} seeds both ran."
        )
    return lines


def step_effects(rows: list[dict]) -> list[str]:
    """A line per step comparison: on how many of the seeds both ran the arm reached the stop in
    fewer env steps, and its median env steps to the stop over the base's."""
    lines = []
    for variant, arm, base in STEP_COMPARISONS:
        runs = {a: {r["seed"]: r for r in rows if r["variant"] == variant and r["learner"] == a} for a in (arm, base)}
        both = sorted(set(runs[arm]) & set(runs[base]))
        if not both:
            continue
        fewer = sum(steps_to_stop(runs[arm][s]) < steps_to_stop(runs[base][s]) for s in both)
        ratio = statistics.median(steps_to_stop(runs[arm][s]) for s in both) / statistics.median(
            steps_to_stop(runs[base][s]) for s in both
        )
        lines.append(f"{variant}: {arm} reached the stop in fewer env steps than {base} on {fewer} of the "
                     f"{len(both)} seeds both ran; median env steps to the stop {ratio:.2f}x {base}'s.")  # fmt: skip
    return lines


def _summary(arm_rows: list[dict]) -> str:
    solved = sum(r["stopped_by"] == "target" for r in arm_rows)
    final = statistics.median(r["greedy_return"] for r in arm_rows)
    heldout = statistics.median(r["heldout_all_correct"] for r in arm_rows)
    return f"{solved}/{len(arm_rows)} solved, median final greedy return {final:.1f}, held-out {heldout:.2f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument(
        "--cap", type=int, default=None, help="env steps a run may take (default: 200,000; Continuous 300,000)"
    )
    add_rows_arguments(p)
    p.add_argument("--arms", nargs="*", default=None, metavar="VARIANT:LEARNER", help="run only these arms")
    p.add_argument("--only-seeds", type=seed_list, default=None, metavar="LIST",
                   help="run only these seeds (comma-separated), so that processes can split an arm")  # fmt: skip
    args = p.parse_args()
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
    else:
        # with --save, the runs already in FILE are kept: an interrupted ladder continues
        rows = saved_so_far(args.save)
        for variant, learner, extra in ARMS:
            if extra is not None and (args.arms is None or f"{variant}:{learner}" in args.arms):
                cap = args.cap or CAPS.get(variant, CAP)
                seeds = args.only_seeds or list(range(args.seeds))
                measure(variant, learner, extra, seeds, cap, rows, lambda r: save_rows(args.save, r))
    headers = ["variant", "learner", "solved", "median env steps to solve", "median seconds to solve",
               "median final greedy return", "median held-out all-correct rate", "cap (env steps)"]  # fmt: skip
    print_table(headers, table(rows))
    for line in [
        *curriculum_effect(rows),
        *arm_effects(rows),
        *step_effects(rows),
        *same_paths(rows),
        sgemm_line(rows),
    ]:
        print(line)
    save_rows(args.save, rows)


if __name__ == "__main__":
    main()
