"""A packed start: cells placed shrunk where they do not fit at rest shape, and grown to full size.

Checked: the growth's schedule (its sizes, the steps at which they change); a cell model built
small and grown by :meth:`set_size_scale` holds what a model built at full size holds (rest
lengths, areas, the shape terms' stiffnesses, the preconditioner), so that a grown cell is the
rest cell, to rounding; the placement shrinks only where full-size cells do not fit, and only
where grown cells can fit the channel; and a packed suspension grows its cells to full size in the
flow, the contact keeping their membranes apart.
"""

import math

import numpy as np
import pytest

from tirbc import runtime
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement, cell_network, grown, placed_size, rbc_rest_positions
from tirbc.cell.params import Dynamics, Integrator
from tirbc.scenes import suspension_geometry
from tirbc.scenes.building import cell_params
from tirbc.scenes.growth import Growth
from tirbc.scenes.params import SceneInputError
from tirbc.scenes.suspension import Suspension

DEFAULTS = {p.name: p.default for p in Suspension.PARAMS}


def values(**changes):
    return Suspension.Spec.of({**DEFAULTS, **changes})


def test_the_size_grows_in_equal_steps_from_the_start_to_full():
    g = Growth(0.6, 1000, increments=8)
    assert g.size_at(0) == 0.6
    sizes, step, changes = [g.size_at(0)], 0, []
    while (step := g.next_step_after(step)) is not None:
        assert g.size_at(step) > g.size_at(step - 1)  # changes exactly there
        changes.append(step)
        sizes.append(g.size_at(step))
    assert changes == [125 * k for k in range(1, 9)]
    assert np.allclose(np.diff(sizes), 0.4 / 8, rtol=1e-12)
    assert sizes[-1] == 1.0 and g.size_at(10**6) == 1.0


def test_a_full_size_start_never_changes_size():
    g = Growth(1.0, 0)
    assert not g.grows and g.size_at(0) == 1.0 and g.next_step_after(0) is None


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5])
def test_a_start_size_outside_zero_to_one_is_refused(bad):
    with pytest.raises(ValueError, match="start_scale"):
        Growth(bad, 100)


@pytest.fixture(scope="module")
def params():
    v = values()
    return cell_params(v, Suspension.plan(v).flow)


def _fields(model):
    return {
        name: getattr(model, name).to_numpy().astype(float)
        for name in ("rest_length", "rest_area", "bend_k", "area_k", "precond")
    }


@pytest.mark.parametrize("scale", [0.5, 0.7])
def test_a_cell_shrunk_by_its_size_scale_is_a_cell_built_small_and_back_at_one_is_itself(
    params, scale
):
    """set_size_scale(s) on a full-size cell gives the fields of a cell built from its rest shape
    s times smaller (to rounding), and set_size_scale(1) gives back the full-size fields exactly."""
    runtime.init(arch="cpu", precision="f64")
    full = cell_network(params, (1e-5, 2e-5), 0.3)
    rest = rbc_rest_positions(params) * scale
    small = cell_network(params, (1e-5, 2e-5), 0.3, rest_positions_m=rest)
    assert full.has_shape_terms  # the red cell: bending and the area penalty are checked too
    dynamics = Dynamics(dt_s=1e-7, integrator=Integrator.OVERDAMPED)
    want = _fields(CellModel([small], dynamics))
    model = CellModel([full], dynamics)
    at_full = _fields(model)
    model.set_size_scale(scale)
    got = _fields(model)
    for name, value in want.items():
        assert not np.allclose(at_full[name], value, rtol=1e-3, atol=0.0), name  # it changed
        np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=0.0, err_msg=name)
    assert model.size_scale == scale
    model.set_size_scale(1.0)
    for name, value in _fields(model).items():
        np.testing.assert_array_equal(value, at_full[name], err_msg=name)
    # the pure-numpy side agrees: the full network made smaller is the one built small
    made = grown(full, scale)
    np.testing.assert_allclose(made.rest_length_m, small.rest_length_m, rtol=1e-12)
    np.testing.assert_allclose(made.bending_stiffness_j, small.bending_stiffness_j, rtol=1e-12)
    assert made.area_stiffness_n_m3 == pytest.approx(small.area_stiffness_n_m3, rel=1e-12)
    assert made.rest_area_m2 == pytest.approx(small.rest_area_m2, rel=1e-12)


