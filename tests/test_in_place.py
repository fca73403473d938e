"""In-place (AA) streaming: the state it holds read back in node order at either parity, the rules
the two-array reference comparison leaves out, and the uses it refuses (f64, so 'exact' means
round-off). The fused step against the staged two-array reference, with every other rule, is in
tests/test_fluid_core.py."""

import dataclasses

import numpy as np
import pytest
from test_fluid_core import ROUND_OFF, random_populations

from tirbc.fluid import (
    FluidConfig,
    Outlet,
    OutletKind,
    Side,
    VelocityInlet,
    Wall,
)
from tirbc.fluid.rasterize import SOLID
from tirbc.fluid.solver import FluidSolver
from tirbc.lattice import W

AMPLITUDE = 0.02  # of the random perturbation of the populations


@pytest.fixture(scope="module")
def periodic():
    config = FluidConfig(nx=7, ny=5, tau=0.9, body_force=(1e-4, -2e-4), streaming="aa")
    return FluidSolver(config)


@pytest.mark.parametrize("steps", [0, 1, 2, 3])
def test_the_state_in_place_reads_back_in_node_order_at_either_parity(periodic, steps):
    """What is set is what is read, after any number of steps, and the kernels' view of the one
    array (the density they compute) agrees with numpy's reading of it. The two readings are
    written apart: a slot taken at the wrong parity or the wrong neighbour fails one of them."""
    solver = periodic
    solver.step(steps)
    assert solver.cur == solver.time % 2  # the parity alternates with the steps
    f = random_populations(7, 5, seed=steps, amplitude=AMPLITUDE)
    solver.set_populations(f)
    np.testing.assert_array_equal(solver.populations(), f)
    np.testing.assert_allclose(solver.density(), f.sum(axis=2), rtol=0, atol=ROUND_OFF)
    held = solver.f.to_numpy()[0]
    assert not np.array_equal(held, f)  # the array itself is not in node order


def test_one_step_in_place_is_one_numpy_stream_and_collide_at_either_parity(periodic):
    """Two steps from each parity against the same steps done by the two-array solver: the local
    step and the neighbour step each move every population to the right node."""
    pull = FluidSolver(dataclasses.replace(periodic.config, streaming="pull"))
    for _ in range(2):
        f = random_populations(7, 5, seed=10 + periodic.cur, amplitude=AMPLITUDE)
        periodic.set_populations(f)
        pull.set_populations(f)
        periodic.step()
        pull.step()
        np.testing.assert_allclose(periodic.populations(), pull.populations(), atol=ROUND_OFF)


def test_a_zero_gradient_outlet_and_a_force_field_stream_in_place_as_with_two_arrays():
    """The rules tests/test_fluid_core.py's reference comparison does not reach: the zero-gradient
    outlet (which reads the next node inward) and a per-node force density."""
    config = FluidConfig(
        nx=18,
        ny=9,
        tau=0.7,
        boundaries=(
            VelocityInlet(Side.LEFT, 0.03, density=1.0),
            Outlet(Side.RIGHT, OutletKind.ZERO_GRADIENT),
            Wall(Side.BOTTOM),
            Wall(Side.TOP),
        ),
        force_field=True,
        streaming="aa",
    )
    force = 1e-5 * np.random.default_rng(5).standard_normal((18, 9, 2))
    solvers = [FluidSolver(config), FluidSolver(dataclasses.replace(config, streaming="pull"))]
    for solver in solvers:
        solver.force_density.from_numpy(force)
        solver.step(30)
    aa, pull = solvers
    fluid = aa.raster.flag != SOLID
    np.testing.assert_allclose(aa.populations()[fluid], pull.populations()[fluid], atol=ROUND_OFF)
    np.testing.assert_allclose(aa.wall_force(Side.TOP), pull.wall_force(Side.TOP), rtol=1e-9)
    assert np.abs(aa.wall_force(Side.TOP)).max() > 0


def test_mass_added_in_place_lands_on_every_node_once(periodic):
    """add_mass writes each node's populations where the parity keeps them: a slot written for
    the wrong node would leave the total right but move mass between nodes."""
    periodic.step()
    f = random_populations(7, 5, seed=3, amplitude=AMPLITUDE)
    periodic.set_populations(f)
    periodic.add_mass(0.35)
    expected = f + W[None, None, :] * 0.35 / 35
    np.testing.assert_allclose(periodic.populations(), expected, rtol=0, atol=ROUND_OFF)


