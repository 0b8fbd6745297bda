"""Observations of N sub-envs at once, equal to what each :class:`~shapesort.env.ShapeSortEnv`
returns: the vector from the task's prebuilt rows, and the pixel frame from the painter's
backgrounds and sprites, each gathered for every env with one indexing."""

from __future__ import annotations

import numpy as np

from shapesort.drawing.pixels import PixelPainter
from shapesort.rules.spec import WIDTH
from shapesort.rules.task import SortTask


class VectorObservations:
    """``observe(stage, obj, x, queued)`` -> ``(N, obs_dim)`` float32, as ``ShapeSortEnv._obs``."""

    def __init__(self, task: SortTask) -> None:
        self.task, self.right_index = task, task.trial_right_index  # read on every step
        self.rows = task.stage_rows.reshape(task.stages * task.n_objects, task.obs_dim)  # [stage * n + object]
        # a queue slot past the episode's end is zeros: one-hots of "object -1" are a row of zeros
        self.slots = np.concatenate([task.one_hots, np.zeros((1, task.block), dtype=np.float32)])

    def observe(
        self, stage: np.ndarray, obj: np.ndarray, x: np.ndarray, queued: np.ndarray | None, trial_right: np.ndarray
    ) -> np.ndarray:
        obs = self.rows.take(stage * self.task.n_objects + obj, axis=0)  # fresh; take beats fancy indexing
        obs[:, self.task.x_index] = x / WIDTH
        if queued is not None:  # (N, queue) object indices, -1 past the end
            obs[:, self.task.queue_slice] = self.slots[queued].reshape(len(obs), -1)
        if self.right_index is not None:
            obs[:, -1] = trial_right
        return obs


#: The most memory the prebuilt sprite bands may take, whatever the number of envs (the pixel
#: id's 16 objects: 4 MB at 64 px, 16 MB at 101 px).
BAND_TABLE_BYTES = 32 << 20


class PixelObservations:
    """``observe(stage, obj, x)`` -> ``(N, size, size, 3)`` uint8, as ``PixelPainter.paint``: each
    env's background, with its sprite copied in where the sprite's mask is set."""

    def __init__(self, painter: PixelPainter) -> None:
        self.painter = painter
        size, r = painter.size, painter.radius
        rows = np.arange(painter.center_y - r, painter.center_y + r + 1)[:, None, None]
        cols, channels = np.arange(-r, r + 1)[None, :, None], np.arange(3)[None, None, :]
        # where each value of a sprite's square sits in a flat frame, its center at column 0
        square = ((rows * size + cols) * 3 + channels).reshape(-1)
        # per object, the flat places its mask covers and their values, padded to one length by
        # repeating the first (writing a value twice changes nothing): one assignment paints all
        covered = [np.repeat(mask[:, :, None], 3, axis=2).reshape(-1) for mask, _ in painter.sprites]
        k = max(int(c.sum()) for c in covered)
        self.places = np.zeros((len(covered), k), dtype=np.intp)
        self.values = np.zeros((len(covered), k), dtype=np.uint8)
        for o, (c, (_, image)) in enumerate(zip(covered, painter.sprites)):
            on = np.flatnonzero(c)
            self.places[o] = np.resize(square[on], k)  # np.resize repeats from the start
            self.values[o] = np.resize(image.reshape(-1)[on], k)
        self.frame_len = size * size * 3
        self.scale = size - 1 - 2 * r
        self.bands = self._bands()
        # a discrete x's band column (its sprite's left edge), looked up: the arithmetic of
        # columns() is several calls a step
        self._left_column = self.columns(np.arange(WIDTH + 1)) - r

    def _bands(self) -> np.ndarray | None:
        """Every band of rows a sprite can cross, prebuilt: ``[(stage * objects + object) * columns
        + column - r]`` is the background's rows ``center_y - r .. center_y + r`` of that stage with
        that object's sprite at that column. Painting is then a copy of the background and one of
        the band, where scattering a sprite's pixels takes one indexed write per pixel. None past
        ``BAND_TABLE_BYTES`` (four attributes' objects, or large frames): those are scattered."""
        painter, r = self.painter, self.painter.radius
        stages, objects, columns = len(painter.backgrounds), len(painter.sprites), self.scale + 1
        rows = painter.backgrounds[:, painter.center_y - r : painter.center_y + r + 1]  # (stages, 2r + 1, size, 3)
        if stages * objects * columns * rows[0].nbytes > BAND_TABLE_BYTES:
            return None
        bands = np.repeat(rows[:, None, None], objects * columns, axis=1).reshape(
            stages, objects, columns, *rows.shape[1:]
        )
        for o, (mask, image) in enumerate(painter.sprites):
            for c in range(columns):  # the sprite's square, its left edge at column c
                np.copyto(bands[:, o, c, :, c : c + 2 * r + 1], image, where=mask[:, :, None])
        return bands.reshape(-1, *rows.shape[1:])

    def columns(self, x: np.ndarray) -> np.ndarray:
        """``PixelPainter.column`` for each x: the same float64 arithmetic, rounding half to even
        as Python's ``round`` does."""
        return self.painter.radius + np.round(x.astype(np.float64) / WIDTH * self.scale).astype(np.int64)

    def observe(
        self,
        stage: np.ndarray,
        obj: np.ndarray,
        x: np.ndarray,
        queued: np.ndarray | None = None,
        trial_right: np.ndarray | None = None,
    ) -> np.ndarray:
        """The frames; a frame shows neither the queue nor whether the trial's drops were right."""
        frames = self.painter.backgrounds.take(stage, axis=0)  # a fresh (N, size, size, 3) array
        if self.bands is not None:
            r, center = self.painter.radius, self.painter.center_y
            left = self._left_column.take(x) if x.dtype.kind == "i" else self.columns(x) - r
            band = (stage * len(self.painter.sprites) + obj) * (self.scale + 1) + left
            frames[:, center - r : center + r + 1] = self.bands.take(band, axis=0)
            return frames
        start = np.arange(len(frames)) * self.frame_len + self.columns(x) * 3
        frames.reshape(-1)[start[:, None] + self.places.take(obj, axis=0)] = self.values.take(obj, axis=0)
        return frames
