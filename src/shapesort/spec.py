"""The rules of the seed paper's sorting game (sections III-B and IV), in one place.

The env plays these rules, the renderer draws them, the baselines and the evaluator reason
with them. This module imports nothing of the package, so every other module can import it.
"""

from __future__ import annotations

import numpy as np

# ---- the objects: bins follow this order in both stages (a one-hot index is a bin index)
SHAPES: tuple[str, ...] = ("circle", "triangle", "square", "cross")
COLORS: tuple[str, ...] = ("red", "green", "blue", "yellow")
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
BOTH_CORRECT_BONUS = 10.0  # on the color drop, when the shape drop of the trial was right too
#: The best return of one trial: two right drops and the bonus.
TRIAL_BEST_RETURN = 2 * CORRECT_REWARD + BOTH_CORRECT_BONUS

# ---- episodes
DEFAULT_TRIALS = 5
#: Steps per trial that the registered time limit allows. The seed's game had no limit, so a
#: policy that never drops never ended. An optimal trial needs at most 34 steps (11 moves, a
#: drop, 21 moves, a drop), so 100 leaves room for exploration and still cuts a loop off.
STEPS_PER_TRIAL_LIMIT = 100

#: The seed of held-out evaluation: far from the training seeds (0, 1, 2, ...), so that the
#: evaluator scores a stream of objects that no training run saw first.
DEFAULT_EVAL_SEED = 1_000_003


def best_return(trials: int = DEFAULT_TRIALS) -> float:
    """The best episode return with ``trials`` trials (150 with the default 5)."""
    return TRIAL_BEST_RETURN * trials


def time_limit(trials: int = DEFAULT_TRIALS) -> int:
    """The registered env's step limit for an episode of ``trials`` trials."""
    return STEPS_PER_TRIAL_LIMIT * trials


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
