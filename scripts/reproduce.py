"""Regenerate the seed's Figs. 7, 8, 11 and Table 1 with the scenes, each as a CSV and a PNG, and
print as the last line one JSON object with the numbers.

    python scripts/reproduce.py --table1     # u_p,max of the seven cells; bond stiffness fitted on row "0"
    python scripts/reproduce.py --table1 --sensitivity  # and each variant's slope per constant
    python scripts/reproduce.py --fig7       # impact E_max, E_min against Av at Ks = 5e5
    python scripts/reproduce.py --fig8       # impact E_max, E_min against Ks at Av = 100
    python scripts/reproduce.py --fig11      # channel DI against the mean flow velocity
    python scripts/reproduce.py --all [--workers 2] [--scheduler tcp://host:8786]
        [--hochmuth ../shared/reference/hochmuth1970_capillary_length.csv]

Runs go through the resumable sweep runner (tirbc.batch) into <out>/runs/: run again, a
finished case is not recomputed. Cost on 2 cores: Table 1 about 15 minutes at the detachment's
60 nodes per diameter (--sensitivity, at 20 nodes, about 30 more), Figs. 7 and 8 a few minutes
each, Fig. 11 about 4 minutes.

Figs. 7 and 8 run the seed's pure network (``model`` "seed"), whose area can change, at the
impact's 12 nodes per cell diameter and again at 20, to say how much of E_min is the lattice.

Table 1's sensitivities (``--sensitivity``): for each variant of the detachment (:data:`VARIANTS`:
what a bond is, and the particles' dynamics), row "0" is run with one constant changed at a time
(:data:`PERTURBATIONS`), and ``sensitivity[variant][constant]`` is d ln u_p,max / d ln(constant),
set beside the seed's (:data:`SEED_SENSITIVITY`). They run at 20 nodes per diameter
(:data:`SENSITIVITY_AT`), with k_b fitted there, where the table runs at the scene's 60.

Table 1 and its calibration. The seed leaves the bonds open; u_p,max of a cell held by bonds that
break at a fixed stretch grows in proportion to their stiffness k_b. k_b is fitted on row "0" alone
(one run at the scene's default, k_b scaled by 42.3 / u_p,max, one run to check) and the six other
rows are predictions at that k_b. The force scale stays the scenes' default: one number cannot fix
two constants, and u_p,max hardly depends on it (the cell is rigid next to its bonds).

Fig. 11 sets the channel's cell lengths beside Hochmuth et al. (1970), read from ``--hochmuth``
(by default ../shared/reference/hochmuth1970_capillary_length.csv beside the project); see
:func:`hochmuth_comparison` for the rule.
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

PROJECT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(PROJECT))

from tirbc.batch import Case, run_sweep  # noqa: E402
from tirbc.calibration import read_hochmuth  # noqa: E402
from tirbc.io_utils import (  # noqa: E402
    atomic_save_figure,
    atomic_write_csv,
    atomic_write_text,
    ensure_writable_dir,
)
from tirbc.study import towards_one, trend  # noqa: E402

TABLE1 = (
    # case, Ks_mem, Ks_cyt, Av_mem, Av_cyt, u_p_max [µm/s] (the seed's Table 1)
    ("+10%", 1.74e6, 1.58e5, 57.9, 12.4, 44.5),
    ("+5%", 1.66e6, 2.50e5, 55.2, 11.9, 43.4),
    ("0", 1.58e6, 2.38e5, 52.6, 11.3, 42.3),
    ("-5%", 1.50e6, 2.26e5, 50.0, 10.7, 41.3),
    ("-10%", 1.42e6, 2.14e5, 47.3, 10.2, 40.2),
    ("elastic", 1.0e6, 1.0e5, 25.0, 5.0, 38.5),
    ("stiff", 2.0e6, 5.0e5, 100.0, 50.0, 47.8),
)
"""The seed's +10% row prints Ks_cyt = 1.58e5, which breaks the +10% pattern (2.62e5); it is run
as printed, and once more with 2.62e5 as a variant outside the error statistics."""
PLUS10_CORRECTED = ("+10% (Ks_cyt 2.62e5)", 1.74e6, 2.62e5, 57.9, 12.4, 44.5)


def default_param(name: str):
    """The detachment scene's default of parameter ``name``."""
    from tirbc.scenes.detachment import Detachment

    return next(p.default for p in Detachment.PARAMS if p.name == name)


