"""The scenes there are: the one list the batch runner, the scene listing and the tests read.

A scene is one module ``tirbc.scenes.<name>`` holding a :class:`~tirbc.scenes.base.Scene` subclass
whose ``NAME`` is ``<name>``, a script ``scenes/<name>.py`` that calls its ``main``, and an entry
here. The entry also says what a smoke run of the scene (ten nodes per cell diameter, 40 steps;
``tests/test_scenes.py``) needs and must report.
"""

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Entry:
    """One scene.

    Attributes:
        name: the scene's ``NAME``, module and script name.
        summary_keys: keys its summary.json always has.
        smoke_options: extra command-line options of a smoke run (e.g. room for a coarse cell).
        smoke_status: (status, exit code) a smoke run ends with.
    """

    name: str
    summary_keys: tuple[str, ...]
    smoke_options: tuple[str, ...] = ()
    smoke_status: tuple[str, int] = ("max_steps", 0)


SCENES = {
    e.name: e
    for e in (
        Entry(
            "impact",
            ("E_max", "E_min", "t_E_min_s", "E_final", "max_area_change", "model"),
            smoke_status=("not_developed", 3),  # 40 steps do not reach the wall
        ),
        Entry(
            "channel",
            ("deformation_index", "cell_velocity_um_s", "length_um", "max_area_change", "model"),
            smoke_options=("--width-um", "12"),
            smoke_status=("not_developed", 3),  # 40 steps do not settle the cell's shape
        ),
        Entry(
            "detachment",
            ("u_p_max_um_s", "detached", "first_rupture_step", "u_last_break_um_s")
            + ("patch_length_um", "max_area_change", "model"),
            smoke_options=("--width-um", "12"),
            smoke_status=("no_observable", 3),  # 40 steps break no bond
        ),
        Entry(
            "stenosis",
            ("deformation_index_max", "transit_time_ms", "deformation_index", "max_area_change")
            + ("model",),
            smoke_options=("--width-um", "12"),
            smoke_status=("not_developed", 3),  # 40 steps do not reach the narrowing
        ),
        Entry(
            "suspension",
            ("relative_apparent_viscosity", "tube_over_discharge_haematocrit")
            + ("cell_free_layer_um", "min_membrane_gap_nodes", "max_area_change", "model"),
            smoke_status=("not_developed", 3),  # 40 steps are far from the developed flow
        ),
    )
}
"""Name -> :class:`Entry`, in the order the listing shows them."""


def names() -> tuple[str, ...]:
    return tuple(SCENES)


def scene_class(name: str):
    """The Scene subclass of scene ``name`` (its module imported now)."""
    if name not in SCENES:
        raise ValueError(f"scene={name!r}: must be one of {', '.join(SCENES)}")
    module = importlib.import_module(f"tirbc.scenes.{name}")
    return next(
        v for v in vars(module).values() if getattr(v, "NAME", None) == name and isinstance(v, type)
    )