def test_a_size_scale_that_is_not_a_positive_number_is_refused(params):
    runtime.init(arch="cpu", precision="f64")
    model = CellModel([cell_network(params)], Dynamics(dt_s=1e-7, integrator=Integrator.OVERDAMPED))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="size scale"):
            model.set_size_scale(bad)
    assert model.size_scale == 1.0


def _placements(**changes):
    v = values(**changes)
    plan = Suspension.plan(v)
    return Suspension.placements(v, plan, cell_params(v, plan.flow))


def test_cells_that_fit_at_rest_shape_start_full_size():
    placements = _placements()
    assert len(placements) == DEFAULTS["cells"] and {p.size for p in placements} == {1.0}


def test_the_start_takes_the_largest_size_at_which_the_cells_fit_in_rows_then_columns(
    monkeypatch,
):
    """packed_start tries rows at full size, then at each of START_SCALES in turn, and only then
    columns the same way, keeping the first that fits (here, by a stand-in placement: rows up to
    0.75, columns up to 0.95; then rows never, columns up to 0.85)."""
    tried = []
    fits = {}

    def place(n, length, width, ring, gap, rng, layouts):
        (layout,) = layouts
        size = round(float(np.ptp(ring[:, 0])), 12)
        tried.append((layout, size))
        if size <= fits[layout] + 1e-12:
            return [Placement(center_m=(k, 0.0)) for k in range(n)]
        return None

    monkeypatch.setattr(suspension_geometry, "place_cells", place)
    ring = np.array([[-0.5, -0.1], [0.5, -0.1], [0.5, 0.1], [-0.5, 0.1]])  # 1 x 0.2
    fits.update(rows=0.75, columns=0.95)
    placed = suspension_geometry.packed_start(3, 10.0, 10.0, ring, 0.1, None)
    assert tried == [("rows", 1.0), ("rows", 0.9), ("rows", 0.8), ("rows", 0.7)]
    assert placed == [Placement(center_m=(k, 0.0), size=0.7) for k in range(3)]
    tried.clear()
    fits.update(rows=0.0, columns=0.85)
    placed = suspension_geometry.packed_start(3, 10.0, 10.0, ring, 0.1, None)
    rows = [("rows", s) for s in (1.0, *suspension_geometry.START_SCALES)]
    assert tried == rows + [("columns", 1.0), ("columns", 0.9), ("columns", 0.8)]
    assert placed == [Placement(center_m=(k, 0.0), size=0.8) for k in range(3)]
    # a channel that one full-size cell and the gap on both sides do not fit: not shrunk at all
    tried.clear()
    assert suspension_geometry.packed_start(3, 10.0, 0.35, ring, 0.1, None) is None
    assert tried == [("rows", 1.0), ("columns", 1.0)]


@pytest.mark.parametrize("cells, width_um", [(16, 20.0), (32, 30.0)])
def test_a_dense_suspension_starts_shrunk_with_its_cells_apart(cells, width_um):
    """At H_T 0.45 the cells do not fit at rest shape; shrunk about their centres (their rest
    shape the full one), they start apart from each other by the start's gap."""
    v = values(cells=cells, width_um=width_um, haematocrit=0.45)
    plan = Suspension.plan(v)
    networks = Suspension.start_networks(v, plan, cell_params(v, plan.flow))
    full = cell_network(cell_params(v, plan.flow))
    scale = placed_size(networks[0])
    assert scale in suspension_geometry.START_SCALES and len(networks) == cells
    for net in networks:
        assert placed_size(net) == scale
        np.testing.assert_array_equal(net.rest_length_m, full.rest_length_m)
    dx = plan.flow.units.dx_m
    length = plan.nx * dx
    rings = [net.positions_m[: net.n_membrane] for net in networks]
    least = np.inf
    for a in range(cells):
        for b in range(a + 1, cells):
            for shift in (-length, 0.0, length):
                d = rings[a][:, None, :] - (rings[b] + np.array([shift, 0.0]))[None, :, :]
                least = min(least, float(np.sqrt((d**2).sum(-1)).min()))
    assert least >= 2.0 * dx * 0.99  # vertices only: at least the gap between the outlines


def test_a_channel_too_narrow_for_one_grown_cell_is_refused_naming_the_flags():
    """Shrunk cells would fit a 4 µm channel, but a full-size cell and the contact's range on both
    sides would not: refused before Taichi starts, not left to fail as the cells grow."""
    with pytest.raises(SceneInputError, match="--haematocrit=0.45, --cells=8, --width-um=4"):
        _placements(cells=8, width_um=4.0, haematocrit=0.45)