def default_bond_stiffness() -> float:
    """The detachment scene's default k_b [N/m], the first guess of the fit."""
    return default_param("bond_stiffness")


FIG7_AV = (5.0, 10.0, 25.0, 50.0, 75.0, 100.0)
FIG7_KS = 5e5
FIG8_KS = (2.5e5, 5e5, 7.5e5, 1e6, 1.5e6, 2e6)
FIG11_U = (100.0, 250.0, 500.0, 750.0, 1000.0, 1250.0, 1500.0)


def cell(ks_mem, ks_cyt, av_mem, av_cyt) -> dict:
    return {
        "ks_membrane": ks_mem,
        "ks_cytosol": ks_cyt,
        "av_membrane": av_mem,
        "av_cytosol": av_cyt,
    }


def _plot(path, draw):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    draw(ax)
    fig.tight_layout()
    atomic_save_figure(fig, path)
    plt.close(fig)


FIT_TOLERANCE = 0.002
"""The fit of k_b on row "0" stops when u_p,max is this close to the seed's (relative)."""
FIT_RUNS = 6
"""At most this many runs of row "0" for the fit."""
SEED_ORDER = ("elastic", "-10%", "-5%", "0", "+5%", PLUS10_CORRECTED[0], "stiff")
"""The seed's u_p,max rises strictly along these rows (the +10% row with Ks_cyt corrected)."""
EXPONENT_ROWS = {"-10%": 0.90, "-5%": 0.95, "0": 1.00, "+5%": 1.05, PLUS10_CORRECTED[0]: 1.10}
"""Rows that scale all four constants together, and their scale."""


def fit_bond_stiffness(sweep, row, guess: float, at=None) -> tuple[float, list[dict]]:
    """k_b [N/m] at which ``row`` lets go at the seed's u_p,max: secant steps on u_p,max(k_b)
    (close to proportional, not exactly), from ``guess``, the runs at the scene's defaults but
    for the parameters ``at`` (such as a resolution); returns k_b and every run of the fit."""
    target = row[5]
    runs = []
    at = at or {}

    def run(k_b):
        s = sweep([Case("detachment", {**cell(*row[1:5]), **at, "bond_stiffness": k_b})])[0]
        u = s.get("u_p_max_um_s")
        if u is None:
            raise RuntimeError(
                f"row {row[0]!r} at bond_stiffness={k_b:.6g}: no u_p,max ({s.get('status')}: "
                f"{s.get('message')})"
            )
        runs.append({"bond_stiffness_n_m": k_b, "u_p_max_um_s": u})
        return u

    k0, u0 = guess, run(guess)
    k1 = float(f"{k0 * target / u0:.4g}")
    while abs(u0 / target - 1) > FIT_TOLERANCE and len(runs) < FIT_RUNS:
        u1 = run(k1)
        if abs(u1 / target - 1) <= FIT_TOLERANCE or u1 == u0:
            k0, u0 = k1, u1
            break
        k0, u0, k1 = k1, u1, float(f"{k1 + (target - u1) * (k1 - k0) / (u1 - u0):.4g}")
    return k0, runs


def exponent(rows) -> float | None:
    """Least-squares d ln u_p,max / d ln(scale) over the rows that scale all four constants."""
    pts = [(math.log(EXPONENT_ROWS[r["case"]]), math.log(r["u_p_max_tirbc_um_s"]))
           for r in rows if r["case"] in EXPONENT_ROWS and r["u_p_max_tirbc_um_s"]]  # fmt: skip
    if len(pts) != len(EXPONENT_ROWS):
        return None
    x, y = (np.array(v) for v in zip(*pts, strict=True))
    return float(np.polyfit(x, y, 1)[0])


