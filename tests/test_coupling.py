"""Two-way coupling of a red cell and the lattice, on small grids (16 nodes per cell diameter).

Bounds, and where they come from:

* rest: f64 round-off. A cell at rest in fluid at rest is an exact steady state of the scheme
  (equilibrium populations reflect onto themselves at q of any value), so only round-off moves it.
* mass: each node the membrane covers removes its mass and each refilled node adds one, so the
  fluid mass plus rho0 per covered node changes at each such event by (rho - rho0) of the node; the
  drift is bounded by the number of events times the largest density deviation in the fluid,
  measured in the same run, plus the interpolated bounce-back's own leak. Checked with the
  momentum-exchange coupling; with the drag coupling the cell slips past the fluid and the
  interpolated bounce-back leaks more (docs/coupling.md gives the measured drift).
* Galilean invariance: D2Q9 BGK is Galilean invariant up to O(Ma^2) = 3e-4 at U = 0.01; the moving
  cell crosses nodes and its force fluctuates with each crossing (measured relative difference of
  the means over 400 steps: 1.4e-3). Tolerance 1%.
* free cell: node crossings modulate a free cell's velocity by up to 0.5% (measured); the
  momentum-exchange cell approaches the stream with a time constant of about 300 steps (measured
  gap 0.6% after 1200 steps). Tolerance 2% after 1800 steps.
* Poiseuille centring: the cell is placed on the mid-line of an even channel, where no membrane
  vertex lies on a node row; the set-up is then mirror-symmetric and the centroid may move off the
  mid-line only by round-off.
"""

import numpy as np
import pytest
from coupled_cases import cell_velocity_lu, centroid_lu, coupled

from tirbc import runtime
from tirbc.coupling import CellForce, CouplingConfig, Refill
from tirbc.simulation import CouplingError

pytestmark = pytest.mark.slow
"""Compiles coupled simulations or runs scenes, studies or sweeps: the whole suite (CI) runs it,
the everyday tier (``-m "not slow"``) leaves it out."""

FORCES = (CellForce.DRAG, CellForce.MOMENTUM_EXCHANGE)
ROUND_OFF = 1e-12


def in_channel(coupling=None, peak_velocity_lu=0.02):
    """A cell on the mid-line of a 96 x 24 periodic channel (no vertex on a node row)."""
    return coupled(
        96,
        24,
        16,
        (30.0, 11.5),
        channel=True,
        peak_velocity_lu=peak_velocity_lu,
        coupling=coupling,
    )


def in_box(stream_lu=0.0, coupling=None):
    """A cell in a 64 x 40 periodic box, the fluid at rest or streaming along x."""
    return coupled(64, 40, 16, (20.3, 20.2), stream_lu=stream_lu, coupling=coupling)


@pytest.mark.parametrize("force", FORCES)
def test_a_cell_at_rest_in_fluid_at_rest_stays_at_rest(force):
    sim = coupled(48, 32, 16, (24.3, 16.2), coupling=CouplingConfig(force=force))
    c0 = centroid_lu(sim)
    sim.run(200)
    assert np.abs(sim.velocity()).max() < ROUND_OFF
    assert np.abs(centroid_lu(sim) - c0).max() < ROUND_OFF


@pytest.mark.parametrize("refill", (Refill.EXTRAPOLATION, Refill.EQUILIBRIUM))
def test_mass_drift_while_a_cell_crosses_a_channel_is_bounded_by_its_cover_and_refill_events(
    refill,
):
    # the raw leak of covering and refilling, without the run's mass restoration
    sim = in_channel(
        CouplingConfig(force=CellForce.MOMENTUM_EXCHANGE, refill=refill, conserve_mass=False)
    )

    def mass_with_covered_nodes():
        return sim.mass() + sim.covered_mask().sum()

    m0 = mass_with_covered_nodes()
    deviation = 0.0
    for _ in range(10):
        sim.run(100)
        rho = sim.fluid.density()[~sim.covered_mask()]
        deviation = max(deviation, float(np.abs(rho - 1.0).max()))
    stats = sim.coupling_stats()
    events = stats["nodes_covered"] + stats["nodes_refilled"]
    assert events > 100  # the cell really moved across nodes
    drift = abs(mass_with_covered_nodes() - m0)
    # leak of interpolated bounce-back: 4e-5 per 1000 steps around a static disc (docs/fluid.md),
    # taken per boundary node of that case (~100) and here ~100 nodes: the same order
    assert drift <= events * deviation + 1e-3, (drift, events, deviation)


