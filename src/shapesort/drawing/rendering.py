"""Pygame drawing for :class:`shapesort.env.ShapeSortEnv`, for every variant of the family.

Imported only when a frame is drawn. ``rgb_array`` frames are drawn on an off-screen
surface and never touch the display, so they work headless; only ``human`` mode opens a
window (user-expectations.md: openai/gym #2924, #1409).

One belt and one row of bins per stage, 240 px apart: v0's two stages give the 600 px canvas,
each further stage adds 240 px. Objects look as :mod:`shapesort.drawing.pixels` draws them (the same
six shapes, palette, size scales and texture patterns), at the scale of the scene.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import pygame  # noqa: E402

from shapesort.drawing.pixels import PALETTE, SIZE_SCALE, texture_pattern  # noqa: E402
from shapesort.errors import DisplayUnavailable  # noqa: E402
from shapesort.rules.spec import ATTRIBUTE_VALUES, HEIGHT, WIDTH  # noqa: E402
from shapesort.rules.task import SortTask  # noqa: E402

Color = tuple[int, int, int]
RGB: dict[str, Color] = {
    name: (int(r), int(g), int(b)) for name, (r, g, b) in zip(ATTRIBUTE_VALUES["color"], PALETTE.tolist())
}
NO_COLOR = (110, 110, 110)  # the object of a task that does not sort by color
BACKGROUND = (245, 245, 240)
HUD_BG = (40, 44, 52)
HUD_FG = (235, 235, 235)
BELT = (90, 90, 90)
BELT_IDLE = (190, 190, 190)
BELT_OFF = (222, 222, 218)
BIN_EDGE = (60, 60, 60)
BIN_FLOOR = (225, 225, 225)
ICON = (120, 120, 120)
LABEL = (30, 30, 30)
OFF_TEXT = (150, 150, 150)
HIGHLIGHT = (250, 160, 0)
GOOD = (40, 160, 70)
BAD = (200, 40, 40)

HUD_HEIGHT = 50
#: Stage k's belt top is at ``BELT_Y0 + k * STAGE_PITCH``, its bins' top ``BIN_OFFSET`` below.
BELT_Y0 = 150
STAGE_PITCH = 240
BIN_OFFSET = 35
BIN_HEIGHT = 110
#: Below the last row of bins: 600 px in all for v0's two stages.
BOTTOM_MARGIN = 65
OBJECT_RADIUS = 22
SIZED_RADIUS = 26  # a "huge" object's radius; smaller sizes scale it as the pixel frames do
QUEUE_RADIUS = 12
DROP_FRAMES = 8  # frames of the falling-object animation in human mode
TEXTURE_CELL = 2  # screen pixels per texel of pixels.texture_pattern


def canvas_height(stages: int) -> int:
    """The frame height for ``stages`` stages: 600 for 2, 840 for 3, 1080 for 4."""
    return BELT_Y0 + (stages - 1) * STAGE_PITCH + BIN_OFFSET + BIN_HEIGHT + BOTTOM_MARGIN


def _draw_shape(surface: Any, shape: int, center: tuple[int, int], radius: int, color: Color) -> None:
    cx, cy = center
    r = radius
    if shape == 0:  # circle
        pygame.draw.circle(surface, color, center, r)
    elif shape == 1:  # triangle
        pygame.draw.polygon(surface, color, [(cx, cy - r), (cx - r, cy + r), (cx + r, cy + r)])
    elif shape == 2:  # square
        pygame.draw.rect(surface, color, pygame.Rect(cx - r, cy - r, 2 * r, 2 * r))
    elif shape == 3:  # cross
        w = max(2, r * 2 // 3)
        pygame.draw.rect(surface, color, pygame.Rect(cx - r, cy - w // 2, 2 * r, w))
        pygame.draw.rect(surface, color, pygame.Rect(cx - w // 2, cy - r, w, 2 * r))
    elif shape == 4:  # diamond: |x| + |y| <= r
        pygame.draw.polygon(surface, color, [(cx, cy - r), (cx + r, cy), (cx, cy + r), (cx - r, cy)])
    else:  # ring: the annulus between 0.55 r and r, as in the pixel frames
        pygame.draw.circle(surface, color, center, r, width=max(2, r - int(0.55 * r)))


def _tint(color: Color) -> Color:
    """The light tint of ``color`` that a textured object shows between its marks."""
    r, g, b = (int(c * 0.35 + 255 * 0.65) for c in color)
    return (r, g, b)


def _draw_texture(
    surface: Any, shape: int, center: tuple[int, int], radius: int, colors: tuple[Color, Color], texture: int
) -> None:
    """``shape`` filled with ``texture`` (1 striped, 2 dotted, 3 checkered): the pattern's marks
    in ``colors[0]``, the rest in ``colors[1]``."""
    side = 2 * radius + 1
    outline = pygame.Surface((side, side), pygame.SRCALPHA)
    _draw_shape(outline, shape, (radius, radius), radius, (255, 255, 255))
    cells = -(-side // TEXTURE_CELL)
    marks = texture_pattern(texture, cells).repeat(TEXTURE_CELL, 0).repeat(TEXTURE_CELL, 1)[:side, :side]
    image = np.where(marks[:, :, None], np.array(colors[0]), np.array(colors[1])).astype(np.uint8)
    alpha = pygame.surfarray.array_alpha(outline).T  # surfarray is indexed [x, y]
    sprite = pygame.image.frombuffer(np.dstack([image, alpha]).tobytes(), (side, side), "RGBA")
    surface.blit(sprite, (center[0] - radius, center[1] - radius))


#: Said to callers of the API and of every command alike: train and play have no rgb_array mode,
#: so it names no flag.
_NO_DISPLAY_MESSAGE = (
    "no display found for render_mode='human': run under a virtual display such as xvfb-run, or render without a window"
)


class Renderer:
    """Draws the scenes that :func:`shapesort.drawing.scene.describe_scene` describes; owns the window
    in human mode."""

    def __init__(self, task: SortTask, *, human: bool, fps: int):
        pygame.font.init()
        self.task = task
        self.human = human
        self.fps = fps
        self.height = canvas_height(task.stages)
        self.window: Any = None
        self.clock: Any = None
        if human:
            self._open_window()
        self.canvas = pygame.Surface((WIDTH, self.height))
        self.font = pygame.font.Font(None, 28)
        self.small_font = pygame.font.Font(None, 24)
        self._text_cache: dict[tuple[str, int, tuple], Any] = {}
        self._backgrounds: dict[int, Any] = {}  # by level: the stages past it greyed out
        self.background = self._background(task.stages)

    def _open_window(self) -> None:
        requested = os.environ.get("SDL_VIDEODRIVER", "")
        no_display = _NO_DISPLAY_MESSAGE
        # On Linux with neither X11 nor Wayland announced there is nothing to open; say so
        # before SDL probes its drivers and prints its own noise to stderr.
        if (
            sys.platform.startswith("linux")
            and not requested
            and not os.environ.get("DISPLAY")
            and not os.environ.get("WAYLAND_DISPLAY")
        ):
            raise DisplayUnavailable(no_display)
        try:
            pygame.display.init()
            driver = pygame.display.get_driver()
            # SDL silently falls back to an invisible off-screen driver when there is no
            # display. Refuse that unless the user asked for it (the tests do).
            if driver in ("offscreen", "dummy") and requested not in ("offscreen", "dummy"):
                pygame.display.quit()
                raise DisplayUnavailable(no_display)
            self.window = pygame.display.set_mode(self._window_size())
        except pygame.error as err:
            raise DisplayUnavailable(
                f"cannot open a window for render_mode='human' ({err}): run under a virtual "
                "display such as xvfb-run, or render without a window"
            ) from None
        pygame.display.set_caption("shapesort")
        self.clock = pygame.time.Clock()

    def _window_size(self) -> tuple[int, int]:
        """The canvas's size, scaled down (to no less than v0's 600 px) when a 3- or 4-stage
        canvas is taller than the desktop."""
        desktop = max((h for _, h in pygame.display.get_desktop_sizes()), default=0)
        if self.height <= HEIGHT or desktop <= 0:
            return WIDTH, self.height
        scale = max(HEIGHT, min(self.height, desktop - 80)) / self.height
        return round(WIDTH * scale), round(self.height * scale)

    # ---------------------------------------------------------------- geometry
    def _belt_y(self, stage: int) -> int:
        return BELT_Y0 + stage * STAGE_PITCH

    def _bin_rect(self, stage: int, index: int) -> pygame.Rect:
        n = self.task.n_bins
        left, right = WIDTH * index // n, WIDTH * (index + 1) // n
        return pygame.Rect(left + 8, self._belt_y(stage) + BIN_OFFSET, right - left - 16, BIN_HEIGHT)

    def _radius(self, attrs: dict[str, int], base: int = OBJECT_RADIUS) -> int:
        if "size" not in attrs:
            return base
        return max(4, round(base * SIZED_RADIUS / OBJECT_RADIUS * SIZE_SCALE[attrs["size"]]))

    # ---------------------------------------------------------------- static parts
    def _text(self, text: str, color: Color = LABEL, small: bool = False) -> Any:
        key = (text, small, color)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 512:  # HUD strings change; keep the cache bounded
                self._text_cache.clear()
            surf = (self.small_font if small else self.font).render(text, True, color)
            self._text_cache[key] = surf
        return surf

    def _background(self, level: int) -> Any:
        """The bins of every stage, those of the stages ``>= level`` greyed out (cached)."""
        bg = self._backgrounds.get(level)
        if bg is None:
            bg = self._backgrounds[level] = self._draw_background(level)
        return bg

    def _draw_background(self, level: int) -> Any:
        bg = pygame.Surface((WIDTH, self.height))
        bg.fill(BACKGROUND)
        for stage, attribute in enumerate(self.task.attributes):
            title = f"stage {stage}: {attribute} bins"
            bg.blit(self._text(title, small=True), (10, self._belt_y(stage) - 75))
            for i, name in enumerate(self.task.values[attribute]):
                rect = self._bin_rect(stage, i)
                self._draw_bin_icon(bg, attribute, i, rect)
                pygame.draw.rect(bg, BIN_EDGE, rect, 2)
                label = self._text(name, small=True)
                bg.blit(label, label.get_rect(center=(rect.centerx, rect.bottom - 16)))
            if stage >= level:  # not played at this level: washed out and marked off
                top = self._belt_y(stage) - 80
                veil = pygame.Surface((WIDTH, BIN_OFFSET + BIN_HEIGHT + 90), pygame.SRCALPHA)
                veil.fill((*BACKGROUND, 190))
                bg.blit(veil, (0, top))
                note = self._text(f"off: not played at level {level}", OFF_TEXT, small=True)
                bg.blit(note, (WIDTH - note.get_width() - 10, self._belt_y(stage) - 75))
        return bg

    def _draw_bin_icon(self, bg: Any, attribute: str, value: int, rect: pygame.Rect) -> None:
        center = (rect.centerx, rect.top + 45)
        if attribute == "color":
            name = self.task.values["color"][value]
            shade = tuple(int(c * 0.45 + 255 * 0.55) for c in RGB[name])
            pygame.draw.rect(bg, shade, rect)
            pygame.draw.rect(bg, RGB[name], rect.inflate(-60, -60).move(0, -12))
            return
        pygame.draw.rect(bg, BIN_FLOOR, rect)
        if attribute == "shape":
            _draw_shape(bg, value, center, 20, ICON)
        elif attribute == "size":
            _draw_shape(bg, 0, center, self._radius({"size": value}), ICON)
        else:  # texture: a square swatch of the pattern
            swatch = pygame.Rect(0, 0, 45, 45)
            swatch.center = center
            if value:
                _draw_texture(bg, 2, center, 22, (ICON, (250, 250, 250)), value)
            else:
                pygame.draw.rect(bg, ICON, swatch)
            pygame.draw.rect(bg, ICON, swatch, 1)

    # ---------------------------------------------------------------- scene
    def _draw_scene(self, scene: dict[str, Any], *, hide_object: bool = False) -> None:
        c = self.canvas
        level = scene.get("level", self.task.stages)
        c.blit(self._background(level), (0, 0))
        active = scene["stage"]
        for stage in range(self.task.stages):
            color = BELT if stage == active else BELT_IDLE if stage < level else BELT_OFF
            pygame.draw.rect(c, color, pygame.Rect(0, self._belt_y(stage), WIDTH, 12))
        if not scene["finished"]:
            under = self.task.bin_index(scene["x"])
            pygame.draw.rect(c, HIGHLIGHT, self._bin_rect(active, under), 4)
            if not hide_object:
                self._draw_object(scene["values"], scene["x"], self._resting_y(active, scene["values"]))
        if self.task.queue:
            self._draw_queue(scene.get("queue", []))
        self._draw_hud(scene)

    def _attrs(self, values: list[int]) -> dict[str, int]:
        return dict(zip(self.task.attributes, values))

    def _resting_y(self, stage: int, values: list[int]) -> int:
        """The object's center when it sits on stage ``stage``'s belt."""
        return self._belt_y(stage) - self._radius(self._attrs(values)) - 2

    def _draw_object(self, values: list[int], x: float, y: float, base: int = OBJECT_RADIUS) -> None:
        attrs = self._attrs(values)
        r = self._radius(attrs, base)
        cx = min(max(int(round(x)), r), WIDTH - r)  # keep it on screen at the walls
        center = (cx, int(y))
        shape = attrs.get("shape", 0)
        color = RGB[ATTRIBUTE_VALUES["color"][attrs["color"]]] if "color" in attrs else NO_COLOR
        if attrs.get("texture", 0):
            _draw_texture(self.canvas, shape, center, r, (color, _tint(color)), attrs["texture"])
        else:
            _draw_shape(self.canvas, shape, center, r, color)
        _draw_shape(self.canvas, shape, center, max(2, 4 * base // OBJECT_RADIUS), (255, 255, 255))

    def _draw_queue(self, queue: list[list[int]]) -> None:
        """The upcoming objects, next first, in a panel at the top right."""
        slot = 2 * QUEUE_RADIUS + 10
        label = self._text("next", small=True)
        width = 16 + label.get_width() + slot * self.task.queue
        panel = pygame.Rect(WIDTH - width - 8, HUD_HEIGHT + 6, width, 2 * QUEUE_RADIUS + 14)
        pygame.draw.rect(self.canvas, (232, 232, 226), panel)
        pygame.draw.rect(self.canvas, BIN_EDGE, panel, 1)
        self.canvas.blit(label, label.get_rect(midleft=(panel.left + 8, panel.centery)))
        for k, values in enumerate(queue[: self.task.queue]):
            x = panel.left + 12 + label.get_width() + slot * k + slot // 2
            self._draw_object(values, x, panel.centery, base=QUEUE_RADIUS)

    def _draw_hud(self, scene: dict[str, Any]) -> None:
        c = self.canvas
        pygame.draw.rect(c, HUD_BG, pygame.Rect(0, 0, WIDTH, HUD_HEIGHT))
        stage = self.task.attributes[min(scene["stage"], self.task.stages - 1)]
        acc = "-" if scene["accuracy"] is None else f"{100 * scene['accuracy']:.0f}%"
        parts = [
            "finished" if scene["finished"] else f"stage {scene['stage']}: {stage}",
            f"trial {scene['trial'] + 1}/{scene['max_trials']}",
            f"score {scene['score']:+.0f}",
            f"accuracy {acc}",
        ]
        for i, part in enumerate(parts):
            c.blit(self._text(part, HUD_FG), (15 + i * 200, 15))

    # ---------------------------------------------------------------- outputs
    def frame(self, scene: dict[str, Any]) -> np.ndarray:
        """An ``(H, 800, 3)`` uint8 RGB frame of the scene; ``H = canvas_height(stages)``."""
        self._draw_scene(scene)
        data = pygame.image.tobytes(self.canvas, "RGB")
        return np.frombuffer(data, dtype=np.uint8).reshape(self.height, WIDTH, 3).copy()

    def show(self, scene: dict[str, Any], drop: dict[str, Any] | None = None) -> bool:
        """Draw the scene in the window (animating a drop first); False once it is closed."""
        if drop is not None:
            start = self._resting_y(drop["stage"], drop["values"])
            rect = self._bin_rect(drop["stage"], drop["bin"])
            before = dict(scene, stage=drop["stage"], finished=False)
            for k in range(1, DROP_FRAMES + 1):
                self._draw_scene(before, hide_object=True)
                y = start + (rect.centery - start) * k / DROP_FRAMES
                self._draw_object(drop["values"], drop["x"], y)
                if k == DROP_FRAMES:
                    pygame.draw.rect(self.canvas, GOOD if drop["correct"] else BAD, rect, 6)
                if not self._present():
                    return False
        self._draw_scene(scene)
        return self._present()

    def _present(self) -> bool:
        # Drain QUIT every frame so the window stays responsive (openai/gym #2684); other
        # events (keys) stay queued for shapesort-play.
        pygame.event.pump()
        if pygame.event.get(pygame.QUIT):
            self.close()
            return False
        size = self.window.get_size()
        shown = self.canvas if size == self.canvas.get_size() else pygame.transform.smoothscale(self.canvas, size)
        self.window.blit(shown, (0, 0))
        pygame.display.flip()
        self.clock.tick(self.fps)
        return True

    def close(self) -> None:
        if self.window is not None:
            pygame.display.quit()  # closes the window for real (Gymnasium PR #1297)
            self.window = None