def seed_exponent() -> float:
    rows = [{"case": r[0], "u_p_max_tirbc_um_s": r[5]} for r in (*TABLE1, PLUS10_CORRECTED)]
    return exponent([r for r in rows if r["case"] != "+10%"])


def table1(out: Path, sweep, sensitivity: bool = False) -> dict:
    seed_row0 = next(r for r in TABLE1 if r[0] == "0")
    guess = default_bond_stiffness()
    fitted, fit_runs = fit_bond_stiffness(sweep, seed_row0, guess)
    rows_in = [*TABLE1, PLUS10_CORRECTED]
    cases = [Case("detachment", {**cell(*r[1:5]), "bond_stiffness": fitted}) for r in rows_in]
    if sensitivity:  # one sweep: the table's rows and every variant's runs share the workers
        coarse, coarse_runs = fit_bond_stiffness(
            sweep, seed_row0, SENSITIVITY_BOND_GUESS, SENSITIVITY_AT
        )
        plan = sensitivity_cases(coarse)
        results = unique_sweep(sweep, cases + [c for _, _, c in plan])
        sens = sensitivities(plan, results[len(cases) :])
        results = results[: len(cases)]
    else:
        results = sweep(cases)
    rows = []
    for r, s in zip(rows_in, results, strict=True):
        u = s.get("u_p_max_um_s")
        rows.append({
            "case": r[0], "ks_membrane": r[1], "ks_cytosol": r[2], "av_membrane": r[3],
            "av_cytosol": r[4], "u_p_max_seed_um_s": r[5], "u_p_max_tirbc_um_s": u,
            "rel_err": None if u is None else (u - r[5]) / r[5],
            "u_last_break_um_s": s.get("u_last_break_um_s"),
            "role": "calibrated" if r[0] == "0" else ("variant" if r is PLUS10_CORRECTED else "predicted"),
            "status": s.get("status"),
        })  # fmt: skip
    table = [r for r in rows if r["role"] != "variant"]
    variants = [r for r in rows if r["role"] == "variant"]
    atomic_write_csv(out / "table1.csv", table)
    atomic_write_csv(out / "table1_variants.csv", variants)

    def draw(ax):
        names = [r["case"].split(" ")[0] + ("*" if r["role"] == "variant" else "") for r in rows]
        ax.bar(names, [r["u_p_max_tirbc_um_s"] or 0 for r in rows], label="tirbc")
        ax.plot(names, [r["u_p_max_seed_um_s"] for r in rows], "kD", label="seed, Table 1")
        ax.set_ylabel("u_p,max [µm/s]")
        ax.set_ylim(30, None)
        ax.set_title(f"Table 1 (k_b fitted on row 0: {fitted:.4g} N/m)", fontsize=9)
        ax.tick_params(axis="x", labelsize=7)
        ax.legend(fontsize=8, loc="upper left")

    _plot(out / "table1.png", draw)
    predicted = [r for r in rows if r["role"] == "predicted"]
    errs = [abs(r["rel_err"]) for r in predicted if r["rel_err"] is not None]
    ordered = [_u(rows, name) for name in SEED_ORDER]
    extra = (
        {}
        if not sensitivity
        else {
            "sensitivity": sens,
            "sensitivity_seed": SEED_SENSITIVITY,
            "sensitivity_at": SENSITIVITY_AT,
            "sensitivity_bond_stiffness_n_m": coarse,
            "sensitivity_fit_runs": coarse_runs,
            "default_variant": DEFAULT_VARIANT,
            "variants_tried": {name: dict(over) for name, over in VARIANTS.items()},
            "variants_as_seed": [name for name, d in sens.items() if as_seed(d)],
        }
    )
    return {
        "table1": {
            **extra,
            "calibrated_on": "0",
            "free_constant": "bond_stiffness",
            "bond_stiffness_first_guess_n_m": guess,
            "fit_runs": fit_runs,
            "bond_stiffness_fitted_n_m": fitted,
            "rows": [
                {k: r[k] for k in ("case", "u_p_max_seed_um_s", "u_p_max_tirbc_um_s", "rel_err",
                                   "u_last_break_um_s", "role")}
                for r in table
            ],
            "variants": [
                {k: r[k] for k in ("case", "u_p_max_seed_um_s", "u_p_max_tirbc_um_s", "rel_err",
                                   "u_last_break_um_s")}
                for r in variants
            ],
            "max_rel_err_uncalibrated_rows": max(errs) if len(errs) == len(predicted) else None,
            "exponent": exponent(rows),
            "exponent_seed": seed_exponent(),
            "order_as_seed": all(b > a for a, b in zip(ordered, ordered[1:], strict=False)),
            "stiff_above_elastic": _u(rows, "stiff") > _u(rows, "elastic"),
        }
    }  # fmt: skip


