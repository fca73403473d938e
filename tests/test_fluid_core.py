"""The fluid kernels against numpy oracles, the fused path against the reference path, and the
invariants they must keep (tests run in f64, so 'exact' means round-off)."""

import dataclasses

import numpy as np
import pytest

from tirbc.fluid import (
    Circle,
    FluidConfig,
    InletMethod,
    InletProfile,
    Interpolation,
    MovingWall,
    Obstacle,
    Outlet,
    OutletKind,
    Periodic,
    PressureOutlet,
    Side,
    VelocityInlet,
    Wall,
    rectangle,
)
from tirbc.fluid import numpy_reference as npref
from tirbc.fluid.buffers import PAGE_BYTES
from tirbc.fluid.cases import run_to_steady
from tirbc.fluid.rasterize import BOUNDARY, PRESCRIBED, SOLID
from tirbc.fluid.solver import FluidSolver
from tirbc.lattice import W

ROUND_OFF = 1e-12  # f64 round-off over tens of steps on O(1) populations


def random_populations(nx, ny, seed=0, amplitude=0.01):
    rng = np.random.default_rng(seed)
    return W[None, None, :] * (1.0 + amplitude * rng.standard_normal((nx, ny, 9)))


def test_streaming_matches_np_roll():
    solver = FluidSolver(FluidConfig(nx=7, ny=5, tau=1.0, streaming="pull"))
    f = random_populations(7, 5)
    solver.set_populations(f)
    solver._stream(solver.cur)
    got = solver.f.to_numpy()[1 - solver.cur]
    expected = npref.stream(np.moveaxis(f, -1, 0))
    np.testing.assert_array_equal(np.moveaxis(got, -1, 0), expected)


@pytest.mark.parametrize("force", [(0.0, 0.0), (1e-4, -2e-4)])
def test_fused_step_matches_numpy_step(force):
    nx, ny, tau = 9, 6, 0.7
    solver = FluidSolver(FluidConfig(nx=nx, ny=ny, tau=tau, body_force=force))
    f = random_populations(nx, ny, seed=1)
    solver.set_populations(f)
    g = np.moveaxis(f, -1, 0)
    for _ in range(5):
        solver.step()
        g = npref.step(g, tau, force)
    np.testing.assert_allclose(np.moveaxis(solver.populations(), -1, 0), g, rtol=0, atol=ROUND_OFF)


def test_ping_pong_swap_alternates_buffers():
    solver = FluidSolver(FluidConfig(nx=4, ny=4, tau=1.0))
    assert solver.cur == 0
    solver.step()
    assert solver.cur == 1
    solver.step()
    assert solver.cur == 0 and solver.time == 2


COMPLEX_BOUNDARIES = [
    (
        VelocityInlet(Side.LEFT, 0.03, InletProfile.PARABOLIC, InletMethod.NON_EQUILIBRIUM),
        PressureOutlet(Side.RIGHT, 1.0),
        Wall(Side.BOTTOM),
        MovingWall(Side.TOP, 0.01),
        Obstacle(Circle((10.3, 6.6), 3.1), Interpolation.QUADRATIC),
    ),
    (
        VelocityInlet(Side.LEFT, 0.02, InletProfile.UNIFORM, InletMethod.EQUILIBRIUM, density=1.0),
        Outlet(Side.RIGHT, OutletKind.CONVECTIVE),
        Wall(Side.BOTTOM),
        Wall(Side.TOP),
        Obstacle(rectangle(8.2, 3.3, 12.7, 7.9), Interpolation.LINEAR),
    ),
    (
        Periodic("x"),
        Wall(Side.BOTTOM),
        Wall(Side.TOP),
        Obstacle(Circle((4.5, 6.2), 2.4), Interpolation.HALFWAY),
        Obstacle(Circle((18.0, 6.0), 2.0), Interpolation.QUADRATIC),
    ),
]