def test_what_in_place_streaming_does_not_do_is_refused_by_name():
    with pytest.raises(ValueError, match="streaming='push': must be one of auto, aa, pull"):
        FluidConfig(nx=4, ny=4, tau=0.8, streaming="push")
    solver = FluidSolver(FluidConfig(nx=4, ny=4, tau=0.8, streaming="aa"))
    with pytest.raises(ValueError, match=r'streaming="pull"'):
        solver.step_reference()


def test_a_cell_in_a_channel_moves_the_same_in_place_on_threads_as_with_two_arrays_serially(
    monkeypatch,
):
    """The moving membrane's links, found before the step, and the refill of the nodes it
    uncovers, written where the parity keeps them: the cell crosses several nodes in 300 steps,
    so nodes are covered and refilled, and both streamings must agree to round-off. The in-place
    run has its loops on threads (forced: the lattice is small enough to run them serially),
    with the bulk's rows and the loop over the cells cut into more parts than items
    (tirbc.runtime.parallel_parts); each node's and each cell's arithmetic is the same as the
    serial loops', and only the order of the atomic sums over the membrane's links differs."""
    from coupled_cases import coupled

    from tirbc import runtime

    case = dict(channel=True, peak_velocity_lu=0.03)
    pull = coupled(48, 20, 10, (14.3, 9.1), streaming="pull", **case)
    start = pull.cells.positions().mean(axis=0)
    pull.step(1)  # compiles, serial
    # read when the set-up is built and when its kernels compile, at the first step
    monkeypatch.setattr(runtime, "serial_below", lambda nodes, limit=0: False)
    monkeypatch.setattr(runtime, "parallel_parts", lambda items, serial=False: 4 * items + 3)
    aa = coupled(48, 20, 10, (14.3, 9.1), streaming="aa", **case)
    assert not aa.fluid.serial and not aa.boundary.serial
    aa.step(1)
    monkeypatch.undo()
    for sim in (aa, pull):
        sim.step(299)
    dx = aa.units.dx_m
    assert np.linalg.norm(aa.cells.positions().mean(axis=0) - start) > 2 * dx
    flag = aa.fluid.flag.to_numpy()
    assert np.array_equal(flag, pull.fluid.flag.to_numpy())
    assert aa.boundary.tally.to_numpy()[1] > 0  # nodes were uncovered and refilled
    fluid = flag != SOLID
    np.testing.assert_allclose(
        aa.fluid.populations()[fluid], pull.fluid.populations()[fluid], rtol=0, atol=ROUND_OFF
    )
    x_aa, x_pull = aa.cells.positions(), pull.cells.positions()
    np.testing.assert_allclose(x_aa, x_pull, rtol=0, atol=ROUND_OFF * dx)


def test_auto_streams_in_place_from_its_size_on_and_the_config_keeps_the_choice():
    assert FluidConfig(nx=256, ny=256, tau=0.8).streaming == "aa"
    assert FluidConfig(nx=255, ny=256, tau=0.8).streaming == "pull"
    assert FluidConfig(nx=4, ny=4, tau=0.8, streaming="aa").streaming == "aa"


def test_the_gpu_schedule_in_place_gives_the_flow_of_the_rows():
    """A thread per node (the GPU schedule, forced on the CPU) against the rows with their SIMD
    inner loop, in place, with every kind of rule: the same per-node arithmetic, so round-off."""
    from test_fluid_core import COMPLEX_BOUNDARIES

    config = FluidConfig(
        nx=24, ny=13, tau=0.8, boundaries=COMPLEX_BOUNDARIES[0], body_force=(2e-6, 0.0),
        streaming="aa",
    )  # fmt: skip
    solvers = [FluidSolver(config) for _ in range(2)]
    solvers[1].row_loops = False  # read when the kernels compile, at the first step
    f = random_populations(24, 13, seed=4, amplitude=AMPLITUDE)
    for solver in solvers:
        solver.set_populations(f)
        solver.step(21)
    fluid = solvers[0].raster.flag != SOLID
    np.testing.assert_allclose(
        solvers[1].populations()[fluid], solvers[0].populations()[fluid], atol=ROUND_OFF
    )
    np.testing.assert_allclose(
        solvers[1].obstacle_force(0), solvers[0].obstacle_force(0), rtol=1e-9, atol=ROUND_OFF
    )
