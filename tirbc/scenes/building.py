"""The building blocks of a scene: the cell from its parameter values (paper or physical units,
scaled with the lattice), the walled periodic channel, the pressure push, the coupling and the
Simulation, and the derived numbers config.json reports. Pure functions of the values."""

import math

from tirbc.cell.forces import PressureGradient
from tirbc.cell.geometry import EvansFung, particle_spacing
from tirbc.cell.laws import RingLaw
from tirbc.cell.params import MODELS, CellParams, Dynamics, Integrator, scaled_for_similarity
from tirbc.coupling import CellForce, CouplingConfig, Refill
from tirbc.fluid.boundaries import Axis, Periodic, Side, Wall
from tirbc.fluid.config import FluidConfig
from tirbc.fluid.rasterize import SOLID
from tirbc.fluid.solver import FluidSolver
from tirbc.scenes.params import SceneInputError
from tirbc.scenes.render import Scene2D
from tirbc.units import FlowScaling, PaperUnits


def cell_params(values: dict, flow: FlowScaling) -> CellParams:
    """The cell from the scene's values, scaled with the lattice (viscosity, Ks, Av and the
    moduli divided by the similarity factor). Paper models keep their paper-unit numbers visible
    and carry the force scale; a physical model (``red-cell``) gives Ks = modulus d_p and
    Av = viscosity d_p in newtons (a force scale of 1 N per unit)."""
    model = cell_model(values)
    if model["physical"]:
        depth = particle_spacing(EvansFung(), CellParams().n_membrane)
        links = {
            "ks_membrane_paper": model["membrane_modulus_n_m"] * depth,
            "av_membrane_paper": model["membrane_viscosity_n_s_m"] * depth,
            "paper_units": PaperUnits(1.0),
        }
    else:
        links = {
            "ks_membrane_paper": values["ks_membrane"],
            "av_membrane_paper": values["av_membrane"],
            "paper_units": PaperUnits(model["force_scale_n_per_paper"]),
        }
    try:
        params = CellParams(
            **links,
            ks_cytosol_paper=values["ks_cytosol"],
            av_cytosol_paper=values["av_cytosol"],
            bending_modulus_j=model["bending_modulus_j"],
            area_modulus_pa=model["area_modulus_pa"],
            cytosol=model["cytosol"],
            ring_law=RingLaw(model["ring_law"]),
            max_strain=model["fene_max_strain"] or math.inf,
            cell_mass_kg=values["cell_mass_pg"] * 1e-15,
        )
    except ValueError as err:
        raise SceneInputError(f"--model={values['model']}: {err}") from None
    return scaled_for_similarity(params, flow.similarity)


def refuse_drag_next_to_wall(values: dict, measured: str) -> None:
    """SceneInputError for ``--coupling=drag`` in a scene with a cell at a wall, where the seed's
    drag coupling was measured unstable (``measured`` says how)."""
    if values["coupling"] == "drag":
        raise SceneInputError(
            "--coupling=drag: the seed's drag coupling is not stable next to a wall in this scene "
            f"(measured: {measured}); use --coupling=momentum_exchange"
        )


def walled_channel(
    values: dict, nx: int, ny: int, body_force=None, obstacles=(), forced: bool = False
) -> FluidSolver:
    """The scenes' lattice: periodic along x, half-way walls at the bottom and the top, the
    scene's tau and streaming (``--streaming``; its default picks two arrays at the scenes' own
    sizes, where in place gains nothing and compiles longer, docs/performance.md); ``body_force`` (lattice
    units) turns Guo forcing on, as ``forced`` does for a force set later; ``obstacles``:
    :class:`~tirbc.fluid.boundaries.Obstacle` s inside the channel (a narrowing, a post)."""
    return FluidSolver(
        FluidConfig(
            nx=nx,
            ny=ny,
            tau=values["tau"],
            boundaries=(Periodic(Axis.X), Wall(Side.BOTTOM), Wall(Side.TOP), *obstacles),
            **({} if body_force is None else {"body_force": body_force}),
            forced=forced,
            streaming=values["streaming"],
        )
    )


def poiseuille_body_force(nu_lu: float, mean_lu: float, ny: int) -> float:
    """Body force (lattice units) of plane Poiseuille flow with mean velocity ``mean_lu`` between
    half-way walls ``ny`` nodes apart: mean = g W^2 / (12 nu)."""
    return 12.0 * nu_lu * mean_lu / ny**2


def pressure_push(values: dict, sim, body_force_lu: float):
    """The push of the drive's pressure gradient on the fluid the cells enclose
    (:class:`~tirbc.cell.forces.PressureGradient`, along +x), added to ``sim`` when
    --pressure-push is on (else None): G = ρ g, g the lattice's body force in SI."""
    if not values["pressure_push"]:
        return None
    units = sim.units
    term = PressureGradient(sim.cells, pressure_gradient_pa_m(units, body_force_lu), sim.depth_m)
    sim.add_force(term)
    return term


def pressure_gradient_pa_m(units, body_force_lu: float) -> float:
    """G = ρ g [Pa/m] of a body force ``body_force_lu`` (lattice units) on the fluid."""
    return units.rho_kg_m3 * units.acceleration_to_si(body_force_lu)


def walled_view(values: dict, nx: int, ny: int, dx_m: float, title: str, fluid=None):
    """The frames' Scene2D of a walled_channel; the colour scale tops at --color-max, or at each
    frame's own range without it; the obstacle nodes of ``fluid`` (a FluidSolver) drawn grey."""
    solid = None if fluid is None else fluid.raster.flag == SOLID
    return Scene2D(
        nx=nx,
        ny=ny,
        dx_m=dx_m,
        walls=("bottom", "top"),
        periodic_x=True,
        field=values["field"],
        scale=values["color_max"],
        title=title,
        solid=solid if solid is not None and solid.any() else None,
    )


