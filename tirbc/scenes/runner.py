"""The one command line and run loop of every scene.

``main(SceneClass, argv)``: parse and check the parameters (exit 2 with one message on bad input,
before Taichi starts where the check allows), start Taichi, build the scene, write config.json,
then step in stretches between samples and frames: sample a CSV row, render a frame, report
progress, stop when the scene says its observable has settled or at ``--max-steps``. However the
run ends (settled, step limit, divergence, Ctrl-C) the frames so far are assembled into a GIF and
an MP4 and summary.json says how it ended. Exit codes: 0 done, 1 the run failed, 2 bad input,
3 the run ended without its observable (a null in summary.json), 130 stopped by Ctrl-C.
"""

import logging
import math
import os
import platform
import shlex
import signal
import socket
import sys
import time
from pathlib import Path

import numpy as np

from tirbc import __version__, checkpoint, runtime
from tirbc.fluid.diagnostics import DivergenceError
from tirbc.io_utils import ensure_writable_dir
from tirbc.scenes.controls import CONTROL_COLUMNS, LiveControl
from tirbc.scenes.frame_worker import FrameWorker, WorkerFailed
from tirbc.scenes.metadata import software_versions, summary_units
from tirbc.scenes.output import SeriesLog, assemble_animations, frame_path, write_json, write_png
from tirbc.scenes.params import COMMON_NAMES, SceneInputError, build_parser, resolve
from tirbc.scenes.progress import Progress
from tirbc.simulation import CouplingError

log = logging.getLogger(__name__)

CHECKPOINT_MINUTES = 5.0
"""Wall time between checkpoints when --checkpoint-every is not given."""
SNAPSHOT_COST_FACTOR = 50.0
"""The last good state is kept in memory, refreshed after a checked stretch once the wall time since
the last refresh is this many times what a refresh costs (at most 2% of the run)."""
RUN_CONTROL = frozenset(
    ("arch", "threads", "out", "frames", "every", "sample_every", "max_steps", "settle", "field")
    + ("image_width", "fps", "vtk", "gui", "quiet", "checkpoint_every", "resume", "color_max")
    + ("hold",)
)
"""Parameters that may differ between a checkpointed run and its continuation (they do not change
the physics)."""


