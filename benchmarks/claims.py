"""The seed paper's claims, measured against the exact optimum: writes docs/claims.md.

    python benchmarks/claims.py [--seeds 10] [--cap v0=50000,Size=150000] [--envs v0,Size] [--save FILE]
    python benchmarks/claims.py --from-json docs/data/claims.json

Each run is one ``shapesort-train`` in a fresh process (``_runs.run_training``), stopped at the
env's stop or at ``--cap`` env steps, and its metrics.csv gives the greedy network's value error
against Q* (``q_bias``, ``q_abs_error``, ``argmax_agreement``) as it trained:

- **(a) overestimation**: Double DQN against DQN (``--no-double``), with the default preset and
  with the paper's values (section VI; with the trial cut, without which no Q* is exact);
- **(b) replay and the target network**: the default, without replay (``--buffer-size`` equal
  to the batch), without a target network (``--target-sync-steps 1``), and without both.

It tables, per arm, the seeds that reached the stop, the IQM env steps to reach it with a
bootstrap interval (unsolved seeds count at the cap), the value error at the end and over the
run, and how often the greedy return fell after first reaching the best; it plots q_bias
against env steps for (a). ``--from-json`` re-tables saved runs.
"""

from __future__ import annotations

import argparse
import collections
import csv
import json
import sys
import warnings
from pathlib import Path

import numpy as np
from _runs import print_table, run_training, seed_list, sgemm_line
from _verdicts import claim_a, claim_b, claim_d, claim_e, drops_after_best

from shapesort.sweep.summary import iqm, iqm_interval

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "claims"
DOC = ROOT / "docs" / "claims.md"
PNG = ROOT / "docs" / "claims-overestimation.png"
ENVS = {"v0": "shapesort/ShapeSort-v0", "Size": "shapesort/ShapeSortSize-v0"}
#: The paper's values (section VI), with the trial cut: Q* is exact only with it.
PAPER = {"preset": "paper", "trial_end_terminal": True, "stop_at_return": "best"}
ARMS = {
    "a": {"default, Double DQN": {}, "default, DQN": {"double": False},
          "paper, Double DQN": PAPER, "paper, DQN": {**PAPER, "double": False}},
    "b": {"default": {}, "no replay": {"buffer_size": 64}, "no target network": {"target_sync_steps": 1},
          "neither": {"buffer_size": 64, "target_sync_steps": 1}},
    # to the cap, past the first best: does a fast decay settle below it?
    "d": {f"eps_decay {d}": {"eps_decay": d, "stop_at_return": None} for d in (0.8, 0.9, 0.95, 0.98, 0.995)},
}  # fmt: skip
#: Claim (e): env steps of training with and without the window, each run this long.
RENDER_STEPS = 1_000
VALUES = ("q_bias", "q_abs_error", "argmax_agreement")


def curve(folder: Path) -> dict[str, list[float]]:
    """The run's value measurements and greedy returns, from its metrics.csv."""
    with open(folder / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, list[float]] = {"measured_at": [], **{name: [] for name in VALUES}}
    for r in rows:
        if r["q_bias"] != "":
            out["measured_at"].append(float(r["env_steps"]))
            for name in VALUES:
                out[name].append(float(r[name]))
    greedy = [r for r in rows if r["greedy_return"] != ""]
    out["greedy_return"] = [float(r["greedy_return"]) for r in greedy]
    out["greedy_at"] = [float(r["env_steps"]) for r in greedy]
    return out


def finished(folder: Path, preset: str, want: dict) -> dict | None:
    """What the run in ``folder`` did, if it finished there with these settings (a rerun reuses it):
    its model.pt is newer than its last checkpoint, and the checkpoint's config is ``want``'s."""
    from shapesort.files.checkpoint import read_checkpoint

    model, checkpoint = folder / "model.pt", folder / "checkpoint.pt"
    if not (model.is_file() and checkpoint.is_file()) or model.stat().st_mtime_ns < checkpoint.stat().st_mtime_ns:
        return None
    state = read_checkpoint(checkpoint)
    if any(state.config.get(name) != value for name, value in {"preset": preset, **want}.items()):
        return None
    return {"env_steps": state.env_steps, "solved_env_steps": state.solved_env_steps, "best_return": state.best_return}