VARIANTS = {
    "H4_spring": {"bond_law": "spring"},
    "H1_membrane_bond": {"bond_law": "membrane"},
    "H3_kelvin_voigt_bond": {"bond_law": "kelvin-voigt"},
    "H2_kelvin_voigt_bond_inertial": {"bond_law": "kelvin-voigt", "integrator": "inertial"},
    "H5_membrane_bond_energy_break": {"bond_law": "membrane", "bond_break": "energy"},
}
"""The detachment's variants (docs/reproduction.md): what a bond is, and the particles' dynamics.
H4 is the scene's default; H1 makes the bond a membrane link to the wall (its stiffness follows
the membrane's Ks), H3 adds the membrane's damper to it, H2 gives the particles the cell's mass,
H5 keeps H1's bond but breaks it at a fixed energy instead of the seed's fixed length."""
DEFAULT_VARIANT = "H4_spring"
"""The variant the scene runs at its defaults."""
PERTURBATIONS = {
    # constant: (parameter, factors); one constant changed at a time, on row "0"
    "ks_membrane": ("ks_membrane", (0.9, 1.1)),
    "ks_cytosol": ("ks_cytosol", (0.9, 1.1)),
    "av_membrane": ("av_membrane", (1.0, 2.0)),
    "particle_mass": ("cell_mass_pg", (0.5, 2.0)),
    "ramp": ("ramp", (0.5, 1.0)),
}
"""The per-constant sensitivities: d ln u_p,max / d ln(constant) from the two factors' runs (1.0:
the variant's row-"0" run)."""
SEED_SENSITIVITY = {"ks_membrane": 0.51, "ks_cytosol": 0.0}
"""The seed's Table 1 read per constant: the six rows but the elastic one fit u_p,max ∝ Ks_mem^0.51
Ks_cyt^0.00 (the +10% row as printed); the seed's Av moves with its Ks in every row, so its table
says nothing of Av alone."""
AS_SEED = {"ks_membrane": (0.40, 0.60), "ks_cytosol": (-0.10, 0.10)}
"""A variant's sensitivities match the seed's when they lie in these ranges."""


def unique_sweep(sweep, cases) -> list[dict]:
    """``sweep`` of ``cases`` where one case may be given more than once (a variant's row "0" is
    the table's): each distinct case runs once, and every position gets its result."""
    keys = [c.key for c in cases]
    first = {}
    for k, c in zip(keys, cases, strict=True):
        first.setdefault(k, c)
    done = dict(zip(first, sweep(list(first.values())), strict=True))
    return [done[k] for k in keys]


SENSITIVITY_AT = {"resolution": 20.0}
"""Where the sensitivities run: at 20 nodes per diameter, seconds a run, where docs/reproduction.md
measured them. At the scene's own 60 nodes each of their 40-odd runs would take minutes, not
seconds. Their k_b is fitted there on row "0" (the slopes are of ln u_p,max, so the level it sets hardly
matters)."""
SENSITIVITY_BOND_GUESS = 4.214e-5
"""First guess of that fit [N/m]: the fit at 20 nodes, the scene's default when it ran there."""


