"""Table 1's per-constant sensitivities and the figures' trends (scripts/reproduce.py), on
synthetic results whose answer is known: a power law u = C k^a gives slope a to round-off."""

import importlib.util
from pathlib import Path

import pytest

from tirbc import study

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("reproduce", ROOT / "scripts" / "reproduce.py")
reproduce = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reproduce)

POWERS = {"ks_membrane": 0.5, "ks_cytosol": -0.05, "av_membrane": 0.2, "particle_mass": 0.25,
          "ramp": 0.1}  # fmt: skip
"""Made-up exponents of u_p,max in each constant."""


def synthetic(plan):
    """Each run's u_p,max from POWERS, the constants read off the run's own parameters."""
    row0 = reproduce.sensitivity_cases(4e-5)[0][2].params
    defaults = {"ramp": 0.25, "cell_mass_pg": 27.2}
    out = []
    for _, _, case in plan:
        u = 42.0
        for constant, (param, _) in reproduce.PERTURBATIONS.items():
            ref = row0[param] if param in row0 else defaults[param]
            u *= (case.params.get(param, ref) / ref) ** POWERS[constant]
        out.append({"u_p_max_um_s": u})
    return out


def test_sensitivities_recover_the_exponents_of_a_power_law():
    plan = reproduce.sensitivity_cases(4e-5)
    got = reproduce.sensitivities(plan, synthetic(plan))
    assert set(got) == set(reproduce.VARIANTS)
    for name, d in got.items():
        inertial = reproduce.VARIANTS[name].get("integrator") == "inertial"
        for constant, a in POWERS.items():
            if constant == "particle_mass" and not inertial:
                assert d[constant] is None  # the mass does not enter an overdamped cell
            else:
                assert d[constant] == pytest.approx(a, abs=1e-12), (name, constant)
    assert reproduce.as_seed(got["H4_spring"])  # 0.5 and -0.05 lie in the seed's ranges


def test_a_run_without_u_p_max_gives_no_slope():
    plan = reproduce.sensitivity_cases(4e-5)
    results = synthetic(plan)
    at = next(i for i, (n, label, _) in enumerate(plan) if label == "ks_membrane*1.1")
    results[at] = {"u_p_max_um_s": None}
    got = reproduce.sensitivities(plan, results)[plan[at][0]]
    assert got["ks_membrane"] is None and not reproduce.as_seed(got)


@pytest.mark.parametrize(
    "values, want",
    [((1.03, 1.02, 1.01), "towards 1"), ((0.99, 0.98), "away from 1"),
     ((0.99, 1.0, 0.98), "mixed"), ((0.99, None), None)],
)  # fmt: skip
def test_trend(values, want):
    assert study.trend(values) == want
