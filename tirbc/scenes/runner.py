"""The one command line of every scene, and how a run starts and ends.

``main(SceneClass, argv)``: parse and check the parameters (exit 2 with one message on bad input,
before Taichi starts where the check allows), start Taichi, build the scene, write config.json,
then step in stretches between samples and frames: sample a CSV row, render a frame, report
progress, stop when the scene says its observable has settled or at ``--max-steps``. However the
run ends (settled, step limit, divergence, Ctrl-C) the frames so far are assembled into a GIF and
an MP4 and summary.json says how it ended. The stepping is :mod:`tirbc.scenes.loop`'s, the outputs
:mod:`tirbc.scenes.sinks`', the window :mod:`tirbc.scenes.window`'s. Exit codes: 0 done, 1 the run failed, 2 bad input,
3 the run ended without its observable (a null in summary.json), 130 stopped by Ctrl-C.
"""

import logging
import math
import platform
import shlex
import signal
import sys
import time
from pathlib import Path

import numpy as np

from tirbc import __version__, checkpoint, runtime
from tirbc.convergence import numerical_error
from tirbc.io_utils import ensure_writable_dir
from tirbc.scenes.controls import LiveControl
from tirbc.scenes.loop import Interrupt, RunLoop
from tirbc.scenes.metadata import software_versions, summary_units
from tirbc.scenes.output import write_json
from tirbc.scenes.params import COMMON_NAMES, SceneInputError, build_parser, resolve
from tirbc.scenes.progress import Progress
from tirbc.scenes.resume import command_line, read_resume, resume_command
from tirbc.scenes.rundir import RUN_LOG, OutputLock, RunLog
from tirbc.scenes.sinks import FrameOutput, Writers, start_frame_worker
from tirbc.scenes.window import LiveWindow, display_problem

log = logging.getLogger(__name__)


