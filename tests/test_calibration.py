"""Fitting the force scale to a DI curve: on a synthetic curve (exact up to interpolation), and on
data the channel scene itself generates at a known force scale (slow)."""

import numpy as np
import pytest

from tirbc.batch import Case, run_sweep
from tirbc.calibration import covered_range, fit_force_scale, model_at
from tirbc.cell.params import MODELS


def test_a_synthetic_curve_gives_back_its_multiplier():
    model_u = np.geomspace(10.0, 5000.0, 200)
    model_di = 0.33 + 0.2 * np.tanh(model_u / 400.0)
    data_u = np.array([100.0, 300.0, 600.0, 1000.0])
    data_di = 0.33 + 0.2 * np.tanh(data_u / 2.5 / 400.0)
    k, rms = fit_force_scale(data_u, data_di, model_u, model_di)
    # linear interpolation on a grid 3% apart in velocity: relative error ~1e-4 here
    assert k == pytest.approx(2.5, rel=1e-3)
    assert rms < 1e-4
    assert np.isnan(model_at(1.0, model_u, model_di, [1.0]))[0]


def test_too_few_points_or_a_model_that_does_not_cover_the_data_are_refused():
    with pytest.raises(ValueError, match="at least 2"):
        fit_force_scale([1.0], [0.3], [1.0, 2.0], [0.3, 0.4])
    with pytest.raises(ValueError, match="increase"):
        fit_force_scale([1.0, 2.0], [0.3, 0.4], [2.0, 1.0], [0.3, 0.4])


def test_a_fit_that_must_cover_every_point_cannot_drop_points():
    """A model curve short of the data's range: free, the fit picks the multiplier that leaves the
    awkward points out; with require_all it stays where every point is covered, at the edge of
    that range when the data want more."""
    model_u = np.geomspace(100.0, 1000.0, 50)
    model_y = np.log(model_u)
    data_u = np.array([50.0, 300.0, 900.0])
    data_y = np.log(data_u / 0.5) + np.array([2.0, 0.0, 0.0])  # first point off the curve
    lo, hi = covered_range(data_u, model_u)
    assert (lo, hi) == pytest.approx((0.9, 0.5))  # empty: no k covers 50 and 900 at once
    with pytest.raises(ValueError, match="every"):
        fit_force_scale(data_u, data_y, model_u, model_y, require_all=True)
    data_u = np.array([300.0, 400.0, 900.0])  # on the curve at k = 0.5
    data_y = np.log(data_u / 0.5)
    k, _ = fit_force_scale(data_u, data_y, model_u, model_y, require_all=True)
    assert k == pytest.approx(0.9, rel=1e-3)  # wants 0.5, covers 900 only down to 0.9
    free, rms = fit_force_scale(data_u, data_y, model_u, model_y)
    assert free == pytest.approx(0.5, rel=1e-3) and rms < 1e-3  # by leaving 900 out


TINY_CHANNEL = {
    "resolution": 10, "width_um": 12.0, "max_steps": 600, "settle": False,
    "ks_membrane": 1.58e6, "av_membrane": 52.6, "ks_cytosol": 2.38e5, "av_cytosol": 11.3,
}  # fmt: skip
BASE_SCALE = 3.659e-18
"""The shear-modulus force scale: a cell soft enough to deform visibly within 600 steps."""


@pytest.mark.slow
def test_the_fit_recovers_the_force_scale_the_data_was_made_with(tmp_path):
    """Data: the channel scene (membrane model) with every elastic constant twice the base one:
    the force scale, the bending and the area modulus. Model: the same scene at the base
    constants, over velocities spaced by 1.25-1.33 times. The fitted multiplier must be 2 within 5%:
    the quasi-static scaling DI_k(U) = DI(U / k) holds up to the cell's relaxation time over the
    flow time (3e-3 here), and linear interpolation over the model's steps costs a few percent."""
    truth = 2.0
    membrane = MODELS["membrane"]
    stiffer = {
        "force_scale": truth * BASE_SCALE,
        "bending_modulus": truth * membrane.bending_modulus_j,
        "area_modulus": truth * membrane.area_modulus_pa,
    }
    data_u = [500.0, 700.0, 1000.0]
    data = run_sweep(
        [Case("channel", {**TINY_CHANNEL, **stiffer, "velocity_um_s": u}) for u in data_u],
        tmp_path / "data", progress=False,
    )  # fmt: skip
    model_u = [200.0, 250.0, 300.0, 400.0, 500.0, 600.0]
    model = run_sweep(
        [Case("channel", {**TINY_CHANNEL, "force_scale": BASE_SCALE, "velocity_um_s": u})
         for u in model_u],
        tmp_path / "model", progress=False,
    )  # fmt: skip
    data_di = [r["deformation_index"] for r in data]
    model_di = [r["deformation_index"] for r in model]
    assert model_di[-1] - model_di[0] > 0.01, model_di  # the curve carries information
    k, rms = fit_force_scale(data_u, data_di, model_u, model_di)
    assert k == pytest.approx(truth, rel=0.05), (k, data_di, model_di)
