"""The rules of the seed paper's sorting game (sections III-B and IV), in one place.

The env plays these rules, the renderer draws them, the baselines and the evaluator reason
with them. This module imports nothing of the package, so every other module can import it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# ---- the objects: bins follow this order in both stages (a one-hot index is a bin index)
SHAPES: tuple[str, ...] = ("circle", "triangle", "square", "cross")
COLORS: tuple[str, ...] = ("red", "green", "blue", "yellow")
#: Every attribute an object can be sorted by, and its values in bin order. v0 sorts by the
#: first four shapes and colors; ``n_bins=6`` uses all six, and the seed's Future Work asks
#: for size and texture ("add object attributes (e.g. size, texture)").
ATTRIBUTE_VALUES: dict[str, tuple[str, ...]] = {
    "shape": (*SHAPES, "diamond", "ring"),
    "color": (*COLORS, "purple", "orange"),
    "size": ("small", "medium", "large", "huge"),
    "texture": ("solid", "striped", "dotted", "checkered"),
}
STAGES = 2  # stage 0 sorts by shape, stage 1 by color
N_BINS = len(SHAPES)
N_OBJECTS = len(SHAPES) * len(COLORS)  # 16 distinct (shape, color) objects

# ---- geometry, in pixels
WIDTH = 800
HEIGHT = 600
BIN_WIDTH = WIDTH // N_BINS  # bin i covers x in [200 i, 200 i + 200)
START_X = 400  # every object starts here
MOVE_PX = 20

# ---- actions
LEFT, RIGHT, DROP = 0, 1, 2
ACTION_NAMES: tuple[str, ...] = ("left", "right", "drop")
N_ACTIONS = len(ACTION_NAMES)

# ---- observation: stage, shape one-hot, color one-hot, x / WIDTH
OBS_DIM = 1 + len(SHAPES) + len(COLORS) + 1

# ---- rewards (paper, section IV)
CORRECT_REWARD = 10.0
WRONG_REWARD = -10.0
BOTH_CORRECT_BONUS = 10.0  # on a trial's last drop, when every drop of the trial was right
#: The best return of one trial: two right drops and the bonus.
TRIAL_BEST_RETURN = 2 * CORRECT_REWARD + BOTH_CORRECT_BONUS

# ---- episodes
DEFAULT_TRIALS = 5
#: The most trials an episode may have. Far past any use, it keeps every count of an episode at
#: the default time limit in an int32 (a 4-stage limit is 200 steps a trial), and the best
#: return an exact float; a longer ``max_steps`` counts its steps in Python ints or int64.
MAX_TRIALS = 1_000_000
#: Steps per stage that the registered time limit allows. The seed's game had no limit, so a
#: policy that never drops never ended. An optimal v0 trial needs at most 34 steps (11 moves, a
#: drop, 21 moves, a drop), so 100 a trial leaves room for exploration and still cuts a loop off.
STEPS_PER_STAGE_LIMIT = 50
STEPS_PER_TRIAL_LIMIT = STEPS_PER_STAGE_LIMIT * STAGES

# ---- the registered family: one env class behind these ids, as MiniGrid registers its variants
ENV_ID = "shapesort/ShapeSort-v0"
_SIZE = {"attributes": ("shape", "color", "size")}
_TEXTURE = {"attributes": ("shape", "color", "size", "texture")}
#: The -v1 ids end their observation with the queue's bit, 1 while the trial's drops were all
#: right: without it a state after a wrong drop reads as one whose bonus is still open
#: (``ShapeSortEnv``'s docstring). v0 keeps the seed's observation; the queue shows the bit
#: already, and frames draw no such bit.
_SHOWN = {"show_trial_right": True}
#: Each id and the env keyword arguments it fixes (``gym.make`` kwargs override them).
VARIANTS: dict[str, dict[str, Any]] = {
    ENV_ID: {},
    "shapesort/ShapeSortSize-v1": {**_SIZE, **_SHOWN},
    "shapesort/ShapeSortTexture-v1": {**_TEXTURE, **_SHOWN},
    "shapesort/ShapeSort6-v1": {"n_bins": 6, **_SHOWN},
    "shapesort/ShapeSortQueue-v0": {"queue": 2},
    "shapesort/ShapeSortContinuous-v1": {"continuous": True, **_SHOWN},
    "shapesort/ShapeSortPixels-v0": {"obs_type": "pixels"},
    # superseded by the -v1 above, kept so that their runs, checkpoints and figures still load
    "shapesort/ShapeSortSize-v0": {**_SIZE},
    "shapesort/ShapeSortTexture-v0": {**_TEXTURE},
    "shapesort/ShapeSort6-v0": {"n_bins": 6},
    "shapesort/ShapeSortContinuous-v0": {"continuous": True},
}
#: Every registered id, the newest version of each name first.
ENV_IDS: tuple[str, ...] = tuple(VARIANTS)


def _name_and_version(env_id: str) -> tuple[str, int]:
    name, _, version = env_id.rpartition("-v")
    return name, int(version)


def _newest(env_id: str) -> str:
    """The newest registered version of ``env_id``'s name."""
    name = _name_and_version(env_id)[0]
    return max((i for i in ENV_IDS if _name_and_version(i)[0] == name), key=_name_and_version)


