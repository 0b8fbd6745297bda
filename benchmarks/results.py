"""Regenerate docs/results.md, its learning-curve PNG, the README's GIF and its figures: one command.

    python benchmarks/results.py            # runs every benchmark (about an hour on 2 cores)
    python benchmarks/results.py --reuse    # only re-collects saved outputs and re-plots

Runs, one after another so that timings do not compete: time_to_solve.py (10 seeds of each
preset), ablation.py, vector_envs.py, throughput.py, env_speed.py, native_vector.py, soak.py
and the others listed below. Each one's printed output is kept in docs/data/<name>.txt; the
curves come from the runs' metrics.csv files under runs/, and a figure is kept as it is where
runs/ lacks any of the seeds its saved rows count. Run it from the repository root.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import re
import statistics
import subprocess
import sys
from pathlib import Path

import readme_figures  # noqa: E402  (run as a script folder)
from _runs import sgemm_line  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DATA = ROOT / "docs" / "data"
# the package from this checkout, for the rules, the plots and the benchmarks this imports
sys.path.insert(0, str(ROOT / "src"))

BENCHMARKS = {
    "time_to_solve": [
        "time_to_solve.py",
        "--seeds",
        "10",
        "--paper-cap",
        "50000",
        "--save",
        str(DATA / "time_to_solve.json"),
    ],
    "ablation": ["ablation.py", "--seeds", "3", "--cap", "30000", "--jobs", "1", "--save", str(DATA / "ablation.json")],
    "vector_envs": ["vector_envs.py", "--seeds", "3", "--save", str(DATA / "vector_envs.json")],
    "throughput": ["throughput.py", "--steps", "6000", "--repeats", "9"],
    "env_speed": ["env_speed.py"],
    "native_vector": ["native_vector.py", "--repeats", "9"],
    "soak": ["soak.py"],
    "startup": ["startup.py", "--repeats", "5"],
    "where_time_goes": ["where_time_goes.py", "--steps", "6000", "--repeats", "3"],
    # the sweep behind the default takes about 40 minutes: its saved rows are re-tabled here, and
    # `python benchmarks/tune_default.py --seeds 3 --save FILE` runs it again
    "tune_default": ["tune_default.py", "--from-json", str(DATA / "tune_default.json")],
    # its second round, about 8 minutes: `python benchmarks/tune_default.py --seeds 10 --arms "update
    # every 2" "update every 4" "sync 50, update every 2" "sync 50, update every 4" --save FILE`
    "tune_default_round2": ["tune_default.py", "--from-json", str(DATA / "tune_default_round2.json")],
    "long_run": ["long_run.py"],
    "checkpoint_memory": ["checkpoint_memory.py"],
    # about 30 minutes on 2 cores
    "pixel_long_run": ["pixel_long_run.py", "--save", str(DATA / "pixel_long_run.json")],
    # the ladder (about 90 runs, several hours two at a time) and the actor-critic baselines (about 30 minutes)
    # are re-tabled from their saved rows; `python benchmarks/ladder.py --seeds 5 --cap 150000 --save FILE`
    # and `python benchmarks/actor_critic.py --save FILE` run them again
    "ladder": ["ladder.py", "--from-json", str(DATA / "ladder.json")],
    # every rung with the learner the plain command picks, beside SB3's baselines: from saved rows
    "whole_ladder": ["whole_ladder.py"],
    # the curriculum's rows of the ladder, against the default's, and what a level-up keeps (exact, from the rules)
    "curriculum": ["curriculum.py", "--from-json", str(DATA / "ladder.json")],
    # exact, from the rules, and SAC's rows of the ladder: seconds
    "continuous_paths": ["continuous_paths.py", "--from-json", str(DATA / "ladder.json")],
    "actor_critic": ["actor_critic.py", "--from-json", str(DATA / "actor_critic.json")],
    # SB3's baselines run long, about 3 minutes a PPO seed: `python benchmarks/sb3_baselines.py --save FILE`
    "sb3_baselines": ["sb3_baselines.py", "--from-json", str(DATA / "sb3_baselines.json")],
    # a Ray Tune grid of 16 PPO runs of 1M env steps (36 minutes on 2 cores), then 4 more past its
    # edge: `python benchmarks/ppo_tune.py --save FILE`, then the same with `--param gamma=0.99
    # --param gae_lambda=1 --param ent_coef=0,0.01,0.03,0.1` (inside `unshare -n` where runs may
    # only talk to loopback)
    "ppo_tune": ["ppo_tune.py", "--from-json", str(DATA / "ppo_tune.json")],
    # the README's first command against 0.1.0's, 36 runs a sitting, about 12 minutes: `python
    # benchmarks/command_speed.py --repeats 6 --save FILE`, once a sitting (an existing FILE gains
    # another), on a machine doing nothing else
    "command_speed": ["command_speed.py", "--from-json", str(DATA / "command_speed.json")],
    # each id's default learner at 1 and 2 torch threads, 28 runs, about 5 minutes: `python
    # benchmarks/threads.py --save FILE` on a machine doing nothing else
    "threads": ["threads.py", "--from-json", str(DATA / "threads.json")],
    # the ladder's five rungs against the learner as the speed round began, 50 runs, about 50
    # minutes on 2 cores: `python benchmarks/ladder_speed.py --save FILE`
    "ladder_speed": ["ladder_speed.py", "--from-json", str(DATA / "ladder_speed.json")],
    # the same, saved before the -v1 ids, when both versions ran the -v0 ids
    "ladder_speed_v0_ids": ["ladder_speed.py", "--from-json", str(DATA / "ladder_speed_v0_ids.json")],
    # the ladder-speed run's Texture models, trial by trial: `python benchmarks/missed_trials.py --model
    # runs/ladder_speed/before/ShapeSortTexture-v0/seed0/model.pt ... --save FILE`, seconds a model
    "missed_trials": ["missed_trials.py", "--from-json", str(DATA / "missed_trials.json")],
    # about 4 minutes
    "ppo_speed": ["ppo_speed.py"],
    "pixel_learner": ["pixel_learner.py", "--save", str(DATA / "pixel_learner.json")],
    # exact, from the rules: seconds
    "discount": ["discount.py"],
    # exact, from the rules: about a minute
    "queue_paths": ["queue_paths.py"],
    # the supervised fits take about 15 minutes and the learner ablation about 2 hours on 2 cores
    # (in a loopback-only namespace: it runs shapesort-sweep): their saved rows are re-tabled here;
    # `python benchmarks/fit_bound.py --save FILE` and `python benchmarks/learners.py ... --save FILE`
    # (the two commands in docs/results.md) run them again
    "fit_bound": ["fit_bound.py", "--from-json", str(DATA / "fit_bound.json")],
    "learners": ["learners.py", "--from-json", str(DATA / "learners.json")],
}
#: What shapesort 0.1.0's scripts measured, kept for the before-and-after table.
BEFORE = DATA / "0.1.0"


def run(name: str) -> str:
    print(f"== {name}", flush=True)
    script, *args = BENCHMARKS[name]
    out = subprocess.run([sys.executable, str(HERE / script), *args], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"{name} failed:\n{out.stderr[-3000:]}")
    text = out.stdout
    (DATA / f"{name}.txt").write_text(text)
    print(text, flush=True)
    return text


def tables(text: str) -> str:
    """What a benchmark printed after its per-run log: its tables and summary lines, with
    the blank lines around each table that markdown needs."""
    text = text.strip()
    text = text.rsplit("\n\n", 1)[-1] if "\n\n" in text else text
    out: list[str] = []
    for line in text.splitlines():
        in_table = bool(out) and out[-1].startswith("|")
        if line.startswith("|") != in_table and out and out[-1] != "":
            out.append("")
        out.append(line)
    return "\n".join(out)


def _grab(text: str, pattern: str) -> float:
    return float(re.search(pattern, text).group(1).replace(",", ""))


def shortest_v0() -> float:
    """v0's mean shortest trial from x = 400, from the rules."""
    from shapesort.rules.spec import ENV_ID
    from shapesort.rules.task import task_of

    return task_of(ENV_ID).optimal_steps_per_trial()