def test_galilean_invariance_dragged_cell_and_cell_held_in_a_stream_feel_the_same_force():
    u = 0.01

    def mean_force(stream_lu, cell_lu):
        # one set-up at a time, Taichi started again before each: the second box is the first's
        # set-up, loaded from the kernel cache instead of compiled again
        runtime.restart()
        sim = in_box(stream_lu)
        sim.cells.hold(0, (cell_lu * sim.units.dx_m / sim.units.dt_s, 0.0))
        forces = []
        for k in range(600):
            sim.step()
            if k >= 200:
                forces.append(sim.momentum_exchange_force(0))
        return np.mean(forces, axis=0)

    f_dragged, f_held = mean_force(0.0, u), mean_force(u, 0.0)
    assert f_held[0] > 0 and f_dragged[0] < 0
    assert abs(f_dragged[0] + f_held[0]) <= 0.01 * f_held[0]


@pytest.mark.parametrize("force", FORCES)
def test_a_free_cell_released_in_a_uniform_stream_reaches_the_stream_velocity(force):
    sim = in_box(0.01, CouplingConfig(force=force))
    sim.run(1800)
    u = sim.velocity()[~sim.covered_mask()].mean(axis=0)
    v = cell_velocity_lu(sim)
    assert abs(v[0] - u[0]) <= 0.02 * u[0]
    assert abs(v[1]) <= 0.02 * u[0]


@pytest.mark.parametrize("force", FORCES)
def test_a_centred_cell_in_poiseuille_flow_stays_centred_and_lags_the_centreline(force):
    sim = in_channel(CouplingConfig(force=force))
    c0 = centroid_lu(sim)
    sim.run(1000)
    c = centroid_lu(sim)
    assert abs(c[1] - c0[1]) < 1e-9
    assert c[0] - c0[0] > 5.0  # it moved
    v = cell_velocity_lu(sim)
    assert 0.0 < v[0] < sim.velocity()[:, :, 0].max()


@pytest.mark.parametrize("force", FORCES)
def test_a_cell_held_against_a_stream_is_pushed_downstream(force):
    sim = in_box(0.01, CouplingConfig(force=force))
    sim.cells.hold(0, (0.0, 0.0))
    sim.run(200)
    f = sim.hydrodynamic_force(0)
    assert f[0] > 0.0
    assert abs(f[1]) < 0.05 * f[0]
    drag = sim.drag_force(0)
    assert drag[0] > 0.0


def test_momentum_exchange_conserves_the_momentum_of_fluid_and_held_cell():
    sim = in_box(0.01)
    sim.cells.hold(0, (0.0, 0.0))
    sim.run(50)
    scale = sim.force_scale
    p0 = np.array(sim.fluid.total_momentum())
    sim.step()
    p1 = np.array(sim.fluid.total_momentum())
    given = sim.link_force(0) / scale  # lattice units: momentum per step
    assert np.allclose(p1 - p0, -given, rtol=1e-9, atol=1e-13)


def test_a_cell_outside_the_channel_is_refused_before_any_step():
    with pytest.raises(ValueError, match="wall line"):
        coupled(96, 24, 16, (30.0, 1.0), channel=True, peak_velocity_lu=0.02)


def test_a_cell_pushed_into_the_wall_stops_with_a_coupling_error():
    sim = in_channel(peak_velocity_lu=0.0)
    speed = 0.05 * sim.units.dx_m / sim.units.dt_s
    sim.cells.hold(0, (0.0, -speed))
    with pytest.raises(CouplingError, match="wall line"):
        sim.run(800, check_every=10)


def test_mismatched_time_steps_are_refused():
    from tirbc.simulation import Simulation

    sim = coupled(48, 32, 16, (24.3, 16.2))
    with pytest.raises(ValueError, match="dt_s"):
        Simulation(sim.fluid, sim.cells, sim.units, CouplingConfig(cell_substeps=2))


