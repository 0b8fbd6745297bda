"""Pixel observations for ``obs_type="pixels"``: small RGB frames drawn with numpy alone.

No pygame and no display: a frame is a prebuilt background for the stage with the object's
sprite copied in at its x, a few microseconds a step. The frame shows what the vector
observation holds: the stage (the lit segment of the top bar), the object (its shape, color,
size and texture), x (the sprite's column), and the bins of the stage (along the bottom, each
with a small icon of its value), as Orouji (2023)'s vision-based sorter sees its objects.
"""

from __future__ import annotations

import functools
import math
import numbers
from typing import Any

import numpy as np
from gymnasium import spaces

from shapesort.errors import EnvOptionError
from shapesort.rules.spec import ATTRIBUTE_VALUES, WIDTH
from shapesort.rules.task import SortTask, shown

MIN_FRAME = 64
MAX_FRAME = 256

#: Colors of the six color values, in bin order.
PALETTE = np.array(
    [(220, 50, 47), (60, 170, 60), (38, 110, 210), (235, 190, 20), (150, 60, 190), (245, 130, 30)], dtype=np.uint8
)
GRAY = np.array((110, 110, 110), dtype=np.uint8)
BACKGROUND, BAR_OFF, BAR_ON, BIN_FLOOR, BIN_EDGE = 235, 70, 255, 200, 40
SIZE_SCALE = (0.45, 0.65, 0.85, 1.0)  # small, medium, large, huge, as a share of the sprite radius
#: The shapes that a size applies to: n_bins is at most 4 wherever size is sorted.
SIZED_SHAPES = range(len(ATTRIBUTE_VALUES["size"]))
#: The texture patterns repeat every 12 px (4 for stripes and checks, 6 for dots). A sprite's
#: center sits at texel (4, 4) of each, where the four textures differ pairwise on the center
#: pixel and its four neighbours, which the four sized shapes cover at every size of every frame
#: size: so no two textures look alike, however small the object. (Patterns started from the
#: sprite's corner showed a small cross dotted and checkered as the same pixels at 64 px.)
TEXTURE_PERIOD, TEXTURE_CENTER = 12, 4


def check_frame_size(frame_size: Any, obs_type: str = "pixels") -> int:
    """``frame_size`` checked: an integer (Python or NumPy) in ``MIN_FRAME..MAX_FRAME``, and the
    default unless the observations are pixels, so that a frame size is never silently ignored."""
    integer = isinstance(frame_size, numbers.Integral) and not isinstance(frame_size, bool)
    if not integer or not MIN_FRAME <= frame_size <= MAX_FRAME:
        raise EnvOptionError(f"frame_size must be an integer in {MIN_FRAME}..{MAX_FRAME}, got {shown(frame_size)}")
    if obs_type != "pixels" and frame_size != MIN_FRAME:
        raise EnvOptionError(
            f"frame_size={int(frame_size)} only applies to pixel observations (obs_type='pixels'), "
            f"not obs_type={obs_type!r}"
        )
    return int(frame_size)


def shape_mask(shape: int, radius: int, extent: float | None = None) -> np.ndarray:
    """A ``(2 radius + 1)``-square boolean mask of one of the six shapes, centered, reaching
    ``extent`` pixels from its center (``radius`` by default)."""
    span = np.arange(-radius, radius + 1) / max(float(radius) if extent is None else extent, 1e-9)
    y, x = np.meshgrid(span, span, indexing="ij")
    if shape == 0:  # circle
        return x**2 + y**2 <= 1.0
    if shape == 1:  # triangle, apex up
        return (y >= -1) & (y <= 1) & (np.abs(x) <= (y + 1) / 2)
    if shape == 2:  # square
        return (np.abs(x) <= 0.85) & (np.abs(y) <= 0.85)
    if shape == 3:  # cross
        return ((np.abs(x) <= 1) & (np.abs(y) <= 0.34)) | ((np.abs(y) <= 1) & (np.abs(x) <= 0.34))
    if shape == 4:  # diamond
        return np.abs(x) + np.abs(y) <= 1.0
    return (x**2 + y**2 <= 1.0) & (x**2 + y**2 >= 0.3)  # ring


@functools.cache
def size_extents(radius: int) -> tuple[float, ...]:
    """How far each size reaches from the sprite's center, small to huge: its ``SIZE_SCALE``
    share of ``radius``, but made a pixel smaller while one of the shapes would cover the same
    pixels as at the next size up. Pixels round: at radius 7 a square at 0.85 and at 1.0 both
    span 11 pixels, and a large and a huge square looked the same."""
    extents = [radius * SIZE_SCALE[-1]]
    for scale in SIZE_SCALE[-2::-1]:
        extent, larger = radius * scale, extents[-1]
        while extent > 1 and any(
            np.array_equal(shape_mask(s, radius, extent), shape_mask(s, radius, larger)) for s in SIZED_SHAPES
        ):
            extent = math.ceil(extent) - 1.0
        extents.append(extent)
    return tuple(extents[::-1])


