"""The built wheel: what it ships, and that it works installed outside the repository."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_ships_the_licence_and_type_marker_and_its_commands_work_outside_the_repo(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = dist.glob("shapesort-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "shapesort/py.typed" in names and "shapesort/cli/train.py" in names
    licence = [n for n in names if n.endswith("/LICENSE") and ".dist-info/" in n]
    assert licence, names
    assert "MIT License" in zipfile.ZipFile(wheel).read(licence[0]).decode()

    # Install the wheel alone (its dependencies are this venv's) into a folder of its own.
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-compile", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
    )
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "SDL_VIDEODRIVER": "dummy"}

    def run(*argv):
        return subprocess.run(list(argv), cwd=work, env=env, capture_output=True, text=True, check=True)

    where = run(sys.executable, "-c", "import shapesort; print(shapesort.__file__)").stdout.strip()
    assert where.startswith(str(site)), where  # the wheel's copy, not the repository's
    bin_dir = site / "bin"
    run(str(bin_dir / "shapesort-train"), "--help")
    trained = json.loads(
        run(
            str(bin_dir / "shapesort-train"),
            "--episodes",
            "1",
            "--checkpoint-dir",
            "run",
            "--batch-size",
            "8",
            "--learning-starts",
            "8",
            "--no-progress",
            "--json",
        ).stdout
    )
    assert trained["episodes"] == 1 and trained["stopped_by"] == "episodes"
    scored = json.loads(
        run(str(bin_dir / "shapesort-eval"), "--model", "run/model.pt", "--episodes", "1", "--json").stdout
    )
    assert scored["episodes"] == 1 and scored["model"] == "run/model.pt"