def sensitivity_cases(k_b: float) -> list[tuple[str, str, Case]]:
    """(variant, label, case) of every run of the sensitivities, at :data:`SENSITIVITY_AT`: each
    variant's row "0" at ``k_b`` (fitted there with the default variant; at row "0" a membrane
    bond is that spring) and its perturbations. The particle mass enters only with the inertial
    integrator."""
    row0 = next(r for r in TABLE1 if r[0] == "0")
    base = {**cell(*row0[1:5]), **SENSITIVITY_AT, "bond_stiffness": k_b}
    defaults = {"ramp": default_param("ramp"), "cell_mass_pg": default_param("cell_mass_pg")}
    plan = []
    for name, over in VARIANTS.items():
        values = {**base, **over}
        plan.append((name, "base", Case("detachment", values)))
        for constant, (param, factors) in PERTURBATIONS.items():
            if constant == "particle_mass" and over.get("integrator") != "inertial":
                continue
            ref = values.get(param, defaults.get(param))
            for f in factors:
                if f != 1.0:
                    case = Case("detachment", {**values, param: ref * f})
                    plan.append((name, f"{constant}*{f:g}", case))
    return plan


def sensitivities(plan, results) -> dict:
    """sensitivity[variant][constant]: d ln u_p,max / d ln(constant), None where a run gave no
    u_p,max or the constant does not enter the variant; with each variant's u_p,max runs."""
    u = {
        (name, label): s.get("u_p_max_um_s")
        for (name, label, _), s in zip(plan, results, strict=True)
    }
    out = {}
    for name in VARIANTS:
        d = {"runs_um_s": {label: u[(n, label)] for n, label in u if n == name}}
        for constant, (_, factors) in PERTURBATIONS.items():
            ends = [u.get((name, "base" if f == 1.0 else f"{constant}*{f:g}")) for f in factors]
            d[constant] = (
                math.log(ends[1] / ends[0]) / math.log(factors[1] / factors[0])
                if None not in ends else None
            )  # fmt: skip
        out[name] = d
    return out


def as_seed(d: dict) -> bool:
    """True when a variant's sensitivities lie in :data:`AS_SEED`'s ranges."""
    return all(d.get(k) is not None and lo <= d[k] <= hi for k, (lo, hi) in AS_SEED.items())


def _u(rows, name):
    return next(r["u_p_max_tirbc_um_s"] or 0 for r in rows if r["case"] == name)


FIG_MODEL = "seed"
"""Figs. 7 and 8 run the paper's pure network: with the area penalty E stays within 1e-3 of 1."""
FIG_RESOLUTIONS = (12, 20)
"""Nodes per cell diameter of Figs. 7 and 8: the impact's default, and a finer check."""