def render_rows(seeds: int) -> list[dict]:
    """Claim (e): training env steps per second with the window (``--render human``) and without,
    the two one after the other for each seed (under Xvfb when this runs in one, else on SDL's
    dummy video driver)."""
    import os

    rows = []
    shown = os.environ.get("DISPLAY") and os.environ.get("SDL_VIDEODRIVER") != "dummy"
    display = "Xvfb" if shown else "SDL's dummy video driver (drawn, never shown)"
    for seed in range(seeds):
        for render in ("none", "human"):
            result = run_training(RUNS / "e" / render / f"seed{seed}", env=ENVS["v0"], seed=seed, episodes=10**6,
                                  max_env_steps=RENDER_STEPS, render=render, stop_at_return=None)  # fmt: skip
            rows.append({"claim": "e", "env": "v0", "arm": render, "seed": seed, "cap": RENDER_STEPS,
                         "env_steps": result["env_steps"], "seconds": result["train_seconds"],
                         "display": display, "sgemm_gflops": result.get("sgemm_gflops")})  # fmt: skip
    return rows


def run_all(args: argparse.Namespace) -> list[dict]:
    rows = []
    for claim in args.claims:
        if claim == "e":
            rows += render_rows(args.seeds)
            continue
        for env in args.envs if claim == "a" else ["v0"]:
            for arm, arm_settings in ARMS[claim].items():
                if args.arms and arm not in args.arms:
                    continue
                settings = dict(arm_settings)
                preset = settings.pop("preset", "default")
                for seed in args.only_seeds or range(args.seeds):
                    folder = RUNS / claim / env / arm.replace(", ", "-").replace(" ", "_") / f"seed{seed}"
                    want = {"env": ENVS[env], "seed": seed, "max_env_steps": args.cap[env], **settings}
                    result = finished(folder, preset, want)
                    if result is None and args.finished_only:
                        continue
                    result = result or run_training(folder, preset, episodes=10**6, **want)
                    row = {"claim": claim, "env": env, "arm": arm, "seed": seed, "cap": args.cap[env],
                           "env_steps": result["env_steps"], "solved_env_steps": result["solved_env_steps"],
                           "best_return": result["best_return"], **curve(folder)}  # fmt: skip
                    print(f"{claim} {env} {arm} seed {seed}: {row['env_steps']} env steps, solved at "
                          f"{row['solved_env_steps']}, final q_bias {row['q_bias'][-1] if row['q_bias'] else None}",
                          file=sys.stderr, flush=True)  # fmt: skip
                    rows.append(row)
    return rows


def decay_runs(rows: list[dict]) -> tuple[dict[str, np.ndarray], dict[str, float], dict[str, list]]:
    """Per arm of claim (d): each seed's env steps to the first greedy best (the cap if never), the
    share of runs below the best at the cap, and each seed's first best (None if never)."""
    steps, below, firsts = {}, {}, {}
    for arm in ARMS["d"]:
        runs = [r for r in rows if r["claim"] == "d" and r["arm"] == arm]
        if not runs:
            continue
        best = max(r["best_return"] for r in rows if r["claim"] == "d")
        first = [next((at for at, g in zip(r["greedy_at"], r["greedy_return"]) if g >= best), None) for r in runs]
        steps[arm] = np.array([f if f is not None else r["cap"] for f, r in zip(first, runs)], dtype=float)
        below[arm] = float(np.mean([r["greedy_return"][-1] < best for r in runs]))
        firsts[arm] = first
    return steps, below, firsts


def decay_table(rows: list[dict]) -> list[list]:
    steps, below, firsts = decay_runs(rows)
    out = []
    for arm, seeds in steps.items():
        runs = [r for r in rows if r["claim"] == "d" and r["arm"] == arm]
        low, high = iqm_interval(seeds)
        error = np.median([r["q_abs_error"][-1] for r in runs if r["q_abs_error"]])
        reached = f"{sum(f is not None for f in firsts[arm])}/{len(runs)}"
        below_n = f"{round(below[arm] * len(runs))}/{len(runs)}"
        out.append([arm, reached, f"{iqm(seeds):,.0f} [{low:,.0f}, {high:,.0f}]", below_n, f"{error:.2f}"])
    return out


DECAY_HEADERS = ["arm", "reached the best", "IQM env steps to the first best [95% interval]",
                 "below the best at the cap", "final q_abs_error"]  # fmt: skip
RENDER_HEADERS = ["render", "seeds", "median env steps/s", "median ratio to none", "range of the ratio", "display"]


