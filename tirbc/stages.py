"""The coupled step's cell pass split into its stages, each its own kernel, for timing.

:meth:`Simulation.step <tirbc.simulation.Simulation.step>` runs the cell pass as one kernel; a
:class:`StagedCellPass` runs the same stages in the same order as separate kernels and times
each (benchmarks only: ``scripts/bench_coupled.py``'s ``stages`` table). The stages:

- ``forces``: the force terms (drive, walls, bonds, cell-cell contact, pressure push);
- ``fluid_to_cells``: the velocity each particle is driven towards and the forces the moving
  boundary passes on (``Simulation.take_fluid``);
- ``cell_model``: the cell model's step, ``cell_substeps`` times (links, shape terms, the
  integrator's solve);
- ``prepare``: each cell's polygon in lattice units, its region, the flags of the region it
  left, the scanline marks of the nodes inside it, its segments sorted into bins;
- ``classify``: every node of every region classified, the link rows rebuilt, covered nodes'
  momentum passed on, uncovered nodes refilled;
- ``observers``: per-step observables (``Simulation.add_observer``).

A staged step computes what a fused one does, with one launch per stage instead of one for the
pass: ``launch`` is the cost of one launch of an empty kernel with the cell pass's three
arguments, measured alongside, so the stages' sum less ``(len(STAGES) - 1) * launch`` is the
fused pass's cost.
"""

import time

import taichi as ti

from tirbc import runtime
from tirbc.launch import DirectLaunch, launch
from tirbc.simulation import RESTORE_MASS_EVERY

STAGES = ("forces", "fluid_to_cells", "cell_model", "prepare", "classify", "observers")
"""The cell pass's stages, in the order they run."""


class StagedCellPass:
    """The cell pass of ``sim`` as one kernel per stage (module docstring)."""

    def __init__(self, sim):
        self.sim = sim
        cells, boundary, fluid = sim.cells, sim.boundary, sim.fluid
        substeps = sim.coupling.cell_substeps
        parts = runtime.parallel_parts(cells.n_cells, boundary.serial)

        @ti.kernel
        def forces():
            if ti.static(len(sim.forces) > 0):
                sim.forces.apply_func()

        @ti.kernel
        def fluid_to_cells(s: ti.i32):
            src, _next = ti.static(fluid.buffers.pair(s))
            ti.loop_config(serialize=boundary.serial)
            for part in range(parts):
                lo, hi = runtime.part_range(part, parts, cells.n_cells)
                for c in range(lo, hi):
                    sim.take_fluid(src, c)

        @ti.kernel
        def cell_model():
            ti.loop_config(serialize=boundary.serial)
            for part in range(parts):
                lo, hi = runtime.part_range(part, parts, cells.n_cells)
                for c in range(lo, hi):
                    for _ in ti.static(range(substeps)):
                        cells.advance_cell(c)

        @ti.kernel
        def prepare(p: ti.i32, update: ti.i32):
            ti.loop_config(serialize=boundary.serial)
            for part in range(parts):
                lo, hi = runtime.part_range(part, parts, cells.n_cells)
                for c in range(lo, hi):
                    boundary.prepare_cell(c, p, update, False)

        @ti.kernel
        def classify(s: ti.i32, p: ti.i32, update: ti.i32):
            src, _next = ti.static(fluid.buffers.pair(s))
            boundary.classify(src, p, update, False)

        @ti.kernel
        def observers():
            for observer in ti.static(sim.observers):
                observer.observe_func()

        @ti.kernel
        def empty(s: ti.i32, p: ti.i32, update: ti.i32):
            pass

        # launched as the fused pass is (tirbc.launch), so that a stage's time is its work and
        # not Taichi's Python
        forces, fluid_to_cells, cell_model, prepare, classify, observers, empty = (
            DirectLaunch(k)
            for k in (forces, fluid_to_cells, cell_model, prepare, classify, observers, empty)
        )
        self._kernels = {
            "forces": lambda s, p, u: forces(),
            "fluid_to_cells": lambda s, p, u: fluid_to_cells(s),
            "cell_model": lambda s, p, u: cell_model(),
            "prepare": lambda s, p, u: prepare(p, u),
            "classify": classify,
            "observers": lambda s, p, u: observers(),
        }
        self._empty = empty

    def step(self, seconds: dict[str, float]) -> None:
        """One coupled step (the fluid pass fused as in :meth:`Simulation.step`, then the cell
        pass stage by stage), adding each stage's wall time [s] to ``seconds[stage]`` and the
        fluid pass's to ``seconds["fluid_pass"]``."""
        sim = self.sim
        fluid, boundary, cells = sim.fluid, sim.boundary, sim.cells
        started = time.perf_counter()
        cur = fluid.cur
        launch(boundary, "fluid_step", cur)
        ti.sync()
        now = time.perf_counter()
        seconds["fluid_pass"] = seconds.get("fluid_pass", 0.0) + now - started
        boundary.update_count += 1
        args = (1 - cur, boundary.parity, boundary.update_count)
        for name in STAGES:
            self._kernels[name](*args)
            ti.sync()
            then, now = now, time.perf_counter()
            seconds[name] = seconds.get(name, 0.0) + now - then
        fluid.swap()
        boundary.flip()
        for _ in range(sim.coupling.cell_substeps):
            cells.count_step()
        sim.steps += 1
        if sim.conserve_mass and sim.steps % RESTORE_MASS_EVERY == 0:
            sim.restore_mass()

    def launch_s(self, calls: int = 2000) -> float:
        """Wall time of one launch of an empty kernel with the cell pass's arguments [s]."""
        self._empty(0, 0, 0)
        ti.sync()
        started = time.perf_counter()
        for _ in range(calls):
            self._empty(0, 0, 0)
        ti.sync()
        return (time.perf_counter() - started) / calls