def impact_figure(out: Path, sweep, name: str, label: str, values, make) -> dict:
    coarse, fine = FIG_RESOLUTIONS
    cases = [
        Case("impact", {**make(v), "model": FIG_MODEL, "resolution": float(n)})
        for n in FIG_RESOLUTIONS
        for v in values
    ]
    both = sweep(cases)
    results, finer = both[: len(values)], both[len(values) :]
    rows = [
        {label: v, "E_min": s.get("E_min"), "E_max": s.get("E_max"), "status": s.get("status"),
         f"E_min_{fine}": f.get("E_min"), f"E_max_{fine}": f.get("E_max"),
         f"status_{fine}": f.get("status")}
        for v, s, f in zip(values, results, finer, strict=True)
    ]  # fmt: skip
    atomic_write_csv(out / f"{name}.csv", rows)

    def draw(ax):
        ax.plot(values, [r["E_max"] for r in rows], "o-", label="E_max")
        ax.plot(values, [r["E_min"] for r in rows], "s-", label="E_min")
        for key, marker, color in (("E_max", "o", "C0"), ("E_min", "s", "C1")):
            ax.plot(values, [r[f"{key}_{fine}"] for r in rows], f"{marker}:", color=color,
                    mfc="none", label=f"{key}, {fine} nodes")  # fmt: skip
        ax.axhline(1.0, color="grey", lw=0.8)
        ax.set_xlabel(f"{label} [paper units]")
        ax.set_title(f"seed {name[:3].title()}. {name[3:]}: impact at 1000 µm/s, the seed's pure "
                     f"network\n{coarse} nodes per diameter (dotted: {fine})", fontsize=9)  # fmt: skip
        ax.legend(fontsize=8)

    _plot(out / f"{name}.png", draw)
    e_min = [r["E_min"] for r in rows]
    e_min_fine = [r[f"E_min_{fine}"] for r in rows]
    figure = {
        label: list(values),
        "resolution": coarse,
        "E_min": e_min,
        "E_max": [r["E_max"] for r in rows],
        "E_min_towards_1": towards_one(e_min),
        "E_max_towards_1": towards_one([r["E_max"] for r in rows]),
        "E_min_trend": trend(e_min),
        f"E_min_{fine}": e_min_fine,
        f"E_max_{fine}": [r[f"E_max_{fine}"] for r in rows],
        f"E_min_trend_{fine}": trend(e_min_fine),
        f"E_max_towards_1_{fine}": towards_one([r[f"E_max_{fine}"] for r in rows]),
        f"E_min_change_{coarse}_to_{fine}": [
            None if None in (a, b) else b - a for a, b in zip(e_min, e_min_fine, strict=True)
        ],
        "model": results[0].get("model"),
        "status": [r["status"] for r in rows],
        f"status_{fine}": [r[f"status_{fine}"] for r in rows],
        "max_area_change": [s.get("max_area_change") for s in results],
    }
    if label == "Av":
        figure["Av_cannot_act"] = damper_against_contact(values, results)
    return {name: figure}


def damper_against_contact(av_values, results) -> dict:
    """Why Av cannot move E: the links' relaxation time Av / Ks [s] against the time from first
    contact to the resting state (t_E_min − contact time), from each run's summary. A damper acts
    only on strain rates faster than its relaxation time; E_min is a resting state, reached long
    after the links have relaxed."""
    ks = FIG7_KS
    relax = [av / ks for av in av_values]
    settle = [
        (s["t_E_min_s"] - s["contact_time_s"])
        if s.get("t_E_min_s") is not None and s.get("contact_time_s") is not None
        else None
        for s in results
    ]
    ratios = [r / t if t else None for r, t in zip(relax, settle, strict=True)]
    known = [x for x in ratios if x is not None]
    return {
        "relaxation_time_s": relax,
        "contact_to_rest_s": settle,
        "ratio": ratios,
        "holds": bool(known) and max(known) < 0.1,
    }


HOCHMUTH_CSV = PROJECT.parent / "shared" / "reference" / "hochmuth1970_capillary_length.csv"
"""Hochmuth et al. (1970), one row per cell: tube diameter D_um, cell velocity v_mm_s, length l_um
(the default of ``--hochmuth``; read where it lies, never copied into the project)."""
HOCHMUTH_SCATTERS = 2.0
"""A simulated length is within the measured scatter when it lies within this many standard
deviations of the measured lengths about their line (about 95% of the measured cells)."""