def _error(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def display_problem() -> str | None:
    """Why Taichi's window cannot open here, or None when it can: on Linux the window is an X11
    one, so DISPLAY must name an X server that accepts a connection (a set variable is not
    enough)."""
    if sys.platform in ("darwin", "win32"):
        return None
    display = os.environ.get("DISPLAY", "")
    if not display:
        if os.environ.get("WAYLAND_DISPLAY"):
            return "WAYLAND_DISPLAY is set but DISPLAY is not; Taichi's window needs an X server"
        return "no display (DISPLAY is not set)"
    host, _, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not number.isdigit():
        return f"DISPLAY={display!r} is not of the form [host]:N"
    try:
        if host in ("", "unix"):
            path = f"/tmp/.X11-unix/X{number}"
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
                sock.settimeout(DISPLAY_TIMEOUT_S)
                try:
                    sock.connect(path)
                except OSError:
                    sock.connect("\0" + path)  # Linux's abstract socket, used by some servers
        else:
            with socket.create_connection((host, 6000 + int(number)), DISPLAY_TIMEOUT_S):
                pass
    except OSError as err:
        return f"DISPLAY={display!r}: no X server answers ({err.strerror or err})"
    return None


DISPLAY_TIMEOUT_S = 2.0
"""How long the display check waits for the X server to accept a connection."""


class OutputLock:
    """An exclusive lock on an output folder for the life of a run (``.tirbc.lock`` in it, held
    with ``flock``, so a run that dies releases it). Taken at construction; a folder a live run
    holds is refused (SceneInputError naming --out)."""

    NAME = ".tirbc.lock"

    def __init__(self, out: Path):
        import fcntl

        path = Path(out) / self.NAME
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(self._fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            raise SceneInputError(
                f"--out={str(out)!r}: in use by a live run (pid {holder}); wait for it or choose "
                "another --out"
            ) from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, str(os.getpid()).encode(), 0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        os.close(self._fd)  # closing releases the flock
        return False


class _Window:
    """The live window: Taichi's GUI showing the rendered frames, with Taichi's own widgets as
    controls (:mod:`tirbc.scenes.controls`): sliders for the drive and the cells' stiffness,
    buttons to pause and run, to step to the next frame, and to switch the field shown."""

    PANEL_WIDTH = 200
    PANEL_HEIGHT = 220
    """The widgets' panel [pixels]: room for two sliders and three buttons."""
    DRIVE_RANGE = (0.0, 3.0)
    STIFFNESS_RANGE = (0.25, 4.0)
    SLIDER_STEP = 0.05

    def __init__(self, title: str, size_hw):
        import taichi as ti

        h, w = size_hw
        # the frame on the left, Taichi's widgets (which it stacks at the top right) in a panel
        # of their own beside it
        self.frame_hw = (h, w)
        self.size_hw = (max(h, self.PANEL_HEIGHT), w + self.PANEL_WIDTH)
        self.gui = ti.GUI(title, res=(self.size_hw[1], self.size_hw[0]))
        self.control = None
        self.sliders = {
            "drive_scale": self.gui.slider("drive x", *self.DRIVE_RANGE, step=self.SLIDER_STEP),
            "stiffness_scale": self.gui.slider(
                "stiffness x", *self.STIFFNESS_RANGE, step=self.SLIDER_STEP
            ),
        }
        for slider in self.sliders.values():
            slider.value = 1.0
        self.shown = {name: 1.0 for name in self.sliders}
        self.pause_button = self.gui.button("pause / run")
        self.step_button = self.gui.button("step")
        self.field_button = self.gui.button("speed / vorticity")

    def attach(self, control) -> None:
        """The run's :class:`~tirbc.scenes.controls.LiveControl`; the sliders start at the
        values in force (those of a resumed run's checkpoint, say)."""
        self.control = control
        for name, value in control.values().items():
            self.sliders[name].value = value
            self.shown[name] = round(float(value), 4)

    def poll(self, step: int) -> list:
        """The changes asked for since the last poll: buttons pressed, sliders moved."""
        import taichi as ti

        from tirbc.scenes.controls import FIELDS, Change

        changes = []
        for event in self.gui.get_events(ti.GUI.PRESS):
            if event.key == self.pause_button:
                changes.append(Change("pause", not self.control.paused))
            elif event.key == self.step_button:
                changes.append(Change("step", True))
            elif event.key == self.field_button:
                other = FIELDS[(FIELDS.index(self.control.field) + 1) % len(FIELDS)]
                changes.append(Change("field", other))
        for name, slider in self.sliders.items():
            value = round(float(slider.value), 4)
            if value != self.shown[name]:
                self.shown[name] = value
                changes.append(Change(name, value))
        return changes

    def refused(self, change) -> None:
        """Put a slider back to the value in force after its change was refused."""
        if change.name in self.sliders:
            value = self.control.values()[change.name]
            self.sliders[change.name].value = value
            self.shown[change.name] = round(float(value), 4)

    def show(self, image: np.ndarray) -> bool:
        canvas = np.full(self.size_hw + (3,), 242, dtype=np.uint8)
        h, w = self.frame_hw
        canvas[:h, :w] = image
        self._image = np.ascontiguousarray(np.flipud(canvas).transpose(1, 0, 2)) / 255.0
        self.gui.set_image(self._image)
        self.gui.show()
        return self.gui.running

    def hold(self) -> None:
        """Keep showing the last frame until the window is closed (or Esc)."""
        import taichi as ti

        if getattr(self, "_image", None) is None:
            return

        while self.gui.running:
            if self.gui.get_event(ti.GUI.ESCAPE):
                break
            self.gui.set_image(self._image)
            self.gui.show()
            time.sleep(0.05)


class _FrameOutput:
    """Draws the run's frames and animations: in a worker process
    (:class:`~tirbc.scenes.frame_worker.FrameWorker`) while the run steps, or here when a window
    shows them or no worker can run."""

    def __init__(self, view, width_px: int, animations: tuple[Path, Path, int], worker=None):
        self.view, self.width_px = view, width_px
        self.worker, self.renderer = worker, None
        if worker is not None:
            try:
                worker.init(view, width_px, *animations)
            except WorkerFailed as err:
                log.warning("%s; the frames are drawn in this process", err)
                worker.close()
                self.worker = None
        if self.worker is None:
            self._draw_here()

    def _draw_here(self) -> None:
        from tirbc.scenes.render import Renderer

        self.worker = None
        if self.renderer is None:
            self.renderer = Renderer(self.view, self.width_px)

    @property
    def size(self) -> tuple[int, int]:
        """(H, W) of a frame [pixels] (drawing here)."""
        return self.renderer.size

    def draw(self, state, path: Path):
        """Draw ``state`` into ``path``; returns the image when drawn here, else None."""
        if self.worker is not None:
            try:
                self.worker.draw(state, path)
                return None
            except WorkerFailed as err:
                log.warning("%s; drawing the frames in this process from now on", err)
                self._draw_here()
        image = self.renderer.render(state)
        write_png(path, image)
        return image

    def set_field(self, field: str) -> None:
        """Show ``field`` ("speed" or "vorticity") from the next frame on."""
        from dataclasses import replace

        self.view = replace(self.view, field=field)
        if self.worker is not None:
            try:
                self.worker.set_field(field)
                return
            except WorkerFailed as err:
                log.warning("%s; drawing the frames in this process from now on", err)
        self.renderer = None  # drawn here from now on, with the new field
        self._draw_here()

    def animate(self, frames: list[Path], gif_path: Path, mp4_path: Path, fps: int):
        """(written, failures) of the GIF and MP4 of ``frames``, once every frame is written."""
        if self.worker is not None:
            try:
                return self.worker.animate(frames)
            except WorkerFailed as err:
                log.warning("%s; assembling the animations in this process", err)
                self.worker = None
        return assemble_animations([p for p in frames if p.exists()], gif_path, mp4_path, fps)

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()


def _wrapped_positions(sim, periodic_x: bool) -> np.ndarray:
    """Particle positions (n, 2) [m] with each cell moved by whole periods into the domain."""
    pos = sim.cells.positions()
    if periodic_x:
        period = sim.fluid.nx * sim.units.dx_m
        x0 = -0.5 * sim.units.dx_m
        for s in sim.cells.slices:
            centre = pos[s.membrane, 0].mean()
            pos[s.particles, 0] -= np.floor((centre - x0) / period) * period
    return pos


def _short(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _frame_index(path: Path) -> int:
    try:
        return int(path.stem.split("_")[-1])
    except ValueError:
        return -1


def _without_first_stretch(stepping_s: float, first, steps_done: int) -> float | None:
    """Stepping time with the first stretch (where the kernels compile, or load from the cache)
    replaced by the run's mean time per step after it; None when there was no second stretch."""
    if first is None or steps_done <= first[0]:
        return None
    per_step = (stepping_s - first[1]) / (steps_done - first[0])
    return stepping_s - first[1] + per_step * first[0]


def _failure_report(err, good: dict, out: Path) -> dict:
    """What broke (step, node or link, quantity) and where the last good state went."""
    report = {"error": type(err).__name__, "message": str(err)}
    for key in ("step", "location", "reason", "cell"):
        if hasattr(err, key):
            value = getattr(err, key)
            report[key] = list(value) if isinstance(value, tuple) else value
    if good["state"] is not None:
        try:
            path = checkpoint.write(out / "last_good.npz", good["state"])
        except OSError as write_error:
            report["last_good_state"] = f"not written: {write_error}"
        else:
            report["last_good_state"] = path.name
            report["last_good_step"] = good["step"]
    return report


def main(scene_cls, argv=None, controls=None) -> int:
    """Run a scene from its command line ``argv``; returns the exit code. ``controls``: an object
    with ``poll(step) -> list[Change]`` (:class:`~tirbc.scenes.controls.ScriptedControls`),
    asked at every frame for changes, as the live window is."""
    prog = f"scenes/{scene_cls.NAME}.py"
    parser = build_parser(prog, scene_cls.__doc__ or "", scene_cls.PARAMS)
    args = parser.parse_args(argv)
    # every check first, before Taichi starts and before anything in --out is touched
    try:
        values = resolve(scene_cls.PARAMS, args)
        if values["out"] is None and values["resume"]:
            out = Path(values["resume"]).parent  # a resumed run writes beside its checkpoint
        else:
            out = Path(values["out"] or Path("results") / scene_cls.NAME)
        values["out"] = str(out)
        try:
            ensure_writable_dir(out)
        except ValueError as err:
            raise SceneInputError(f"--out={str(out)!r}: {err}") from None
        if values["frames"] == 0 and values["every"] is None and (values["vtk"] or values["gui"]):
            flag = "--vtk" if values["vtk"] else "--gui"
            raise SceneInputError(
                f"{flag} with --frames=0: VTK files and the window follow the frames; give "
                "--frames > 0 or --every"
            )
        if values["vtk"]:
            from tirbc.scenes.vtk import require_meshio

            require_meshio()
        if not runtime.backend_available(values["arch"]):
            raise SceneInputError(
                f"--arch={values['arch']}: Taichi finds no usable {values['arch']} device on this "
                "machine; use --arch cpu, or --arch auto to take a GPU where there is one"
            )
        if values["gui"]:
            problem = display_problem()
            if problem:
                raise SceneInputError(f"--gui: {problem}; run without --gui")
        scene_cls.check(values)
        plan = scene_cls.plan(values)
        plan.check(values)
        scene_cls.preflight(values, plan)
        resumed = _read_resume(values, scene_cls) if values["resume"] else None
        lock = OutputLock(out)
    except (SceneInputError, ValueError) as err:
        return _error(prog, str(err))
    with lock:
        worker = _start_frame_worker(values)  # starts while Taichi and the scene do
        try:
            runtime.init(
                arch=values["arch"], precision=values["precision"], threads=values["threads"]
            )
            started = time.perf_counter()
            try:
                scene = scene_cls(values)
            except (SceneInputError, ValueError) as err:
                return _error(prog, str(err))
            if resumed is not None:
                try:
                    checkpoint.load(values["resume"], scene.sim)
                    scene.restore_state(resumed["scene"])
                except (ValueError, TypeError, AttributeError) as err:
                    return _error(prog, f"--resume={values['resume']!r}: {err}")
            previous_handler = signal.getsignal(signal.SIGINT)
            command = _command(scene_cls.NAME, sys.argv[1:] if argv is None else argv)
            try:
                with _RunLog(out / RUN_LOG):
                    return _run(
                        scene, values, out, args, started, resumed, worker, controls, command
                    )
            finally:  # _run's own Ctrl-C handler, gone however it ended
                signal.signal(signal.SIGINT, previous_handler)
        finally:
            if worker is not None:
                worker.close()


RUN_LOG = "run.log"
"""The run's log in its output folder: warnings, errors and the traceback of whatever broke."""


class _RunLog:
    """Copies tirbc's log records (INFO and above) into the run folder's ``run.log`` for the life
    of the run."""

    def __init__(self, path: Path):
        self.handler = logging.FileHandler(path, mode="a", encoding="utf-8", delay=True)
        self.handler.setLevel(logging.INFO)
        self.handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
        )
        self.logger = logging.getLogger("tirbc")

    def __enter__(self):
        self.level = self.logger.level
        # with no handler of its own, Python prints warnings on stderr; keep that once ours is in
        self.console = None
        if not self.logger.hasHandlers():
            self.console = logging.StreamHandler(sys.stderr)
            self.console.setLevel(logging.WARNING)
            self.logger.addHandler(self.console)
        if self.logger.getEffectiveLevel() > logging.INFO:
            self.logger.setLevel(logging.INFO)
        self.logger.addHandler(self.handler)
        return self

    def __exit__(self, *exc):
        if self.console is not None:
            self.logger.removeHandler(self.console)
        self.logger.removeHandler(self.handler)
        self.logger.setLevel(self.level)
        self.handler.close()
        return False


def _command(name: str, argv) -> list[str]:
    """The command line of this run, as a user would type it again: the script as it was
    started (``scenes/<name>.py`` when the scene runs from elsewhere, a test or a sweep)."""
    script = sys.argv[0] if Path(sys.argv[0]).name == f"{name}.py" else f"scenes/{name}.py"
    return ["python", script, *[str(a) for a in argv]]


def _resume_command(command: list[str], checkpoint_path: Path) -> str:
    """The command that continues this run from ``checkpoint_path``: the same parameters, with
    --resume in place of any earlier one."""
    kept, skip = [], False
    for word in command:
        if skip:
            skip = False
            continue
        if word == "--resume":
            skip = True
            continue
        if word.startswith("--resume="):
            continue
        kept.append(word)
    return shlex.join([*kept, "--resume", str(checkpoint_path)])


def _read_resume(values: dict, scene_cls) -> dict:
    """The ``extra`` of the checkpoint named by --resume, refused (SceneInputError) when it cannot
    be read, was written by another scene or with other physical parameters."""
    path = values["resume"]
    try:
        extra = checkpoint.extra_of(checkpoint.read(path))
    except ValueError as err:
        raise SceneInputError(f"--resume={path!r}: {err}") from None
    keys = ("values", "scene", "rows", "frames", "last_frame_step", "vtk_files")
    if (
        not isinstance(extra, dict)
        or not set(keys) <= set(extra)
        or not isinstance(extra["values"], dict)
        or not isinstance(extra["scene"], dict)
        or not isinstance(extra["rows"], list)
    ):
        raise SceneInputError(f"--resume={path!r}: not a checkpoint of a scene run")
    saved = dict(extra["values"])
    for p in scene_cls.PARAMS:  # a checkpoint saved under a parameter's former name
        for old in p.aliases:
            if old in saved and p.name not in saved:
                saved[p.name] = saved.pop(old)
    writer = extra.get("scene_name")
    if writer is None:  # a checkpoint from before the scene's name was saved in it
        foreign = set(saved) - {p.name for p in scene_cls.PARAMS}
        writer = "another scene" if foreign else scene_cls.NAME
    if writer != scene_cls.NAME:
        name = f"scenes/{writer}.py" if writer != "another scene" else writer
        raise SceneInputError(
            f"--resume={path!r}: a checkpoint of {name}, not of scenes/{scene_cls.NAME}.py; "
            "resume it with the scene that wrote it"
        )
    for name, value in values.items():
        if name not in RUN_CONTROL and saved.get(name) != value:
            flag = "--" + name.replace("_", "-")
            raise SceneInputError(
                f"--resume={path!r}: {flag}={value!r} differs from the checkpoint's "
                f"{saved.get(name)!r}; a run continues only with its own parameters"
            )
    return extra


def _start_frame_worker(values: dict):
    """A :class:`FrameWorker` when the run draws frames and no window shows them, else None
    (also when it cannot start: the frames are then drawn in this process)."""
    if values["gui"] or (values["frames"] == 0 and values["every"] is None):
        return None
    try:
        return FrameWorker()
    except WorkerFailed as err:
        log.warning("%s; the frames are drawn in this process", err)
        return None


class _Writers:
    """What a run writes as it goes: the CSV rows, the frames (and VTK files) in order, the window,
    and at the end the animations. No stepping here."""

    def __init__(self, scene, values: dict, out: Path, resumed, drawing, window):
        sim = scene.sim
        self.scene, self.values, self.out = scene, values, out
        self.drawing, self.window = drawing, window
        self.frames_dir = out / "frames"
        self.frames_dir.mkdir(exist_ok=True)
        # a run resumed into its own folder keeps the frames drawn before the checkpoint
        same_folder = resumed is not None and resumed["values"]["out"] == values["out"]
        kept = resumed["frames"] if same_folder else 0
        stale = [p for p in self.frames_dir.glob("frame_*.png") if _frame_index(p) >= kept]
        stale += [] if same_folder else list((out / "vtk").glob("*.vtu"))
        stale += [out / f"{scene.NAME}.{ext}" for ext in ("gif", "mp4")] + [out / "summary.json"]
        for old in stale:
            old.unlink(missing_ok=True)
        self.vtk = None
        if values["vtk"]:
            from tirbc.scenes.vtk import CellTopology, VtkWriter

            lay = sim.cells.layout
            cells = CellTopology.from_slices(sim.cells.slices, lay.links, lay.rest_length_m)
            kept_vtk = resumed["vtk_files"] if same_folder else 0
            self.vtk = VtkWriter(
                out / "vtk", sim.units, sim.fluid.nx, sim.fluid.ny, cells, count=kept_vtk
            )
        self.series = SeriesLog(out / "series.csv", tuple(scene.COLUMNS) + CONTROL_COLUMNS)
        if resumed:
            self.series.rows = list(resumed["rows"])
        self.frames: list[Path] = [frame_path(self.frames_dir, k) for k in range(kept)]
        self.missing = [p for p in self.frames if not p.exists()]
        if self.missing:  # deleted since the checkpoint: the animation shows the frames left
            self.frames = [p for p in self.frames if p.exists()]
        self.next_frame = kept  # the index of the next frame file
        self.last_frame_step = resumed["last_frame_step"] if same_folder else -1

    def state(self) -> dict:
        """The writers' part of a checkpoint's ``extra``."""
        return {
            "rows": list(self.series.rows),
            "frames": self.next_frame,
            "last_frame_step": self.last_frame_step,
            "vtk_files": self.vtk.count if self.vtk is not None else 0,
        }

    def frame(self, row) -> tuple[bool, np.ndarray | None]:
        """Draw a frame of the state now (and VTK files) unless one was drawn at this step;
        returns (drawn, the image when drawn in this process)."""
        sim, scene = self.scene.sim, self.scene
        if self.drawing is None or self.last_frame_step == sim.steps:
            return False, None
        path = frame_path(self.frames_dir, self.next_frame)
        self.next_frame += 1
        image = self.drawing.draw(scene.frame_state(scene.label(row)), path)
        self.frames.append(path)
        self.last_frame_step = sim.steps
        if self.vtk is not None:
            positions = _wrapped_positions(sim, scene.view.periodic_x)
            self.vtk.write(
                sim.time_s,
                sim.fluid.density(),
                sim.velocity(),
                sim.covered_mask(),
                positions,
                sim.cells.velocities(),
            )
        return True, image

    def finish(self, status: str, outputs: dict, notes: list) -> str:
        """The CSV flushed, the last frame of a finished run (shown in the window too), the GIF
        and MP4; each failure a note. Returns the status: "interrupted" after a Ctrl-C meanwhile,
        else ``status``."""
        name, fps = self.scene.NAME, self.values["fps"]
        gif, mp4 = self.out / f"{name}.gif", self.out / f"{name}.mp4"
        try:
            if self.series.rows:
                self.series.flush()
            if status in ("max_steps", "settled") and self.drawing is not None and self.series.rows:
                _, image = self.frame(self.series.rows[-1])
                if self.window is not None and image is not None:
                    self.window.show(image)
            if self.drawing is not None:
                written, failures = self.drawing.animate(self.frames, gif, mp4, fps)
            else:
                written, failures = assemble_animations(self.frames, gif, mp4, fps)
            outputs.update({k: f"{name}.{k}" for k, ok in written.items() if ok})
            notes += [f"{k} not written: {e}" for k, e in failures.items()]
        except KeyboardInterrupt:
            status = "interrupted"
            notes.append("stopped by the user (Ctrl-C) while finishing the outputs")
        except Exception as err:  # the summary must still say how the run ended
            notes.append(f"finishing the outputs failed: {type(err).__name__}: {err}")
        finally:
            if self.drawing is not None:
                self.drawing.close()
        drawn = [p for p in self.frames if p.exists()]
        if len(drawn) < len(self.frames):  # a worker that failed before it drew them
            notes.append(f"{len(self.frames) - len(drawn)} frames were not drawn")
        outputs["frames"] = len(drawn)
        if self.vtk is not None:
            outputs["vtk_files"] = self.vtk.count
        return status


class _Interrupt:
    """The run's Ctrl-C handler: the first Ctrl-C asks the loop to stop after the stretch it is
    in, at a state a checkpoint can hold; a second stops at once (KeyboardInterrupt)."""

    def __init__(self):
        self.asked = False

    def __call__(self, signum, frame):
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True


class _Loop:
    """The run loop: steps in stretches between samples, frames, checkpoints and the scene's
    events; takes the live controls' changes at each frame; keeps the last good state and the
    periodic checkpoints; stops after the stretch in which ``interrupt`` was asked."""

    def __init__(
        self, scene, values: dict, out: Path, writers: _Writers, control, sources, interrupt, every
    ):
        self.scene, self.sim, self.values = scene, scene.sim, values
        self.writers, self.control, self.sources = writers, control, sources
        self.window = writers.window
        self.every = every  # steps between frames, or None
        self.checkpoint_every = values["checkpoint_every"]
        self.checkpoint_path = out / "checkpoint.npz"
        self.last_checkpoint = time.perf_counter()
        self.periodic_step = None  # the step of the last periodic checkpoint this run wrote
        self.good = {"state": None, "at": -math.inf, "cost": 0.0}
        self.interrupt = interrupt
        self.between_steps = False  # stopped by Ctrl-C at a state a checkpoint can hold
        self.stepping_s = 0.0  # wall time spent stepping (and in the scene's phase changes)
        self.first_stretch = None  # (steps, seconds) of the first stretch, which compiles

    def sample(self) -> dict:
        """A row of the scene's observables and the control values in force."""
        return {**self.scene.sample(), **self.control.values()}

    def extra(self) -> dict:
        """A checkpoint's ``extra``: the parameters, the scene's state, the writers'."""
        return {
            "scene_name": self.scene.NAME,
            "values": self.values,
            "scene": self.scene.checkpoint_state(),
            **self.writers.state(),
        }

    def after_checked_stretch(self) -> None:
        """Checkpoint when due; refresh the in-memory last good state when it is cheap enough."""
        sim, good = self.sim, self.good
        now = time.perf_counter()
        due = (
            sim.steps % self.checkpoint_every == 0
            if self.checkpoint_every
            else now - self.last_checkpoint >= 60 * CHECKPOINT_MINUTES
        )
        if due:
            checkpoint.save(self.checkpoint_path, sim, self.extra())
            self.last_checkpoint = time.perf_counter()
            self.periodic_step = sim.steps
        if now - good["at"] >= SNAPSHOT_COST_FACTOR * good["cost"]:
            first = good["state"] is None
            good["state"] = checkpoint.state(sim, self.extra())
            good["step"] = sim.steps
            good["at"] = time.perf_counter()
            # the first snapshot compiles the fields' copy kernels: time the next one instead
            good["cost"] = 0.0 if first else good["at"] - now

    def frame(self, row) -> bool:
        """Draw a frame, show it, take the controls' changes; False when the window was
        closed."""
        drawn, image = self.writers.frame(row)
        if not drawn:
            return True
        window = self.window
        if window is not None and image is not None and not window.show(image):
            return False
        return self.take_changes(image)

    def take_changes(self, image) -> bool:
        """Apply the changes the window and the scripted controls ask for; while paused, keep
        showing the window until it runs again. Returns False when the window was closed."""
        sim, series, control, window = self.sim, self.writers.series, self.control, self.window
        while True:
            changed = False
            for source in self.sources:
                for change in source.poll(sim.steps):
                    try:
                        changed |= control.apply(change)
                    except ValueError as err:
                        print(
                            f"scenes/{self.scene.NAME}.py: control refused: {err}", file=sys.stderr
                        )
                        if source is window:
                            window.refused(change)
            if changed and (not series.rows or series.rows[-1]["step"] != sim.steps):
                series.append(self.sample())
            elif changed:  # this step's row, with the new values
                row = self.sample()
                series.rows[-1] = {c: row[c] for c in series.columns}
            if not control.paused or window is None or self.interrupt.asked:
                break
            if image is not None and not window.show(image):
                return False
            time.sleep(0.03)
        if control.step_once:
            control.step_once, control.paused = False, True
        return True

    def run(self, max_steps: int, sample_every: int, progress, resumed) -> tuple:
        """Step to the end; returns (status, message, the error that stopped it or None)."""
        sim, scene, series, every = self.sim, self.scene, self.writers.series, self.every
        status, message, err_seen = "max_steps", "", None
        try:
            if not resumed:
                row = self.sample()
                series.append(row)
                self.frame(row)
            self.after_checked_stretch()
            while sim.steps < max_steps:
                ticked = time.perf_counter()
                scene.before_chunk()
                if sim.steps >= max_steps:
                    break
                target = (sim.steps // sample_every + 1) * sample_every
                if every:
                    target = min(target, (sim.steps // every + 1) * every)
                if self.checkpoint_every:
                    ce = self.checkpoint_every
                    target = min(target, (sim.steps // ce + 1) * ce)
                event = scene.next_event_step()
                if event is not None and event > sim.steps:
                    target = min(target, event)
                n = min(target, max_steps) - sim.steps
                sim.run(n, check_every=n)
                self.stepping_s += time.perf_counter() - ticked
                if self.first_stretch is None:
                    self.first_stretch = (n, self.stepping_s)
                row = None
                if sim.steps % sample_every == 0 or sim.steps >= max_steps:
                    row = self.sample()
                    series.append(row)
                    progress.update(sim.steps, scene.label(row))
                    if self.values["settle"] and scene.settled(series):
                        status = "settled"
                        self.frame(row)
                        break
                if every and sim.steps % every == 0:
                    if not self.frame(row if row is not None else self.sample()):
                        status, message = "window_closed", "the live window was closed"
                        break
                self.after_checked_stretch()
                if self.interrupt.asked:
                    self.between_steps = True  # the state a checkpoint can hold
                    status = "interrupted"
                    message = f"stopped by the user (Ctrl-C) at step {sim.steps}"
                    break
        except (DivergenceError, CouplingError) as err:
            status, message, err_seen = "diverged", str(err), err
        except KeyboardInterrupt:
            status, message = "interrupted", "stopped by the user (Ctrl-C)"
        except Exception as err:  # keep what was written; say what broke
            log.exception("the run failed")
            status, message, err_seen = "failed", f"{type(err).__name__}: {err}", err
        return status, message, err_seen

    def final_checkpoint(self, status: str, err_seen, out: Path, outputs: dict, notes: list):
        """The failure report of a broken run (returned), or the checkpoint of the state the run
        ended in, to continue it with --resume (a second Ctrl-C, which may fall between the fluid
        and the cell half of a step, leaves the last periodic one)."""
        report = None
        if status in ("diverged", "failed"):
            report = _failure_report(err_seen, self.good, out)
        elif status != "interrupted" or self.between_steps:
            try:
                checkpoint.save(self.checkpoint_path, self.sim, self.extra())
                outputs["checkpoint"] = self.checkpoint_path.name
            except Exception as err:
                notes.append(f"checkpoint not written: {type(err).__name__}: {err}")
        if "checkpoint" not in outputs and self.periodic_step is not None:
            outputs["checkpoint"] = self.checkpoint_path.name  # the last periodic one
            outputs["checkpoint_step"] = self.periodic_step
        return report


def _run(
    scene,
    values: dict,
    out: Path,
    args,
    started: float,
    resumed=None,
    worker=None,
    controls=None,
    command=(),
) -> int:
    """Step ``scene`` to its end and write what the run leaves; returns the exit code.
    ``command``: the run's command line as :func:`_command` gives it."""
    sim = scene.sim
    info = runtime.info()
    config = {
        "scene": scene.NAME,
        "tirbc_version": __version__,
        "versions": software_versions(),
        "command": shlex.join(command),
        "config_file": args.config,
        "backend": {"arch": info.arch, "precision": info.precision, "threads": info.threads},
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "parameters": {k: values[k] for k in values if k not in COMMON_NAMES},
        "numerics": {k: values[k] for k in values if k in COMMON_NAMES},
        "derived": scene.derived,
    }
    max_steps = scene.max_steps
    if values["max_steps"] is not None:
        max_steps = min(max_steps, values["max_steps"])
    expected = min(scene.expected_steps, max_steps)
    every = values["every"]
    if every is None and values["frames"] > 0:
        # --frames N over the expected run, its first step and its last among them
        every = max(1, math.ceil(expected / max(1, values["frames"] - 1)))
    drawing = None
    if every:
        animations = (out / f"{scene.NAME}.gif", out / f"{scene.NAME}.mp4", values["fps"])
        drawing = _FrameOutput(scene.view, values["image_width"], animations, worker)
    elif worker is not None:
        worker.close()
    try:
        window = _Window(scene.TITLE, drawing.size) if values["gui"] and drawing else None
    except Exception as err:  # before anything in --out is removed
        print(
            f"scenes/{scene.NAME}.py: error: --gui: the window did not open: {err}", file=sys.stderr
        )
        drawing.close()
        return 2
    control = LiveControl(scene, on_field=drawing.set_field if drawing else None)
    if window is not None:
        window.attach(control)
    sources = [s for s in (window, controls) if s is not None]
    # the Ctrl-C handler is in place before config.json is written, so that a Ctrl-C once it
    # exists is always a stop of the run
    interrupt = _Interrupt()
    previous_handler = signal.signal(signal.SIGINT, interrupt)
    write_json(out / "config.json", config)
    writers = _Writers(scene, values, out, resumed, drawing, window)
    loop = _Loop(scene, values, out, writers, control, sources, interrupt, every)
    sample_every = values["sample_every"] or scene.sample_every
    progress = Progress(expected, enabled=not values["quiet"])
    start_step = sim.steps
    status, message, err_seen = loop.run(max_steps, sample_every, progress, resumed)
    signal.signal(signal.SIGINT, previous_handler)
    progress.close(finished=status in ("settled", "max_steps"))
    notes = [message] if message else []
    if writers.missing:
        notes.append(f"{len(writers.missing)} frames drawn before the checkpoint were missing")
    outputs = {"csv": "series.csv", "config": "config.json"}
    report = loop.final_checkpoint(status, err_seen, out, outputs, notes)
    status = writers.finish(status, outputs, notes)
    message = "; ".join(notes)
    series = writers.series
    try:
        result = scene.summary(series) if series.rows else {}
        if series.rows and "area_ratio" in series.columns:
            change = np.abs(series.column("area_ratio") - 1.0)
            result["max_area_change"] = float(change.max())
    except Exception as err:  # a broken summary is a failed run, with its traceback kept
        log.exception("the summary of the observables failed")
        result, status = {}, "failed"
        message = "; ".join([f"the summary of the observables failed: {type(err).__name__}: {err}"]
                            + notes)  # fmt: skip
    if status in ("max_steps", "settled") and scene.OBSERVABLES:
        why = None
        if result.get(scene.OBSERVABLES[0]) is None:
            status = "no_observable"
            why = f"the run ended before its {scene.OBSERVABLES[0]} was found"
        elif status == "max_steps":
            why = scene.undeveloped(series)
            status = "not_developed" if why else status
        if why:
            message = "; ".join([why, *notes])
    summary = {
        "scene": scene.NAME,
        "status": status,
        "message": message,
        "steps": sim.steps,
        "time_s": sim.time_s,
        "wall_time_s": time.perf_counter() - started,
        "stepping_s": loop.stepping_s,
        "stepping_without_compile_s": _without_first_stretch(
            loop.stepping_s, loop.first_stretch, sim.steps - start_step
        ),
        "outputs": outputs,
        **({"report": report} if report else {}),
        **result,
    }
    resume = None
    if status in ("interrupted", "window_closed") and "checkpoint" in outputs:
        resume = _resume_command(command, out / outputs["checkpoint"])
        summary["resume_command"] = resume
    summary["units"] = summary_units(summary, scene.SUMMARY_UNITS)
    write_json(out / "summary.json", summary)
    held = ("settled", "max_steps", "not_developed", "no_observable", "diverged")
    hold = window is not None and values["hold"] and status in held
    if hold:
        print(f"{scene.NAME}: the window stays open on the last frame; close it to finish")
    line = _last_line(scene, status, message, summary, out, resume)
    print(line, file=sys.stderr if status in ("diverged", "failed") else sys.stdout, flush=True)
    if hold:
        try:
            window.hold()
        except KeyboardInterrupt:
            pass
    return EXIT_CODES.get(status, 1)


EXIT_CODES = {
    "settled": 0,
    "max_steps": 0,
    "not_developed": 3,
    "no_observable": 3,
    "interrupted": 130,
    "window_closed": 130,
    "diverged": 1,
    "failed": 1,
}
"""Exit code of each status a run ends with (2, bad input, ends a run before it starts)."""


def _last_line(scene, status: str, message: str, summary: dict, out: Path, resume) -> str:
    """The console's last line: the observables only when they are results, else what happened
    and no number."""
    name, steps = scene.NAME, summary["steps"]
    ran = f"{steps} steps ({summary['time_s'] * 1e6:.1f} µs simulated, {summary['wall_time_s']:.1f} s)"
    if status in ("settled", "max_steps"):
        found = ", ".join(f"{k} {_short(summary.get(k))}" for k in scene.OBSERVABLES)
        return f"{name}: {status} after {ran}; {found}; results in {out}/"
    if status in ("interrupted", "window_closed"):
        how = "stopped by the user" if status == "interrupted" else "the window was closed"
        then = f"resume with: {resume}" if resume else "no checkpoint to resume from was written"
        return f"{name}: {status} ({how}) after {ran}; no result; {then}"
    if status in ("diverged", "failed"):
        return f"{name}: error: {status} after {ran}: {message}; no result; what was written is in {out}/"
    return f"{name}: {status} after {ran}: {message}; no result; the outputs so far are in {out}/"