def before_after(outputs: dict[str, str]) -> str:
    """The speed and path-quality targets: 0.1.0's figures, today's, and the target."""
    old = [r for r in json.loads((BEFORE / "time_to_solve.json").read_text()) if r["preset"] == "default"]
    new = [r for r in json.loads((DATA / "time_to_solve.json").read_text()) if r["preset"] == "default"]
    med = lambda rows, key: statistics.median(r[key] for r in rows)  # noqa: E731
    old_tp, tp = (BEFORE / "throughput.txt").read_text(), outputs["throughput"]
    steps = [r["greedy_steps"] for r in new if r["greedy_steps"] is not None]
    shortest = shortest_v0()
    long_run = outputs["long_run"]
    help_s = _grab(outputs["startup"], r"answered \| ([0-9.]+)")
    first_s = _grab(outputs["startup"], r"episode starts \| ([0-9.]+)")
    written = _grab(long_run, r"bytes written to disk, whole run \| ([0-9,.]+) MB")
    rows = [
        ("a whole `shapesort-train --seed S` command, median of 10 seeds", "<= 14 s",
         f"{med(old, 'process_seconds'):.1f} s (`train()` in a process)", f"{med(new, 'process_seconds'):.1f} s"),
        ("the same command against 0.1.0's, same machine and seeds (11-13), interleaved", "<= 0.30x", "1.00x",
         f"{_grab(outputs['command_speed'], r'[|] median [|][^0-9]*([0-9.]+)x'):.2f}x"),
        ("what it stops on", "", "greedy return 150", "150, and paths <= 1.05x the shortest"),
        ("env steps to that stop, median", "", f"{med(old, 'env_steps'):,.0f}", f"{med(new, 'env_steps'):,.0f}"),
        ("seeds that stop there, of 10", "10", f"{sum(r['solved_env_steps'] is not None for r in old)}",
         f"{sum(r['stopped_by'] == 'target' for r in new)}"),
        (f"greedy steps per trial / shortest ({shortest:g}), median", "<= 1.05", "not measured",
         f"{statistics.median(steps) / shortest:.3f}" if steps else "-"),
        ("the update vs 0.1.0's autograd update, same run", ">= 1.5x", "1.00x",
         f"{_grab(tp, r'autograd update: ([0-9.]+)x'):.2f}x"),
        ("training loop vs SB3's DQN, same run", ">= 2.0x", f"{_grab(old_tp, r'SB3: ([0-9.]+)x'):.2f}x",
         f"{_grab(tp, r'SB3: ([0-9.]+)x'):.2f}x"),
        ("training loop vs its own update alone", ">= 90%", f"{_grab(old_tp, r'ceiling: ([0-9.]+)%'):.1f}%",
         f"{_grab(tp, r'ceiling: ([0-9.]+)%'):.1f}%"),
        ("`shapesort-train --help` answered", "< 1 s", "", f"{help_s} s"),
        ("launch to the first episode", "<= 2 s", "", f"{first_s} s"),
        ("peak memory of a default run", "<= 400 MB", f"{max(r['peak_rss_mb'] for r in old):.0f} MB",
         f"{max(r['peak_rss_mb'] for r in new):.0f} MB"),
        ("disk written by `--preset paper`'s 2,000 episodes", "<= 1 GB", "11.4 GB (see below)", f"{written:,.0f} MB"),
    ]  # fmt: skip
    lines = ["| figure | target | 0.1.0 | now |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return "\n".join(lines)


def targets(outputs: dict[str, str]) -> str:
    """0.1.0's targets next to what is measured now."""
    rows = json.loads((DATA / "time_to_solve.json").read_text())
    default = [r for r in rows if r["preset"] == "default"]
    med = lambda key: statistics.median(r[key] for r in default)  # noqa: E731
    grab = lambda name, pattern: float(re.search(pattern, outputs[name]).group(1).replace(",", ""))  # noqa: E731
    env_ratio = grab("env_speed", r"unwrapped\) \| [0-9,]+ \| ([0-9.]+)x")
    measured = [
        ("time to solve (default, median of 10 seeds)", "<= 60 s", f"{med('train_seconds'):.1f} s"),
        ("env steps to solve (default, median)", "<= 30k", f"{med('env_steps'):,.0f}"),
        (
            "seeds solved (default)",
            "10 of 10",
            f"{sum(r['solved_env_steps'] is not None for r in default)} of {len(default)}",
        ),
        ("throughput vs the update-alone ceiling", ">= 90%", f"{grab('throughput', r'ceiling: ([0-9.]+)%'):.1f}%"),
        ("throughput vs SB3's DQN", ">= 1.5x", f"{grab('throughput', r'SB3: ([0-9.]+)x'):.2f}x"),
        ("raw env step vs CartPole-v1 (unwrapped)", ">= 3x", f"{env_ratio:.2f}x"),
        ("rgb_array frames/s", ">= 300", f"{grab('env_speed', r'rgb_array: ([0-9,]+) frames'):,.0f}"),
        ("peak memory of a default training run", "<= 600 MB", f"{max(r['peak_rss_mb'] for r in default):.0f} MB"),
    ]
    lines = ["| figure | target | measured |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in measured]
    return "\n".join(lines)


def heldout() -> str:
    """shapesort-eval --episodes 100 --json on every default-preset model, held-out seed."""
    lines = [
        "| training seed | mean return (100 episodes) | std | truncated episodes | steps per trial "
        "| shortest possible | path efficiency |",
        "|---|---|---|---|---|---|---|",
    ]
    models = sorted(
        (ROOT / "runs" / "time_to_solve" / "default").glob("seed*/model.pt"), key=lambda p: int(p.parent.name[4:])
    )
    if not models and (DATA / "heldout.txt").exists():  # --reuse in a checkout without the runs
        return (DATA / "heldout.txt").read_text()
    for model in models:
        out = subprocess.run(
            [sys.executable, "-m", "shapesort", "eval", "--model", str(model), "--episodes", "100", "--json"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        )
        m = json.loads(out.stdout)
        lines.append(
            f"| {model.parent.name[4:]} | {m['mean_return']:.1f} | {m['std_return']:.1f} | {m['truncated_episodes']} "
            f"| {m['mean_steps_per_trial']:.2f} | {m['optimal_steps_per_trial']:.2f} | {m['path_efficiency']:.1%} |"
        )
    text = "\n".join(lines) + "\n"
    (DATA / "heldout.txt").write_text(text)
    return text


#: Timing benchmarks whose saved output may predate the pace line that they print now
PACE_FROM_ROWS = ("time_to_solve", "vector_envs")


def saved_rows(name: str) -> list[dict]:
    path = DATA / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else []


def every_seed_here(groups: dict[str, list[Path]], expected: dict[str, int], figure: str = "the figure") -> bool:
    """Whether the runs under runs/ hold every seed that the saved rows count for each group a
    figure shows. A checkout that holds only some of them (runs/ is not committed) keeps the
    figure made from all of them, rather than redraw it from the few it has."""
    missing = [
        label
        for label, n in expected.items()
        if n and sum((f / "metrics.csv").exists() for f in groups.get(label, [])) < n
    ]
    if missing:
        print(f"results.py: kept {figure}: runs/ lacks seeds of {'; '.join(missing)}", file=sys.stderr)
    return not missing


def ladder_figures() -> dict[str, str]:
    """The ladder table's cells by name, for the template's prose (ladder.figures)."""
    from ladder import figures

    return figures(saved_rows("ladder"))


def sb3_figures() -> dict[str, str]:
    """SB3's baselines' cells by name, for the template's prose (sb3_baselines.figures)."""
    from sb3_baselines import figures

    return figures(saved_rows("sb3_baselines"))


def curves() -> Path:
    from shapesort.tools.plot import plot_greedy_curves

    groups, expected = {}, {}
    rows = saved_rows("time_to_solve")
    for preset in ("default", "paper"):
        groups[f"--preset {preset}"] = sorted((ROOT / "runs" / "time_to_solve" / preset).glob("seed*"))
        expected[f"--preset {preset}"] = sum(r.get("preset") == preset for r in rows)
    if not every_seed_here(groups, expected, "docs/learning_curves.png"):
        return ROOT / "docs" / "learning_curves.png"
    return plot_greedy_curves(groups, ROOT / "docs" / "learning_curves.png")


#: The rungs past v0 in the ladder's order: a name each id holds
RUNG_ORDER = ("6", "Size", "Texture", "Queue", "Continuous", "Pixels")


def ladder_curves() -> str:
    """The ladder's figure: greedy return over the best against env steps for each rung past
    v0, by its own learner (SAC where the actions are continuous, the DQN's default elsewhere),
    drawn from the curves that the saved rows keep (``greedy_curve``), so any checkout redraws
    it. Returns the sentence that says which rungs it shows, and which it cannot."""
    import numpy as np

    from shapesort.rules.spec import LATEST_IDS, VARIANTS
    from shapesort.tools.plot import plot_greedy_runs

    rows = saved_rows("ladder")
    groups, without = {}, []
    variants = [env_id.removeprefix("shapesort/") for env_id in LATEST_IDS[1:]]  # v0: the time-to-solve figure
    for variant in sorted(variants, key=lambda v: [name in v for name in RUNG_ORDER].index(True)):
        learner = "sac" if VARIANTS[f"shapesort/{variant}"].get("continuous") else "default"
        arm = [r for r in rows if r["variant"] == variant and r["learner"] == learner]
        if arm and all("greedy_curve" in r for r in arm):
            runs = [{key: np.array(values, dtype=float) for key, values in r["greedy_curve"].items()} for r in arm]
            for run, r in zip(runs, arm):
                run["greedy_return"] /= r["best_possible"]
            groups[f"{variant}, {learner}"] = runs
        elif arm:
            without.append(variant)
    lacking = "".join(f" {v}'s rows predate the saved curves, and runs/ lacks its runs: not drawn." for v in without)
    if not groups:
        return f"No rung's rows keep their curves yet, so the figure is kept as it was.{lacking}"
    title = "the ladder: greedy return / best (mean and 95% bootstrap interval over seeds)"
    plot_greedy_runs(groups, ROOT / "docs" / "ladder_curves.png", title=title, best=1.0, normalized=True)
    *most, last = [label.split(",")[0] for label in groups]
    return f"It shows {', '.join(most) + ' and ' if most else ''}{last}, each by its own learner.{lacking}"


def baseline_curves() -> Path:
    """SB3's baselines' greedy curves (the 20-episode points their saved rows hold) over the
    best return, one line per arm with a 95% bootstrap band over seeds: drawn from the rows
    alone, so any checkout redraws it."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shapesort.tools.plot import draw_band

    rows = saved_rows("sb3_baselines")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for i, arm in enumerate(dict.fromkeys(r["arm"] for r in rows)):
        runs = [r for r in rows if r["arm"] == arm]
        points = min(len(r["curve"]) for r in runs)
        steps = np.array([s for s, _ in runs[0]["curve"][:points]])
        values = np.array([[v / r["best_return"] for _, v in r["curve"][:points]] for r in runs])
        ax = axes[0] if runs[0]["algorithm"] == "PPO" else axes[1]
        draw_band(ax, steps, values, color=f"C{i}", label=f"{arm} ({len(runs)} seeds)")
    for ax, title in zip(axes, ("SB3's PPO", "SB3's SAC")):
        ax.axhline(1.0, color="black", lw=0.8, ls="--")
        ax.set_xlabel("env steps")
        ax.set_title(f"{title}: greedy return / best (mean, 95% bootstrap band)", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    axes[0].set_ylabel("greedy return / the best possible")
    out = ROOT / "docs" / "baseline_curves.png"
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return out


#: The variants whose learner curves docs/results.md shows: the hardest that the DQN trains.
HARDEST = {"size": "ShapeSortSize-v0", "texture": "ShapeSortTexture-v0"}


def learner_curves() -> None:
    """Greedy return over the best against env steps, one line per learner, for each of the
    hardest variants (the runs of benchmarks/learners.py); kept as they are without the runs."""
    from shapesort.tools.plot import plot_greedy_curves

    rows = saved_rows("learners")
    for short, variant in HARDEST.items():
        groups, expected = {}, {}
        for arm in ("default", "dueling", "per", "nstep3", "all"):
            groups[arm] = sorted((ROOT / "runs" / "learners" / arm / "trials").glob(f"env-shapesort~{variant}*/seed*"))
            expected[arm] = sum(r["arm"] == arm and r["env"] == f"shapesort/{variant}" for r in rows)
        if any(expected.values()) and every_seed_here(groups, expected, f"docs/learners_{short}.png"):
            groups = {arm: folders for arm, folders in groups.items() if expected[arm]}
            title = f"{variant}: greedy return / best, per learner (mean and 95% bootstrap interval)"
            plot_greedy_curves(groups, ROOT / "docs" / f"learners_{short}.png", title=title, normalize=True)


def gif() -> Path | None:
    model = ROOT / "runs" / "time_to_solve" / "default" / "seed0" / "model.pt"
    if not model.exists():
        return None
    out = ROOT / "docs" / "agent.gif"
    subprocess.run(
        [sys.executable, "-m", "shapesort", "eval", "--model", str(model), "--episodes", "1", "--record", str(out)],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reuse", action="store_true", help="use docs/data/*.txt instead of rerunning")
    p.add_argument("--only", nargs="*", default=None, help="rerun only these benchmarks")
    args = p.parse_args()
    DATA.mkdir(parents=True, exist_ok=True)
    outputs = {}
    for name in BENCHMARKS:
        saved = DATA / f"{name}.txt"
        rerun = not args.reuse and (args.only is None or name in args.only)
        outputs[name] = run(name) if rerun or not saved.exists() else saved.read_text()
    for name in PACE_FROM_ROWS:  # saved before their scripts printed the pace: the rows' own
        if "sgemm" not in outputs[name]:
            outputs[name] = outputs[name].rstrip() + "\n" + sgemm_line(saved_rows(name))
    outputs["heldout"] = heldout()
    png = curves()
    ladder_caption = ladder_curves()
    learner_curves()
    baseline_curves()
    gif()
    import torch

    machine = f"{platform.machine()}, Python {platform.python_version()}, torch {torch.__version__}"
    template = (HERE / "results_template.md").read_text()
    doc = template.format(
        date=datetime.date.today().isoformat(),
        machine=machine,
        png=png.name,
        targets=targets(outputs),
        before_after=before_after(outputs),
        shortest=f"{shortest_v0():g}",
        L=ladder_figures(),
        ladder_caption=ladder_caption,
        S=sb3_figures(),
        **{name: tables(text) for name, text in outputs.items()},
    )
    (ROOT / "docs" / "results.md").write_text(doc)
    readme = ROOT / "README.md"
    readme.write_text(readme_figures.with_block(readme.read_text(), DATA))
    print(f"wrote docs/results.md, {png.relative_to(ROOT)} and the README's figures")


if __name__ == "__main__":
    main()