def hochmuth_comparison(lengths_um, velocities_um_s, data: dict, channel_um: float) -> dict:
    """The simulated cell lengths beside Hochmuth's at the same cell velocity.

    The rule: of Hochmuth's tubes, the one whose diameter is closest to the channel's width (9.7
    µm for the 9.3 µm channel); a least-squares line l(v) = a + b v through its cells; their
    scatter s, the standard deviation of the measured lengths about that line (n - 2 degrees of
    freedom). A simulated length L at cell velocity v is compared where v lies within the tube's
    measured velocities (no extrapolation) and is within the measured scatter when |L - l(v)| <=
    HOCHMUTH_SCATTERS s. ``within`` is true when at least one length is compared and every
    compared one is within; None where a length or a velocity is missing.

    Returns a dict: ``tube_um``, ``line_intercept_um`` (a), ``line_slope_um_per_um_s`` (b),
    ``scatter_um`` (s), the ``velocity_range_um_s`` of the tube's cells, and per simulated point
    ``compared``, ``hochmuth_length_um`` (l(v), None where not compared) and
    ``deviation_in_scatters`` ((L - l(v)) / s), with ``within``.
    """
    tubes = np.unique(data["tube_um"])
    tube = float(tubes[np.argmin(np.abs(tubes - channel_um))])
    mine = data["tube_um"] == tube
    v, length = data["velocity_um_s"][mine], data["length_um"][mine]
    if len(v) < 3:
        raise ValueError(f"Hochmuth's {tube:g} µm tube has {len(v)} cells: a line needs 3")
    b, a = np.polyfit(v, length, 1)
    scatter = float(np.sqrt(np.sum((length - (a + b * v)) ** 2) / (len(v) - 2)))
    if not scatter > 0:
        raise ValueError(f"Hochmuth's {tube:g} µm tube: its cells lie on a line, no scatter")
    lo, hi = float(v.min()), float(v.max())
    out = {
        "tube_um": tube,
        "line_intercept_um": float(a),
        "line_slope_um_per_um_s": float(b),
        "scatter_um": scatter,
        "velocity_range_um_s": [lo, hi],
        "compared": [],
        "hochmuth_length_um": [],
        "deviation_in_scatters": [],
    }
    complete = None not in lengths_um and None not in velocities_um_s
    for sim_length, sim_v in zip(lengths_um, velocities_um_s, strict=True):
        compared = bool(complete and lo <= sim_v <= hi)
        ref = float(a + b * sim_v) if compared else None
        out["compared"].append(compared)
        out["hochmuth_length_um"].append(ref)
        out["deviation_in_scatters"].append(
            float((sim_length - ref) / scatter) if compared else None
        )
    deviations = [abs(d) for d in out["deviation_in_scatters"] if d is not None]
    if complete:
        out["within"] = bool(deviations) and max(deviations) <= HOCHMUTH_SCATTERS
    else:
        out["within"] = None
    return out


def rest_deformation_index(values: dict) -> float:
    """DI of the channel's cell at rest: its rest ring placed as the channel places it (diameter
    across the flow), DI = L / D as the channel reports it
    (:func:`tirbc.cell.observables.deformation_index`)."""
    from tirbc.cell.network import cell_network
    from tirbc.cell.observables import deformation_index
    from tirbc.scenes.building import cell_params
    from tirbc.scenes.channel import Channel

    v = {**{p.name: p.default for p in Channel.PARAMS}, **values}
    net = cell_network(cell_params(v, Channel.plan(v).flow), angle_rad=0.5 * math.pi)
    return deformation_index(net.positions_m[: net.n_membrane])


FIG11_MIN_GROWTH = 0.15
"""DI at the highest velocity must be at least this fraction above DI at the lowest."""