def render_table(rows: list[dict]) -> list[list]:
    """Per arm: the median env steps/s over seeds, and the median of the per-seed ratios to none."""
    runs = [r for r in rows if r["claim"] == "e"]
    rate = {(r["arm"], r["seed"]): r["env_steps"] / r["seconds"] for r in runs}
    seeds = sorted({r["seed"] for r in runs if ("none", r["seed"]) in rate and ("human", r["seed"]) in rate})
    if not seeds:
        return []
    display = next(r["display"] for r in runs)
    out = []
    for arm in ("none", "human"):
        ratios = np.array([rate[(arm, s)] / rate[("none", s)] for s in seeds])
        out.append([arm, len(seeds), f"{np.median([rate[(arm, s)] for s in seeds]):,.0f}",
                    f"{np.median(ratios):.3f}", f"{ratios.min():.3f} to {ratios.max():.3f}", display])  # fmt: skip
    return out


def table(rows: list[dict], claim: str) -> list[list]:
    out = []
    for env in dict.fromkeys(r["env"] for r in rows if r["claim"] == claim):
        for arm in ARMS[claim]:
            runs = [r for r in rows if r["claim"] == claim and r["env"] == env and r["arm"] == arm]
            if not runs:
                continue
            steps = np.array([r["solved_env_steps"] or r["cap"] for r in runs], dtype=float)
            low, high = iqm_interval(steps)
            final = {name: np.median([r[name][-1] for r in runs if r[name]]) for name in VALUES}
            mean_bias = np.median([np.mean(r["q_bias"]) for r in runs if r["q_bias"]])
            out.append([
                env, arm, f"{sum(r['solved_env_steps'] is not None for r in runs)}/{len(runs)}",
                f"{iqm(steps):,.0f} [{low:,.0f}, {high:,.0f}]", f"{final['q_bias']:+.2f}", f"{mean_bias:+.2f}",
                f"{final['q_abs_error']:.2f}", f"{final['argmax_agreement']:.3f}",
                f"{np.median([drops_after_best(r['greedy_return']) for r in runs]):.0f}",
            ])  # fmt: skip
    return out


HEADERS = ["env", "arm", "solved", "IQM env steps to solve [95% interval]", "final q_bias", "mean q_bias",
           "final q_abs_error", "final argmax agreement", "greedy drops after the best"]  # fmt: skip


