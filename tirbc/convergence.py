"""How much of a scene's observable is the lattice: the scene run at three resolutions, at a
second tau and at a quarter of its Reynolds number; the resolutions' values extrapolated to zero
node spacing (Richardson), the observed order, and the default's error against the extrapolated
value. ``scripts/convergence.py`` runs a study through the sweep runner; :func:`numerical_error`
gives a run's summary the recorded error of its observables where the study's settings are the
run's.

Richardson extrapolation. With node spacing h = 1 / N (N nodes per cell diameter), an observable
converging as f(h) = f_0 + C h^p gives, from three resolutions N_0 < N_1 < N_2,

    (f_0 - f_1) / (f_1 - f_2) = (h_0^p - h_1^p) / (h_1^p - h_2^p),

which fixes p (the right side grows monotonically with p), then f_0 = f_2 - (f_1 - f_2) h_2^p /
(h_1^p - h_2^p). It holds only where the three values move one way (monotone convergence) and p
comes out in ORDER_RANGE; otherwise no order is claimed and the default's error is bounded by the
largest difference between it and the finer runs (``basis`` "spread").

Seeds. A scene whose result depends on a random start (the suspension's tilts, ``seed``) scatters
from run to run by more than its lattice error. A study with ``seeds`` runs every case at each
seed and takes the mean over the seeds as the case's value, so that the resolutions are compared
with that scatter divided by the square root of the seeds' count. It reports, beside the means,
each case's values at every seed, the standard error of each mean, and ``run_scatter``: the
relative standard deviation of one run at the default settings, what a single run's value may
differ by from another seed's for reasons that are not the lattice.

Offsets. A scene whose cell stays where it was put (the detachment's adhered cell) depends on
where the cell lies relative to the nodes, which no resolution fixes: a cell shifted by half a node
is the same physics on another lattice. Its study varies the sub-node shift (``offset_nodes``)
instead of a seed (:attr:`Study.scatter`), with the same means and scatter; ``run_scatter`` is
then how far one run's value depends on where the cell was placed.
"""

import json
import math
import os
import statistics
from dataclasses import dataclass, replace
from pathlib import Path

TABLE = Path(__file__).resolve().parent / "scenes" / "numerical_error.json"
"""The recorded studies (``scripts/convergence.py SCENE --record``): one entry a scene, or a list
of them where a scene was studied at several settings (:func:`entries`)."""
TABLE_VARIABLE = "TIRBC_NUMERICAL_ERROR_TABLE"
"""An environment variable naming another table for the scenes' summaries to read."""
ORDER_RANGE = (0.5, 4.0)
"""Observed orders accepted as convergence: a second-order lattice with a first-order moving
boundary lies in 1 to 2; values outside this range come from noise between nearly equal runs."""
REYNOLDS_FACTOR = 0.25
"""The Reynolds-number study runs at this fraction of the scene's Reynolds number."""


@dataclass(frozen=True)
class Observable:
    """A summary value studied; ``rest`` is subtracted first (E_min - 1, the loss of area, not
    E_min, whose relative change near 1 would hide the error)."""

    key: str
    rest: float = 0.0

    @property
    def name(self) -> str:
        return self.key if self.rest == 0.0 else f"{self.key} - {self.rest:g}"

    def value(self, summary: dict | None) -> float | None:
        if not summary or summary.get("status") not in ("settled", "max_steps"):
            return None
        x = summary.get(self.key)
        return None if x is None or not math.isfinite(x) else float(x) - self.rest


@dataclass(frozen=True)
class Study:
    """The plan of one scene's study. ``resolution_factors`` multiply the base resolution, the
    base first; ``other_tau`` is the second tau. ``by_model``: the observables studied instead
    where the scene runs another cell model (model -> observables). ``scatter``: the parameter a
    study over starts varies (:func:`cases`' ``seeds``): the random ``seed``, or ``offset_nodes``,
    the cell's shift against the lattice (module docstring)."""

    scene: str
    observables: tuple
    other_tau: float
    resolution_factors: tuple = (1.0, 1.5, 2.0)
    reynolds_factor: float = REYNOLDS_FACTOR
    by_model: tuple = ()
    scatter: str = "seed"

    def for_model(self, model) -> "Study":
        """This study with the observables of cell model ``model`` (:attr:`by_model`)."""
        observables = dict(self.by_model).get(model)
        return self if observables is None else replace(self, observables=observables)


