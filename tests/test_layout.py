"""The layout is the architecture: the design card's four heads, folders by concern, one home for
errors, and docs/architecture.md naming every module and every test file."""

import ast
import collections
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "shapesort"
ARCHITECTURE = (ROOT / "docs" / "architecture.md").read_text()


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _folders() -> list[Path]:
    return [PACKAGE, *sorted(p for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists())]


def test_the_design_cards_four_files_are_the_heads():
    heads = {"env.py": "ShapeSortEnv", "agent.py": "DoubleDQNAgent", "train.py": "train", "evaluate.py": "evaluate"}
    for name, defined in heads.items():
        tree = ast.parse((PACKAGE / name).read_text())
        names = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
        assert defined in names, f"{name} does not define {defined}"
    assert "load_policy" in (PACKAGE / "evaluate.py").read_text()


def test_no_folder_holds_more_than_8_modules_nor_three_sharing_a_prefix():
    for folder in _folders():
        modules = [p.stem for p in folder.glob("*.py") if not p.stem.startswith("__")]
        assert len(modules) <= 8, (folder.name, modules)
        prefixes = collections.Counter(stem.split("_")[0] for stem in modules)
        assert max(prefixes.values(), default=0) <= 2, (folder.name, prefixes)


def test_every_error_class_lives_in_errors_py():
    strays = []
    for module in _modules():
        if module.name == "errors.py":
            continue
        for node in ast.walk(ast.parse(module.read_text())):
            if isinstance(node, ast.ClassDef):
                bases = {getattr(b, "id", getattr(b, "attr", "")) for b in node.bases}
                if any(b.endswith(("Error", "Exception")) for b in bases) or node.name.endswith("Error"):
                    strays.append(f"{module.relative_to(PACKAGE)}:{node.name}")
    assert strays == []


def test_architecture_page_names_every_module_and_every_test_file():
    missing = [str(m.relative_to(PACKAGE)) for m in _modules() if m.name not in ARCHITECTURE]
    assert missing == [], f"docs/architecture.md does not name {missing}"
    tests = sorted(p for p in (ROOT / "tests").rglob("test_*.py"))
    missing = [
        str(t.relative_to(ROOT / "tests")) for t in tests if str(t.relative_to(ROOT / "tests")) not in ARCHITECTURE
    ]
    assert missing == [], f"docs/architecture.md does not name {missing}"


def test_tests_mirror_the_folders():
    folders = {p.name for p in _folders()[1:]}
    test_folders = {p.name for p in (ROOT / "tests").iterdir() if p.is_dir() and any(p.glob("test_*.py"))}
    assert test_folders <= folders, test_folders - folders
    assert {"rules", "drawing", "dqn", "training", "files", "sweep", "tools", "cli"} <= test_folders
