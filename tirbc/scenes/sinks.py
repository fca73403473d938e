"""What a run writes as it steps: the CSV rows, the frames (drawn in a worker process or here), the
VTK files, the live window's image, and at the end the GIF and MP4. Each has its cadence (the
run loop's :class:`~tirbc.scenes.loop.Cadence`): rows every --sample-every steps, frames every
--every (or --frames over the run), VTK files with the frames or every --vtk-every steps."""

import logging
from pathlib import Path

import numpy as np

from tirbc.scenes.controls import CONTROL_COLUMNS
from tirbc.scenes.frame_worker import FrameWorker, WorkerFailed
from tirbc.scenes.output import SeriesLog, assemble_animations, frame_path, write_png

log = logging.getLogger(__name__)


class FrameOutput:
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


def wrapped_positions(sim, periodic_x: bool) -> np.ndarray:
    """Particle positions (n, 2) [m] with each cell moved by whole periods into the domain."""
    pos = sim.cells.positions()
    if periodic_x:
        period = sim.fluid.nx * sim.units.dx_m
        x0 = -0.5 * sim.units.dx_m
        for s in sim.cells.slices:
            centre = pos[s.membrane, 0].mean()
            pos[s.particles, 0] -= np.floor((centre - x0) / period) * period
    return pos


def frame_index(path: Path) -> int:
    try:
        return int(path.stem.split("_")[-1])
    except ValueError:
        return -1


def start_frame_worker(values: dict):
    """A :class:`FrameWorker` when the run draws frames and no window shows them, else None
    (also when it cannot start: the frames are then drawn in this process)."""
    if values["gui"] or (values["frames"] == 0 and values["every"] is None):
        return None
    try:
        return FrameWorker()
    except WorkerFailed as err:
        log.warning("%s; the frames are drawn in this process", err)
        return None


class Writers:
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
        stale = [p for p in self.frames_dir.glob("frame_*.png") if frame_index(p) >= kept]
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
        self.vtk_every = values["vtk_every"]  # None: a VTK file with each frame
        self.last_vtk_step = -1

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
        if self.vtk_every is None:
            self.vtk_file()
        return True, image

    def vtk_file(self) -> None:
        """Write the VTK files of the state now (with --vtk), unless they were written at this
        step."""
        sim = self.scene.sim
        if self.vtk is None or self.last_vtk_step == sim.steps:
            return
        self.last_vtk_step = sim.steps
        positions = wrapped_positions(sim, self.scene.view.periodic_x)
        self.vtk.write(
            sim.time_s,
            sim.fluid.density(),
            sim.velocity(),
            sim.covered_mask(),
            positions,
            sim.cells.velocities(),
        )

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
