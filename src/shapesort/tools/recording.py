"""Recording the greedy agent to a GIF or an MP4, from rgb_array frames (``shapesort-eval --record``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from shapesort.errors import CheckpointError, RecordingError
from shapesort.files.atomic import atomic_write


def check_recording(path: Path) -> None:
    """Fail before any work when ``path`` cannot be written or its writer is missing."""
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise RecordingError(f"--record {path}: the file must end in .gif or .mp4")
    try:
        import imageio  # noqa: F401
    except ImportError:
        raise RecordingError(
            "--record needs imageio: pip install imageio (from a clone: pip install -e '.[video]')"
        ) from None
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise RecordingError(
                "--record .mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg (or record a .gif)"
            ) from None
    if not path.parent.exists():
        raise RecordingError(f"--record {path}: the folder {path.parent} does not exist")
    if not path.parent.is_dir():
        raise RecordingError(f"--record {path}: {path.parent} is not a folder")
    if path.is_dir():
        raise RecordingError(f"--record {path}: is a folder; name the file to write")


def shrunk(frame: np.ndarray, scale: float = 0.5) -> np.ndarray:
    """``frame`` downscaled by ``scale``, as the recording keeps it: each frame is shrunk as it
    comes, so an evaluation holds a quarter of its full-size frames (1.4 MB each at 800x600)."""
    from PIL import Image

    if scale == 1:
        return frame
    size = (int(frame.shape[1] * scale), int(frame.shape[0] * scale))
    return np.asarray(Image.fromarray(frame).resize(size, Image.Resampling.LANCZOS))


def write_video(frames: list[np.ndarray], path: Path, *, fps: int = 10, scale: float = 0.5) -> Path:
    """Write rgb frames to a GIF or MP4, downscaled by ``scale`` (1: as they are, already
    :func:`shrunk`), atomically."""
    import imageio.v3 as iio

    if scale != 1:
        frames = [shrunk(f, scale) for f in frames]
    path = Path(path)
    suffix = path.suffix.lower()
    video = np.stack(frames)

    def write(fh: Any) -> None:
        if suffix == ".gif":
            iio.imwrite(fh, video, extension=suffix, duration=int(1000 / fps), loop=0)
        else:
            iio.imwrite(fh, video, extension=suffix, fps=fps)

    try:
        atomic_write(path, write)
    except CheckpointError as err:
        raise RecordingError(str(err)) from None
    return path