def mean_interval(per_seed: np.ndarray, resamples: int = 2_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``per_seed`` (seeds x grid; NaN where a run had stopped): the mean over the runs
    still going, and a 95% percentile-bootstrap interval of it, resampling seeds."""
    rng = np.random.default_rng(0)
    picks = rng.integers(0, len(per_seed), size=(resamples, len(per_seed)))
    with warnings.catch_warnings():  # a column where every run had stopped is NaN, and says so
        warnings.simplefilter("ignore", RuntimeWarning)
        means = np.nanmean(per_seed[picks], axis=1)
        return np.nanmean(per_seed, axis=0), np.nanpercentile(means, 2.5, axis=0), np.nanpercentile(means, 97.5, axis=0)


#: What plot() draws for claim (a), a row each: (row's key, its x key, its label).
PLOTTED = (("q_bias", "measured_at", "q_bias: mean max Q - V*"), ("q_abs_error", "measured_at", "q_abs_error"),
           ("greedy_return", "greedy_at", "greedy return"))  # fmt: skip


def plot(rows: list[dict], path: Path) -> None:
    """Claim (a) against env steps, each arm's mean over seeds with a bootstrap interval, on a shared
    grid: q_bias and q_abs_error (the counterpart of van Hasselt et al.'s Figure 3, with exact values)
    and the greedy return. A run counts until it stops (at its env's stop or the cap)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = list(dict.fromkeys(r["env"] for r in rows if r["claim"] == "a"))
    if not envs:
        return
    fig, axes = plt.subplots(len(PLOTTED), len(envs), figsize=(6 * len(envs), 3.2 * len(PLOTTED)), squeeze=False)
    for column, env in enumerate(envs):
        for (key, at, label), ax in zip(PLOTTED, axes[:, column]):
            for arm in ARMS["a"]:
                runs = [r for r in rows if r["claim"] == "a" and r["env"] == env and r["arm"] == arm and r[key]]
                if not runs:
                    continue
                grid = np.linspace(0, max(r[at][-1] for r in runs), 60)
                per_seed = np.array([np.interp(grid, r[at], r[key], left=np.nan, right=np.nan) for r in runs])
                mean, low, high = mean_interval(per_seed)
                ax.plot(grid, mean, label=f"{arm} ({len(runs)} seeds)")
                ax.fill_between(grid, low, high, alpha=0.2)
            if key == "q_bias":
                ax.axhline(0, color="black", lw=0.8)
            ax.set(title=f"{env}: {key}", xlabel="env steps", ylabel=label)
        axes[0, column].legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def claims_doc(rows: list[dict]) -> str:
    seeds = max(r["seed"] for r in rows if r["claim"] in ("a", "b")) + 1
    counts = collections.Counter((r["claim"], r["env"], r["arm"]) for r in rows if r["claim"] == "a")
    each = (
        f"{seeds} seeds each"
        if set(counts.values()) == {seeds}
        else (f"up to {seeds} seeds each (the table's solved column counts each arm's; the rest are still to run)")
    )
    envs = ",".join(dict.fromkeys(r["env"] for r in rows if r["claim"] == "a"))
    caps = ",".join(f"{env}={cap}" for env, cap in dict.fromkeys((r["env"], r["cap"]) for r in rows
                                                                    if r["claim"] in ("a", "b")))  # fmt: skip
    lines = [
        "# The seed paper's claims, measured",
        "",
        "Generated by `python benchmarks/claims.py --from-json docs/data/claims.json` from the saved runs; "
        f"`python benchmarks/claims.py --seeds {seeds} --cap {caps} --envs {envs} --claims a,b "
        "--save docs/data/claims.json` runs (a) and (b) again, and `--claims d` and (under `xvfb-run`) "
        "`--claims e` the others. Each run stops at its env's stop or at the cap; "
        "an unsolved seed counts at the cap. The value error is the greedy network's against the exact "
        "optimal values Q\\* ([learners](learners.md#values-against-the-exact-optimum)).",
        "",
        "## (a) Double DQN and overestimation",
        "",
        '> "The use of Double DQN reduced the overestimation of Q-values, leading to more stable and '
        'accurate learning" (section VII), and its first takeaway, "Double DQN provides improved '
        'stability over standard DQN by reducing overestimation".',
        "",
        "Double DQN against DQN (`--no-double`), with the default preset and with the paper's values "
        "(section VI) with the trial cut (`--trial-end-terminal`: without it no Q\\* is exact), "
        f"{each}.",
        "",
        *md_table(HEADERS, table(rows, "a")),
        "",
        *claim_a(rows),
        "",
        f"![q_bias, q_abs_error and the greedy return against env steps: each arm's mean over seeds, "
        f"with a 95% bootstrap interval; a run counts until it stops]({PNG.name})",
        "",
        "## (b) Experience replay and the target network",
        "",
        '> "Experience replay and target network separation are essential components for '
        'successful training" (section VII).',
        "",
        "The default on v0; without replay (`--buffer-size 64`, the batch: each update samples the "
        "latest 64 transitions); without a target network (`--target-sync-steps 1`); and without both.",
        "",
        *md_table(HEADERS, table(rows, "b")),
        "",
        *claim_b(rows),
        "",
        "## (c) Sensitivity",
        "",
        '> "training performance was sensitive to hyperparameters such as the learning rate, batch '
        'size, and epsilon decay" (section VII): [sensitivity](sensitivity.md) answers it.',
        "",
        *decay_section(rows),
        *render_section(rows),
    ]
    return "\n".join(lines)


def section(
    claim: str, title: str, quote: str, text: str, headers: list[str], body: list[list], verdict: list[str]
) -> list[str]:
    """A claim's section: the paper's words, then what was measured and the verdict, or how to measure it."""
    head = [f"## ({claim}) {title}", "", f'> "{quote}" (section VII).', ""]
    if not body:
        return [*head, f"Not run yet: `python benchmarks/claims.py --claims {claim}`.", ""]
    return [*head, text, "", *md_table(headers, body), "", *verdict, ""]


def decay_section(rows: list[dict]) -> list[str]:
    cap = next((r["cap"] for r in rows if r["claim"] == "d"), 0)
    text = (f"The default on v0 with the per-episode decay from x0.8 to x0.995, each run to {cap:,} env "
            "steps without stopping at the best: the env steps to the first greedy return at the best, and "
            "how many runs ended below it.")  # fmt: skip
    quote = "Faster epsilon decay improved convergence speed but sometimes led to suboptimal policy learning"
    steps, below, _ = decay_runs(rows)
    return section("d", "Epsilon decay", quote, text, DECAY_HEADERS, decay_table(rows), claim_d(rows, steps, below))


def render_section(rows: list[dict]) -> list[str]:
    text = (f"The default on v0 for {RENDER_STEPS:,} env steps with `--render human` and without, one after "
            "the other on the same machine for each seed: training env steps per second. The window shows every "
            "step at the env's `render_fps` (30), with the drop animation, as Gymnasium's human mode paces "
            "itself, so the frame rate, not the drawing, bounds a watched run.")  # fmt: skip
    quote = "running the agent with GUI rendering enabled during training significantly slowed down performance"
    body = render_table(rows)
    ratio = float(body[1][3]) if body else None
    pace = sgemm_line([r for r in rows if r["claim"] == "e"])
    return section("e", "Rendering", quote, text, RENDER_HEADERS, body, [f"{pace}.", "", *claim_e(ratio)])


def md_table(headers: list[str], rows: list[list]) -> list[str]:
    return [
        "| " + " | ".join(headers) + " |",
        "|" + "---|" * len(headers),
        *("| " + " | ".join(map(str, r)) + " |" for r in rows),
    ]


def run_key(row: dict) -> tuple:
    """A saved run's identity: a rerun of one replaces it, and runs split over several sittings add up."""
    return row["claim"], row["env"], row["arm"], row["seed"]


def caps(text: str) -> dict[str, int]:
    """``--cap``: one number for every env, or ``ENV=N`` pairs (the ENVS keys), comma-separated."""
    if "=" not in text:
        return dict.fromkeys(ENVS, int(text))
    pairs = dict(pair.split("=", 1) for pair in text.split(","))
    if set(pairs) - set(ENVS):
        raise argparse.ArgumentTypeError(f"envs are {', '.join(ENVS)}, not {', '.join(set(pairs) - set(ENVS))}")
    return {env: int(n) for env, n in pairs.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--cap", type=caps, default=caps("v0=50000,Size=150000"),
                   help="env steps at most per run: one number, or one per env (v0=50000,Size=150000)")  # fmt: skip
    p.add_argument("--envs", type=lambda s: s.split(","), default=["v0", "Size"], help="claim (a)'s envs: v0,Size")
    p.add_argument("--claims", type=lambda s: s.split(","), default=["a", "b"])
    p.add_argument("--arms", type=lambda s: s.split(";"), default=None,
                   help="train only these arms, ';'-separated (two processes can split a claim's arms)")  # fmt: skip
    p.add_argument("--only-seeds", type=seed_list, default=None, metavar="LIST",
                   help="train only these seeds, in this order (9,8,7: a second process from the end)")  # fmt: skip
    p.add_argument("--save", type=Path, default=None, metavar="FILE")
    p.add_argument("--finished-only", action="store_true", help="table the runs that finished; train none")
    p.add_argument("--from-json", type=Path, default=None, metavar="FILE", help="re-table saved runs")
    p.add_argument(
        "--check", action="store_true", help="with --from-json: exit 1 if docs/claims.md is not what they give"
    )
    args = p.parse_args()
    if not args.from_json and "a" in args.claims and set(args.envs) - set(args.cap):
        p.error(f"--cap names no cap for {', '.join(set(args.envs) - set(args.cap))}")
    rows = json.loads(args.from_json.read_text()) if args.from_json else run_all(args)
    if args.save is not None and args.save.exists() and not args.from_json:  # keep the saved runs not rerun now
        rerun = {run_key(r) for r in rows}
        rows = [r for r in json.loads(args.save.read_text()) if run_key(r) not in rerun] + rows
    if args.check:
        return 0 if DOC.read_text() == claims_doc(rows) else 1
    if args.save is not None:
        args.save.write_text(json.dumps(rows) + "\n")
    for claim in dict.fromkeys(r["claim"] for r in rows):
        print(f"claim ({claim})")
        if claim in ("a", "b"):
            print_table(HEADERS, table(rows, claim))
        elif claim == "d":
            print_table(DECAY_HEADERS, decay_table(rows))
        else:
            print_table(RENDER_HEADERS, render_table(rows))
            print(sgemm_line([r for r in rows if r["claim"] == "e"]))
    plot(rows, PNG)
    DOC.write_text(claims_doc(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
