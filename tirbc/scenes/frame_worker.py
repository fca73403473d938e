"""Frames drawn and written by a second process while the simulation steps.

Drawing a frame with matplotlib, writing it as PNG and adding it to the GIF and MP4 costs tens of
milliseconds; in the impact scene at its defaults the frames and animations were about 5 s of a
10 s run, all of it in the process that steps. The small lattices of the scenes step on one
thread, so on a machine with a second core a :class:`FrameWorker` does this there instead: the
run hands over each frame's :class:`~tirbc.scenes.render.FrameState` (plain numpy data) and goes
on stepping; the worker draws and writes the frames in order, adds each to the animations as it
goes (:class:`~tirbc.scenes.output.AnimationWriter`), and writes the GIF and MP4 when asked.

The worker is ``python -m tirbc.scenes.frame_worker``, a fresh interpreter that imports numpy,
matplotlib and imageio but not Taichi. Messages are pickles over its stdin and stdout, between two
processes of the same run; a thread of the run writes them, so that the run never waits for the
worker until it asks for the animations. A worker that cannot start or dies makes
:class:`FrameWorker` raise :class:`WorkerFailed`; the run then draws in its own process
(``tirbc.scenes.runner``).
"""

from __future__ import annotations

import os
import pickle
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

CLOSE_TIMEOUT_S = 60
"""How long closing waits for the worker to finish what it was sent [s]."""


class WorkerFailed(RuntimeError):
    """The worker process could not be started, or stopped answering."""


class FrameWorker:
    """The run's side of the worker. The process starts here, and imports its libraries while
    the run builds its scene; :meth:`init` then tells it what to draw."""

    def __init__(self):
        env = dict(os.environ, MPLBACKEND="Agg")
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "tirbc.scenes.frame_worker"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                env=env,
            )
        except OSError as err:
            raise WorkerFailed(f"the frame worker did not start: {err}") from err
        self.error: str | None = None
        self.closed = False
        self.outbox: queue.Queue = queue.Queue()
        self.feeder = threading.Thread(target=self._feed, daemon=True)
        self.feeder.start()

    def init(self, view, width_px: int, gif_path: Path, mp4_path: Path, fps: int) -> None:
        """The run's :class:`~tirbc.scenes.render.Scene2D`, the frame width [pixels] and the
        animations the frames go into."""
        self._send(("init", view, int(width_px), str(gif_path), str(mp4_path), int(fps)))

    def set_field(self, field: str) -> None:
        """Draw ``field`` ("speed" or "vorticity") from the next queued frame on."""
        self._send(("field", field))

    def draw(self, state, path: Path) -> None:
        """Queue one frame, to be drawn and written whole to ``path``."""
        self._send(("frame", state, str(path)))

    def animate(self, frames: list[Path]):
        """Wait for the queued frames, then write the GIF and MP4 of ``frames`` (those of them
        that exist); returns (written, failures) as
        :func:`~tirbc.scenes.output.assemble_animations`, the failures including any frame that
        could not be drawn."""
        self._send(("animate", [str(p) for p in frames]))
        self.outbox.join()
        self._check()
        try:
            return pickle.load(self.proc.stdout)
        except (EOFError, OSError, pickle.UnpicklingError) as err:
            raise WorkerFailed(f"the frame worker stopped (exit code {self.proc.poll()})") from err

    def close(self) -> None:
        """Stop the worker (after what it has queued) and the thread that feeds it; never
        raises; a second call does nothing."""
        if self.closed:
            return
        self.closed = True
        try:
            self._send(("close",))
            self.outbox.put(None)  # the feeder's own end
            self.feeder.join(timeout=CLOSE_TIMEOUT_S)
            self.proc.stdin.close()
            self.proc.wait(timeout=CLOSE_TIMEOUT_S)
        except (WorkerFailed, OSError, ValueError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()
        finally:
            self.proc.stdout.close()

    def _send(self, message) -> None:
        self._check()
        self.outbox.put(message)

    def _check(self) -> None:
        if self.error is not None:
            raise WorkerFailed(self.error)

    def _feed(self) -> None:
        """The thread that writes the queued messages to the worker, in order, until it gets
        None. After a failure it keeps taking messages (and drops them), so nothing waits on it."""
        while True:
            message = self.outbox.get()
            try:
                if message is None:
                    return
                if self.error is None:
                    pickle.dump(message, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                    self.proc.stdin.flush()
            except (OSError, ValueError):
                self.error = f"the frame worker stopped (exit code {self.proc.poll()})"
            except Exception as err:  # a frame that cannot be sent: say so, keep the thread
                self.error = f"a frame could not be sent to the worker: {type(err).__name__}: {err}"
            finally:
                self.outbox.task_done()


def serve(requests, replies) -> None:
    """The worker's loop: draw and write the frames it is sent and add them to the animations;
    write the animations when asked."""
    import matplotlib.figure  # noqa: F401  (imported now, while the run builds its scene)

    from tirbc.scenes.output import (
        GIF_MAX_FRAMES,
        AnimationWriter,
        assemble_animations,
        write_png,
    )
    from tirbc.scenes.render import Renderer

    renderer = writer = None
    drawn: list[str] = []  # the frames added to the writer, in order
    frame_errors: list[str] = []
    while True:
        try:
            message = pickle.load(requests)
        except EOFError:
            break
        kind = message[0]
        if kind == "init":
            _, view, width_px, gif, mp4, fps = message
            renderer = Renderer(view, width_px)
            writer = AnimationWriter(gif, mp4, fps)
        elif kind == "field":
            from dataclasses import replace

            renderer = Renderer(replace(renderer.scene, field=message[1]), renderer.width_px)
        elif kind == "frame":
            _, state, path = message
            try:
                image = renderer.render(state)
                write_png(path, image)
            except Exception as err:  # keep drawing; the run hears of it with the animations
                frame_errors.append(f"{Path(path).name}: {type(err).__name__}: {err}")
                continue
            if drawn is not None and len(drawn) < GIF_MAX_FRAMES:
                writer.add(image)  # records its own failures, never raises
                drawn.append(path)
            elif drawn is not None:  # too many for the GIF: assembled from the files instead
                writer.discard()
                drawn = None
        elif kind == "animate":
            frames = message[1]
            if drawn == frames:
                written, failures = writer.finish()
            else:  # frames this worker did not draw (a resumed run's), or too many
                writer.discard()
                existing = [Path(p) for p in frames if Path(p).exists()]
                written, failures = assemble_animations(existing, writer.gif_path,
                                                        writer.mp4_path, writer.fps)  # fmt: skip
            if frame_errors:
                failures["frames"] = f"{len(frame_errors)} not drawn, the first {frame_errors[0]}"
            pickle.dump((written, failures), replies, protocol=pickle.HIGHEST_PROTOCOL)
            replies.flush()
        elif kind == "close":
            break
    if writer is not None:
        writer.discard()


if __name__ == "__main__":
    # Ctrl-C at the terminal reaches the whole process group: the run stops after its stretch
    # and asks for the animations, which this process (and the ffmpeg it starts) must still write
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the replies go to the real stdout; anything a library prints goes to stderr
    replies = sys.stdout.buffer
    sys.stdout = sys.stderr
    serve(sys.stdin.buffer, replies)
