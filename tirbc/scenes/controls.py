"""Changes made to a run while it goes on: the live window's controls, and the same changes from a
script (:class:`ScriptedControls`, for tests and for runs that repeat a session's changes).

A control is a :class:`Change`: its name, its value and the step it is made at. Every change goes
through :class:`LiveControl`, which applies it to the scene at run time (the parameters reach the
kernels as values, so nothing compiles again) and keeps the values now in force. The run loop
writes those values into every row of ``series.csv`` (``CONTROL_COLUMNS``) and samples a row at the
step of each change, so the file says what was changed and when.

Names:

* ``drive_scale``: the scene's drive over the one its parameters give (``Scene.set_drive_scale``:
  the channel's pressure gradient, the detachment's flow ramp, the impact's force on the cell);
* ``stiffness_scale``: every link's Ks over the model's (``CellModel.set_stiffness_scale``);
* ``field``: what the frames show, ``speed`` or ``vorticity``;
* ``pause`` (value True or False) and ``step`` (run to the next frame, then pause): window only,
  they change the run's pace, not its result.
"""

from __future__ import annotations

from dataclasses import dataclass

CONTROL_COLUMNS = ("drive_scale", "stiffness_scale")
"""The control values written into every row of ``series.csv``."""
FIELDS = ("speed", "vorticity")
"""What the frames can show."""


@dataclass(frozen=True)
class Change:
    """One control change: ``name`` (see the module), ``value``."""

    name: str
    value: object


class LiveControl:
    """Applies :class:`Change` s to a scene and its frames.

    Args:
        scene: the running :class:`~tirbc.scenes.base.Scene`.
        on_field: called with the new field's name when ``field`` changes (the frames' drawer).
    """

    def __init__(self, scene, on_field=None):
        self.scene, self.on_field = scene, on_field
        self.paused = False
        self.step_once = False
        self.field = scene.view.field

    def values(self) -> dict:
        """The control values in force, for a row of ``series.csv``."""
        return {
            "drive_scale": float(self.scene.drive_scale),
            "stiffness_scale": float(self.scene.sim.cells.stiffness_scale),
        }

    def apply(self, change: Change) -> bool:
        """Apply one change; returns whether it changed the run's physics (then the caller
        samples a row). Raises ValueError (nothing changed) for a value out of range or an
        unknown name."""
        name, value = change.name, change.value
        physics = False
        if name == "drive_scale":
            self.scene.set_drive_scale(float(value))
            physics = True
        elif name == "stiffness_scale":
            self.scene.sim.cells.set_stiffness_scale(float(value))
            physics = True
        elif name == "field":
            if value not in FIELDS:
                raise ValueError(f"field={value!r}: must be one of {', '.join(FIELDS)}")
            self.field = value
            if self.on_field is not None:
                self.on_field(value)
        elif name == "pause":
            self.paused = bool(value)
            self.step_once = False
        elif name == "step":
            self.paused, self.step_once = False, True
        else:
            raise ValueError(f"control {name!r}: unknown (drive_scale, stiffness_scale, field, "
                             "pause, step)")  # fmt: skip
        return physics


class ScriptedControls:
    """Changes made at given steps, as the window would make them: ``{step: [Change, ...]}``.
    The run asks for them at each frame (:meth:`poll`), so a change takes effect at the first
    frame at or after its step."""

    def __init__(self, script: dict[int, list[Change]]):
        self.script = {int(k): list(v) for k, v in script.items()}

    def poll(self, step: int) -> list[Change]:
        due = sorted(k for k in self.script if k <= step)
        return [change for k in due for change in self.script.pop(k)]
