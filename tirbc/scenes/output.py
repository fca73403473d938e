"""What a scene leaves behind, written as the run goes and each file whole (temp file + rename):

<out>/config.json      the effective parameters and the derived lattice (before the first step)
<out>/series.csv       observables over time, rewritten whole every few seconds
<out>/frames/frame_NNNNN.png
<out>/<scene>.gif, <scene>.mp4   built frame by frame, each written whole at the end (also after a
                                 failure; from the PNGs when the frames are not all this run's)
<out>/vtk/fluid_NNNNN.vtu, cells_NNNNN.vtu   with --vtk, and fluid.pvd, cells.pvd (each frame's
                                 simulated time, for ParaView), rewritten after every frame
<out>/summary.json     the result, how the run ended and a unit for every key
<out>/run.log          warnings and errors of the run, the traceback of whatever broke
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


PNG_COMPRESSION = 1
"""zlib level of the frame files: half the time of the default (14 against 28 ms for an 800 x 528
frame), for files a third larger."""


def write_png(path, image: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG, whole."""
    import imageio.v3 as iio

    data = iio.imwrite("<bytes>", image, extension=".png", compress_level=PNG_COMPRESSION)
    atomic_write_bytes(path, data)


GIF_MAX_FRAMES = 200
"""The GIF shows at most this many frames, evenly spaced over the run (the MP4 shows every
frame); Pillow holds a GIF's frames until it writes the file."""


class AnimationWriter:
    """An animated GIF and an H.264 MP4 written frame by frame, each whole at :meth:`finish`.

    The MP4 is streamed to ffmpeg (a process of its own, which encodes while the caller goes on)
    into a temporary file; the GIF keeps each frame as a one-byte-per-pixel palette image until it
    is written. Either failing does not stop the other. The MP4 needs the ffmpeg binary of
    ``imageio-ffmpeg`` (a dependency of tirbc); frames are the same size, a multiple of 16 pixels
    (see the renderer), as H.264 players expect.

    Args:
        gif_path, mp4_path: the files to write.
        fps: frames per second of the MP4; ``frame_ms``: how long the GIF shows each of its frames
            (default 1000 / fps).
    """

    def __init__(self, gif_path, mp4_path, fps: int, frame_ms: int | None = None):
        self.gif_path, self.mp4_path, self.fps = Path(gif_path), Path(mp4_path), fps
        self.frame_ms = int(round(1000.0 / fps)) if frame_ms is None else frame_ms
        self.gif_frames: list = []
        self.failures: dict[str, str] = {}
        self.mp4_tmp = self.mp4_path.with_name(f".{self.mp4_path.stem}.tmp.mp4")
        self.mp4 = None

    def add(self, image: np.ndarray, gif: bool = True) -> None:
        """Append an (H, W, 3) uint8 frame to the MP4, and to the GIF unless ``gif`` is False."""
        from PIL import Image

        if gif and "gif" not in self.failures:
            try:
                # median cut: 26 ms a frame; Pillow's fast octree (5 ms) bands the colour
                # gradients visibly
                self.gif_frames.append(
                    Image.fromarray(image).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
                )
            except Exception as err:
                self.failures["gif"] = f"{type(err).__name__}: {err}"
                self.gif_frames = []
        if "mp4" not in self.failures:
            try:
                if self.mp4 is None:
                    import imageio.v2 as imageio

                    self.mp4 = imageio.get_writer(
                        self.mp4_tmp, fps=self.fps, codec="libx264", quality=7,
                        macro_block_size=16, ffmpeg_log_level="error",
                    )  # fmt: skip
                self.mp4.append_data(image)
            except Exception as err:
                self.failures["mp4"] = f"{type(err).__name__}: {err}"
                self._close_mp4(quietly=True)

    def finish(self) -> tuple[dict[str, bool], dict[str, str]]:
        """Write both files; returns ({"gif": written?, "mp4": written?}, {format: error})."""
        written = {"gif": False, "mp4": False}
        if self.gif_frames and "gif" not in self.failures:
            gif_tmp = self.gif_path.with_name(f".{self.gif_path.stem}.tmp.gif")
            try:
                first, *rest = self.gif_frames
                first.save(gif_tmp, format="GIF", save_all=True, append_images=rest,
                           duration=self.frame_ms, loop=0)  # fmt: skip
                gif_tmp.replace(self.gif_path)
                written["gif"] = True
            except Exception as err:
                self.failures["gif"] = f"{type(err).__name__}: {err}"
            finally:
                gif_tmp.unlink(missing_ok=True)
        self.gif_frames = []
        if self.mp4 is not None and "mp4" not in self.failures:
            try:
                self._close_mp4()
                self.mp4_tmp.replace(self.mp4_path)
                written["mp4"] = True
            except Exception as err:
                self.failures["mp4"] = f"{type(err).__name__}: {err}"
        self.discard()
        return written, dict(self.failures)

    def discard(self) -> None:
        """Drop what was added; no file is written."""
        self.gif_frames = []
        self._close_mp4(quietly=True)
        self.mp4_tmp.unlink(missing_ok=True)

    def _close_mp4(self, quietly: bool = False) -> None:
        writer, self.mp4 = self.mp4, None
        if writer is not None:
            try:
                writer.close()
            except Exception:  # an ffmpeg that broke: its failure is already recorded
                if not quietly:
                    raise


def assemble_animations(frames: list[Path], gif_path, mp4_path, fps: int):
    """Write an animated GIF and an H.264 MP4 of the PNG ``frames``, reading one frame at a time,
    so memory stays bounded however many frames there are: the MP4 is streamed to ffmpeg with
    every frame; the GIF keeps at most GIF_MAX_FRAMES of them, evenly spaced over the run, as
    one-byte-per-pixel palette images until it is written (each shown for the time of the frames
    it stands for).

    Returns ({"gif": written?, "mp4": written?}, {format: error text} for those that failed), as
    :class:`AnimationWriter` does.
    """
    import imageio.v3 as iio

    if not frames:
        return {"gif": False, "mp4": False}, {}
    picked = set(range(len(frames)))
    if len(frames) > GIF_MAX_FRAMES:
        picked = {int(k) for k in np.linspace(0, len(frames) - 1, GIF_MAX_FRAMES)}
    frame_ms = int(round(1000.0 * len(frames) / (fps * len(picked))))
    writer = AnimationWriter(gif_path, mp4_path, fps, frame_ms)
    try:
        for k, path in enumerate(frames):
            try:
                image = np.asarray(iio.imread(path))[..., :3]
            except Exception as err:
                writer.discard()
                text = f"{Path(path).name}: {type(err).__name__}: {err}"
                return {"gif": False, "mp4": False}, {"gif": text, "mp4": text}
            writer.add(image, gif=k in picked)
    except BaseException:
        writer.discard()
        raise
    return writer.finish()