def _advance(scene, until: int, sizes=None) -> None:
    """Step ``scene`` to step ``until`` as the runner does: at most 100 steps at a time, never
    past the scene's next event, the scene called before each stretch."""
    sim = scene.sim
    while sim.steps < until:
        scene.before_chunk()
        if sizes is not None:
            sizes.append(sim.cells.size_scale)
        event = scene.next_event_step()
        sim.step(min(100, until - sim.steps, (event if event is not None else 10**9) - sim.steps))
        sim.check_health()


@pytest.mark.slow  # a coupled scene run in the test's process: 20-50 s
def test_a_packed_suspension_grows_its_cells_to_full_size_in_the_flow(monkeypatch, tmp_path):
    """Four cells at H_T 0.45 in a 10 µm channel start shrunk (0.6) and grow over half a channel
    width of travel (GROWTH_WIDTHS shortened from 5 for the test's cost: 1105 steps), stepped as
    the runner steps, stopping at each of the scene's events: they end at full size, with the rest
    cell's rest lengths exactly, their membranes never closer than the moving boundary allows, and
    their areas within 0.5% of the rest area 2000 steps later (measured: 0.942-0.946 at the end of
    the growth, the areas lagging the rest shape's, and 0.9984-0.9987 2000 steps on; over one
    channel width, 0.989 and 0.996). A checkpoint taken a third of the way through the growth and resumed in a second
    scene is at full size at the growth's end, in the same state to the bit."""
    from tirbc import checkpoint
    from tirbc.cell.contact import MIN_GAP_NODES
    from tirbc.scenes import suspension_schedule

    monkeypatch.setattr(suspension_schedule, "GROWTH_WIDTHS", 0.5)
    runtime.init(arch="cpu", precision="f64")
    v = values(cells=4, width_um=10.0, haematocrit=0.45)
    plan = Suspension.plan(v)
    v, networks = Suspension.preflight(v, plan)
    scene = Suspension(v, plan, networks)
    sim, growth = scene.sim, scene.growth
    assert growth.grows and growth.start_scale == 0.6 and sim.cells.size_scale == 0.6
    # the moving boundary's window is sized for the grown cells: their rest extent, with the
    # coupling's room to deform (window_growth 1.6) and the 4 nodes of margin, as at full size
    # (along the periodic x axis never more than the channel's length)
    dx = plan.flow.units.dx_m
    extent = max(float(np.ptp(net.positions_m[: net.n_membrane], axis=0).max()) for net in networks)
    need = math.ceil(extent / 0.6 / dx * 1.6 - 1e-9) + 4
    assert sim.boundary.window[1] >= need and sim.boundary.window[0] >= min(need, plan.nx)
    sizes = []
    _advance(scene, growth.steps // 3, sizes)
    checkpoint.save(tmp_path / "mid.npz", sim)
    mid = sim.cells.size_scale
    _advance(scene, growth.steps, sizes)
    grown_state = {
        name: getattr(sim.cells, name).to_numpy()
        for name in ("position", "rest_length", "rest_area", "bend_k")
    }
    _advance(scene, growth.steps + 2000, sizes)
    assert sizes[-1] == 1.0 and np.all(np.diff(sizes) >= 0)
    assert len(set(sizes)) == growth.increments + 1  # every increment was taken
    np.testing.assert_array_equal(sim.cells.rest_length.to_numpy(), sim.cells.layout.rest_length_m)
    assert scene.contact.min_gap_since_m() / plan.flow.units.dx_m > MIN_GAP_NODES
    areas = np.array([sim.cells.observe(c).area_m2 for c in range(sim.cells.n_cells)])
    np.testing.assert_allclose(areas / scene.rest_area, 1.0, atol=0.005)

    # Taichi started again: the second scene is then the first's set-up, loaded from the kernel
    # cache instead of compiled again (nothing of the first scene is used below)
    runtime.restart()
    resumed = Suspension(v, plan, networks)
    checkpoint.load(tmp_path / "mid.npz", resumed.sim)
    assert resumed.sim.cells.size_scale == mid < 1.0
    _advance(resumed, growth.steps)
    for name, value in grown_state.items():
        np.testing.assert_array_equal(getattr(resumed.sim.cells, name).to_numpy(), value, name)
