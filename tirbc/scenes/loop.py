"""The run loop of a scene: stepping in stretches between samples, frames, checkpoints and the
scene's events, with the live controls, the last good state and Ctrl-C handled between stretches."""

import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tirbc import checkpoint
from tirbc.fluid.diagnostics import DivergenceError
from tirbc.scenes.sinks import Writers
from tirbc.simulation import CouplingError

log = logging.getLogger(__name__)

CHECKPOINT_MINUTES = 5.0
"""Wall time between checkpoints when --checkpoint-every is not given."""
CHECK_EVERY = 100
"""Most steps between two health checks of the run (a stretch that ends where a row, frame, VTK
file or checkpoint is due is always checked first)."""
SNAPSHOT_COST_FACTOR = 200.0
"""The last good state is kept in memory, refreshed after a checked stretch once the wall time since
the last refresh is this many times what a refresh costs (at most 0.5% of the run; at 2% it was
56 refreshes, 0.6 s, of the default suspension's 34 s)."""


@dataclass(frozen=True)
class Cadence:
    """An output's cadence: due at every multiple of ``steps`` (None: never on its own)."""

    steps: int | None

    def due(self, step: int) -> bool:
        return bool(self.steps) and step % self.steps == 0

    def next_after(self, step: int) -> int | None:
        """The first step after ``step`` at which the output is due, or None."""
        return (step // self.steps + 1) * self.steps if self.steps else None


def failure_report(err, good: dict, out: Path) -> dict:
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


class Interrupt:
    """The run's Ctrl-C handler: the first Ctrl-C asks the loop to stop after the stretch it is
    in, at a state a checkpoint can hold; a second stops at once (KeyboardInterrupt)."""

    def __init__(self):
        self.asked = False

    def __call__(self, signum, frame):
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True


class RunLoop:
    """The run loop: steps in stretches between samples, frames, checkpoints and the scene's
    events; takes the live controls' changes at each frame; keeps the last good state and the
    periodic checkpoints; stops after the stretch in which ``interrupt`` was asked."""

    def __init__(
        self, scene, values: dict, out: Path, writers: Writers, control, sources, interrupt, every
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
        self.checked_at = scene.sim.steps  # the step of the last health check

    def sample(self) -> dict:
        """A row of the scene's observables and the control values in force."""
        return {**self.scene.sample(), **self.control.values()}

    def extra(self) -> dict:
        """A checkpoint's ``extra``: the parameters, the scene's state, the writers'."""
        return {
            "scene_name": self.scene.NAME,
            "values": self.values.as_dict(),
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

    def cadences(self, sample_every: int) -> dict[str, Cadence]:
        """Each output's cadence: rows, frames, VTK files (when not with the frames), checkpoints
        (when given in steps)."""
        return {
            "rows": Cadence(sample_every),
            "frames": Cadence(self.every),
            "vtk": Cadence(self.writers.vtk_every if self.writers.vtk is not None else None),
            "checkpoints": Cadence(self.checkpoint_every),
        }

    def next_stop(self, cadences: dict[str, Cadence], max_steps: int) -> int:
        """The step to run to: the first at which an output is due or the scene must get
        control, and at most ``max_steps``."""
        step = self.sim.steps
        stops = [c.next_after(step) for c in cadences.values()] + [max_steps]
        event = self.scene.next_event_step()
        if event is not None and event > step:
            stops.append(event)
        return min(s for s in stops if s is not None)

    def run(self, max_steps: int, sample_every: int, progress, resumed) -> tuple:
        """Step to the end; returns (status, message, the error that stopped it or None)."""
        sim, scene, series = self.sim, self.scene, self.writers.series
        cadences = self.cadences(sample_every)
        status, message, err_seen = "max_steps", "", None
        try:
            if not resumed:
                row = self.sample()
                series.append(row)
                self.frame(row)
                if cadences["vtk"].steps:
                    self.writers.vtk_file()
            self.after_checked_stretch()
            while sim.steps < max_steps:
                ticked = time.perf_counter()
                scene.before_chunk()
                if sim.steps >= max_steps:
                    break
                stop = self.next_stop(cadences, max_steps)
                n = stop - sim.steps
                # checked where anything is written or could be, and at least every CHECK_EVERY
                # steps; the scene's own events (every 20 steps in the detachment) need none
                checked = (
                    stop >= max_steps
                    or stop - self.checked_at >= CHECK_EVERY
                    or any(c.due(stop) for c in cadences.values())
                    or self.interrupt.asked
                )
                if checked:
                    sim.run(n, check_every=n)
                    self.checked_at = sim.steps
                else:
                    sim.step(n)
                self.stepping_s += time.perf_counter() - ticked
                if self.first_stretch is None:
                    self.first_stretch = (n, self.stepping_s)
                row = None
                if cadences["rows"].due(sim.steps) or sim.steps >= max_steps:
                    row = self.sample()
                    series.append(row)
                    progress.update(sim.steps, scene.label(row))
                    if self.values["settle"] and scene.settled(series):
                        status = "settled"
                        self.frame(row)
                        break
                if cadences["frames"].due(sim.steps):
                    if not self.frame(row if row is not None else self.sample()):
                        status, message = "window_closed", "the live window was closed"
                        break
                if cadences["vtk"].due(sim.steps):
                    self.writers.vtk_file()
                if not checked:
                    continue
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
            report = failure_report(err_seen, self.good, out)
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