@pytest.mark.parametrize(
    "boundaries, streaming",
    [(b, "aa") for b in COMPLEX_BOUNDARIES] + [(COMPLEX_BOUNDARIES[0], "pull")],
    ids=["neq-pressure-aa", "eq-convective-aa", "periodic-aa", "neq-pressure-pull"],
)
def test_fused_step_matches_reference_step(boundaries, streaming):
    """The fused step, in place or by two arrays, against the staged two-array reference. In
    place, a solid node's slots take what its fluid neighbours stream into the wall, so its
    populations are not compared (nothing reads them). Both streamings share every link rule, so
    the two-array step needs one configuration here; the coupled scenes' tests run it too."""
    config = FluidConfig(
        nx=24, ny=13, tau=0.8, boundaries=boundaries, body_force=(2e-6, 0.0), streaming=streaming
    )
    fused = FluidSolver(config)
    ref = FluidSolver(dataclasses.replace(config, streaming="pull"))
    f = random_populations(24, 13, seed=2, amplitude=0.02)
    fused.set_populations(f)
    ref.set_populations(f)
    assert (fused.raster.flag == BOUNDARY).any() and (fused.raster.flag == SOLID).any()
    for _ in range(20):
        fused.step()
        ref.step_reference()
    fluid = fused.raster.flag != SOLID
    np.testing.assert_allclose(
        fused.populations()[fluid], ref.populations()[fluid], rtol=0, atol=ROUND_OFF
    )
    np.testing.assert_allclose(fused.velocity(), ref.velocity(), rtol=0, atol=ROUND_OFF)
    np.testing.assert_allclose(
        fused.obstacle_force(0), ref.obstacle_force(0), rtol=1e-9, atol=ROUND_OFF
    )
    assert np.abs(fused.obstacle_force(0)).max() > 0


@pytest.mark.parametrize(
    "boundaries", COMPLEX_BOUNDARIES, ids=["neq-pressure", "eq-convective", "periodic"]
)
def test_every_loop_schedule_of_the_fused_step_gives_the_same_flow(boundaries):
    """The bulk rows on parallel threads (CPU default on large lattices; the 13 rows cut into
    more parts than rows, as several threads have them: tirbc.runtime.parallel_parts),
    serialised (small lattices) and a thread per node (the GPU schedule, forced on the CPU)
    compute the same per-node arithmetic; only SIMD against scalar code may round differently."""
    config = FluidConfig(nx=24, ny=13, tau=0.8, boundaries=boundaries, body_force=(2e-6, 0.0))
    solvers = [FluidSolver(config) for _ in range(3)]
    solvers[0].serial = False  # these three are read when the kernels compile, at the first step
    solvers[0].row_parts = lambda: 3 * 13 + 1
    solvers[1].serial = True
    solvers[2].row_loops = False
    f = random_populations(24, 13, seed=4, amplitude=0.02)
    for solver in solvers:
        solver.set_populations(f)
        solver.step(20)
    for solver in solvers[1:]:
        np.testing.assert_allclose(
            solver.populations(), solvers[0].populations(), rtol=0, atol=ROUND_OFF
        )
        np.testing.assert_allclose(
            solver.obstacle_force(0), solvers[0].obstacle_force(0), rtol=1e-9, atol=ROUND_OFF
        )


def test_mass_is_conserved_exactly_in_a_periodic_box():
    solver = FluidSolver(FluidConfig(nx=16, ny=12, tau=0.6))
    solver.set_populations(random_populations(16, 12, seed=3, amplitude=0.05))
    m0 = solver.total_mass()
    solver.step(500)
    assert abs(solver.total_mass() - m0) / m0 < ROUND_OFF


def test_mass_is_conserved_with_halfway_and_moving_walls():
    config = FluidConfig(
        nx=10,
        ny=8,
        tau=0.9,
        boundaries=(
            Wall(Side.LEFT),
            Wall(Side.RIGHT),
            Wall(Side.BOTTOM),
            MovingWall(Side.TOP, 0.05),
        ),
    )
    solver = FluidSolver(config)
    m0 = solver.total_mass()
    solver.step(1000)
    # half-way bounce-back returns every population it takes; the moving-wall terms of a flat lid
    # cancel link by link (sum of w_i e_i.u_w over a node's wall links is 0, and the two corners'
    # unmatched links carry opposite terms with the same reference density): round-off only
    assert abs(solver.total_mass() - m0) / m0 < ROUND_OFF
    assert solver.max_mach() > 0.01  # the lid really drives a flow


def test_body_force_balances_obstacle_force_in_periodic_box():
    """At steady state in a periodic box the obstacle carries the whole body force.

    Interpolated bounce-back leaks a little mass (about 1e-5 of it per 1000 steps here), so the flow
    creeps and a strict steady-state test never ends; 6000 steps are three viscous times (16^2/nu)."""
    force = 2e-6
    config = FluidConfig(
        nx=24,
        ny=16,
        tau=0.9,
        body_force=(force, 0.0),
        boundaries=(
            Periodic("x"),
            Periodic("y"),
            Obstacle(Circle((11.7, 7.5), 3.3), Interpolation.QUADRATIC),
        ),
    )
    solver = FluidSolver(config)
    solver.step(6000)
    n_fluid = int((solver.raster.flag != SOLID).sum())
    fx, fy = solver.obstacle_force(0)
    assert fx == pytest.approx(force * n_fluid, rel=1e-6)
    assert abs(fy) < 1e-3 * fx  # mirror symmetry about y = 7.5 up to the node layout


