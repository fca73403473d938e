"""The one command line and run loop of every scene.

``main(SceneClass, argv)``: parse and check the parameters (exit 2 with one message on bad input,
before Taichi starts where the check allows), start Taichi, build the scene, write config.json,
then step in stretches between samples and frames: sample a CSV row, render a frame, report
progress, stop when the scene says its observable has settled or at ``--max-steps``. However the
run ends (settled, step limit, divergence, Ctrl-C) the frames so far are assembled into a GIF and
an MP4 and summary.json says how it ended. Exit codes: 0 done, 1 the run failed, 2 bad input, 130 stopped by Ctrl-C.
"""

import logging
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from tirbc import __version__, runtime
from tirbc.fluid.diagnostics import DivergenceError
from tirbc.io_utils import ensure_writable_dir
from tirbc.scenes.output import SeriesLog, assemble_animations, frame_path, write_json, write_png
from tirbc.scenes.params import COMMON_NAMES, SceneInputError, build_parser, resolve
from tirbc.scenes.progress import Progress
from tirbc.simulation import CouplingError

log = logging.getLogger(__name__)


def _error(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or (
        sys.platform in ("darwin", "win32")
    )


class _Window:
    """The live window: Taichi's GUI showing the rendered frames."""

    def __init__(self, title: str, size_hw):
        import taichi as ti

        h, w = size_hw
        self.gui = ti.GUI(title, res=(w, h))

    def show(self, image: np.ndarray) -> bool:
        self.gui.set_image(np.ascontiguousarray(np.flipud(image).transpose(1, 0, 2)) / 255.0)
        self.gui.show()
        return self.gui.running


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


def main(scene_cls, argv=None) -> int:
    prog = f"scenes/{scene_cls.NAME}.py"
    parser = build_parser(prog, scene_cls.__doc__ or "", scene_cls.PARAMS)
    args = parser.parse_args(argv)
    try:
        values = resolve(scene_cls.PARAMS, args)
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
        if values["gui"] and not _has_display():
            raise SceneInputError("--gui: no display found (DISPLAY is not set); run without --gui")
        scene_cls.check(values)
    except (SceneInputError, ValueError) as err:
        return _error(prog, str(err))
    runtime.init(arch=values["arch"], precision=values["precision"], threads=values["threads"])
    started = time.perf_counter()
    try:
        scene = scene_cls(values)
    except (SceneInputError, ValueError) as err:
        return _error(prog, str(err))
    return _run(scene, values, out, args, started)


def _run(scene, values: dict, out: Path, args, started: float) -> int:
    from tirbc.scenes.render import Renderer

    sim = scene.sim
    info = runtime.info()
    config = {
        "scene": scene.NAME,
        "tirbc_version": __version__,
        "command": " ".join([f"scenes/{scene.NAME}.py", *sys.argv[1:]]),
        "config_file": args.config,
        "backend": {"arch": info.arch, "precision": info.precision, "threads": info.threads},
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "parameters": {k: values[k] for k in values if k not in COMMON_NAMES},
        "numerics": {k: values[k] for k in values if k in COMMON_NAMES},
        "derived": scene.derived,
    }
    write_json(out / "config.json", config)
    frames_dir = out / "frames"
    frames_dir.mkdir(exist_ok=True)
    stale = [*frames_dir.glob("frame_*.png"), *(out / "vtk").glob("*.vtu")]
    stale += [out / f"{scene.NAME}.{ext}" for ext in ("gif", "mp4")] + [out / "summary.json"]
    for old in stale:
        old.unlink(missing_ok=True)
    every = values["every"]
    if every is None and values["frames"] > 0:
        expected = scene.expected_steps
        if values["max_steps"] is not None:
            expected = min(expected, values["max_steps"])
        every = max(1, expected // values["frames"])
    renderer = Renderer(scene.view, values["image_width"]) if every else None
    window = _Window(scene.TITLE, renderer.size) if values["gui"] and renderer else None
    vtk = None
    if values["vtk"]:
        from tirbc.scenes.vtk import VtkWriter

        vtk = VtkWriter(out / "vtk", sim.fluid.nx, sim.fluid.ny, sim.units.dx_m)
    series = SeriesLog(out / "series.csv", scene.COLUMNS)
    sample_every = values["sample_every"] or scene.sample_every
    max_steps = scene.max_steps
    if values["max_steps"] is not None:
        max_steps = min(max_steps, values["max_steps"])
    progress = Progress(max_steps, enabled=not values["quiet"])
    frames: list[Path] = []
    last_frame_step = -1

    def frame(row):
        nonlocal last_frame_step
        if renderer is None or last_frame_step == sim.steps:
            return True
        image = renderer.render(scene.frame_state(scene.label(row)))
        path = frame_path(frames_dir, len(frames))
        write_png(path, image)
        frames.append(path)
        last_frame_step = sim.steps
        if vtk is not None:
            u = sim.velocity() * (sim.units.dx_m / sim.units.dt_s)
            positions = _wrapped_positions(sim, scene.view.periodic_x)
            links = sim.cells.layout.links
            vtk.write(u, sim.covered_mask(), positions, sim.cells.velocities(), links)
        if window is not None:
            return window.show(image)
        return True

    status, message = "max_steps", ""
    try:
        row = scene.sample()
        series.append(row)
        frame(row)
        while sim.steps < max_steps:
            scene.before_chunk()
            if sim.steps >= max_steps:
                break
            next_sample = (sim.steps // sample_every + 1) * sample_every
            target = next_sample
            if every:
                target = min(target, (sim.steps // every + 1) * every)
            event = scene.next_event_step()
            if event is not None and event > sim.steps:
                target = min(target, event)
            n = min(target, max_steps) - sim.steps
            sim.run(n, check_every=n)
            row = None
            if sim.steps % sample_every == 0 or sim.steps >= max_steps:
                row = scene.sample()
                series.append(row)
                progress.update(sim.steps, scene.label(row))
                if values["settle"] and scene.settled(series):
                    status = "settled"
                    frame(row)
                    break
            if every and sim.steps % every == 0:
                if not frame(row if row is not None else scene.sample()):
                    status, message = "window_closed", "the live window was closed"
                    break
    except (DivergenceError, CouplingError) as err:
        status, message = "diverged", str(err)
    except KeyboardInterrupt:
        status, message = "interrupted", "stopped by the user (Ctrl-C)"
    except Exception as err:  # keep what was written; say what broke
        log.exception("the run failed")
        status, message = "failed", f"{type(err).__name__}: {err}"
    progress.close()
    notes = [message] if message else []
    outputs = {"csv": "series.csv", "config": "config.json"}
    try:
        if series.rows:
            series.flush()
        if status in ("max_steps", "settled") and renderer is not None and series.rows:
            frame(series.rows[-1])
        written, failures = assemble_animations(
            frames, out / f"{scene.NAME}.gif", out / f"{scene.NAME}.mp4", values["fps"]
        )
        outputs.update({k: f"{scene.NAME}.{k}" for k, ok in written.items() if ok})
        notes += [f"{k} not written: {e}" for k, e in failures.items()]
    except KeyboardInterrupt:
        status = "interrupted"
        notes.append("stopped by the user (Ctrl-C) while finishing the outputs")
    except Exception as err:  # the summary must still say how the run ended
        notes.append(f"finishing the outputs failed: {type(err).__name__}: {err}")
    outputs["frames"] = len(frames)
    message = "; ".join(notes)
    if vtk is not None:
        outputs["vtk_files"] = vtk.count
    try:
        result = scene.summary(series) if series.rows else {}
    except Exception as err:
        result = {}
        message += f"; the summary of the observables failed: {type(err).__name__}: {err}"
    summary = {
        "scene": scene.NAME,
        "status": status,
        "message": message,
        "steps": sim.steps,
        "time_s": sim.time_s,
        "wall_time_s": time.perf_counter() - started,
        "outputs": outputs,
        **result,
    }
    write_json(out / "summary.json", summary)
    print(
        f"{scene.NAME}: {status} after {sim.steps} steps ({sim.time_s * 1e6:.1f} µs simulated, "
        f"{summary['wall_time_s']:.1f} s); results in {out}/"
    )
    if status in ("diverged", "failed"):
        print(f"{scene.NAME}: error: {message}", file=sys.stderr)
        return 1
    if status == "interrupted":
        return 130
    return 0