#: Each superseded id and the newest version of its name, which replaced it.
SUPERSEDED: dict[str, str] = {i: newest for i in ENV_IDS if (newest := _newest(i)) != i}
#: The newest version of each name: the ids to use, and the ones the docs and the ladder show.
LATEST_IDS: tuple[str, ...] = tuple(i for i in ENV_IDS if i not in SUPERSEDED)


def same_task_id(env_id: str, env_kwargs: dict[str, Any]) -> str | None:
    """The registered id that ``env_id`` with ``env_kwargs`` is, where those set only
    ``show_trial_right``: ``env_id`` itself, or the id that superseded it or that it superseded.
    None for any other kwarg, or where no id shows the task that way."""
    if env_id not in VARIANTS or set(env_kwargs) - {"show_trial_right"}:
        return None
    want = {**VARIANTS[env_id], **env_kwargs}
    if not want.get("show_trial_right", True):  # the class's default, which no id names
        del want["show_trial_right"]
    return next((i for i, kwargs in VARIANTS.items() if kwargs == want), None)


#: The seed of held-out evaluation: far from the training seeds (0, 1, 2, ...), so that the
#: evaluator scores a stream of objects that no training run saw first.
DEFAULT_EVAL_SEED = 1_000_003


def best_return(trials: int = DEFAULT_TRIALS, stages: int = STAGES) -> float:
    """The best episode return: a right drop per stage and the bonus, each trial (150 for v0)."""
    return (stages * CORRECT_REWARD + BOTH_CORRECT_BONUS) * trials


def time_limit(trials: int = DEFAULT_TRIALS, stages: int = STAGES) -> int:
    """An env's own time limit for an episode of ``trials``, unless ``max_steps`` sets one: 50
    steps a stage, each trial (500 for v0)."""
    return STEPS_PER_STAGE_LIMIT * stages * trials


def bin_index(x: int) -> int:
    """The bin under position ``x``; x = 800, the right wall, is in the last bin."""
    return min(int(x) // BIN_WIDTH, N_BINS - 1)


def bin_indices(xs: np.ndarray) -> np.ndarray:
    """:func:`bin_index` for an array of integer positions."""
    return np.minimum(xs // BIN_WIDTH, N_BINS - 1)


def shortest_trial(shape: int, color: int) -> int:
    """The fewest steps that sort one object right: moves from x = 400 into its shape bin, a
    drop, moves from there into its color bin (the object keeps its x), and a drop."""
    positions = range(0, WIDTH + 1, MOVE_PX)
    return 2 + min(
        abs(START_X - x1) // MOVE_PX + abs(x1 - x2) // MOVE_PX
        for x1 in positions
        if bin_index(x1) == shape
        for x2 in positions
        if bin_index(x2) == color
    )


#: The mean of :func:`shortest_trial` over the 16 equally likely objects: 14.375 steps.
OPTIMAL_STEPS_PER_TRIAL = sum(shortest_trial(s, c) for s in range(len(SHAPES)) for c in range(len(COLORS))) / N_OBJECTS
