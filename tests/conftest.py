import os

# Tests never need a display: pygame draws off-screen, and "human" mode opens an
# invisible window on SDL's dummy driver.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import dataclasses  # noqa: E402
import pickle  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import NamedTuple  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

import shapesort  # noqa: E402
from shapesort.agent import QNetwork  # noqa: E402
from shapesort.files.checkpoint import MODEL_FORMAT, ModelFile, write_model  # noqa: E402
from shapesort.training.config import TrainConfig  # noqa: E402

#: Fields that make a training run take a fraction of a second, with a checkpoint after every
#: round, as the tests of resume and of files expect.
TINY = dict(
    checkpoint_seconds=0.0,
    batch_size=16,
    buffer_size=400,
    learning_starts=16,
    stop_at_return=None,
    progress=False,
    device="cpu",
    stop_at_steps_ratio=None,
)
#: What a default v0 model file records of its network: the paper's MLP on Fourier features of
#: input 0 (the stage) and input 9 (x).
DEFAULT_V0_ARCHITECTURE = {"obs_dim": 10, "n_actions": 3, "hidden": 256, "fourier": 4, "fourier_inputs": 1 | 1 << 9}
#: The shared run: trained once per session, read by many tests, written to by none.
SHARED_SEED, SHARED_EPISODES = 1, 3


def _tiny_config(folder, **overrides) -> TrainConfig:
    return TrainConfig.from_preset("default", checkpoint_dir=str(folder), **{**TINY, **overrides})


@pytest.fixture(scope="session")
def tiny():
    """``tiny(folder, **overrides)``: a TrainConfig that trains in a fraction of a second."""
    return _tiny_config


class TrainedRun(NamedTuple):
    folder: Path
    result: object  # shapesort.train.TrainResult
    config: TrainConfig


@pytest.fixture(scope="session")
def tiny_flags() -> list[str]:
    """TINY as shapesort-train flags, with the shared run's seed: every learner flag among them
    matches the shared run, so a copy of it resumes with them."""
    return [
        "--batch-size",
        "16",
        "--learning-starts",
        "16",
        "--stop-at-return",
        "none",
        "--no-progress",
        "--device",
        "cpu",
        "--checkpoint-seconds",
        "0",
        "--seed",
        str(SHARED_SEED),
    ]


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory) -> TrainedRun:
    """One small finished run (checkpoint.pt, checkpoint.prev.pt, model.pt, best.pt, metrics.csv,
    config.json), shared by every test that only reads such a folder. Copy it to change it."""
    from shapesort.train import train

    folder = tmp_path_factory.mktemp("trained")
    config = _tiny_config(folder, episodes=SHARED_EPISODES, seed=SHARED_SEED)
    return TrainedRun(folder, train(config), config)


@pytest.fixture(scope="session")
def save_model():
    """``save_model(path, net=None, **fields)``: a model file, written by checkpoint.write_model."""

    def save(path, net=None, **fields) -> Path:
        net = net or QNetwork()
        model = ModelFile(
            architecture=net.architecture(),
            policy_net=net.state_dict(),
            config={},
            episode=0,
            greedy_return=0.0,
            shapesort_version=shapesort.__version__,
        )
        for name, value in fields.items():
            setattr(model, name, value)
        write_model(path, model)
        return Path(path)

    return save


# --------------------------------------------------------------------------- hostile files
#: Every kind of file that a checkpoint or model reader must turn away with one line.
BAD_KINDS = ("empty", "truncated", "random", "pickle", "directory", "version", "format", "architecture")


class _RunsCode:
    """Unpickling this runs a shell command: a file that holds one must never be loaded."""

    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        return (os.system, (self.command,))


class _Prints:
    def __reduce__(self):
        return (print, ("PWNED",))