def texture_pattern(texture: int, side: int, offset: int = 0) -> np.ndarray:
    """Where a ``side``-square sprite takes its full color (elsewhere a light tint); the pattern
    starts ``offset`` texels in, on both axes."""
    y, x = np.mgrid[0:side, 0:side] + offset
    if texture == 1:  # striped
        return (y // 2) % 2 == 0
    if texture == 2:  # dotted
        return (x % 3 != 2) & (y % 3 != 2) & ((x // 3 + y // 3) % 2 == 0)
    if texture == 3:  # checkered
        return (x // 2 + y // 2) % 2 == 0
    return np.ones((side, side), dtype=bool)  # solid


# Each part is made once per radius and shared, read-only, by every sprite and painter: the
# 256 objects of four attributes have 16 masks and 16 images (a few kB each, 20 radii at most).
@functools.cache
def sprite_mask(shape: int, radius: int, size: int | None = None) -> np.ndarray:
    """The mask of ``shape`` at ``size`` (None: unsized, reaching the whole radius)."""
    mask = shape_mask(shape, radius, None if size is None else size_extents(radius)[size])
    mask.flags.writeable = False
    return mask


@functools.cache
def centered_texture(texture: int, radius: int) -> np.ndarray:
    """The pattern of ``texture`` over a sprite of ``radius``, its center at TEXTURE_CENTER."""
    pattern = texture_pattern(texture, 2 * radius + 1, (TEXTURE_CENTER - radius) % TEXTURE_PERIOD)
    pattern.flags.writeable = False
    return pattern


@functools.cache
def sprite_image(color: int | None, texture: int, radius: int) -> np.ndarray:
    """A sprite's pixels: its color (gray without one) where its texture is full, a tint elsewhere."""
    rgb = GRAY if color is None else PALETTE[color]
    tint = (rgb.astype(np.float32) * 0.35 + 255 * 0.65).astype(np.uint8)
    image = np.where(centered_texture(texture, radius)[:, :, None], rgb, tint).astype(np.uint8)
    image.flags.writeable = False
    return image


class PixelPainter:
    """Draws ``(frame_size, frame_size, 3)`` uint8 observations of a :class:`SortTask`."""

    def __init__(self, task: SortTask, frame_size: int = MIN_FRAME):
        frame_size = check_frame_size(frame_size)
        if task.queue:
            raise EnvOptionError("queue: pixel frames do not draw queued objects; use obs_type='vector'")
        if task.show_trial_right:
            raise EnvOptionError("show_trial_right: pixel frames do not show it; use obs_type='vector'")
        self.task, self.size = task, frame_size
        self.space = spaces.Box(0, 255, (frame_size, frame_size, 3), dtype=np.uint8)
        self.radius = max(3, frame_size // 10)
        self.center_y = frame_size // 2 - 2
        self.bar_height = max(3, frame_size // 10)
        self.bins_top = frame_size - max(8, frame_size // 5)
        self.backgrounds = np.stack([self._background(stage) for stage in range(task.stages)])
        self.sprites = [self._sprite(values, self.radius) for values in task.objects()]

    def paint(self, stage: int, object_index: int, x: float) -> np.ndarray:
        frame = self.backgrounds[stage].copy()
        mask, image = self.sprites[object_index]
        r, cx = self.radius, self.column(x)
        view = frame[self.center_y - r : self.center_y + r + 1, cx - r : cx + r + 1]
        np.copyto(view, image, where=mask[:, :, None])
        return frame

    def column(self, x: float) -> int:
        """The column of the sprite's center at ``x``. The whole sprite stays in the frame: 41
        grid positions over (size - 2r) columns, so every x on the 20 px grid has its own column."""
        r = self.radius
        return r + int(round(float(x) / WIDTH * (self.size - 1 - 2 * r)))

    # ---------------------------------------------------------------- prebuilt parts
    def _sprite(self, values: tuple[int, ...], radius: int) -> tuple[np.ndarray, np.ndarray]:
        attrs = dict(zip(self.task.attributes, values))
        mask = sprite_mask(attrs.get("shape", 0), radius, attrs.get("size"))
        return mask, sprite_image(attrs.get("color"), attrs.get("texture", 0), radius)

    def _background(self, stage: int) -> np.ndarray:
        size, task = self.size, self.task
        frame = np.full((size, size, 3), BACKGROUND, dtype=np.uint8)
        # the stage bar: one segment per stage, the current one lit
        edges = np.linspace(0, size, task.stages + 1).astype(int)
        for s in range(task.stages):
            frame[: self.bar_height, edges[s] : edges[s + 1] - 1] = BAR_ON if s == stage else BAR_OFF
        # the conveyor under the object
        belt = self.center_y + self.radius + 2
        frame[belt : belt + 2] = BIN_EDGE
        # the bins of this stage, each with an icon of its value
        frame[self.bins_top :] = BIN_FLOOR
        bin_edges = np.linspace(0, size, task.n_bins + 1).astype(int)
        attribute = task.attributes[stage]
        icon_r = max(2, min((bin_edges[1] - bin_edges[0]) // 2 - 2, (size - self.bins_top) // 2 - 1))
        icon_y = (self.bins_top + size) // 2
        for b in range(task.n_bins):
            frame[self.bins_top :, bin_edges[b]] = BIN_EDGE
            values = tuple(b if a == attribute else 0 for a in task.attributes)
            mask, image = self._icon(attribute, values, icon_r)
            cx = (bin_edges[b] + bin_edges[b + 1]) // 2
            view = frame[icon_y - icon_r : icon_y + icon_r + 1, cx - icon_r : cx + icon_r + 1]
            np.copyto(view, image, where=mask[:, :, None])
        return frame

    def _icon(self, attribute: str, values: tuple[int, ...], radius: int) -> tuple[np.ndarray, np.ndarray]:
        """A bin's icon: its value drawn alone (a gray shape, a color swatch, a size, a texture)."""
        value = values[self.task.attributes.index(attribute)]
        side = 2 * radius + 1
        if attribute == "color":
            return np.ones((side, side), dtype=bool), np.broadcast_to(PALETTE[value], (side, side, 3)).copy()
        # drawn as the sprites are: sizes at their extents, textures centered
        mask = sprite_mask(value if attribute == "shape" else 2, radius, value if attribute == "size" else None)
        full = centered_texture(value if attribute == "texture" else 0, radius)
        image = np.where(full[:, :, None], GRAY, np.uint8(215)).astype(np.uint8)
        return mask, image
