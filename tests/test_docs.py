"""The docs site: its generated env pages follow the code, and it builds with warnings as errors.

The build is a real ``sphinx-build -W --keep-going`` in a subprocess, as a user or CI runs it,
into a temporary folder; nothing is written under docs/.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from shapesort.rules.spec import LATEST_IDS, SUPERSEDED

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SCRIPTS = DOCS / "_scripts"


def _common() -> ModuleType:
    """docs/_scripts/common.py, which names the pages (it is no package, so it is loaded by path)."""
    spec = importlib.util.spec_from_file_location("docs_common", SCRIPTS / "common.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(*args: str, timeout: float) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy", PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, env=env, cwd=ROOT, timeout=timeout, check=False
    )


def test_the_env_pages_are_in_step_with_the_code() -> None:
    result = _run(str(SCRIPTS / "gen_env_pages.py"), "--check", timeout=60)
    assert result.returncode == 0, f"stale env pages:\n{result.stderr}"


def test_check_names_a_stale_page(tmp_path: Path) -> None:
    # a copy of what the generator reads and writes, so that the real pages are never touched
    copy = tmp_path / "docs"
    for part in ("_scripts", "envs", "_static/envs"):
        shutil.copytree(DOCS / part, copy / part)
    page = copy / "envs" / "shapesort6-v1.md"
    page.write_text(page.read_text(encoding="utf-8") + "\nEdited by hand.\n", encoding="utf-8")
    result = _run(str(copy / "_scripts" / "gen_env_pages.py"), "--check", timeout=60)
    assert result.returncode == 1
    assert "stale: docs/envs/shapesort6-v1.md" in result.stderr
    assert "shapesort-v0.md" not in result.stderr


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built as CI builds it: every warning fails the build."""
    out = tmp_path_factory.mktemp("site")
    result = _run("-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(DOCS), str(out), timeout=300)
    assert result.returncode == 0, f"sphinx-build failed:\n{result.stderr[-6000:]}"
    return out


def test_the_newest_version_of_every_id_has_a_page_with_its_gif(site: Path) -> None:
    common = _common()
    manifest = common.read_manifest()
    assert set(manifest) == set(LATEST_IDS)  # a superseded id has neither page nor GIF
    index = (site / "envs" / "index.html").read_text(encoding="utf-8")
    for old, new in SUPERSEDED.items():  # the index names each superseded id beside its successor
        assert f"{old}</span></code> by <code" in index and new in index
        assert not (site / "envs" / f"{common.slug(old)}.html").exists()
    for env_id in LATEST_IDS:
        page = site / "envs" / f"{common.slug(env_id)}.html"
        assert page.is_file(), f"no page for {env_id}"
        html = page.read_text(encoding="utf-8")
        assert env_id in html
        assert f'src="../_images/{manifest[env_id]["file"]}"' in html, f"{env_id}: its GIF is not shown"
        # a GIF of the oracle must say so on its page
        assert ("The oracle, not a learner" in html) == (manifest[env_id]["policy"] == "oracle")
        assert f'href="{common.slug(env_id)}.html"' in index


def test_the_api_page_renders_the_signatures(site: Path) -> None:
    html = (site / "api.html").read_text(encoding="utf-8")
    for target, name in [
        ("shapesort.ShapeSortEnv", "ShapeSortEnv"),
        ("shapesort.make_env", "make_env"),
        ("shapesort.train.train", "train"),
        ("shapesort.train.TrainResult", "TrainResult"),
        ("shapesort.training.config.TrainConfig", "TrainConfig"),
        ("shapesort.evaluate.evaluate", "evaluate"),
        ("shapesort.evaluate.load_policy", "load_policy"),
        ("shapesort.agent.DoubleDQNAgent", "DoubleDQNAgent"),
        ("shapesort.errors.ShapeSortError", "ShapeSortError"),
        ("shapesort.rules.task.SortTask", "SortTask"),
    ]:
        # the signature's own markup: autodoc found the object and rendered it
        signature = re.search(rf'<dt class="sig sig-object py" id="{re.escape(target)}">(.*?)</dt>', html, re.S)
        assert signature is not None, f"{target} is not documented"
        assert f'<span class="sig-name descname"><span class="pre">{name}</span></span>' in signature.group(1)
    # train's parameters, and its docstring, not the package's function or an empty entry
    assert '<span class="pre">config</span>' in html
    assert "Train (or resume) a Double DQN" in html
    # the env's Markdown docstring became rubrics and tables, not literal '## Rewards'
    assert '<p class="rubric">Rewards</p>' in html
    assert "## Rewards" not in html


def test_the_results_pages_and_their_data(site: Path) -> None:
    results = (site / "results.html").read_text(encoding="utf-8")
    assert 'id="the-difficulty-ladder"' in results
    assert 'href="data/index.html"' in results
    listing = (site / "data" / "index.html").read_text(encoding="utf-8")
    assert 'href="ladder.json"' in listing
    assert (site / "data" / "ladder.json").is_file()
    assert (site / "sensitivity.html").is_file()
    assert (site / "architecture.html").is_file()


def test_the_claims_page_is_generated_from_its_saved_runs(site: Path) -> None:
    saved = DOCS / "data" / "claims.json"
    done = _run(str(ROOT / "benchmarks" / "claims.py"), "--from-json", str(saved), "--check", timeout=120)
    assert done.returncode == 0, "docs/claims.md is not what docs/data/claims.json gives: rerun benchmarks/claims.py"
    page = (site / "claims.html").read_text(encoding="utf-8")
    assert "Double DQN and overestimation" in page and "claims-overestimation.png" in page


def test_a_trained_pixel_gif_replays_every_observation_of_its_episode(monkeypatch: pytest.MonkeyPatch) -> None:
    """gen_gifs.py rebuilds a trained pixel id's observations from the seed and the actions taken:
    for the oracle's episode they are the very observations its own recording kept."""
    import numpy as np

    from shapesort.registration import make_env
    from shapesort.rules.baselines import oracle_for

    monkeypatch.syspath_prepend(str(SCRIPTS))  # gen_gifs imports common by name, as a script does
    spec = importlib.util.spec_from_file_location("docs_gen_gifs", SCRIPTS / "gen_gifs.py")
    assert spec is not None and spec.loader is not None
    gen_gifs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen_gifs)
    env_id = "shapesort/ShapeSortPixels-v0"
    _, entry = gen_gifs.record_oracle(env_id)
    twin = make_env(env_id, max_trials=gen_gifs.TRIALS, obs_type="vector")
    policy, actions = oracle_for(twin.unwrapped.task), []
    obs, _ = twin.reset(seed=gen_gifs.DEFAULT_EVAL_SEED)
    done = False
    while not done:
        actions.append(np.int64(policy(obs)[0]))
        obs, _, terminated, truncated, _ = twin.step(int(actions[-1]))
        done = terminated or truncated
    replayed = gen_gifs.replay_observations(env_id, actions)
    assert len(replayed) == len(entry["observations"]) == len(actions) + 1
    assert all(np.array_equal(a, b) for a, b in zip(replayed, entry["observations"]))


