"""The host side of :class:`~tirbc.cell.model.CellModel` (a mixin): holding and releasing a cell,
changing its time step and stiffness, setting and reading positions, velocities, forces and drag
from numpy, and the observables of one cell (area, strains, energies), all in SI."""

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from tirbc.cell import laws, observables, reference
from tirbc.cell.network import grown
from tirbc.cell.stability import check_time_step
from tirbc.fieldcopy import read_field


class CellHostSide:
    """The cell model's numpy side (module docstring)."""

    def _jacobi_diagonal(self, drag_n_s_m, rest_length_m) -> np.ndarray:
        """(n,) drag + Σ Av/L0 over each particle's links [N s/m]."""
        lay = self.layout
        damper = lay.av_n_s / rest_length_m
        diag = np.array(drag_n_s_m, dtype=float)
        np.add.at(diag, lay.links[:, 0], damper)
        np.add.at(diag, lay.links[:, 1], damper)
        return diag

    def _preconditioner(self, lay) -> np.ndarray:
        """(n,) the Jacobi preconditioner of the overdamped system: drag + Σ Av/L0 over a
        particle's links, the largest eigenvalue its 2x2 diagonal block can have. It does not
        depend on the link directions (computed once) and vanishes only for a particle with no
        drag and no damper (refused here under the overdamped integrator)."""
        diag = self._jacobi_diagonal(lay.drag_n_s_m, lay.rest_length_m)
        if self.overdamped and np.any(diag <= 0):
            i = int(np.flatnonzero(diag <= 0)[0])
            raise ValueError(
                f"particle {i} has neither drag nor a damped link: the overdamped integrator "
                "cannot give it a velocity (drag_n_s_m > 0 or av_n_s > 0 on one of its links "
                "needed)"
            )
        return diag

    def hold(self, cell: int, velocity_m_s=(0.0, 0.0)) -> None:
        """Move ``cell`` rigidly at ``velocity_m_s`` (0: hold it in place) instead of integrating
        it; the drag it feels is still recorded in ``drag_force``."""
        self._check_cell(cell)
        self.held[cell] = 1
        self.held_velocity[cell] = tuple(float(v) for v in velocity_m_s)
        s = self.slices[cell].particles
        vel = self.velocities()
        vel[s] = velocity_m_s
        self.set_velocities(vel)

    def release(self, cell: int) -> None:
        """Integrate ``cell`` again from its current state."""
        self._check_cell(cell)
        self.held[cell] = 0

    def _check_cell(self, cell: int) -> None:
        if not 0 <= cell < self.n_cells:
            raise ValueError(f"cell={cell!r}: this model has {self.n_cells} cell(s)")

    def set_time_step(self, dt_s: float, check_stability: bool = True) -> None:
        """Change dt (same integrator and strain-rate kind), checked like the first one, at the
        cells' drag, stiffness and size now."""
        dynamics = replace(self.dynamics, dt_s=dt_s)
        if check_stability:
            check_time_step(self._networks_as(), dynamics)
        self.dynamics = dynamics
        self.time_step[None] = dynamics.dt_s

    def _networks_as(self, stiffness=None, size=None) -> list:
        """The networks as the model steps them: at the drag the particles now have, the
        stiffness scale and the size scale (each the model's own unless given)."""
        stiffness = self.stiffness_scale if stiffness is None else stiffness
        size = self.size_scale if size is None else size
        return [
            replace(
                grown(net, size), ks_n=net.ks_n * stiffness, drag_n_s_m=self.drag_n_s_m[s.particles]
            )
            for net, s in zip(self.networks, self.slices, strict=True)
        ]

    def set_stiffness_scale(self, scale: float, check_stability: bool = True) -> None:
        """Multiply every link's Ks by ``scale`` (> 0) against the Ks the model was built with,
        from the next step on; Av, drag and the shape terms are left alone. Refused (ValueError,
        nothing changed) when the cell time step would then be beyond the integrator's stability
        limit at the drag the particles now have."""
        scale = float(scale)
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"stiffness scale={scale!r}: must be a finite number > 0")
        if check_stability:
            check_time_step(self._networks_as(stiffness=scale), self.dynamics)
        self.ks.from_numpy((self.layout.ks_n * scale).astype(self._np_real))
        self.stiffness_scale = scale

    def set_size_scale(self, factor: float, check_stability: bool = True) -> None:
        """Make every cell's rest shape ``factor`` (> 0) times the size the model was built with,
        from the next step on (:func:`~tirbc.cell.network.grown`: rest lengths, rest areas, and
        the bending and area stiffnesses that go with them), the positions left where they are:
        a cell built small and grown in place. Refused (ValueError, nothing changed) when the
        cell time step would then be beyond the integrator's stability limit; checked only for a
        smaller size than now (a larger cell's links and shape terms are softer, never
        stiffer)."""
        factor = float(factor)
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"size scale={factor!r}: must be a finite number > 0")
        if check_stability and factor < self.size_scale:
            check_time_step(self._networks_as(size=factor), self.dynamics)
        lay, real = self.layout, self._np_real
        self.rest_length.from_numpy((lay.rest_length_m * factor).astype(real))
        if self.has_shape_terms:
            self.rest_area.from_numpy((lay.rest_area_m2 * factor**2).astype(real))
            self.bend_k.from_numpy((lay.bending_stiffness_j / factor).astype(real))
            self.area_k.from_numpy((lay.area_stiffness_n_m3 / factor**2).astype(real))
        diag = self._jacobi_diagonal(self.drag_n_s_m, lay.rest_length_m * factor)
        self.precond.from_numpy(diag.astype(real))
        self.size_scale = factor
        self.record_strains()  # the strain rate of the next step is not the jump in rest length

    # --- state in and out (numpy, SI) ----------------------------------------------------------
    def positions(self) -> np.ndarray:
        """(n, 2) particle positions [m]."""
        return read_field(self, "position").astype(float)

    def velocities(self) -> np.ndarray:
        """(n, 2) particle velocities [m/s]."""
        return read_field(self, "velocity").astype(float)

    def set_positions(self, positions_m: np.ndarray, reset_strain_history: bool = True) -> None:
        """Overwrite all positions (n, 2) [m]; by default the finite-difference strain history
        too."""
        self.position.from_numpy(self._checked(positions_m, "positions_m"))
        if reset_strain_history:
            self.record_strains()
        self.locate_drag_points()

    def set_velocities(self, velocities_m_s: np.ndarray) -> None:
        self.velocity.from_numpy(self._checked(velocities_m_s, "velocities_m_s"))

    def set_external_forces(self, forces_n: np.ndarray) -> None:
        """External force on each particle (n, 2) [N]; stays until changed."""
        self.external_force.from_numpy(self._checked(forces_n, "forces_n"))

    def least_membrane_drag(self) -> float:
        """The smallest drag of a membrane particle, as set now [N s/m] (inf without membrane
        particles): what bounds the stiffness of an explicit force on them."""
        membrane = self.layout.is_membrane.astype(bool)
        return float(self.drag.to_numpy()[membrane].min()) if membrane.any() else math.inf

    def set_drag(self, drag_n_s_m: np.ndarray) -> None:
        """Replace the drag coefficient of every particle (n,) [N s/m] (and the preconditioner
        built from it); the overdamped integrator needs drag > 0 or a damped link on each."""
        drag = np.asarray(drag_n_s_m, dtype=float)
        if drag.shape != (self.n_particles,) or not np.all(np.isfinite(drag)) or np.any(drag < 0):
            raise ValueError(
                f"drag_n_s_m: expected finite values >= 0 of shape ({self.n_particles},)"
            )
        diag = self._jacobi_diagonal(drag, self.layout.rest_length_m * self.size_scale)
        if self.overdamped and np.any(diag <= 0):
            raise ValueError("drag_n_s_m: a particle would have neither drag nor a damped link")
        self.drag.from_numpy(drag.astype(self._np_real))
        self.precond.from_numpy(diag.astype(self._np_real))
        self.drag_n_s_m = drag.copy()

    def set_fluid_velocity(self, velocities_m_s: np.ndarray) -> None:
        """Fluid velocity at each particle's drag point (n, 2) [m/s]; stays until changed."""
        self.fluid_velocity.from_numpy(self._checked(velocities_m_s, "velocities_m_s"))

    def sample_fluid(self, sampler: Callable[[np.ndarray], np.ndarray]) -> None:
        """fluid_velocity = sampler(drag points), with sampler: (n, 2) positions [m] -> (n, 2)
        velocities [m/s]."""
        self.set_fluid_velocity(np.asarray(sampler(self.drag_point.to_numpy().astype(float))))

    def _checked(self, arr, name):
        arr = np.asarray(arr, dtype=float)
        if arr.shape != (self.n_particles, 2) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: expected finite values of shape ({self.n_particles}, 2)")
        return arr.astype(self._np_real)

    # --- observables ---------------------------------------------------------------------------
    def membrane_positions(self, cell: int = 0) -> np.ndarray:
        """(n_membrane, 2) membrane particles of ``cell`` in ring order [m]."""
        return self.positions()[self.slices[cell].membrane]

    def outline(self, cell: int = 0) -> np.ndarray:
        """Closed membrane polygon of ``cell`` for drawing, (n_membrane + 1, 2) [m]."""
        return observables.outline(self.membrane_positions(cell))

    def link_strains(self) -> np.ndarray:
        """(m,) strains of all links at the current positions."""
        return observables.link_strains(
            self.positions(), self.layout.links, self.layout.rest_length_m
        )

    def elastic_energy(self, cell: int | None = None) -> float:
        """Σ Ks L0 ∫f dε over the links of ``cell`` (all cells when None) [J], f the link's
        tension law (½ ε² for a linear one), at the Ks in force (``stiffness_scale`` times the
        model's)."""
        links = slice(None) if cell is None else self.slices[cell].links
        lay = self.layout
        ks = lay.ks_n[links] * self.stiffness_scale
        return reference.elastic_energy(
            self.positions(), lay.links[links], lay.rest_length_m[links], ks,
            ring=lay.ring_link[links].astype(bool), law=lay.ring_law, max_strain=lay.max_strain,
        )  # fmt: skip

    def checked_strains(self) -> np.ndarray:
        """(m,) the largest strain each link may reach (:func:`tirbc.cell.laws.checked_strain`:
        its time step was checked up to there)."""
        lay = self.layout
        ring = laws.checked_strain(lay.ring_law, lay.max_strain)
        return np.where(lay.ring_link.astype(bool), ring, laws.LINEAR_CHECKED_STRAIN)

    def shape_energy(self, cell: int | None = None) -> float:
        """Bending plus area energy of ``cell`` (all cells when None) [J]; 0 for the seed's
        network."""
        cells = range(self.n_cells) if cell is None else [cell]
        pos = self.positions()
        total = 0.0
        for c in cells:
            net, ring = self.networks[c], pos[self.slices[c].membrane]
            if net.n_membrane == 0:
                continue
            total += reference.bending_energy(ring, net.bending_stiffness_j, net.rest_angle_rad)
            total += reference.area_energy(ring, net.area_stiffness_n_m3, net.rest_area_m2)
        return total

    def observe(self, cell: int = 0, flow_direction=(1.0, 0.0)) -> observables.CellObservables:
        """Area, E, DI, centroid, velocity, strains and energy of one cell."""
        s, net = self.slices[cell], self.networks[cell]
        if net.n_membrane == 0:
            raise ValueError(f"body {cell} has no membrane ring: no area, DI or centroid")
        return observables.observe(
            self.positions()[s.particles],
            self.velocities()[s.particles],
            net.n_membrane,
            net.links,
            net.rest_length_m,
            net.ks_n * self.stiffness_scale,
            net.rest_area_m2,
            flow_direction,
        )