def _error(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def _short(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


SCATTER_WORDS = {"seed": "seeds", "offset_nodes": "the cell's sub-node placements"}
"""What the last line calls the starts a study over starts varied (its ``scatter_parameter``)."""


def _lattice_error(key: str, errors: dict, scatter: str = "seed") -> str:
    """The last line's note on an observable with a recorded numerical error, such as
    " (lattice error 2.7%)" (" of E_min - 1" where the study measured the change; ", one run's
    scatter over seeds 0.69%" where it ran several seeds, ``scatter`` naming what they varied),
    else ""."""
    for name, error in errors.items():
        if name == key or name.startswith(f"{key} - "):
            of = "" if name == key else f" of {name}"
            spread = error.get("run_scatter")
            words = SCATTER_WORDS.get(scatter, scatter)
            note = "" if spread is None else f", one run's scatter over {words} {_percent(spread)}"
            return f" (lattice error {_percent(error['relative'])}{of}{note})"
    return ""


def _percent(fraction: float) -> str:
    """A relative error in per cent, two significant figures ("2.7%", "0.83%", "103%")."""
    value = 100.0 * fraction
    return f"{value:.2g}%" if value < 99.5 else f"{value:.0f}%"


def _studied_keys(scene, summary: dict, errors: dict) -> tuple:
    """The observables of the last line: the scene's own, then those a study recorded an error
    of at this run's settings that the summary holds (the realistic cell's flattening in the
    impact, whose own observables are E_min and E_max)."""
    extra = []
    for name in errors:
        key = name.split(" - ")[0]
        if key not in scene.OBSERVABLES and key not in extra and summary.get(key) is not None:
            extra.append(key)
    return (*scene.OBSERVABLES, *extra)


def without_first_stretch(stepping_s: float, first, steps_done: int) -> float | None:
    """Stepping time with the first stretch (where the kernels compile, or load from the cache)
    replaced by the run's mean time per step after it; None when there was no second stretch."""
    if first is None or steps_done <= first[0]:
        return None
    per_step = (stepping_s - first[1]) / (steps_done - first[0])
    return stepping_s - first[1] + per_step * first[0]


def _check_outputs(values) -> None:
    """SceneInputError for outputs that cannot be written as asked: a window or VTK files
    without frames to follow, a VTK cadence without VTK files."""
    no_frames = values["frames"] == 0 and values["every"] is None
    if no_frames and values["gui"]:
        raise SceneInputError(
            "--gui with --frames=0: the window shows the frames; give --frames > 0 or --every"
        )
    if no_frames and values["vtk"] and values["vtk_every"] is None:
        raise SceneInputError(
            "--vtk with --frames=0: VTK files follow the frames unless --vtk-every is given; "
            "give --frames > 0, --every or --vtk-every"
        )
    if values["vtk_every"] is not None and not values["vtk"]:
        raise SceneInputError(
            f"--vtk-every={values['vtk_every']} without --vtk: no VTK files are written"
        )


def main(scene_cls, argv=None, controls=None) -> int:
    """Run a scene from its command line ``argv``; returns the exit code. ``controls``: an object
    with ``poll(step) -> list[Change]`` (:class:`~tirbc.scenes.controls.ScriptedControls`),
    asked at every frame for changes, as the live window is."""
    prog = f"scenes/{scene_cls.NAME}.py"
    parser = build_parser(prog, scene_cls.__doc__ or "", scene_cls.PARAMS)
    args = parser.parse_args(argv)
    # every check first, before Taichi starts and before anything in --out is touched
    try:
        values = resolve(scene_cls.PARAMS, args, scene_cls.Spec)
        if values["out"] is None and values["resume"]:
            out = Path(values["resume"]).parent  # a resumed run writes beside its checkpoint
        else:
            out = Path(values["out"] or Path("results") / scene_cls.NAME)
        values = values.replace(out=str(out))
        try:
            ensure_writable_dir(out)
        except ValueError as err:
            raise SceneInputError(f"--out={str(out)!r}: {err}") from None
        _check_outputs(values)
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
        values, networks = scene_cls.preflight(values, plan)
        resumed = read_resume(values, scene_cls) if values["resume"] else None
        lock = OutputLock(out)
    except (SceneInputError, ValueError) as err:
        return _error(prog, str(err))
    with lock:
        worker = start_frame_worker(values)  # starts while Taichi and the scene do
        try:
            runtime.init(
                arch=values["arch"], precision=values["precision"], threads=values["threads"]
            )
            started = time.perf_counter()
            try:
                scene = scene_cls(values, plan, networks)
            except (SceneInputError, ValueError) as err:
                return _error(prog, str(err))
            if resumed is not None:
                try:
                    checkpoint.load(values["resume"], scene.sim)
                    scene.restore_state(resumed["scene"])
                except (ValueError, TypeError, AttributeError) as err:
                    return _error(prog, f"--resume={values['resume']!r}: {err}")
            previous_handler = signal.getsignal(signal.SIGINT)
            command = command_line(scene_cls.NAME, sys.argv[1:] if argv is None else argv)
            try:
                with RunLog(out / RUN_LOG):
                    return _run(
                        scene, values, out, args, started, resumed, worker, controls, command
                    )
            finally:  # _run's own Ctrl-C handler, gone however it ended
                signal.signal(signal.SIGINT, previous_handler)
        finally:
            if worker is not None:
                worker.close()


def _config(scene, values: dict, args, command) -> dict:
    """config.json: what ran, on what, with which parameters and derived numbers."""
    info = runtime.info()
    return {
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


def _frame_cadence(scene, values: dict) -> tuple[int, int, int | None]:
    """(max_steps, expected steps, steps between frames or None)."""
    max_steps = scene.max_steps
    if values["max_steps"] is not None:
        max_steps = min(max_steps, values["max_steps"])
    expected = min(scene.expected_steps, max_steps)
    every = values["every"]
    if every is None and values["frames"] > 0:
        # --frames N over the expected run, its first step and its last among them
        every = max(1, math.ceil(expected / max(1, values["frames"] - 1)))
    return max_steps, expected, every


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
    ``command``: the run's command line as :func:`command_line` gives it."""
    sim = scene.sim
    max_steps, expected, every = _frame_cadence(scene, values)
    drawing = None
    if every:
        animations = (out / f"{scene.NAME}.gif", out / f"{scene.NAME}.mp4", values["fps"])
        drawing = FrameOutput(scene.view, values["image_width"], animations, worker)
    elif worker is not None:
        worker.close()
    try:
        window = LiveWindow(scene.TITLE, drawing.size) if values["gui"] and drawing else None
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
    interrupt = Interrupt()
    previous_handler = signal.signal(signal.SIGINT, interrupt)
    write_json(out / "config.json", _config(scene, values, args, command))
    writers = Writers(scene, values, out, resumed, drawing, window)
    loop = RunLoop(scene, values, out, writers, control, sources, interrupt, every)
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
    status, message, result = _results(scene, writers.series, status, notes, values.physics())
    summary = {
        "scene": scene.NAME,
        "status": status,
        "message": message,
        "steps": sim.steps,
        "time_s": sim.time_s,
        "wall_time_s": time.perf_counter() - started,
        "stepping_s": loop.stepping_s,
        "stepping_without_compile_s": without_first_stretch(
            loop.stepping_s, loop.first_stretch, sim.steps - start_step
        ),
        "outputs": outputs,
        **({"report": report} if report else {}),
        **result,
    }
    resume = None
    if status in ("interrupted", "window_closed") and "checkpoint" in outputs:
        resume = resume_command(command, out / outputs["checkpoint"])
        summary["resume_command"] = resume
    summary["units"] = summary_units(summary, scene.SUMMARY_UNITS)
    write_json(out / "summary.json", summary)
    return _finish(scene, window, values, status, message, summary, out, resume)


def _results(scene, series, status: str, notes: list, physics: dict) -> tuple[str, str, dict]:
    """(status, message, the scene's results): a run that reached its end without its observable,
    or before its observable developed, says so in its status; a broken summary is a failed run.
    A result at the settings of a recorded convergence study (``physics``: the spec's) carries
    the study's numerical error."""
    message = "; ".join(notes)
    try:
        result = scene.summary(series) if series.rows else {}
        if series.rows and "area_ratio" in series.columns and "max_area_change" not in result:
            change = np.abs(series.column("area_ratio") - 1.0)
            result["max_area_change"] = float(change.max())
    except Exception as err:  # a broken summary is a failed run, with its traceback kept
        log.exception("the summary of the observables failed")
        why = f"the summary of the observables failed: {type(err).__name__}: {err}"
        return "failed", "; ".join([why, *notes]), {}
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
    if status in ("max_steps", "settled"):
        defaults = {p.name: p.default for p in scene.PARAMS}
        result.update(numerical_error(scene.NAME, physics, defaults=defaults))
    return status, message, result


def _finish(scene, window, values, status, message, summary, out, resume) -> int:
    """Print the last line, hold the window open where asked; returns the exit code."""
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
        study = summary.get("numerical_error", {})
        errors = study.get("observables", {})
        scatter = study.get("scatter_parameter", "seed")
        found = ", ".join(
            f"{k} {_short(summary.get(k))}{_lattice_error(k, errors, scatter)}"
            for k in _studied_keys(scene, summary, errors)
        )
        return f"{name}: {status} after {ran}; {found}; results in {out}/"
    if status in ("interrupted", "window_closed"):
        how = "stopped by the user" if status == "interrupted" else "the window was closed"
        then = f"resume with: {resume}" if resume else "no checkpoint to resume from was written"
        return f"{name}: {status} ({how}) after {ran}; no result; {then}"
    if status in ("diverged", "failed"):
        return f"{name}: error: {status} after {ran}: {message}; no result; what was written is in {out}/"
    return f"{name}: {status} after {ran}: {message}; no result; the outputs so far are in {out}/"