PAPER_CONSTANTS = ("ks_membrane", "av_membrane", "ks_cytosol", "av_cytosol")

DEFAULT_FENE_MAX_STRAIN = 1.0
"""--fene-max-strain when --ring-law=fene is chosen for a model whose own law is not FENE."""


def cell_model(values: dict) -> dict:
    """The cell model's effective constants: ``--model``'s defaults (:data:`MODELS`) under any of
    --force-scale, --membrane-modulus, --membrane-viscosity, --bending-modulus, --area-modulus,
    --cytosol, --ring-law, --fene-max-strain given (physical values, before the similarity
    scaling). SceneInputError for a flag the model does not take."""
    defaults = MODELS[values["model"]]
    physical = defaults.physical
    flag = f"--model={defaults.name}"
    for name in ("membrane_modulus", "membrane_viscosity"):
        if values.get(name) is not None and not physical:
            raise SceneInputError(
                f"--{name.replace('_', '-')}={values[name]:g}: {flag} takes its ring's constants "
                "in paper units (--ks-membrane, --av-membrane); --model red-cell takes this one"
            )
    if physical and values.get("force_scale") is not None:
        raise SceneInputError(
            f"--force-scale={values['force_scale']:g}: {flag} gives its constants in physical "
            "units (--membrane-modulus, --membrane-viscosity), not in paper units"
        )
    if physical and values.get("cytosol"):
        raise SceneInputError(
            f"--cytosol=true: {flag} is the membrane ring around an incompressible interior "
            "(the area penalty), without the seed's cytosol links"
        )

    def pick(name, default):
        return default if values.get(name) is None else float(values[name])

    law = values.get("ring_law") or defaults.ring_law.value
    fene = law == RingLaw.FENE.value
    own_max = defaults.max_strain if defaults.ring_law is RingLaw.FENE else DEFAULT_FENE_MAX_STRAIN
    out = {"model": defaults.name, "physical": physical}
    if physical:
        out["membrane_modulus_n_m"] = pick("membrane_modulus", defaults.membrane_modulus_n_m)
        out["membrane_viscosity_n_s_m"] = pick(
            "membrane_viscosity", defaults.membrane_viscosity_n_s_m
        )
    else:
        out["force_scale_n_per_paper"] = pick(
            "force_scale", defaults.force_scale.newton_per_paper_force
        )
    return {
        **out,
        "bending_modulus_j": pick("bending_modulus", defaults.bending_modulus_j),
        "area_modulus_pa": pick("area_modulus", defaults.area_modulus_pa),
        "cytosol": defaults.cytosol if values.get("cytosol") is None else bool(values["cytosol"]),
        "ring_law": law,
        "fene_max_strain": pick("fene_max_strain", own_max) if fene else None,
    }


def link_flags(values: dict) -> str:
    """The flags that set the links' constants, with their values (for messages)."""
    model = cell_model(values)
    if model["physical"]:
        text = (
            f"--membrane-modulus={model['membrane_modulus_n_m']:g}, --membrane-viscosity="
            f"{model['membrane_viscosity_n_s_m']:g}"
        )
    else:
        text = ", ".join(f"--{n.replace('_', '-')}={values[n]:g}" for n in PAPER_CONSTANTS)
    if model["ring_law"] == RingLaw.FENE.value:
        text += f", --ring-law=fene, --fene-max-strain={model['fene_max_strain']:g}"
    return text


def cell_summary(values: dict) -> dict:
    """The cell's model and constants, for summary.json: Ks, Av in paper units (comparable with
    the seed) for the paper models, the membrane's modulus and viscosity for a physical one."""
    model = cell_model(values)
    paper = {} if model["physical"] else {f"{n}_paper": values[n] for n in PAPER_CONSTANTS}
    return {**paper, **model}


def coupling_config(values: dict) -> CouplingConfig:
    return CouplingConfig(
        force=CellForce(values["coupling"]),
        refill=Refill(values["refill"]),
        cell_substeps=cell_substeps(values),
    )


def cell_substeps(values: dict) -> int:
    """--cell-substeps, given or chosen by :meth:`Scene.preflight`."""
    n = values["cell_substeps"]
    if n is None:
        raise ValueError(
            "cell_substeps is not chosen yet: use the values the scene's preflight(values, plan) "
            "returns"
        )
    return int(n)


def cell_dynamics(values: dict, dt_s: float) -> Dynamics:
    """The cells' integrator and time step: the lattice's ``dt_s`` over --cell-substeps."""
    return Dynamics(dt_s=dt_s / cell_substeps(values), integrator=Integrator(values["integrator"]))


def build_simulation(values: dict, fluid, cells, units, coupling):
    """The Simulation, with a cell that does not fit the lattice reported as bad input naming
    the parameters that set the fit."""
    from tirbc.simulation import Simulation

    try:
        return Simulation(fluid, cells, units, coupling)
    except ValueError as err:
        raise SceneInputError(
            f"--resolution={values['resolution']}: {err}; change the resolution or the scene's "
            "geometry (gap, width, length)"
        ) from None


def lattice_summary(flow: FlowScaling, nx: int, ny: int) -> dict:
    """The derived lattice, for config.json."""
    u = flow.units
    return {
        "nx": nx,
        "ny": ny,
        "dx_m": u.dx_m,
        "dt_s": u.dt_s,
        "tau": flow.tau,
        "velocity_lu": flow.velocity_lu,
        "mach": flow.velocity_lu / math.sqrt(1 / 3),
        "similarity_factor": flow.similarity.factor,
        "reynolds_physical": flow.reynolds_physical,
        "reynolds_model": flow.reynolds_model,
    }