def _benchmark(monkeypatch: pytest.MonkeyPatch, script: str, name: str) -> ModuleType:
    """``benchmarks/<script>`` as a module named ``name``, with the benchmarks folder importable."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _verdicts(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    return _benchmark(monkeypatch, "_verdicts.py", "claims_verdicts")


def test_the_claims_verdict_rules_on_runs_made_up_to_hold_and_not(monkeypatch: pytest.MonkeyPatch) -> None:
    """The rules of docs/claims.md: (a) holds only where DQN overestimates, Double DQN's bias is
    lower and it falls back less; (b) a part is essential when at most half as many seeds solve
    without it; (e) holds below 0.5x."""
    verdicts = _verdicts(monkeypatch)

    def run(claim: str, arm: str, seed: int, bias: float, returns: list[float], solved: bool = True) -> dict:
        return {"claim": claim, "env": "v0", "arm": arm, "seed": seed, "q_bias": [bias, bias],
                "greedy_return": returns, "solved_env_steps": 1000 if solved else None}  # fmt: skip

    steady, shaky = [0.0, 150.0, 150.0, 150.0], [0.0, 150.0, 120.0, 150.0, 90.0, 150.0, 100.0]
    holds = [run("a", "default, DQN", s, 3.0 + s % 2, shaky) for s in range(6)]
    holds += [run("a", "default, Double DQN", s, 0.5, steady) for s in range(6)]
    assert verdicts.claim_a(holds)[0].startswith("Verdict: **holds**")
    # Double DQN lower and steadier again, but DQN under V*: no overestimation for it to reduce
    under = [dict(r, q_bias=[b - 4.0, b - 4.0]) for r in holds for b in [r["q_bias"][0]]]
    assert verdicts.claim_a(under)[0].startswith("Verdict: **does not hold**")
    b = [run("b", "default", s, 0, steady) for s in range(4)]
    b += [run("b", "no replay", s, 0, steady, solved=s == 0) for s in range(4)]
    b += [run("b", "no target network", s, 0, steady, solved=s != 0) for s in range(4)]
    assert verdicts.claim_b(b)[0].startswith("Verdict: **holds only** for replay")
    assert "**holds**" in verdicts.claim_e(0.02)[0] and "**does not hold**" in verdicts.claim_e(0.8)[0]


def test_the_queue_fit_shows_random_queues_filled_as_at_a_random_trial_and_scores_by_the_rules(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """benchmarks/fit_bound.py on the queue: its states' queues, and its score of three policies
    whose outcome the rules fix."""
    import numpy as np

    from shapesort.rules.baselines import oracle_for
    from shapesort.rules.spec import DROP, RIGHT
    from shapesort.rules.task import task_of

    fit_bound = _benchmark(monkeypatch, "fit_bound.py", "fit_bound")
    task = task_of("shapesort/ShapeSortQueue-v0")
    queues = fit_bound.random_queues(task, 5_000, np.random.default_rng(0)).reshape(5_000, task.queue, task.block)
    assert set(queues.sum(axis=2).sum(axis=1).tolist()) == {0.0, 2.0, 4.0}  # 0, 1 or 2 objects queued
    assert abs((queues.sum(axis=(1, 2)) == 4).mean() - 3 / 5) < 0.03  # both slots at 3 of 5 trials
    assert fit_bound.queue_score(oracle_for(task), task) == {"perfect": 1.0, "loops": 0.0}
    assert fit_bound.queue_score(lambda obs: np.full(len(obs), RIGHT), task) == {"perfect": 0.0, "loops": 1.0}
    # dropping at once sorts an object right where both its bins lie under x: 1 in 16, at every x
    assert fit_bound.queue_score(lambda obs: np.full(len(obs), DROP), task) == {"perfect": 1 / 16, "loops": 0.0}


def test_the_curriculum_sweep_counts_an_unsolved_seed_at_its_cap_and_reads_the_target(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """benchmarks/curriculum.py: the IQM env steps to the stop, against the default's, with
    an unsolved seed at its cap; and what a level-up keeps, from the exact values."""
    sweep = _benchmark(monkeypatch, "curriculum.py", "curriculum_sweep")

    def row(learner: str, seed: int, steps: int, solved: bool = True) -> dict:
        return {"variant": "ShapeSortTexture-v0", "learner": learner, "seed": seed, "env_steps": steps,
                "stopped_by": "target" if solved else "max_env_steps", "cap": 300_000, "greedy_return": 250.0,
                "best_possible": 250.0, "heldout_all_correct": 1.0, "final_level": "4 of 4",
                "level_starts": [1_000, 2_000, 3_000 + seed]}  # fmt: skip

    base = [row("default", s, steps) for s, steps in enumerate([100_000, 200_000, 200_000, 200_000, 400_000])]
    fast = [row("curriculum", s, 100_000) for s in range(4)] + [row("curriculum", 4, 50_000, solved=False)]
    table, lines = sweep.sweep_table(base + fast)
    assert [line[:3] for line in table] == [["ShapeSortTexture-v0", "default", "5/5"],
                                            ["ShapeSortTexture-v0", "curriculum", "4/5"]]  # fmt: skip
    assert table[1][3].startswith("100,000 [") and table[1][3].endswith("(at least)")  # seed 4 counts at 300k
    assert table[1][4] == "0.50 (at least)" and table[1][5] == "3,002" and table[1][6] == "2.0e-03"
    assert lines == [
        "The target, Texture's stop with the default schedule in at most 0.7x the IQM env steps without "
        "a curriculum: 0.50x, 4 of 5 seeds solved: not met."  # a lower bound: seed 4 counts at its cap
    ]
    table, lines = sweep.sweep_table(base + [row("curriculum", s, 100_000) for s in range(5)])
    assert lines[0].endswith("0.50x, 5 of 5 seeds solved: met.") and table[1][4] == "0.50"
    kept = sweep.level_up_lines()
    assert len(kept) == 2 + 3 and all("stays the same" in line for line in kept)


def test_the_continuous_path_bound_is_the_grid_s_at_full_moves_and_grows_as_moves_shrink(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """benchmarks/continuous_paths.py: with moves of the whole box its fewest steps are the
    rules' own shortest trial for every object; shorter largest moves never take fewer."""
    from shapesort.rules.task import task_of

    paths = _benchmark(monkeypatch, "continuous_paths.py", "continuous_paths")
    task = task_of("shapesort/ShapeSortContinuous-v0")
    for values in task.objects():
        full = paths.shortest_trial(values, 1.0)
        assert full == task.shortest_trial(values), values
        assert full <= paths.shortest_trial(values, 0.99) <= paths.shortest_trial(values, 0.9), values
    # an object in the start's own bins: both drops at once, however short the moves
    assert paths.shortest_trial((2, 2), 0.5) == 2
    # 200 px to the next bin's edge: 10 full moves, 11 of 0.99 of the box
    assert paths.shortest_trial((3, 3), 1.0) == 12 and paths.shortest_trial((3, 3), 0.99) == 13


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "benchmarks").glob("*.py")))
def test_every_benchmark_names_what_the_package_has(script: str) -> None:
    """Every ``from shapesort... import name`` in a benchmark, a function's lazy ones included,
    resolves: results.py regenerates docs/results.md from these scripts, and a module that moved
    breaks one only when its benchmark next runs."""
    import ast
    import importlib

    tree = ast.parse((ROOT / "benchmarks" / script).read_text())
    found = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("shapesort")]
    for node in found:
        module = importlib.import_module(node.module)
        for alias in node.names:
            name = f"{node.module}.{alias.name}"
            assert hasattr(module, alias.name) or importlib.util.find_spec(name) is not None, f"{script}: {name}"


