"""What each ``'auto'`` field of the training config resolves to, and the measurements behind it.

:class:`~shapesort.training.config.TrainConfig` holds ``'auto'`` as given, so that a saved
config says what the user asked for; the run works out the value from the env with these.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from shapesort.rules.discounting import sorting_gamma
from shapesort.rules.spec import VARIANTS
from shapesort.rules.task import SortTask

#: ``buffer_size='auto'``. A frame transition takes 24.6 kB at 64x64, so frames keep the paper's
#: 50,000 (1.2 GB); a vector one takes about 100 bytes, so 200,000 cost about 20 MB.
AUTO_VECTOR_BUFFER, AUTO_FRAME_BUFFER = 200_000, 50_000
#: ``fourier='auto'``: the frequencies for up to three stages, and for four or more. Fitted to the
#: exact optimal values (benchmarks/fit_bound.py), 4 hold v0's and Size's (three stages) within
#: 30k updates, but 255 of Texture's 256 objects after 40k; 8 hold all of Texture's after 30k.
AUTO_FOURIER: tuple[int, int] = (4, 8)
#: ``threads='auto'`` for vectors, and for frames. A vector run at 2 threads ends on the weights it
#: ends on at 1, in less time; a pixel run's convolutions take another path at 2, so frames keep the
#: 1 that the ladder's pixel rows ran at (docs/results.md, torch threads: benchmarks/threads.py).
AUTO_THREADS: tuple[int, int] = (2, 1)
AUTO_ENTROPY_PER_ACTION = -2.0  # target_entropy='auto': twice Haarnoja et al.'s -1 (docs: the SAC rows)
#: ``values_every='auto'``: states per env step between measurements (batch-64 updates pass ~160 rows an env step).
VALUE_STATES_PER_ENV_STEP = 16
#: ``episodes='auto'``: twice the episodes of the ladder's slowest default seed to the stop, rounded up to 500s;
#: for a rung it did not solve, twice its cap's at the shortest paths. Kwargs that make no id's task take 500.
AUTO_EPISODES: dict[str, int] = {
    "shapesort/ShapeSort-v0": 500, "shapesort/ShapeSort6-v0": 1_500, "shapesort/ShapeSortSize-v0": 1_500,
    "shapesort/ShapeSortTexture-v0": 5_500, "shapesort/ShapeSortQueue-v0": 1_500, "shapesort/ShapeSortPixels-v0": 1_000,
    "shapesort/ShapeSortContinuous-v0": 5_000, "shapesort/ShapeSortContinuous-v1": 4_000,  # SAC's rows: it learns these
    "shapesort/ShapeSort6-v1": 1_000, "shapesort/ShapeSortSize-v1": 1_000, "shapesort/ShapeSortTexture-v1": 1_000,
}  # fmt: skip


def env_settings(env: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env's keyword arguments: the id's own (none for an id it does not know), under ``env_kwargs``."""
    return {**VARIANTS.get(env, {}), **env_kwargs}


def learner_for(settings: dict[str, Any]) -> str:
    """The learner that an env of these keyword arguments takes: sac for continuous actions, else dqn."""
    return "sac" if settings.get("continuous") else "dqn"


def observes_frames(settings: dict[str, Any]) -> bool:
    """Whether an env of these keyword arguments observes frames, not vectors: what the thread
    count and the buffer's capacity follow."""
    return settings.get("obs_type") == "pixels"


def buffer_capacity(buffer_size: Any, frames: bool) -> int:
    """The transitions that a ``buffer_size`` (a number, or 'auto': the one for frames, or vectors)
    holds; a value that is neither raises TypeError or ValueError, as int() does."""
    return (AUTO_FRAME_BUFFER if frames else AUTO_VECTOR_BUFFER) if buffer_size == "auto" else int(buffer_size)


def auto_fourier(task: SortTask) -> int:
    """The Fourier frequencies that ``fourier='auto'`` gives ``task``."""
    return AUTO_FOURIER[1] if task.stages >= 4 else AUTO_FOURIER[0]


def auto_threads(frames: bool) -> int:
    """The torch threads that ``threads='auto'`` gives frames, or vectors: at most the CPUs this
    process may run on."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return min(AUTO_THREADS[frames], cpus)


#: The learner fields whose 'auto' is worked out from the env: how, and the type of a value.
RESOLVED: dict[str, tuple[Callable[[SortTask], float], type]] = {
    "gamma": (sorting_gamma, float),
    "fourier": (auto_fourier, int),
}


def resolve_auto(name: str, value: Any, task: SortTask) -> Any:
    """A learner field's value for ``task``: 'auto' worked out from its rules, else the value as its type."""
    auto, kind = RESOLVED[name]
    return auto(task) if value == "auto" else kind(value)
