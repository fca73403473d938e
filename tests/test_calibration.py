"""Fitting the ring's constants to a curve with the bending modulus held: read between sweeps at
a few multipliers (synthetic curves with a known answer), the shipped red cell is the fit, and
on data the channel scene itself generates at a known multiplier (slow)."""

import numpy as np
import pytest

from tirbc.batch import Case, run_sweep
from tirbc.calibration import curve_between, fit_between_sweeps
from tirbc.cell import red_cell_fit
from tirbc.cell.laws import RingLaw
from tirbc.cell.params import MODELS


def family(k, u):
    """A made-up model family: the curve of multiplier k, smooth in log k and in u."""
    return 0.33 + 0.2 * np.tanh(u / (400.0 * k)) + 0.01 * np.log(k)


MULTIPLIERS = np.array([0.5, 0.7, 1.0, 1.4, 2.0])


def sweeps(u_max=5000.0):
    u = np.geomspace(10.0, u_max, 200)
    return [(u, family(m, u)) for m in MULTIPLIERS]


def test_a_fit_between_sweeps_gives_back_the_multiplier_of_the_data():
    data_u = np.array([100.0, 300.0, 600.0, 1000.0])
    truth = 1.2  # between two sweeps: read by interpolation in log(multiplier)
    k, rms, covered, at_edge = fit_between_sweeps(data_u, family(truth, data_u), MULTIPLIERS,
                                                  sweeps())  # fmt: skip
    # interpolation between sweeps 1.4x apart: the family's curvature in log k leaves ~1% here
    assert k == pytest.approx(truth, rel=0.02)
    assert rms < 2e-3 and not at_edge
    assert covered == pytest.approx((0.5, 2.0))
    on_sweep = curve_between(1.4, MULTIPLIERS, sweeps(), data_u)
    np.testing.assert_allclose(on_sweep, family(1.4, data_u), rtol=1e-3)  # a sweep itself
    assert np.isnan(curve_between(3.0, MULTIPLIERS, sweeps(), data_u)).all()  # beyond the runs


def test_data_the_sweeps_cannot_cover_are_refused_and_the_edge_is_flagged():
    data_u = np.array([100.0, 8000.0])  # beyond every sweep's velocities
    with pytest.raises(ValueError, match="every data point"):
        fit_between_sweeps(data_u, family(1.0, data_u), MULTIPLIERS, sweeps())
    data_u = np.array([100.0, 300.0])
    k, _, _, at_edge = fit_between_sweeps(data_u, family(4.0, data_u), MULTIPLIERS, sweeps())
    assert k == pytest.approx(2.0, rel=1e-2) and at_edge  # wants 4, the runs stop at 2


def test_the_red_cell_ships_the_constants_the_calibration_wrote():
    fit, model = red_cell_fit.FIT, MODELS["red-cell"]
    assert model.membrane_modulus_n_m == fit["membrane_modulus_n_m"]
    assert model.membrane_viscosity_n_s_m == fit["membrane_viscosity_n_s_m"]
    assert model.bending_modulus_j == fit["bending_modulus_j"]
    assert model.area_modulus_pa == fit["area_modulus_pa"]
    assert model.ring_law is RingLaw(fit["ring_law"]) and model.max_strain == fit["max_strain"]
    # the fit's constants are its multiplier times the constants its sweeps started from (each
    # written to 6 significant digits)
    assert fit["membrane_modulus_n_m"] == pytest.approx(
        fit["multiplier"] * fit["base_membrane_modulus_n_m"], rel=1e-5, abs=0
    )
    assert fit["membrane_viscosity_n_s_m"] == pytest.approx(
        fit["multiplier"] * fit["base_membrane_viscosity_n_s_m"], rel=1e-5, abs=0
    )


TINY_CHANNEL = {"resolution": 10, "width_um": 12.0, "frames": 0}
"""A coarse, wide channel whose cell settles in 8-17 s on one core: the fit interpolates between
steady states, so the runs must reach them (600 undeveloped steps left DI within 0.02 of rest)."""


@pytest.mark.slow
def test_the_fit_recovers_the_multiplier_the_data_was_made_with(tmp_path):
    """Data: the channel scene's red cell with its modulus and viscosity 1.4 times the shipped
    ones (bending and area penalty held), its length against the mean velocity (as the
    calibration fits it; DI, set by the bending here, moved by 0.4% between multipliers 1 and 2).
    Model: the same scene swept at multipliers 1 and 2.
    The fitted multiplier must be 1.4 within 10%: linear interpolation in log(multiplier) over a
    factor of 2 (the synthetic test above measures ~1% at 1.4x steps; 10% allows for the wider
    step and the settle tolerance of 1% in DI). One data point, at a velocity the model runs
    share, so that no interpolation in velocity enters: measured 1.413. The model's second
    velocity, 500 µm/s, shows the length growing with the flow."""
    red = MODELS["red-cell"]
    truth = 1.4

    def ring(m):
        return {
            "membrane_modulus": m * red.membrane_modulus_n_m,
            "membrane_viscosity": m * red.membrane_viscosity_n_s_m,
        }

    data_u = [700.0]
    data = run_sweep(
        [Case("channel", {**TINY_CHANNEL, **ring(truth), "velocity_um_s": u}) for u in data_u],
        tmp_path / "data", progress=False,
    )  # fmt: skip
    model_u = [500.0, 700.0]
    curves = []
    for m in (1.0, 2.0):
        runs = run_sweep(
            [Case("channel", {**TINY_CHANNEL, **ring(m), "velocity_um_s": u}) for u in model_u],
            tmp_path / f"model{m}", progress=False,
        )  # fmt: skip
        assert [r["status"] for r in runs] == ["settled"] * len(model_u), runs
        curves.append((model_u, [r["length_um"] for r in runs]))
    assert [r["status"] for r in data] == ["settled"] * len(data_u), data
    data_length = [r["length_um"] for r in data]
    # the curves carry information: the length grows with velocity and falls with stiffness
    assert curves[0][1][-1] - curves[0][1][0] > 0.1 and curves[0][1][1] - curves[1][1][1] > 0.1
    k, rms, _, _ = fit_between_sweeps(data_u, data_length, [1.0, 2.0], curves)
    assert k == pytest.approx(truth, rel=0.10), (k, data_length, curves)
