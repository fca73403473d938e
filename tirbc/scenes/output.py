"""What a scene leaves behind, written as the run goes and each file whole (temp file + rename):

<out>/config.json      the effective parameters and the derived lattice (before the first step)
<out>/series.csv       observables over time, rewritten whole every few seconds
<out>/frames/frame_NNNNN.png
<out>/<scene>.gif, <scene>.mp4   assembled from the PNGs at the end (also after a failure)
<out>/vtk/fluid_NNNNN.vtu, cells_NNNNN.vtu   with --vtk
<out>/summary.json     the result and how the run ended
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path

import numpy as np

from tirbc.io_utils import atomic_write_bytes, atomic_write_text


def _plain(value):
    """JSON-safe: numpy scalars and arrays to Python, non-finite floats to None, enums to
    values."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "value") and hasattr(type(value), "__members__"):
        return value.value
    return value


def write_json(path, data: dict) -> None:
    atomic_write_text(path, json.dumps(_plain(data), indent=2, sort_keys=False) + "\n")


class SeriesLog:
    """Rows of observables (dicts with the same keys) kept in memory and written whole to a CSV
    (temp file + rename) at most every ``interval_s`` seconds while rows come in, and by
    :meth:`flush` at the end."""

    def __init__(self, path, columns: tuple[str, ...], interval_s: float = 2.0):
        self.path = Path(path)
        self.columns = tuple(columns)
        self.rows: list[dict] = []
        self.interval_s = interval_s
        self._written = -math.inf

    def append(self, row: dict) -> None:
        missing = set(self.columns) - set(row)
        if missing:
            raise KeyError(f"row lacks columns {sorted(missing)}")
        self.rows.append({c: row[c] for c in self.columns})
        if time.monotonic() - self._written >= self.interval_s:
            self.flush()

    def flush(self) -> None:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow(
                [f"{v:.9g}" if isinstance(v, float) else v for v in (row[c] for c in self.columns)]
            )
        atomic_write_text(self.path, buffer.getvalue())
        self._written = time.monotonic()

    def column(self, name: str) -> np.ndarray:
        return np.array([row[name] for row in self.rows], dtype=float)

    def __len__(self) -> int:
        return len(self.rows)


def frame_path(folder: Path, index: int) -> Path:
    return Path(folder) / f"frame_{index:05d}.png"


def write_png(path, image: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG, whole."""
    import imageio.v3 as iio

    atomic_write_bytes(path, iio.imwrite("<bytes>", image, extension=".png"))


GIF_MAX_FRAMES = 200
"""The GIF shows at most this many frames, evenly spaced over the run (the MP4 shows every
frame); Pillow holds a GIF's frames until it writes the file."""


def assemble_animations(frames: list[Path], gif_path, mp4_path, fps: int):
    """Write an animated GIF and an H.264 MP4 of the PNG ``frames``, reading one frame at a time,
    so memory stays bounded however many frames there are: the MP4 is streamed to ffmpeg with
    every frame; the GIF keeps at most GIF_MAX_FRAMES of them, evenly spaced over the run, as
    one-byte-per-pixel palette images until it is written (each shown for the time of the frames
    it stands for).

    Returns ({"gif": written?, "mp4": written?}, {format: error text} for those that failed);
    one failing does not stop the other. The MP4 needs the ffmpeg binary of ``imageio-ffmpeg`` (a
    dependency of tirbc); frames are the same size, a multiple of 16 pixels (see the renderer), as
    H.264 players expect.
    """
    import imageio.v2 as imageio
    import imageio.v3 as iio
    from PIL import Image

    written = {"gif": False, "mp4": False}
    failures: dict[str, str] = {}
    if not frames:
        return written, failures
    gif_path, mp4_path = Path(gif_path), Path(mp4_path)

    picked = frames
    if len(frames) > GIF_MAX_FRAMES:
        picked = [frames[int(k)] for k in np.linspace(0, len(frames) - 1, GIF_MAX_FRAMES)]

    def palette_frames():
        for p in picked:
            with Image.open(p) as im:
                yield im.convert("RGB").quantize(colors=255, method=Image.Quantize.MEDIANCUT)

    gif_tmp = gif_path.with_name(f".{gif_path.stem}.tmp.gif")
    try:
        images = palette_frames()
        first = next(images)
        first.save(gif_tmp, format="GIF", save_all=True, append_images=images,
                   duration=int(round(1000.0 * len(frames) / (fps * len(picked)))), loop=0)  # fmt: skip
        gif_tmp.replace(gif_path)
        written["gif"] = True
    except Exception as err:
        failures["gif"] = f"{type(err).__name__}: {err}"
    finally:
        gif_tmp.unlink(missing_ok=True)
    tmp = mp4_path.with_name(f".{mp4_path.stem}.tmp.mp4")
    try:
        writer = imageio.get_writer(
            tmp, fps=fps, codec="libx264", quality=7, macro_block_size=16, ffmpeg_log_level="error"
        )
        try:
            for p in frames:
                writer.append_data(iio.imread(p))
        finally:
            writer.close()
        tmp.replace(mp4_path)
        written["mp4"] = True
    except Exception as err:
        failures["mp4"] = f"{type(err).__name__}: {err}"
    finally:
        tmp.unlink(missing_ok=True)
    return written, failures