def test_scanline_classification_matches_the_crossing_number_test_at_every_node():
    import taichi as ti

    from tirbc.coupling.geometry import inside_polygon

    sim = in_channel()
    sim.run(30)  # a deformed, moved cell
    boundary = sim.boundary
    inside = ti.field(ti.i32, shape=(sim.fluid.nx, sim.fluid.ny))

    @ti.kernel
    def classify_all():
        for x, y in inside:
            inside[x, y] = 0
            if inside_polygon(
                ti.cast(x, boundary.poly.dtype),
                ti.cast(y, boundary.poly.dtype),
                boundary.poly,
                boundary.start[0],
                boundary.count[0],
            ):
                inside[x, y] = 1

    classify_all()
    reference = inside.to_numpy().astype(bool)
    # the node count of a polygon differs from its area in nodes by less than its perimeter
    dx = sim.units.dx_m
    area_nodes = sim.cells.observe(0).area_ratio * sim.cells.networks[0].rest_area_m2 / dx**2
    perimeter_nodes = np.linalg.norm(np.diff(sim.cells.outline(0), axis=0), axis=1).sum() / dx
    assert abs(reference.sum() - area_nodes) < perimeter_nodes
    assert np.array_equal(sim.covered_mask(), reference)


def test_momentum_exchange_on_halfway_links_is_refused():
    from tirbc.fluid.boundaries import Interpolation

    with pytest.raises(ValueError, match="HALFWAY"):
        CouplingConfig(force=CellForce.MOMENTUM_EXCHANGE, boundary=Interpolation.HALFWAY)


def test_a_link_past_its_checked_strain_names_more_cell_substeps_and_a_torn_one_does_not(
    monkeypatch,
):
    """The strain check's two failures and their remedies: a link beyond its law's checked strain
    (where the cell's step is not known to be stable) names raising --cell-substeps, which mended
    the suspension at a quarter of its Reynolds number (docs/accuracy.md); a link beyond
    MAX_LINK_STRAIN (folded or torn) does not. The strains are set by hand, the cell at rest."""
    from tirbc.simulation import MAX_LINK_STRAIN

    sim = coupled(48, 24, 10, (24.3, 12.2), channel=True)
    cells = sim.cells
    strain = np.zeros(len(cells.layout.links))
    strain[3] = 0.3
    monkeypatch.setattr(cells, "link_strains", lambda: strain)
    monkeypatch.setattr(cells, "checked_strains", lambda: np.full_like(strain, 0.25))
    with pytest.raises(
        CouplingError, match=r"link 3 has strain 0\.3, beyond the .*--cell-substeps"
    ):
        sim.check_health()
    strain[3] = 1.5 * MAX_LINK_STRAIN
    monkeypatch.setattr(cells, "checked_strains", lambda: np.full_like(strain, MAX_LINK_STRAIN))
    with pytest.raises(CouplingError, match="folded or tore") as torn:
        sim.check_health()
    assert "--cell-substeps" not in str(torn.value)


def test_a_failure_amid_grown_sound_waves_says_so_and_one_without_them_does_not(monkeypatch):
    """A failed check names sound waves when the fluid's density spread has grown past
    SOUND_SPREAD and SOUND_GROWTH times its first healthy value (tirbc/fluid/sound.py): here a
    5% density wave laid on the fluid by hand, the link torn by hand as in the test above."""
    from tirbc.fluid.sound import SOUND_GROWTH, SOUND_SPREAD, density_spread
    from tirbc.simulation import MAX_LINK_STRAIN

    sim = coupled(48, 24, 10, (24.3, 12.2), channel=True)
    sim.check_health()  # healthy: the reference spread
    first = sim.sound.first
    cells = sim.cells
    strain = np.zeros(len(cells.layout.links))
    strain[3] = 1.5 * MAX_LINK_STRAIN
    monkeypatch.setattr(cells, "link_strains", lambda: strain)
    with pytest.raises(CouplingError, match="folded or tore") as quiet:
        sim.check_health()
    assert "sound" not in str(quiet.value)
    f = sim.fluid.populations()
    x = np.arange(sim.fluid.nx)[:, None, None]
    sim.fluid.set_populations(f * (1.0 + 0.05 * np.sin(2 * np.pi * x / sim.fluid.nx)))
    spread = density_spread(sim.fluid)
    assert spread > SOUND_SPREAD and spread > SOUND_GROWTH * first
    with pytest.raises(CouplingError, match="sound waves grew in the lattice") as loud:
        sim.check_health()
    assert "folded or tore" in str(loud.value) and "sound waves" in loud.value.reason
    sim.sound.first = spread / 2  # the same spread from the start: the flow's own, not sound
    with pytest.raises(CouplingError) as steady:
        sim.check_health()
    assert "sound" not in str(steady.value)
