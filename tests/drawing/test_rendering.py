"""The pygame frames of every registered variant: sizes, and that what a scene holds shows; and
the numpy pixel observations: no two objects draw the same frame, at any frame size."""

import itertools
import os

import numpy as np
import pytest

import shapesort.drawing.rendering as rendering
from shapesort.drawing.pixels import BACKGROUND, MAX_FRAME, MIN_FRAME, PixelPainter
from shapesort.drawing.rendering import Renderer
from shapesort.drawing.scene import describe_scene
from shapesort.registration import ENV_IDS, make_env, shapesort_env
from shapesort.rules.spec import ATTRIBUTE_VALUES, DROP
from shapesort.rules.task import SortTask

#: The frame height by stage count: v0's 600 px, then 240 px more a stage.
HEIGHTS = {2: 600, 3: 840, 4: 1080}
TEXTURE = "shapesort/ShapeSortTexture-v0"


def random_action(env, rng):
    if "Continuous" in env.spec.id:
        return np.array([rng.uniform(-1, 1), 1.0 if rng.random() < 0.15 else -1.0], dtype=np.float32)
    return int(rng.choice(3, p=[0.425, 0.425, 0.15]))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_variant_draws_frames_of_its_height(env_id):
    env = make_env(env_id, render_mode="rgb_array", max_trials=2)
    inner = shapesort_env(env)
    height = HEIGHTS[inner.task.stages]
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    seen: dict[tuple, bytes] = {}
    for _ in range(60):
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.shape == (height, 800, 3)
        scene = describe_scene(inner)
        key = (scene["stage"], tuple(scene["values"]), round(float(scene["x"])), scene["finished"])
        seen.setdefault(key, frame.tobytes())
        _, _, terminated, truncated, _ = env.step(random_action(env, rng))
        if terminated or truncated:
            env.reset()
    env.close()
    # scenes with another object, stage or x give other frames
    assert len(seen) > 5
    assert len(set(seen.values())) == len(seen)


def test_more_stages_make_taller_frames():
    heights = {}
    for env_id in ("shapesort/ShapeSort-v0", "shapesort/ShapeSortSize-v0", TEXTURE):
        env = make_env(env_id, render_mode="rgb_array")
        env.reset(seed=0)
        heights[env_id] = env.render().shape[0]
        env.close()
    assert list(heights.values()) == [600, 840, 1080]
    assert rendering.canvas_height(2) == 600


def renderer_and_scene(env_id, **reset_options):
    env = make_env(env_id, render_mode="rgb_array")
    env.reset(seed=0, options=reset_options or None)
    inner = shapesort_env(env)
    scene = describe_scene(inner)
    renderer = Renderer(inner.task, human=False, fps=30)
    env.close()
    return renderer, scene


def test_each_attribute_of_the_object_shows():
    renderer, scene = renderer_and_scene(TEXTURE, shape=0, color=0, size=0, texture=0)
    base = renderer.frame(scene)
    for stage in range(4):
        for value in range(1, 4):
            values = list(scene["values"])
            values[stage] = value
            other = renderer.frame(dict(scene, values=values))
            assert other.shape == base.shape
            changed = np.argwhere((other != base).any(axis=2))
            # only around the object, on stage 0's belt (the object sits on it whatever its size)
            assert len(changed) > 20, (stage, value)
            assert changed[:, 0].max() < 160 and changed[:, 0].min() > 50


