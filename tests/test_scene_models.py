"""The scenes' cell models (``--model``): the seed's pure network stays reachable unchanged, the
membrane model carries bending and the area penalty, and each flag overrides the model's default.
No Taichi: the cells are built as numpy networks."""

import numpy as np
import pytest

from tirbc.cell.laws import RingLaw
from tirbc.cell.network import cell_network
from tirbc.cell.params import (
    MODELS,
    RBC_BENDING_MODULUS_J,
    SEED_FORCE_SCALE,
    CellParams,
    scaled_for_similarity,
)
from tirbc.scenes.base import flow_scaling
from tirbc.scenes.building import cell_model, cell_params
from tirbc.scenes.channel import Channel
from tirbc.scenes.params import SceneInputError

DEFAULTS = {p.name: p.default for p in Channel.PARAMS}
UM = 1e-6


def params_for(**values):
    v = {**DEFAULTS, **values}
    return cell_params(v, flow_scaling(v, v["velocity_um_s"] * UM))


def test_the_seed_model_is_the_network_the_scenes_ran_before():
    got = params_for(model="seed")
    flow = flow_scaling(DEFAULTS, DEFAULTS["velocity_um_s"] * UM)
    want = scaled_for_similarity(CellParams(paper_units=SEED_FORCE_SCALE), flow.similarity)
    assert got == want
    net = cell_network(got)
    assert not net.has_shape_terms and net.n_particles == 23 and net.n_links == 46


def test_the_membrane_model_has_bending_and_area_and_no_cytosol():
    got = params_for(model="membrane")
    defaults = MODELS["membrane"]
    factor = flow_scaling(DEFAULTS, DEFAULTS["velocity_um_s"] * UM).similarity.factor
    assert got.bending_modulus_j == pytest.approx(
        defaults.bending_modulus_j / factor, rel=1e-6, abs=0
    )
    assert got.area_modulus_pa == pytest.approx(defaults.area_modulus_pa / factor, rel=1e-6, abs=0)
    assert got.paper_units.newton_per_paper_force == pytest.approx(
        defaults.force_scale.newton_per_paper_force / factor, rel=1e-6, abs=0
    )
    net = cell_network(got)
    assert net.has_shape_terms and net.n_particles == net.n_links == 20
    assert np.all(net.bending_stiffness_j > 0) and net.area_stiffness_n_m3 > 0


def test_flags_override_the_models_defaults():
    v = {**DEFAULTS, "model": "seed", "bending_modulus": RBC_BENDING_MODULUS_J}
    v.update(area_modulus=500.0, cytosol=False, force_scale=1e-17)
    model = cell_model(v)
    assert model == {
        "model": "seed",
        "physical": False,
        "force_scale_n_per_paper": 1e-17,
        "bending_modulus_j": RBC_BENDING_MODULUS_J,
        "area_modulus_pa": 500.0,
        "cytosol": False,
        "ring_law": "linear",
        "fene_max_strain": None,
    }


def test_a_ring_without_cytosol_or_area_penalty_is_refused_naming_the_model():
    with pytest.raises(SceneInputError, match="--model=membrane: cytosol=False with area"):
        params_for(model="membrane", area_modulus=0.0)


def test_the_red_cell_is_in_physical_units_and_hardens():
    """Ks = modulus d_p and Av = viscosity d_p [N, N s], scaled with the lattice like every
    force; the ring follows the FENE law; paper-unit flags are refused, naming the flag."""
    red = MODELS["red-cell"]
    got = params_for(model="red-cell")
    factor = flow_scaling(DEFAULTS, DEFAULTS["velocity_um_s"] * UM).similarity.factor
    depth = got.particle_diameter_m
    assert got.ks_membrane_n == pytest.approx(red.membrane_modulus_n_m * depth / factor)
    assert got.av_membrane_n_s == pytest.approx(red.membrane_viscosity_n_s_m * depth / factor)
    assert got.ring_law is RingLaw.FENE and got.max_strain == red.max_strain
    assert not got.cytosol and got.bending_modulus_j == pytest.approx(
        red.bending_modulus_j / factor
    )
    twice = params_for(model="red-cell", membrane_modulus=2 * red.membrane_modulus_n_m)
    assert twice.ks_membrane_n == pytest.approx(2 * got.ks_membrane_n)
    linear = params_for(model="red-cell", ring_law="linear")
    assert linear.ring_law is RingLaw.LINEAR
    with pytest.raises(SceneInputError, match="--force-scale=1e-17: --model=red-cell"):
        params_for(model="red-cell", force_scale=1e-17)
    with pytest.raises(SceneInputError, match="--membrane-modulus=5e-06: --model=seed"):
        params_for(model="seed", membrane_modulus=5e-6)
    with pytest.raises(SceneInputError, match="--cytosol=true: --model=red-cell"):
        params_for(model="red-cell", cytosol=True)
    fene = cell_model({**DEFAULTS, "model": "seed", "ring_law": "fene"})
    assert fene["fene_max_strain"] == 1.0  # the default largest strain for a linear model
