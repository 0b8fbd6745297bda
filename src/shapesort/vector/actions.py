"""A batch of actions for the native vector env, checked, as each sub-env's move and drop.

numpy only, as the rest of the env side.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shapesort.errors import InvalidAction
from shapesort.rules.spec import DROP, LEFT, MOVE_PX, RIGHT, WIDTH

#: A discrete action's move in pixels (none for a drop) plus MOVE_PX: an index into WITHIN_WALLS.
MOVE_OFFSET = np.full(3, MOVE_PX, dtype=np.int64)
MOVE_OFFSET[LEFT], MOVE_OFFSET[RIGHT] = 0, 2 * MOVE_PX
MOVE_OFFSET.flags.writeable = False
#: ``x + MOVE_OFFSET[action]`` -> the x that the move leads to, between the walls (a lookup beats np.clip).
WITHIN_WALLS = np.clip(np.arange(-MOVE_PX, WIDTH + MOVE_PX + 1), 0, WIDTH)
WITHIN_WALLS.flags.writeable = False


def parse_actions(actions: Any, checked: np.ndarray, continuous: bool) -> tuple[np.ndarray, np.ndarray]:
    """(move, drop) for every env from a batch of actions; ``checked`` are the envs that act, the
    others' actions may be anything. A discrete move is a MOVE_OFFSET (that of a drop for a drop),
    a continuous one is in [-1, 1]. Raises InvalidAction, on one line, for a bad batch."""
    n = len(checked)
    if continuous:
        try:
            value = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise InvalidAction(f"actions must be {n} pairs [move, drop] in [-1, 1]") from None
        if value.shape != (n, 2):
            raise InvalidAction(f"actions must have shape ({n}, 2), got {value.shape}")
        if not np.isfinite(value[checked]).all():
            raise InvalidAction("actions must be finite")
        return np.clip(value[:, 0], -1.0, 1.0), value[:, 1] > 0
    chosen = np.asarray(actions)
    if chosen.shape == (n, 1):  # an action of shape (1,) per sub-env, as a single env takes it
        chosen = chosen.reshape(n)
    if not chosen.dtype.isnative:  # big-endian: the unsigned view below reads the bytes as they lie
        chosen = chosen.astype(chosen.dtype.newbyteorder("="))
    if chosen.shape != (n,) or chosen.dtype.kind not in "iu":  # signed or unsigned integers (not bool)
        raise InvalidAction(f"actions must be {n} integers in {{0, 1, 2}}, got {chosen.dtype} of shape {chosen.shape}")
    # seen unsigned, a negative action is above 2 too: one comparison finds both
    unsigned = chosen.view(f"u{chosen.itemsize}") if chosen.dtype.kind == "i" else chosen
    bad = unsigned > 2
    if bad.any() and (bad := bad & checked).any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidAction(f"actions[{i}] must be 0 (left), 1 (right) or 2 (drop), got {int(chosen[i])}")
    # an ignored env's action, clipped, indexes the table all the same
    return MOVE_OFFSET.take(chosen, mode="clip"), chosen == DROP
