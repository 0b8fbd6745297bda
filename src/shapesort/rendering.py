"""Pygame drawing for :class:`shapesort.env.ShapeSortEnv`.

Imported only when a frame is drawn. ``rgb_array`` frames are drawn on an off-screen
surface and never touch the display, so they work headless; only ``human`` mode opens a
window (user-expectations.md: openai/gym #2924, #1409).
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import pygame  # noqa: E402

from shapesort.errors import DisplayUnavailable  # noqa: E402
from shapesort.spec import BIN_WIDTH, COLORS, HEIGHT, SHAPES, WIDTH, bin_index  # noqa: E402

RGB = {"red": (220, 50, 47), "green": (60, 170, 60), "blue": (38, 110, 210), "yellow": (235, 190, 20)}
BACKGROUND = (245, 245, 240)
HUD_BG = (40, 44, 52)
HUD_FG = (235, 235, 235)
BELT = (90, 90, 90)
BELT_IDLE = (190, 190, 190)
BIN_EDGE = (60, 60, 60)
LABEL = (30, 30, 30)
GOOD = (40, 160, 70)
BAD = (200, 40, 40)

HUD_HEIGHT = 50
# (belt top y, bin top y) for stage 0 (shapes) and stage 1 (colors).
BELT_Y = (150, 390)
BIN_TOP = (185, 425)
BIN_HEIGHT = 110
OBJECT_RADIUS = 22
DROP_FRAMES = 8  # frames of the falling-object animation in human mode


def _draw_shape(surface: Any, shape: int, center: tuple[int, int], radius: int, color: tuple[int, int, int]) -> None:
    cx, cy = center
    r = radius
    name = SHAPES[shape]
    if name == "circle":
        pygame.draw.circle(surface, color, center, r)
    elif name == "triangle":
        pygame.draw.polygon(surface, color, [(cx, cy - r), (cx - r, cy + r), (cx + r, cy + r)])
    elif name == "square":
        pygame.draw.rect(surface, color, pygame.Rect(cx - r, cy - r, 2 * r, 2 * r))
    else:  # cross
        w = max(2, r * 2 // 3)
        pygame.draw.rect(surface, color, pygame.Rect(cx - r, cy - w // 2, 2 * r, w))
        pygame.draw.rect(surface, color, pygame.Rect(cx - w // 2, cy - r, w, 2 * r))


_NO_DISPLAY_MESSAGE = (
    "no display found for render_mode='human': use --render rgb_array (or none), "
    "or run under a virtual display such as xvfb-run"
)


class Renderer:
    """Draws the scenes that ``ShapeSortEnv._scene()`` describes; owns the window in human mode."""

    def __init__(self, *, human: bool, fps: int):
        pygame.font.init()
        self.human = human
        self.fps = fps
        self.window: Any = None
        self.clock: Any = None
        if human:
            self._open_window()
        self.canvas = pygame.Surface((WIDTH, HEIGHT))
        self.font = pygame.font.Font(None, 28)
        self.small_font = pygame.font.Font(None, 24)
        self._text_cache: dict[tuple[str, int, tuple], Any] = {}
        self.background = self._draw_background()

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
            self.window = pygame.display.set_mode((WIDTH, HEIGHT))
        except pygame.error as err:
            raise DisplayUnavailable(
                f"cannot open a window for render_mode='human' ({err}): use --render "
                "rgb_array (or none), or run under a virtual display such as xvfb-run"
            ) from None
        pygame.display.set_caption("shapesort")
        self.clock = pygame.time.Clock()

    # ---------------------------------------------------------------- static parts
    def _text(self, text: str, color: tuple[int, int, int] = LABEL, small: bool = False) -> Any:
        key = (text, small, color)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 512:  # HUD strings change; keep the cache bounded
                self._text_cache.clear()
            surf = (self.small_font if small else self.font).render(text, True, color)
            self._text_cache[key] = surf
        return surf

    def _bin_rect(self, stage: int, index: int) -> pygame.Rect:
        return pygame.Rect(index * BIN_WIDTH + 8, BIN_TOP[stage], BIN_WIDTH - 16, BIN_HEIGHT)

    def _draw_background(self) -> Any:
        bg = pygame.Surface((WIDTH, HEIGHT))
        bg.fill(BACKGROUND)
        for stage, names in ((0, SHAPES), (1, COLORS)):
            title = "stage 0: shape bins" if stage == 0 else "stage 1: color bins"
            bg.blit(self._text(title, small=True), (10, BELT_Y[stage] - 75))
            for i, name in enumerate(names):
                rect = self._bin_rect(stage, i)
                if stage == 0:
                    pygame.draw.rect(bg, (225, 225, 225), rect)
                    _draw_shape(bg, i, (rect.centerx, rect.top + 45), 20, (120, 120, 120))
                else:
                    shade = tuple(int(c * 0.45 + 255 * 0.55) for c in RGB[name])
                    pygame.draw.rect(bg, shade, rect)
                    pygame.draw.rect(bg, RGB[name], rect.inflate(-60, -60).move(0, -12))
                pygame.draw.rect(bg, BIN_EDGE, rect, 2)
                label = self._text(name, small=True)
                bg.blit(label, label.get_rect(center=(rect.centerx, rect.bottom - 16)))
        return bg

    # ---------------------------------------------------------------- scene
    def _draw_scene(self, scene: dict[str, Any], *, hide_object: bool = False) -> None:
        c = self.canvas
        c.blit(self.background, (0, 0))
        active = scene["stage"]
        for stage in (0, 1):
            color = BELT if stage == active else BELT_IDLE
            pygame.draw.rect(c, color, pygame.Rect(0, BELT_Y[stage], WIDTH, 12))
        if not scene["finished"]:
            under = bin_index(scene["x"])
            pygame.draw.rect(c, (250, 160, 0), self._bin_rect(active, under), 4)
            if not hide_object:
                self._draw_object(scene["shape"], scene["color"], scene["x"], BELT_Y[active] - OBJECT_RADIUS - 2)
        self._draw_hud(scene)

    def _draw_object(self, shape: int, color: int, x: int, y: float) -> None:
        cx = min(max(int(x), OBJECT_RADIUS), WIDTH - OBJECT_RADIUS)  # keep it on screen at the walls
        _draw_shape(self.canvas, shape, (cx, int(y)), OBJECT_RADIUS, RGB[COLORS[color]])
        _draw_shape(self.canvas, shape, (cx, int(y)), 4, (255, 255, 255))

    def _draw_hud(self, scene: dict[str, Any]) -> None:
        c = self.canvas
        pygame.draw.rect(c, HUD_BG, pygame.Rect(0, 0, WIDTH, HUD_HEIGHT))
        stage = "shape" if scene["stage"] == 0 else "color"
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
        """A ``(600, 800, 3)`` uint8 RGB frame of the scene."""
        self._draw_scene(scene)
        data = pygame.image.tobytes(self.canvas, "RGB")
        return np.frombuffer(data, dtype=np.uint8).reshape(HEIGHT, WIDTH, 3).copy()

    def show(self, scene: dict[str, Any], drop: dict[str, Any] | None = None) -> bool:
        """Draw the scene in the window (animating a drop first); False once it is closed."""
        if drop is not None:
            start = BELT_Y[drop["stage"]] - OBJECT_RADIUS - 2
            end = self._bin_rect(drop["stage"], drop["bin"]).centery
            before = dict(scene, stage=drop["stage"], finished=False)
            for k in range(1, DROP_FRAMES + 1):
                self._draw_scene(before, hide_object=True)
                y = start + (end - start) * k / DROP_FRAMES
                self._draw_object(drop["shape"], drop["color"], drop["x"], y)
                if k == DROP_FRAMES:
                    rect = self._bin_rect(drop["stage"], drop["bin"])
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
        self.window.blit(self.canvas, (0, 0))
        pygame.display.flip()
        self.clock.tick(self.fps)
        return True

    def close(self) -> None:
        if self.window is not None:
            pygame.display.quit()  # closes the window for real (Gymnasium PR #1297)
            self.window = None