class BadFiles:
    """Builds hostile copies of a real shapesort file (a model or a checkpoint).

    ``make(kind, good, path)`` writes a ``kind`` file at ``path`` from the good file ``good``
    and returns ``path``. The "pickle" kind would create ``marker`` (and print PWNED) if it
    were ever unpickled unsafely. "missing" writes nothing.
    """

    kinds = BAD_KINDS
    #: What a reader says about each kind (the architecture is judged by whoever builds the net).
    reasons = {
        "empty": "is empty",
        "truncated": "a PyTorch file that is truncated or damaged",
        "random": "not a shapesort model or checkpoint",
        # refused before any of it runs: its opcodes are read, never executed
        "pickle": "it holds objects that could run code",
        "directory": "is a folder",
        "version": "format version 99 is not supported",
        "format": "not a shapesort",
        "missing": "no such file",
    }

    def __init__(self, marker: Path):
        self.marker = marker

    def assert_policy_refused(self, kind: str, path: Path, otherwise: str, capfd) -> None:
        """``load_policy(path)`` refuses the ``kind`` file in one line that names it, with the
        kind's reason (``otherwise`` for a kind the network's builder judges), running none of it."""
        from shapesort.errors import CheckpointError
        from shapesort.evaluate import load_policy

        with pytest.raises(CheckpointError) as err:
            load_policy(path)
        message = str(err.value)
        assert message.startswith(f"{path}:") and "\n" not in message
        # a folder is a run folder to load_policy, as to the commands: this one holds no model
        reason = "a folder with no model.pt, best.pt or checkpoint.pt" if kind == "directory" else None
        assert (reason or self.reasons.get(kind, otherwise)) in message
        assert not self.marker.exists() and "PWNED" not in "".join(capfd.readouterr())

    def make(self, kind: str, good: Path, path: Path) -> Path:
        good_bytes = Path(good).read_bytes()
        if kind == "missing":
            return path
        if kind == "directory":
            path.mkdir()
            return path
        raw = {
            "empty": lambda: b"",
            "truncated": lambda: good_bytes[: len(good_bytes) // 3],
            "random": lambda: np.random.default_rng(1).bytes(5000),
        }.get(kind)
        if raw is not None:
            path.write_bytes(raw())
            return path
        data = torch.load(good, map_location="cpu", weights_only=True)
        if kind == "pickle":
            path.write_bytes(
                pickle.dumps(
                    {
                        "format": data["format"],
                        "version": data["version"],
                        "x": _RunsCode(f"touch {self.marker}"),
                        "y": _Prints(),
                    }
                )
            )
            return path
        if kind == "version":
            data["version"] = 99
        elif kind == "format":
            data["format"] = "somebody-else"
        elif kind == "architecture":
            # the file claims the architecture it was saved with, and holds a smaller network
            agent = data.get("agent", {})  # a checkpoint's policy: the DQN's policy net, or SAC's actor
            net = data["policy_net"] if data["format"] == MODEL_FORMAT else agent.get("policy_net", agent.get("actor"))
            for name, tensor in list(net.items()):
                net[name] = tensor[..., :3].clone()
        else:
            raise ValueError(kind)
        torch.save(data, path)
        return path


@pytest.fixture
def bad_files(tmp_path) -> BadFiles:
    return BadFiles(tmp_path / "PWNED")


def pytest_generate_tests(metafunc):
    # a test that takes ``bad_kind`` runs once per hostile file; ``bad_path_kind`` adds a missing one
    if "bad_kind" in metafunc.fixturenames:
        metafunc.parametrize("bad_kind", BAD_KINDS)
    if "bad_path_kind" in metafunc.fixturenames:
        metafunc.parametrize("bad_path_kind", (*BAD_KINDS, "missing"))


# --------------------------------------------------------------------------- processes and states
def train_command(*args: str) -> list[str]:
    """``python -m shapesort train ARGS`` as an argv."""
    return [sys.executable, "-m", "shapesort", "train", *args]


@pytest.fixture
def spawn_training(tiny_flags):
    """``spawn_training(folder, *extra, episodes=100000)``: a tiny training process in the background."""

    def start(folder: Path, *extra: str, episodes: int = 100_000) -> subprocess.Popen:
        argv = train_command("--episodes", str(episodes), "--checkpoint-dir", str(folder), *tiny_flags, *extra)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)

    return start


def wait_until(done, proc: subprocess.Popen, timeout: float = 60.0, what: str = "training made no progress") -> None:
    """Poll ``done()`` until it is true; fail if ``proc`` exits first or time runs out."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if done():
            return
        if proc.poll() is not None:
            raise AssertionError(f"training exited early: {proc.communicate()[1]}")
        time.sleep(0.01)
    proc.kill()
    raise AssertionError(what)


def wait_for_episode(folder: Path, episode: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Wait until ``folder/metrics.csv`` holds ``episode`` rows."""
    metrics = folder / "metrics.csv"
    wait_until(lambda: metrics.exists() and len(metrics.read_text().splitlines()) > episode, proc, timeout)


def assert_same(a, b, path: str = "state", ignore: tuple[str, ...] = ()) -> None:
    """Deep equality of files' contents: dataclasses, dicts, lists, tensors (exactly), numbers.

    Keys named in ``ignore`` (wall times, folders) are skipped at every depth."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), path
        a, b = ({f.name: getattr(x, f.name) for f in dataclasses.fields(x)} for x in (a, b))
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            if k not in ignore:
                assert_same(a[k], b[k], f"{path}.{k}", ignore)
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]", ignore)
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), path
    else:
        assert type(a) is type(b) and (a == b or (a != a and b != b)), path  # NaN equals NaN here


def modules_loaded_by(code: str, *modules: str) -> list[str]:
    """Which of ``modules`` a fresh interpreter has imported after running ``code``."""
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {list(modules)!r} if m in sys.modules))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