STUDIES = {
    "impact": Study(
        "impact",
        (Observable("E_min", 1.0), Observable("E_max", 1.0)),
        other_tau=1.0,
        # the realistic cell keeps its area, so its impact is read by its shape (the scene's
        # docstring): the flattening 1 - H_min/H0 and the spreading L_max/D0 - 1
        by_model=(
            ("red-cell", (Observable("H_min_over_H0", 1.0), Observable("L_max_over_D0", 1.0))),
        ),
    ),
    "channel": Study("channel", (Observable("deformation_index"),), other_tau=1.5),
    "detachment": Study(
        "detachment",
        (Observable("u_p_max_um_s"), Observable("u_last_break_um_s")),
        other_tau=1.5,
        scatter="offset_nodes",
    ),
    "stenosis": Study(
        "stenosis", (Observable("deformation_index_max"), Observable("transit_time_ms")), 1.5
    ),
    "suspension": Study(
        "suspension",
        (
            Observable("relative_apparent_viscosity"),
            Observable("tube_over_discharge_haematocrit"),
            Observable("cell_free_layer_um"),
        ),
        other_tau=1.5,
    ),
}


def solve_order(h, f, lo: float = ORDER_RANGE[0], hi: float = ORDER_RANGE[1]) -> float | None:
    """The order p of f = f_0 + C h^p through three points (h decreasing), by bisection; None
    where the values do not converge monotonically or p is outside [lo, hi]."""
    d1, d2 = f[0] - f[1], f[1] - f[2]
    if d1 == 0.0 or d2 == 0.0 or (d1 > 0) != (d2 > 0):
        return None
    target = d1 / d2

    def ratio(p):
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p)

    if not ratio(lo) <= target <= ratio(hi):
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if ratio(mid) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    return 0.5 * (lo + hi)


def richardson(resolutions, values) -> dict:
    """Extrapolation of the values at three resolutions [nodes per diameter], the first the
    default's: ``extrapolated``, ``order``, ``default_error`` (relative, |f_default - f_0| / |f_0|
    or, with basis "spread", the largest |f_default - f_i| / |f_i| over the finer runs) and
    ``basis``. Every key is None where a value is missing."""
    out = {"extrapolated": None, "order": None, "default_error": None, "basis": None}
    if len(values) != 3 or any(v is None for v in values):
        return out
    if not resolutions[0] < resolutions[1] < resolutions[2]:
        raise ValueError(f"resolutions={list(resolutions)}: must increase")
    h = [1.0 / n for n in resolutions]
    p = solve_order(h, values)
    if p is not None:
        f0 = values[2] - (values[1] - values[2]) * h[2] ** p / (h[1] ** p - h[2] ** p)
        if f0 != 0.0:
            error = abs(values[0] - f0) / abs(f0)
            return {"extrapolated": f0, "order": p, "default_error": error, "basis": "richardson"}
    spread = [abs(values[0] - v) / abs(v) for v in values[1:] if v != 0.0]
    out.update(default_error=max(spread) if spread else None, basis="spread")
    return out


def relative_change(base, other) -> float | None:
    if base is None or other is None or base == 0.0:
        return None
    return (other - base) / abs(base)


def cases(study: Study, base: dict, seeds=None) -> dict:
    """Label -> parameters of each run: ``base`` (the parameters the study sets: its resolution,
    tau and Reynolds number and any others given; the scene's defaults stand for the rest) at each
    resolution, then at the other tau and at the lower Reynolds number; with ``seeds``, each of
    these at every value of the study's :attr:`~Study.scatter` parameter (labelled
    "<case> seed <n>", "<case> offset_nodes <x>", the cases in the same order)."""
    runs = {}
    for factor in study.resolution_factors:
        n = round(base["resolution"] * factor, 6)
        runs[f"resolution {n:g}"] = {**base, "resolution": n}
    runs[f"tau {study.other_tau:g}"] = {**base, "tau": study.other_tau}
    re = round(base["reynolds"] * study.reynolds_factor, 9)
    runs[f"reynolds {re:g}"] = {**base, "reynolds": re}
    if not seeds:
        return runs
    return {
        _start_label(label, study, seed): {**params, study.scatter: seed}
        for label, params in runs.items()
        for seed in seeds
    }