def test_a_table_of_saved_runs_gives_the_machines_pace_that_its_runs_recorded(monkeypatch: pytest.MonkeyPatch) -> None:
    """Timings from machines that differ compare through the sgemm each run recorded as it ran;
    rows from before it was recorded are counted apart, and never guessed."""
    runs = _benchmark(monkeypatch, "_runs.py", "benchmark_runs")
    assert runs.sgemm_line([{}, {"sgemm_gflops": None}]).endswith("not recorded (they ran before it was)")
    line = runs.sgemm_line([{"sgemm_gflops": 80.0}, {"sgemm_gflops": 100.0}, {"sgemm_gflops": 170.0}, {}])
    assert "median 100 GFLOP/s over 3 runs; the other 1 of 4 ran before it was recorded" in line


def test_a_run_row_names_its_files_from_the_repository_so_rows_from_a_frozen_clone_read_here(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A benchmark run from a clone whose runs/ links to this checkout's records its files as
    runs/..., not under the clone's own path, and at_root opens them; paths elsewhere stay whole."""
    runs = _benchmark(monkeypatch, "_runs.py", "benchmark_runs")
    clone, here = tmp_path / "clone", tmp_path / "here"
    (here / "runs").mkdir(parents=True)
    clone.mkdir()
    (clone / "runs").symlink_to(here / "runs")
    monkeypatch.setattr(runs, "ROOT", clone)
    row = runs.run_training(clone / "runs" / "seed0", seed=0, episodes=1)
    assert row["folder"] == "runs/seed0" and row["model_path"] == "runs/seed0/model.pt"
    monkeypatch.setattr(runs, "ROOT", here)
    assert runs.at_root(row["model_path"]) == here / "runs" / "seed0" / "model.pt"
    assert runs.at_root(row["model_path"]).is_file()
    assert runs.from_root(str(tmp_path / "elsewhere" / "model.pt")) == str(tmp_path / "elsewhere" / "model.pt")


def test_a_figure_is_redrawn_only_from_every_seed_its_saved_rows_count(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """runs/ is not committed: a checkout holding two of a group's five seeds keeps the figure
    drawn from all five instead of redrawing it from two."""
    results = _benchmark(monkeypatch, "results.py", "benchmark_results")
    folders = []
    for seed in range(5):
        folder = tmp_path / f"seed{seed}"
        folder.mkdir()
        folders.append(folder)
    for folder in folders[:2]:
        (folder / "metrics.csv").write_text("episode\n")
    assert not results.every_seed_here({"a": folders}, {"a": 5})
    assert not results.every_seed_here({}, {"a": 5})
    assert results.every_seed_here({"a": folders[:2]}, {"a": 2, "b": 0})  # a group no row counts is no gap
    for folder in folders[2:]:
        (folder / "metrics.csv").write_text("episode\n")
    assert results.every_seed_here({"a": folders}, {"a": 5})


def test_a_ladder_row_keeps_its_greedy_curve_and_the_file_keeps_it_on_one_line(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A row carries its run's greedy evaluations (the first ``episodes`` metrics rows that have
    one), so the ladder's figure needs no runs/; save_rows writes a list of numbers on one line
    and the file reads back as the rows."""
    ladder = _benchmark(monkeypatch, "ladder.py", "benchmark_ladder")
    runs = _benchmark(monkeypatch, "_runs.py", "benchmark_runs")
    (tmp_path / "metrics.csv").write_text(
        "episode,env_steps,greedy_return\n1,50,-0.0390625\n2,110,\n3,170,12.3456789\n4,230,150.0\n"
    )
    curve = ladder.greedy_curve(tmp_path, 3)
    assert curve == {"env_steps": [50, 170], "greedy_return": [-0.039, 12.346]}
    rows = [{"variant": "ShapeSortSize-v1", "greedy_curve": curve, "folder": "runs/x", "level_starts": []}]
    path = tmp_path / "rows.json"
    runs.save_rows(path, rows)
    text = path.read_text()
    assert json.loads(text) == rows
    assert '"env_steps": [50, 170]' in text and '"greedy_return": [-0.039, 12.346]' in text


def test_the_ladder_figure_draws_each_rung_from_its_rows_curves_over_the_best(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """The figure takes each rung past v0 by its own learner (SAC on continuous actions), each
    run's greedy return over its best, from the saved rows alone; a rung whose rows keep no
    curve is named as not drawn."""
    import shapesort.tools.plot

    results = _benchmark(monkeypatch, "results.py", "benchmark_results")

    def row(variant: str, learner: str, seed: int, curve: list[float] | None, best: float = 200.0) -> dict:
        kept = {} if curve is None else {"greedy_curve": {"env_steps": [100, 200, 300], "greedy_return": curve}}
        return {"variant": variant, "learner": learner, "seed": seed, "best_possible": best, **kept}

    rows = [row("ShapeSortSize-v1", "default", s, [20.0, 100.0, 200.0]) for s in range(2)]
    rows += [row("ShapeSortSize-v1", "hidden-128", 0, [0.0, 0.0, 0.0]),  # not the rung's own learner
             row("ShapeSortContinuous-v1", "sac", 0, [15.0, 75.0, 150.0], best=150.0),
             row("ShapeSortContinuous-v1", "default", 0, [0.0, 0.0, 0.0], best=150.0),
             row("ShapeSortQueue-v0", "default", 0, None)]  # fmt: skip
    (tmp_path / "ladder.json").write_text(json.dumps(rows))
    monkeypatch.setattr(results, "DATA", tmp_path)
    drawn = {}

    def plot(groups: dict, out: Path, **kwargs: object) -> Path:
        drawn.update(groups=groups, out=out, **kwargs)
        return out

    monkeypatch.setattr(shapesort.tools.plot, "plot_greedy_runs", plot)
    caption = results.ladder_curves()
    assert list(drawn["groups"]) == ["ShapeSortSize-v1, default", "ShapeSortContinuous-v1, sac"]
    size, continuous = drawn["groups"].values()
    assert len(size) == 2 and [list(run["greedy_return"]) for run in size] == [[0.1, 0.5, 1.0]] * 2
    assert list(continuous[0]["greedy_return"]) == [0.1, 0.5, 1.0]
    assert list(continuous[0]["env_steps"]) == [100, 200, 300]
    assert drawn["best"] == 1.0 and drawn["normalized"] and drawn["out"].name == "ladder_curves.png"
    assert "It shows ShapeSortSize-v1 and ShapeSortContinuous-v1" in caption
    assert "ShapeSortQueue-v0's rows predate the saved curves, and runs/ lacks its runs: not drawn" in caption
    (tmp_path / "ladder.json").write_text(json.dumps(rows[:1]))
    assert results.ladder_curves().startswith("It shows ShapeSortSize-v1, each")
    drawn.clear()
    (tmp_path / "ladder.json").write_text(json.dumps(rows[-1:]))
    assert results.ladder_curves().startswith("No rung's rows keep their curves yet") and not drawn


def test_the_ppo_grid_reads_its_params_as_shapesort_sweep_does_and_names_each_trial(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """benchmarks/ppo_tune.py: NAME=V1,V2 values, every combination once in the grid's order, a
    trial file per (env, values, seed), and a table row per setting from the saved rows."""
    import argparse

    grid = _benchmark(monkeypatch, "ppo_tune.py", "benchmark_ppo_tune")
    assert grid.parse_param("gae_lambda=0.95,1") == ("gae_lambda", [0.95, 1.0])
    for bad in ("gamma", "gamma=", "=0.9", "gamma=high"):
        with pytest.raises(argparse.ArgumentTypeError):
            grid.parse_param(bad)
    combos = grid.settings({"gamma": [0.99, 0.995], "ent_coef": [0.0, 0.01]})
    assert combos[0] == {"gamma": 0.99, "ent_coef": 0.0} and combos[-1] == {"gamma": 0.995, "ent_coef": 0.01}
    assert len(combos) == 4
    names = {grid.trial_name("shapesort/ShapeSort-v0", v, s) for v in combos for s in (0, 1)}
    assert len(names) == 8 and "ShapeSort-v0_gamma-0.99_ent_coef-0_seed1.json" in names

    def row(values: dict, seed: int, final: float, rate: float) -> dict:
        return {"values": values, "seed": seed, "mean_return": final, "best_return": 150.0, "all_correct_rate": rate,
                "truncated_episodes": 0, "curve": [[50_000, final / 2], [100_000, final]]}  # fmt: skip

    rows = [row(combos[0], 0, 150.0, 1.0), row(combos[0], 1, 100.0, 0.5), row(combos[1], 0, 10.0, 0.0)]
    table = grid.table(rows)
    assert [r[0] for r in table] == ["gamma 0.99, ent_coef 0", "gamma 0.99, ent_coef 0.01"]
    assert table[0][1:3] == [2, "1/2"] and table[0][5] == "150.0" and table[1][1:3] == [1, "0/1"]
    rows.append(row(combos[1], 1, 200.0, 1.0))  # an IQM of 105 over two seeds, against 125
    assert grid.best(rows) == (combos[0], 125.0)


def test_the_ladders_step_comparisons_count_seeds_both_ran_and_an_unsolved_seed_at_its_cap(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ladder = _benchmark(monkeypatch, "ladder.py", "benchmark_ladder")

    def row(learner: str, seed: int, steps: int, stopped_by: str = "target") -> dict:
        return {"variant": "ShapeSort-v0", "learner": learner, "seed": seed, "env_steps": steps,
                "stopped_by": stopped_by, "cap": 150_000}  # fmt: skip

    # seed 2 ran only with the default; the arm's seed 1 missed the stop (it counts at its cap)
    rows = [row("default", 0, 20_000), row("default", 1, 30_000), row("default", 2, 10_000),
            row("hidden-128", 0, 10_000), row("hidden-128", 1, 90_000, "max_env_steps")]  # fmt: skip
    (line,) = ladder.step_effects(rows)
    assert "fewer env steps than default on 1 of the 2 seeds both ran" in line
    assert "median env steps to the stop 3.20x default's" in line  # 80,000 against 25,000


def test_the_ladders_prose_figures_are_its_table_cells_by_name(monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/results.md's prose quotes ladder.figures(): the same medians the table prints, under
    names that say the rung, the learner and the cell."""
    ladder = _benchmark(monkeypatch, "ladder.py", "benchmark_ladder")

    def row(seed: int, steps: int, stopped_by: str, greedy: float, heldout: float) -> dict:
        return {"variant": "ShapeSortSize-v0", "learner": "default", "seed": seed, "env_steps": steps,
                "stopped_by": stopped_by, "greedy_return": greedy, "heldout_all_correct": heldout}  # fmt: skip

    rows = [row(0, 50_000, "target", 200.0, 1.0), row(1, 70_000, "target", 200.0, 0.98),
            row(2, 150_000, "budget", 180.5, 0.9)]  # fmt: skip
    figures = ladder.figures(rows)
    assert figures["Size default solved"] == "2 of 3"
    assert figures["Size default steps"] == "60,000"  # the median over the seeds that solved
    assert figures["Size default greedy"] == "200.0" and figures["Size default heldout"] == "0.98"
    assert figures["Size default seed2 greedy"] == "180.5" and figures["Size default seed2 heldout"] == "0.90"
    assert not any(key.startswith("v0 ") for key in figures)
    v0 = ladder.figures([{**r, "variant": "ShapeSort-v0"} for r in rows])
    assert v0["v0 default solved"] == "2 of 3"


def test_sb3s_prose_figures_and_curve_lines_come_from_its_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """A seed counts as solved only when its final policy sorts every held-out object right; a
    curve counts as still rising only when it ends at its highest and above where it began."""
    sb3 = _benchmark(monkeypatch, "sb3_baselines.py", "benchmark_sb3_baselines")
    arm = "SAC on Continuous"

    def row(seed: int, final: float, rate: float, curve: list) -> dict:
        return {"arm": arm, "seed": seed, "mean_return": final, "all_correct_rate": rate, "best_return": 150.0,
                "truncated_episodes": 0, "curve": curve}  # fmt: skip

    rows = [row(0, 150.0, 1.0, [[1, 10.0], [2, 150.0]]), row(1, 40.0, 0.2, [[1, 50.0], [2, 40.0]]),
            row(2, 0.0, 0.0, [[1, 0.0], [2, 0.0]])]  # fmt: skip
    figures = sb3.figures(rows)
    assert figures[f"{arm} solved"] == "1 of 3" and "PPO on v0 solved" not in figures
    line = sb3.curve_line(arm, rows)
    assert "at most 150.0 of 150 (seed 0, at 2 env steps)" in line
    assert "on 1 of 3 seeds the curve ends at its highest" in line
    assert sb3.sampled_line(arm, rows) is None  # rows from before the sampled policy was scored


def test_sb3s_sampled_policy_line_gives_each_seed_that_holds_it(monkeypatch: pytest.MonkeyPatch) -> None:
    sb3 = _benchmark(monkeypatch, "sb3_baselines.py", "benchmark_sb3_baselines")
    rows = [{"seed": 0, "sampled_return": 12.5, "sampled_all_correct_rate": 0.25, "sampled_truncated_episodes": 3},
            {"seed": 1}]  # fmt: skip
    line = sb3.sampled_line("PPO on v0", rows)
    assert "held-out returns 12.5;" in line and "all-correct rates 0.25;" in line
    assert "time limit 3 of 100" in line


def test_the_command_speed_ratio_is_the_median_over_seeds_of_each_seeds_paired_ratios(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    speed = _benchmark(monkeypatch, "command_speed.py", "benchmark_command_speed")

    def row(version: str, seed: int, repeat: int, seconds: float) -> dict:
        return {"version": version, "seed": seed, "repeat": repeat, "seconds": seconds}

    # seed 1's pairs: 0.2, 0.5, 0.3 (median 0.3); seed 2's: 0.25 (the unpaired run counts in no ratio)
    rows = [row("now", 1, 0, 2.0), row("0.1.0", 1, 0, 10.0), row("now", 1, 1, 5.0), row("0.1.0", 1, 1, 10.0),
            row("now", 1, 2, 3.0), row("0.1.0", 1, 2, 10.0), row("now", 2, 0, 5.0), row("0.1.0", 2, 0, 20.0),
            row("now", 2, 1, 1.0)]  # fmt: skip
    _, table = speed.ratio_table(rows, [1, 2])
    assert table[0][3] == "0.30x" and table[1][3] == "0.25x" and table[1][4] == 1
    assert table[-1][3] == "0.28x (target <= 0.30x: met)"
    assert table[0][5:] == ["10.0-10.0", "2.0-5.0"] and table[1][5:] == ["20.0-20.0", "1.0-5.0"]
    assert all(len(line) == 7 for line in table)


def test_the_command_speed_table_names_each_sitting_and_the_src_it_ran(monkeypatch: pytest.MonkeyPatch) -> None:
    speed = _benchmark(monkeypatch, "command_speed.py", "benchmark_command_speed")
    rows = [{"repeat": 0}, {"repeat": 1, "sitting": 0, "src_commit": "abc1234"},
            {"repeat": 6, "sitting": 1, "src_commit": "abc1234+"}]  # fmt: skip
    line = speed.sittings_line(rows)
    assert line == "2 sittings of alternating pairs (0: src at abc1234, src not recorded; 1: src at abc1234+)"
    assert speed.sittings_line(rows[:1]) == "1 sitting of alternating pairs (0: src not recorded)"


def test_the_ladders_speed_ratio_is_the_sum_of_the_rungs_median_seconds_split_into_steps_and_pace(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    speed = _benchmark(monkeypatch, "ladder_speed.py", "benchmark_ladder_speed")

    def row(variant: str, version: str, steps: int, seconds: float, stop: str = "target") -> dict:
        return {
            "variant": variant,
            "version": version,
            "env_steps": steps,
            "train_seconds": seconds,
            "stopped_by": stop,
        }

    # v0: before's medians 1,000 steps and 10 s, now's 500 steps and 4 s; Size: 30 s against 30 s,
    # with one of now's two seeds at its cap. A rung that one version lacks joins no sum.
    rows = [row("ShapeSort-v0", "before", 1000, 10.0), row("ShapeSort-v0", "now", 400, 3.0),
            row("ShapeSort-v0", "now", 600, 5.0), row("ShapeSortSize-v0", "before", 3000, 30.0),
            row("ShapeSortSize-v0", "now", 2000, 20.0), row("ShapeSortSize-v0", "now", 4000, 40.0, "max_env_steps"),
            row("ShapeSortTexture-v0", "now", 100, 1.0)]  # fmt: skip
    headers, table, lines = speed.table(rows)
    assert [r[0] for r in table] == ["ShapeSort-v0", "ShapeSortSize-v0"]
    v0 = dict(zip(headers, table[0]))
    assert v0["now: median s"] == "4.0" and v0["env steps now/before"] == "0.50x"
    assert v0["s per env step now/before"] == "0.80x" and v0["s now/before"] == "0.40x"
    assert dict(zip(headers, table[1]))["now: solved"] == "1/2"
    assert lines == ["sum of the rungs' median seconds to the stop: now 34 s, before 40 s (83db354): 0.85x "
                     "(target <= 0.50x: missed)",
                     "a seed short of the stop counts at its cap, on ShapeSortSize-v0; over the rungs that both "
                     "versions solved on every seed: now 4 s, before 10 s: 0.40x"]  # fmt: skip
    # this checkout runs the -v1 that superseded Size: a rung, named by both ids
    rows = [{**r, "variant": "ShapeSortSize-v1"} if r["variant"] == "ShapeSortSize-v0" and r["version"] == "now" else r
            for r in rows]  # fmt: skip
    headers, table, lines = speed.table(rows)
    assert [r[0] for r in table] == ["ShapeSort-v0", "ShapeSortSize-v0 / Size-v1"]
    assert dict(zip(headers, table[1]))["now: solved"] == "1/2" and lines[0].endswith("0.85x (target <= 0.50x: missed)")


def test_the_ppo_grids_run_of_the_long_runs_setting_is_the_long_runs_run() -> None:
    """The grid's gamma 0.99, lambda 0.95, entropy 0.01 trials are sb3_baselines.py's ``PPO on
    v0, gamma 0.99`` arm on the same seeds: the saved rows must agree, or one of the two scripts
    no longer runs what the docs say it does."""
    grid = json.loads((DOCS / "data" / "ppo_tune.json").read_text())
    arm = {r["seed"]: r for r in json.loads((DOCS / "data" / "sb3_baselines.json").read_text())
           if r["arm"] == "PPO on v0, gamma 0.99"}  # fmt: skip
    same = [r for r in grid if r["values"] == {"gamma": 0.99, "gae_lambda": 0.95, "ent_coef": 0.01}]
    assert same
    for row in same:
        for key in ("mean_return", "all_correct_rate", "truncated_episodes", "curve"):
            assert row[key] == arm[row["seed"]][key], key


def test_the_tuned_ppo_arms_run_the_grids_best_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    grid = _benchmark(monkeypatch, "ppo_tune.py", "benchmark_ppo_tune")
    sb3 = _benchmark(monkeypatch, "sb3_baselines.py", "benchmark_sb3_baselines")
    best, _ = grid.best(json.loads((DOCS / "data" / "ppo_tune.json").read_text()))
    assert best == sb3.PPO_TUNED
    assert sb3.ARM_VALUES["PPO on v0, tuned"] == sb3.ARM_VALUES["PPO on Size, tuned"] == best


def test_a_pixel_solve_is_priced_in_updates_from_the_ladders_rows_and_an_unsolved_arm_is_left_out(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    pixel_learner = _benchmark(monkeypatch, "pixel_learner.py", "pixel_learner")
    pixels = pixel_learner.PIXELS

    def run(arm: str, steps: int, stopped_by: str = "target") -> dict:
        return {"variant": pixels, "learner": arm, "env_steps": steps, "stopped_by": stopped_by}

    rows = [run("default", 10_000), run("default", 30_000), run("default", 20_000),
            run("patch-encoder", 40_000), run("patch-encoder", 300_000, "max_env_steps"),
            run("atari-encoder", 8_000), {**run("default", 1), "variant": "ShapeSort-v0"}]  # fmt: skip
    costs = {learner: (2.0, 0.0) for _, learner in pixel_learner.SOLVE_COSTS}
    costs[pixel_learner.DEFAULT_LEARNER] = (4.0, 0.0)
    solves = pixel_learner.solve_costs(rows, costs)
    # 20,000 env steps at an update every 2 env steps, 4 ms an update; another rung's row is not a pixel arm's
    assert solves["default"] == (3, 20_000, 40.0)
    assert solves["atari-encoder"] == (1, 8_000, 8.0)
    assert "patch-encoder" not in solves and "sprite-encoder-hidden-128" not in solves  # a seed unsolved; no rows


def test_missed_trials_names_a_wrong_drop_whose_next_observation_a_perfect_trial_also_sees(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The oracle, except that in Size-v0 it drops a color at once wherever the color's bin is
    the rightmost: the next observation (the size stage, in the shape's bin) is one the perfect
    trial passes on its way back from the color's bin, where the size's bin lies on that way."""
    import numpy as np

    from shapesort.env import ShapeSortEnv
    from shapesort.rules.baselines import oracle_for
    from shapesort.rules.spec import DROP, VARIANTS

    missed = _benchmark(monkeypatch, "missed_trials.py", "benchmark_missed_trials")
    env = ShapeSortEnv(max_trials=1, **VARIANTS["shapesort/ShapeSortSize-v0"])
    oracle = oracle_for(env.task)
    assert missed.trial_misses(env, oracle) == []

    def hasty(obs):
        actions = oracle(obs)
        hurry = (np.rint(obs[:, 0] * 2) == 1) & (obs[:, 1 + 4 + 3] == 1)  # the color stage, a yellow object
        return np.where(hurry, DROP, actions)

    misses = missed.trial_misses(env, hasty)
    yellow = [m for m in misses if m["object"][1] == 3]
    assert misses == yellow and len(yellow) == 4 * 4 - 4  # every yellow object but those sorted into bin 3
    assert {(m["stage"], m["right_bin"], m["loops"]) for m in misses} == {(1, 3, False)}
    for m in misses:
        # the oracle drops at the first x inside a bin, so the wrong drop leaves x where the shape's
        # drop was; the perfect trial walks back from 600 to the size's bin, and passes that x when
        # it is not left of the size bin's last x
        shape, size = m["object"][0], m["object"][2]
        x = {0: 180, 1: 380, 2: 400}[shape]
        assert m["bin"] == shape and m["aliased"] == (size < 3 and x >= 200 * size + 180)
    shown = ShapeSortEnv(max_trials=1, **VARIANTS["shapesort/ShapeSortSize-v1"])
    assert missed.trial_misses(shown, hasty) == misses  # aliased in a -v0's inputs, the bit left out


def test_threads_benchmark_tells_a_pair_on_the_same_weights_from_one_that_parted(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], trained_run
) -> None:
    threads = _benchmark(monkeypatch, "threads.py", "benchmark_threads")
    digest = threads.weights_digest(trained_run.folder / "model.pt")
    assert digest == threads.weights_digest(trained_run.folder / "model.pt") and len(digest) == 16

    def row(env: str, seed: int, count: int, weights: str, seconds: float, steps: int = 4000) -> dict:
        return {"env": env, "seed": seed, "threads": count, "weights": weights, "train_seconds": seconds,
                "env_steps": steps, "sgemm_gflops": 80.0}  # fmt: skip

    v0, pixels = "shapesort/ShapeSort-v0", "shapesort/ShapeSortPixels-v0"
    threads.table([row(v0, 0, 1, "a", 4.0), row(v0, 0, 2, "a", 3.0), row(pixels, 0, 1, "b", 9.0),
                   row(pixels, 0, 2, "c", 9.0, 4100), row(v0, 1, 1, "d", 4.0)])  # fmt: skip
    out = capsys.readouterr().out
    assert "| `shapesort/ShapeSort-v0` | 0 | 4,000 | yes | 4.0 | 3.0 | 0.75x |" in out
    assert "| `shapesort/ShapeSortPixels-v0` | 0 | 4,000 | no |" in out
    assert "| 1 |" not in out  # seed 1 ran at one count only: no pair
    assert "vectors: the same weights on 1 of 1 pairs; 2 threads take a median 0.75x" in out
    assert "frames: the same weights on 0 of 1 pairs" in out