@pytest.mark.parametrize("env_id", [TEXTURE, "shapesort/ShapeSort6-v0"])
def test_each_bin_has_its_own_icon(env_id):
    renderer, scene = renderer_and_scene(env_id)
    frame = renderer.frame(dict(scene, finished=True))  # no object, no highlight
    task = renderer.task
    for stage in range(task.stages):
        top = 150 + 240 * stage + 35
        centers = [(800 * i // task.n_bins + 800 * (i + 1) // task.n_bins) // 2 for i in range(task.n_bins)]
        # above the label: the icon alone
        icons = [frame[top + 10 : top + 80, c - 45 : c + 45] for c in centers]
        assert all((icon != icon[0, 0]).any() for icon in icons), stage  # something drawn
        for i in range(task.n_bins):
            for j in range(i):
                assert not np.array_equal(icons[i], icons[j]), (stage, i, j)


def test_an_object_without_color_is_gray():
    env = make_env("shapesort/ShapeSort-v0", render_mode="rgb_array", attributes=("shape", "size"))
    env.reset(seed=0, options={"shape": "square", "size": "huge"})
    frame = env.render()
    env.close()
    assert frame.shape == (600, 800, 3)
    # the huge square's body, left of the white center mark, over x = 400
    assert tuple(frame[150 - 26 - 2, 400 - 12]) == rendering.NO_COLOR


def test_float_x_is_rounded_for_drawing():
    renderer, scene = renderer_and_scene("shapesort/ShapeSortContinuous-v0")
    at = {x: renderer.frame(dict(scene, x=x)) for x in (400.0, 400.3, 400.6, 401.0)}
    assert np.array_equal(at[400.0], at[400.3]) and np.array_equal(at[400.6], at[401.0])
    assert not np.array_equal(at[400.0], at[401.0])


def test_the_queue_shows_the_upcoming_objects():
    renderer, scene = renderer_and_scene("shapesort/ShapeSortQueue-v0")
    assert len(scene["queue"]) == 2
    base = renderer.frame(dict(scene, queue=[[0, 0], [0, 0]]))
    other = renderer.frame(dict(scene, queue=[[1, 2], [0, 0]]))
    empty = renderer.frame(dict(scene, queue=[]))
    for frame in (other, empty):
        changed = np.argwhere((frame != base).any(axis=2))
        assert len(changed) > 20
        # in the "next" panel at the top right, under the HUD
        assert changed[:, 0].min() >= 50 and changed[:, 0].max() < 100 and changed[:, 1].min() > 600
    # v0 has no queue panel: the same scene without a queue draws nothing there
    v0, v0_scene = renderer_and_scene("shapesort/ShapeSort-v0")
    panel = v0.frame(v0_scene)[56:94, 700:790]
    assert (panel == rendering.BACKGROUND).all()


def washed_out(pixels):
    """The mean distance of ``pixels`` from the background color."""
    return np.abs(pixels.astype(int) - rendering.BACKGROUND).mean()


def test_stages_past_the_level_are_greyed_out():
    full_renderer, full = renderer_and_scene("shapesort/ShapeSortSize-v0", level=3, shape=1, color=2, size=0)
    _, short = renderer_and_scene("shapesort/ShapeSortSize-v0", level=1, shape=1, color=2, size=0)
    assert short["level"] == 1 and full["level"] == 3
    a, b = full_renderer.frame(full), full_renderer.frame(short)
    assert np.array_equal(a[:300], b[:300])  # HUD and stage 0 alike
    for stage in (1, 2):  # the bins of stages 1 and 2 washed out towards the background
        rows = slice(185 + 240 * stage, 295 + 240 * stage)
        assert not np.array_equal(a[rows], b[rows])
        assert washed_out(b[rows]) < washed_out(a[rows]) / 2


@pytest.mark.parametrize("env_id", ["shapesort/ShapeSortQueue-v0", "shapesort/ShapeSort6-v0", TEXTURE])
def test_human_mode_draws_every_variant_headless(env_id, monkeypatch):
    import pygame

    assert os.environ.get("SDL_VIDEODRIVER") == "dummy"  # conftest; the renderer refuses dummy otherwise
    monkeypatch.setattr(rendering, "DROP_FRAMES", 2)
    env = make_env(env_id, render_mode="human", max_trials=2)
    inner = shapesort_env(env)
    inner.metadata = {**inner.metadata, "render_fps": 1000}
    env.reset(seed=0)
    window = pygame.display.get_surface()
    assert window is not None and not inner.window_closed
    width, height = window.get_size()
    # a 4-stage canvas is scaled to fit the dummy driver's 768 px desktop, never below 600 px
    canvas = HEIGHTS[inner.task.stages]
    assert 600 <= height <= canvas and abs(width / height - 800 / canvas) < 0.01
    action = np.array([0.0, 1.0], dtype=np.float32) if "Continuous" in env_id else DROP
    env.step(action)  # the drop animation
    env.step(action)
    assert not inner.window_closed
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    env.step(0)
    assert inner.window_closed
    env.close()


def test_rgb_frames_do_not_open_a_window():
    import pygame

    pygame.display.quit()
    renderer = Renderer(SortTask(("shape", "color", "size", "texture"), queue=4), human=False, fps=30)
    scene = {
        "stage": 3, "level": 4, "trial": 0, "max_trials": 5, "values": [1, 3, 1, 2],
        "queue": [[0, 1, 2, 3], [1, 1, 1, 1], [2, 2, 2, 0], [3, 0, 0, 1]],
        "x": 799.6, "score": 0.0, "accuracy": None, "finished": False,
    }  # fmt: skip
    frame = renderer.frame(scene)
    assert frame.shape == (1080, 800, 3) and pygame.display.get_surface() is None
    finished = renderer.frame(dict(scene, finished=True))
    assert not np.array_equal(frame, finished)


# ---------------------------------------------------------------- the pixel observations
#: Every combination of the four attributes, each in sort order (the order does not change a
#: sprite, only which stage comes first), with every n_bins that each accepts.
ATTRIBUTE_SETS = [s for k in range(1, 5) for s in itertools.combinations(ATTRIBUTE_VALUES, k)]


@pytest.mark.parametrize("attributes", ATTRIBUTE_SETS, ids="+".join)
def test_no_two_objects_draw_the_same_pixel_frame_at_any_frame_size(attributes):
    """At one (stage, x), two objects' frames differ only where their sprites are pasted: paint()
    copies the stage's background and pastes the object's sprite in a (2 r + 1)-square at x's
    column. So, at every frame size from 64 to 256, every n_bins and every stage: the rows the
    sprites are pasted on are bare background at every column, paint() is that background with
    the sprite pasted at x's column, and the sprites pasted on bare background are pairwise
    distinct. Painting all 41 x of every object at every size instead takes minutes (the frames
    of the 4-attribute set alone are 8 GB at 256 px); test_env_family paints them at 64 and 72."""
    for n_bins in range(2, min(len(ATTRIBUTE_VALUES[a]) for a in attributes) + 1):
        task = SortTask(attributes, n_bins)
        for size in range(MIN_FRAME, MAX_FRAME + 1):
            painter = PixelPainter(task, size)
            r, side = painter.radius, 2 * painter.radius + 1
            top = painter.center_y - r
            assert (painter.backgrounds[:, top : top + side] == BACKGROUND).all(), (n_bins, size)
            pasted = np.stack(
                [np.where(mask[:, :, None], image, np.uint8(BACKGROUND)) for mask, image in painter.sprites]
            )
            distinct = {sprite.tobytes() for sprite in pasted}
            assert len(distinct) == task.n_objects, (n_bins, size, task.n_objects - len(distinct))
            for stage in range(task.stages):  # one object and x a stage, varied with the size
                index, x = (size * 7 + stage) % task.n_objects, 20 * ((size + stage) % 41)
                frame, left = painter.paint(stage, index, x), painter.column(x) - r
                expected = painter.backgrounds[stage].copy()
                expected[top : top + side, left : left + side] = pasted[index]
                assert np.array_equal(frame, expected), (n_bins, size, stage, index, x)