def _start_label(label: str, study: Study, value) -> str:
    return f"{label} {study.scatter} {value:g}"


def _seed_values(obs: Observable, summaries: dict, label: str, study: Study, seeds) -> list:
    """The observable of case ``label`` at each seed or offset (None where a run gave none)."""
    if not seeds:
        return [obs.value(summaries.get(label))]
    return [obs.value(summaries.get(_start_label(label, study, seed))) for seed in seeds]


def _mean(values: list) -> float | None:
    """The mean of one case's values over the seeds; None unless every seed gave one (a seed
    that diverged would bias the mean of the rest)."""
    if not values or any(v is None for v in values):
        return None
    return statistics.fmean(values)


def _standard_error(values: list) -> float | None:
    """The standard error of :func:`_mean` (sample standard deviation / sqrt(n))."""
    if len(values) < 2 or any(v is None for v in values):
        return None
    return statistics.stdev(values) / math.sqrt(len(values))


def report(study: Study, base: dict, summaries: dict, seeds=None) -> dict:
    """The study's results from each run's summary (label -> summary, as :func:`cases` names
    them): per observable its values, the extrapolation and the tau and Reynolds changes; with
    ``seeds``, each value is the mean over the seeds, and ``seed_values``, ``standard_errors``,
    ``run_scatter`` and ``statistical_error`` (the default mean's standard error, relative) say
    how far the seeds scatter (module docstring)."""
    runs = cases(study, base)
    labels = list(runs)
    res_labels = labels[: len(study.resolution_factors)]
    resolutions = [runs[k]["resolution"] for k in res_labels]
    observables = {}
    for obs in study.observables:
        per_seed = {k: _seed_values(obs, summaries, k, study, seeds) for k in labels}
        values = [_mean(per_seed[k]) for k in res_labels]
        default = values[0]
        tau_value = _mean(per_seed[labels[-2]])
        re_value = _mean(per_seed[labels[-1]])
        observables[obs.name] = {
            "values": {f"{n:g}": v for n, v in zip(resolutions, values, strict=True)},
            **richardson(resolutions, values),
            "tau": {
                f"{base['tau']:g}": default,
                f"{study.other_tau:g}": tau_value,
                "change": relative_change(default, tau_value),
            },
            "reynolds": {
                f"{base['reynolds']:g}": default,
                f"{runs[labels[-1]]['reynolds']:g}": re_value,
                "change": relative_change(default, re_value),
            },
        }
        if seeds:
            observables[obs.name].update(_scatter(per_seed, labels, default))
    result = {
        "scene": study.scene,
        "resolution": base["resolution"],
        "tau": base["tau"],
        "reynolds": base["reynolds"],
        "runs": {
            k: _run_row(p, summaries.get(k), study.scatter)
            for k, p in cases(study, base, seeds).items()
        },
        "observables": observables,
    }
    if seeds:
        result["seeds"] = list(seeds)
        result["scatter_parameter"] = study.scatter
    return result


def _scatter(per_seed: dict, labels: list, default: float | None) -> dict:
    """How one observable's values scatter over the seeds (:func:`report`)."""
    errors = {k: _standard_error(v) for k, v in per_seed.items()}
    se = errors[labels[0]]
    known = se is not None and bool(default)
    return {
        "seed_values": per_seed,
        "standard_errors": errors,
        "run_scatter": statistics.stdev(per_seed[labels[0]]) / abs(default) if known else None,
        "statistical_error": se / abs(default) if known else None,
    }


def _run_row(params: dict, summary: dict | None, scatter: str) -> dict:
    summary = summary or {}
    seed = {scatter: params[scatter]} if scatter in params else {}
    return {
        "resolution": params["resolution"],
        "tau": params["tau"],
        "reynolds": params["reynolds"],
        **seed,
        "status": summary.get("status"),
        "steps": summary.get("steps"),
        "wall_s": summary.get("wall_s"),
        "key": summary.get("key"),
        "message": summary.get("message") or None,
    }


