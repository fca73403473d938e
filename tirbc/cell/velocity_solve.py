"""The overdamped velocity solve of :class:`~tirbc.cell.model.CellModel` (a mixin of Taichi
functions): per cell, (Γ + C + R) v = Γ u + F_spring + F_ext, by conjugate gradients.

Γ: each particle's Stokes drag [N s/m]; C: the link dampers Av/L0 ê êᵀ; R: the resistances that
force terms add, a symmetric 2x2 tensor per particle [N s/m] for a force −R v against a wall at
rest (``resistance``; only in a model whose ``has_resistance`` is set, see
:meth:`ResistanceSolve.use_resistance`). Such a force is then as implicit as the drag: a film's
resistance hundreds of times the drag is stable at any step, which an explicit −R v_n-1 is not.

The preconditioner is Jacobi: the scalar ``precond`` (drag + Σ Av/L0) for each particle, or,
with resistances, the 2x2 block (precond I + R)⁻¹, so that a stiff direction does not slow the
others.
"""

import taichi as ti


class ResistanceSolve:
    """The cell model's velocity solve (module docstring)."""

    def use_resistance(self) -> None:
        """Let force terms add resistances to ``resistance`` (before the model's kernels are
        first compiled: the solve is compiled with or without them)."""
        if not self.overdamped:
            raise ValueError(
                "a resistance (an implicit force −R v) needs the overdamped integrator; "
                "the inertial one takes external forces explicitly"
            )
        self.has_resistance = True

    @ti.func
    def apply_system(self, src: ti.template(), dst: ti.template(), p0, p1, l0, l1):
        """dst = (Γ + C + R) src on one cell's particles (serial within the cell)."""
        for i in range(p0, p1):
            dst[i] = self.drag[i] * src[i]
            if ti.static(self.has_resistance):
                dst[i] = dst[i] + self.resistance[i] @ src[i]
        for l in range(l0, l1):
            i, j = self.link_ends[l][0], self.link_ends[l][1]
            e = self.link_direction[l]
            f = (self.av[l] / self.rest_length[l]) * e.dot(src[i] - src[j]) * e
            dst[i] = dst[i] + f
            dst[j] = dst[j] - f

    @ti.func
    def _precondition(self, i, r):
        """M⁻¹ r for particle i's vector r."""
        z = r / self.precond[i]
        if ti.static(self.has_resistance):
            block = self.resistance[i] + self.precond[i] * ti.Matrix.identity(
                self.velocity.dtype, 2
            )
            z = block.inverse() @ r
        return z

    @ti.func
    def _norm_preconditioned(self, i, r):
        """rᵀ M⁻¹ r for particle i's vector r."""
        rr = r.dot(r) / self.precond[i]
        if ti.static(self.has_resistance):
            rr = r.dot(self._precondition(i, r))
        return rr

    @ti.func
    def _solve_velocities(self, c, p0, p1, l0, l1):
        """Overdamped force balance of cell c: (Γ + C + R) v = Γ u + link_force + external_force,
        by Jacobi-preconditioned conjugate gradients started from the previous velocities."""
        self.apply_system(self.velocity, self.cg_ap, p0, p1, l0, l1)
        rz = 0.0
        bb = 0.0
        for i in range(p0, p1):
            b = self.drag[i] * self.fluid_velocity[i] + self.link_force[i]
            b += self.external_force[i]
            r = b - self.cg_ap[i]
            self.cg_r[i] = r
            self.cg_p[i] = self._precondition(i, r)
            rz += self._norm_preconditioned(i, r)
            bb += self._norm_preconditioned(i, b)
        # relative to the right-hand side; to the first residual when b = 0 (solution v = 0)
        ref = bb if bb > 0.0 else rz
        target = self._tolerance**2 * ref
        it = 0
        while it < self._cg_max_iter and rz > target:
            self.apply_system(self.cg_p, self.cg_ap, p0, p1, l0, l1)
            pap = 0.0
            for i in range(p0, p1):
                pap += self.cg_p[i].dot(self.cg_ap[i])
            if pap <= 0.0:
                break
            alpha = rz / pap
            rz_new = 0.0
            for i in range(p0, p1):
                self.velocity[i] = self.velocity[i] + alpha * self.cg_p[i]
                self.cg_r[i] = self.cg_r[i] - alpha * self.cg_ap[i]
                rz_new += self._norm_preconditioned(i, self.cg_r[i])
            beta = rz_new / rz
            for i in range(p0, p1):
                self.cg_p[i] = self._precondition(i, self.cg_r[i]) + beta * self.cg_p[i]
            rz = rz_new
            it += 1
        self.cg_iterations[c] = it
        self.cg_residual[c] = ti.sqrt(rz / ref) if ref > 0.0 else 0.0