def test_torque_sign_in_shear_flow():
    """A fixed disc in Couette shear (top wall moving +x) feels a clockwise (negative) torque."""
    config = FluidConfig(
        nx=30,
        ny=20,
        tau=0.8,
        boundaries=(
            Periodic("x"),
            Wall(Side.BOTTOM),
            MovingWall(Side.TOP, 0.05),
            Obstacle(Circle((14.5, 9.5), 3.0), Interpolation.LINEAR),
        ),
    )
    solver = FluidSolver(config)
    run_to_steady(solver, rtol=1e-8)
    assert solver.obstacle_torque(0) < 0
    assert solver.obstacle_force(0)[0] > 0


def test_rasterize_marks_prescribed_and_solid_nodes():
    config = FluidConfig(nx=20, ny=10, tau=0.8, boundaries=COMPLEX_BOUNDARIES[0])
    flag = FluidSolver(config).raster.flag
    assert (flag[0] == PRESCRIBED).all() and (flag[-1] == PRESCRIBED).all()
    assert flag[10, 6] == SOLID
    assert (flag[1:-1, 0] == BOUNDARY).all()


def test_divergence_is_reported_with_step_and_node():
    from tirbc.fluid import DivergenceError

    solver = FluidSolver(FluidConfig(nx=8, ny=8, tau=1.0))
    f = solver.populations()
    f[5, 3, 2] = np.nan
    solver.set_populations(f)
    with pytest.raises(DivergenceError, match=r"node \(5, 3\)") as err:
        solver.check_health()
    assert err.value.location == (5, 3) and "NaN" in err.value.reason


def test_negative_density_is_reported():
    from tirbc.fluid import DivergenceError

    solver = FluidSolver(FluidConfig(nx=8, ny=8, tau=1.0))
    f = solver.populations()
    f[1:6, 2:7, :] = -0.1  # a block, so that one step of streaming cannot refill its centre
    solver.set_populations(f)
    with pytest.raises(DivergenceError, match="density is <= 0") as err:
        solver.run(10, check_every=1)
    assert err.value.step == 1


def test_unstable_run_stops_with_divergence_error():
    from tirbc.fluid import DivergenceError

    # tau just above 1/2 with a Mach-0.29 shear layer: BGK blows up within a few hundred steps
    n = 32
    y = np.arange(n)
    u = np.zeros((n, n, 2))
    u[:, :, 0] = np.where((y > n // 4) & (y < 3 * n // 4), 0.165, -0.165)[None, :]
    u[:, :, 1] = 0.01 * np.sin(2 * np.pi * np.arange(n) / n)[:, None]
    solver = FluidSolver(FluidConfig(nx=n, ny=n, tau=0.5001))
    solver.initialize(u=u)
    with pytest.raises(DivergenceError) as err:
        solver.run(5000, check_every=50)
    assert 0 < err.value.step <= 5000


def test_a_forced_lattice_takes_a_body_force_set_later_and_an_unforced_one_refuses_it():
    """``forced=True`` compiles Guo's forcing in with a zero body force: the force set before the
    first step then gives the populations of a lattice built with that force, to the bit."""
    later = FluidSolver(FluidConfig(nx=8, ny=8, tau=0.8, forced=True))
    later.set_body_force(1e-5, 0.0)
    built = FluidSolver(FluidConfig(nx=8, ny=8, tau=0.8, body_force=(1e-5, 0.0)))
    later.step(10)
    built.step(10)
    assert np.array_equal(later.populations(), built.populations())
    assert later.total_momentum()[0] > 0
    plain = FluidSolver(FluidConfig(nx=8, ny=8, tau=0.8))
    with pytest.raises(ValueError, match="built without forcing"):
        plain.set_body_force(1e-5, 0.0)


@pytest.mark.parametrize("streaming, arrays", [("pull", 18), ("aa", 9)])
@pytest.mark.parametrize("nx, ny", [(256, 256), (64, 32), (37, 11)])
def test_population_arrays_start_on_different_lines_of_a_page(nx, ny, streaming, arrays):
    """The population arrays (9 directions x 2 buffers, or 9 in place) must not share an offset
    within a 4 KiB page: laid end to end at 256^2 they all did, and the step ran at half speed
    (docs/performance.md). Read from Taichi's own layout, not from the padding arithmetic."""
    solver = FluidSolver(FluidConfig(nx=nx, ny=ny, tau=1.0, streaming=streaming))
    solver.step()
    lines = solver.buffers.array_offsets().ravel() % PAGE_BYTES // 64
    assert lines.size == arrays and len(set(lines.tolist())) == arrays, lines
    assert np.array_equal(solver.populations().shape, (nx, ny, 9))