def table_entry(result: dict, applies_to: dict, command: str) -> dict:
    """What the table keeps of a study: per observable the default's error and how it was found,
    and the settings (a spec's :meth:`physics`) it applies to."""
    errors = {}
    for name, o in result["observables"].items():
        if o["default_error"] is None:
            continue
        errors[name] = {
            "relative": o["default_error"],
            "basis": o["basis"],
            "extrapolated": o["extrapolated"],
            "order": o["order"],
            "tau_change": o["tau"]["change"],
            "reynolds_change": o["reynolds"]["change"],
        }
        if "run_scatter" in o:
            errors[name].update(
                run_scatter=o["run_scatter"], statistical_error=o["statistical_error"]
            )
    entry = {
        "resolution": result["resolution"],
        "resolutions": [float(k) for k in next(iter(result["observables"].values()))["values"]],
        "errors": errors,
        "applies_to": applies_to,
        "command": command,
    }
    if result.get("seeds"):
        scatter = result.get("scatter_parameter", "seed")
        entry["seeds"] = result["seeds"]
        if scatter != "seed":
            entry["scatter_parameter"] = scatter
        entry["applies_to"] = {k: v for k, v in applies_to.items() if k != scatter}
    return entry


def read_table(path=TABLE) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}


def entries(table: dict, scene: str) -> list:
    """The recorded studies of ``scene`` in ``table``: one entry, or a list of them where the
    scene was studied at several settings (the impact's two cell models)."""
    found = table.get(scene)
    if not found:
        return []
    return found if isinstance(found, list) else [found]


def with_entry(table: dict, scene: str, entry: dict) -> dict:
    """``table`` with ``entry`` recorded for ``scene``: in place of the study at the same
    settings (its ``applies_to``), else after the scene's other studies."""
    settings = _canonical(entry["applies_to"])
    kept = [e for e in entries(table, scene) if _canonical(e["applies_to"]) != settings]
    studies = [*kept, entry]
    return {**table, scene: studies[0] if len(studies) == 1 else studies}


def numerical_error(scene: str, physics: dict, path=None, defaults=None) -> dict:
    """``{"numerical_error": {...}}`` for a run whose settings (its spec's :meth:`physics`) are
    those a recorded study ran at, else ``{}``: the error of each studied observable at that
    resolution, not an error of any other run. ``path``: the table (default: the variable
    TABLE_VARIABLE, else :data:`TABLE`). ``defaults``: each parameter's default; a parameter the
    study did not have (one added since) matches where the run leaves it at its default, which
    is the model the study ran. A study over seeds (or offsets) applies to a run at any of them. Of a
    scene's several studies, the one at the run's settings; of two that both are (one seed and
    several, say), the one recorded last."""
    path = path or os.environ.get(TABLE_VARIABLE) or TABLE
    for entry in reversed(entries(read_table(path), scene)):
        found = _error_of(entry, physics, defaults or {})
        if found:
            return {"numerical_error": found}
    return {}


def _error_of(entry: dict, physics: dict, defaults: dict) -> dict | None:
    """What :func:`numerical_error` reports of one study, or None where the run's settings are
    not the study's."""
    studied = entry["applies_to"]
    scatter = entry.get("scatter_parameter", "seed")
    if "seeds" in entry:
        if physics.get(scatter) not in entry["seeds"]:
            return None
        physics = {k: v for k, v in physics.items() if k != scatter}
    run = {
        k: v
        for k, v in physics.items()
        if k in studied or k not in defaults or _canonical(v) != _canonical(defaults[k])
    }
    if _canonical(studied) != _canonical(run):
        return None
    found = {
        "resolution": entry["resolution"],
        "resolutions_studied": entry["resolutions"],
        "observables": entry["errors"],
        "measured_by": entry["command"],
    }
    if "seeds" in entry:
        found["seeds_studied"] = entry["seeds"]
        if scatter != "seed":
            found["scatter_parameter"] = scatter
    return found


def _canonical(d: dict) -> str:
    return json.dumps(d, sort_keys=True, default=str)
