"""The README is a front door: short, its figures generated from docs/data, its commands CI's."""

import importlib.util
import json
import re
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _figures_module():
    if str(ROOT / "benchmarks") not in sys.path:  # the generator imports its sibling scripts
        sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location("readme_figures", ROOT / "benchmarks" / "readme_figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_is_at_most_200_lines():
    assert len(README.read_text().splitlines()) <= 200


def test_readme_figures_are_the_block_that_docs_data_gives():
    figures = _figures_module()
    text = README.read_text()
    assert figures.with_block(text) == text, "run python benchmarks/readme_figures.py"
    assert figures.START in text and figures.END in text


def test_no_measured_figure_outside_the_block():
    # a figure with a unit or a ratio outside the generated block would drift from docs/data
    figures = _figures_module()
    text = README.read_text()
    outside = text[: text.index(figures.START)] + text[text.index(figures.END) :]
    measured = re.findall(r"\b\d[\d,.]*\s?(?:s\b|x\b|%|MB|GB|env steps|steps/s)", outside)
    settings = {"5%", "10 s"}  # the stop rule (paths within 5% of the shortest) and the checkpoint interval
    assert [m for m in measured if m not in settings] == [], measured


def test_the_block_follows_the_data(tmp_path):
    # the generator reads the data, not constants: a changed run changes the block
    figures = _figures_module()
    data = tmp_path / "data"
    shutil.copytree(ROOT / "docs" / "data", data)
    rows = json.loads((data / "ladder.json").read_text())
    for row in rows:
        if row["variant"] == "ShapeSort-v0" and row["learner"] == "default":
            row["stopped_by"] = "max_env_steps"
    (data / "ladder.json").write_text(json.dumps(rows))
    # an unsolved seed counts at its cap, and the cell says it is a lower bound
    unsolved = "| `shapesort/ShapeSort-v0` | DQN (default) | 0/5 | 150,000 [150,000, 150,000] (at least) |"
    assert unsolved in figures.block(data)
    assert figures.block(data) != figures.block(ROOT / "docs" / "data")
    # the continuous rung: SAC's rows once the ladder has them, a line saying so until then
    rows = [r for r in rows if r["variant"] != "ShapeSortContinuous-v1"]
    (data / "ladder.json").write_text(json.dumps(rows))
    assert "| `shapesort/ShapeSortContinuous-v1` | SAC (default), not yet on the ladder | - |" in figures.block(data)
    sac = {**rows[0], "variant": "ShapeSortContinuous-v1", "learner": "sac", "seed": 0}
    sac.update(stopped_by="target", env_steps=12_345, train_seconds=67.0, heldout_all_correct=1.0)
    (data / "ladder.json").write_text(json.dumps([*rows, sac]))
    solved = "| `shapesort/ShapeSortContinuous-v1` | SAC (default) | 1/1 | 12,345 [12,345, 12,345] | 67 [67, 67] | 1.00"
    assert solved in figures.block(data)
    # the baselines sit beside the rungs: SB3's PPO, which sorted no held-out set all right
    assert "| `shapesort/ShapeSort-v0` | PPO (SB3 baseline) | 0/5 |" in figures.block(data)


def test_readme_commands_are_what_ci_runs():
    text = README.read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    commands = re.findall(r"```bash\n(.*?)\n```", text, flags=re.S)[:2]
    assert commands[0].startswith("python3 -m venv .venv") and "shapesort-train --seed 0" in commands[0]
    install, test = commands[1].split(" && ")[1:]
    assert install in ci.replace(" -q ", " ") and test in ci.replace(" -q\n", " -q\n")


@pytest.mark.parametrize("link", re.findall(r"\]\(((?:docs|src|benchmarks)/[^)#]*)", README.read_text()))
def test_readme_links_resolve(link):
    assert (ROOT / link).exists(), link