def fig11(out: Path, sweep, hochmuth: dict) -> dict:
    """``hochmuth``: Hochmuth's cells (:func:`read_hochmuth`)."""
    from tirbc.scenes.channel import SETTLE_DI_RANGE, Channel

    row0 = next(r for r in TABLE1 if r[0] == "0")
    base = cell(*row0[1:5])
    results = sweep([Case("channel", {**base, "velocity_um_s": u}) for u in FIG11_U])
    rows = [
        {"velocity_um_s": u, "DI": s.get("deformation_index"), "status": s.get("status"),
         "cell_velocity_um_s": s.get("cell_velocity_um_s"), "length_um": s.get("length_um"),
         "max_area_change": s.get("max_area_change"), "model": s.get("model")}
        for u, s in zip(FIG11_U, results, strict=True)
    ]  # fmt: skip
    atomic_write_csv(out / "fig11.csv", rows)

    def draw(ax):
        ax.plot(FIG11_U, [r["DI"] for r in rows], "o-")
        ax.set_xlabel("mean flow velocity [µm/s]")
        ax.set_ylabel("DI = L / D")
        ax.set_title(f"seed Fig. 11: channel 9.3 µm, {rows[0]['model']} model", fontsize=9)

    _plot(out / "fig11.png", draw)
    di = [r["DI"] for r in rows]
    lengths = [r["length_um"] for r in rows]
    velocities = [r["cell_velocity_um_s"] for r in rows]
    complete = None not in di and None not in lengths and None not in velocities
    channel_um = next(p.default for p in Channel.PARAMS if p.name == "width_um")
    beside = hochmuth_comparison(lengths, velocities, hochmuth, channel_um)
    growth = (di[-1] / di[0] - 1.0) if complete else None
    never_falls = complete and all(
        b >= a * (1.0 - SETTLE_DI_RANGE) for a, b in zip(di, di[1:], strict=False)
    )
    return {
        "fig11": {
            "velocity_um_s": list(FIG11_U),
            "cell_velocity_um_s": velocities,
            "DI": di,
            "length_um": lengths,
            "max_area_change": [r["max_area_change"] for r in rows],
            "model": rows[0]["model"],
            "DI_rest": rest_deformation_index(base),
            "lengths_in_hochmuth_band": beside.pop("within"),
            "hochmuth": beside,
            "DI_growth": growth,
            "DI_grows_15_percent": growth is not None and growth >= FIG11_MIN_GROWTH,
            "DI_never_falls_beyond_settle_tolerance": never_falls,
        }
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("table1", "fig7", "fig8", "fig11", "all"):
        parser.add_argument(f"--{name}", action="store_true")
    parser.add_argument("--sensitivity", action="store_true",
                        help="with --table1: each variant's u_p,max sensitivity to one constant "
                             "at a time (VARIANTS, PERTURBATIONS; about 20 minutes on 2 cores)")  # fmt: skip
    parser.add_argument("--out", default="results/reproduce")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--scheduler", default=None, help="a Dask distributed scheduler address")
    parser.add_argument("--hochmuth", default=str(HOCHMUTH_CSV),
                        help="Hochmuth et al. (1970) cell lengths, CSV D_um, v_mm_s, l_um (Fig. "
                             "11; default: %(default)s)")  # fmt: skip
    a = parser.parse_args(argv)
    chosen = [n for n in ("table1", "fig7", "fig8", "fig11") if getattr(a, n) or a.all]
    if not chosen:
        parser.error("choose --table1, --fig7, --fig8, --fig11 or --all")
    if a.sensitivity and "table1" not in chosen:
        parser.error("--sensitivity: goes with --table1 (or --all)")
    try:
        hochmuth = read_hochmuth(a.hochmuth) if "fig11" in chosen else None
    except (OSError, ValueError) as err:
        print(f"reproduce: error: --hochmuth={a.hochmuth}: {err}", file=sys.stderr)
        return 2
    try:
        out = ensure_writable_dir(a.out)
    except ValueError as err:
        print(f"reproduce: error: {err}", file=sys.stderr)
        return 2

    def sweep(cases):
        return run_sweep(cases, out / "runs", workers=a.workers, scheduler=a.scheduler)

    result = {}
    if "table1" in chosen:
        try:
            result.update(table1(out, sweep, sensitivity=a.sensitivity))
        except RuntimeError as err:
            print(f"reproduce: error: {err}", file=sys.stderr)
            return 1
    if "fig7" in chosen:
        result.update(impact_figure(out, sweep, "fig7", "Av", FIG7_AV,
                                    lambda av: cell(FIG7_KS, FIG7_KS, av, av)))  # fmt: skip
    if "fig8" in chosen:
        result.update(impact_figure(out, sweep, "fig8", "Ks", FIG8_KS,
                                    lambda ks: cell(ks, ks, 100.0, 100.0)))  # fmt: skip
    if "fig11" in chosen:
        result.update(fig11(out, sweep, hochmuth))
    atomic_write_text(out / "reproduce.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps(result[chosen[0]] if len(chosen) == 1 else result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
