"""Per-node lattice-Boltzmann math as Taichi functions (lattice units).

These are the pieces the solver's kernels are assembled from, kept at module level so that small
test kernels can call them. Populations of one node are a 9-vector ordered as :mod:`tirbc.lattice`.
"""

import taichi as ti

from tirbc.lattice import OPP, E, W

EX = tuple(int(e[0]) for e in E)
EY = tuple(int(e[1]) for e in E)
WT = tuple(float(w) for w in W)
OP = tuple(int(o) for o in OPP)


@ti.func
def pulled(src: ti.template(), i: ti.template(), x, y, xm, xp, ym, yp):
    """Population i streaming into node (x, y) from src: that of node x - e_i, given the wrapped
    neighbour columns xm = x - 1, xp = x + 1 and rows ym = y - 1, yp = y + 1."""
    sx, sy = upstream(i, x, y, xm, xp, ym, yp)
    return src[sx, sy][i]


@ti.func
def upstream(i: ti.template(), x, y, xm, xp, ym, yp):
    """Node x - e_i, given the wrapped neighbour columns and rows as :func:`pulled`."""
    sx, sy = x, y
    if ti.static(EX[i] == 1):
        sx = xm
    elif ti.static(EX[i] == -1):
        sx = xp
    if ti.static(EY[i] == 1):
        sy = ym
    elif ti.static(EY[i] == -1):
        sy = yp
    return sx, sy


@ti.func
def feq(rho, ux, uy):
    """Equilibrium 9-vector: rho w_i (1 + 3 e.u + 4.5 (e.u)^2 - 1.5 u.u)."""
    f = ti.Vector([0.0] * 9)
    usq = 1.5 * (ux * ux + uy * uy)
    for i in ti.static(range(9)):
        eu = 3.0 * (EX[i] * ux + EY[i] * uy)
        f[i] = WT[i] * rho * (1.0 + eu + 0.5 * eu * eu - usq)
    return f


@ti.func
def density(f):
    rho = 0.0
    for i in ti.static(range(9)):
        rho += f[i]
    return rho


@ti.func
def momentum(f):
    mx = 0.0
    my = 0.0
    for i in ti.static(range(9)):
        if ti.static(EX[i] != 0):
            mx += EX[i] * f[i]
        if ti.static(EY[i] != 0):
            my += EY[i] * f[i]
    return ti.Vector([mx, my])


@ti.func
def bgk_guo(f, fx, fy, omega, with_force: ti.template()):
    """BGK collision with Guo's forcing (Guo, Zheng & Shi 2002).

    u = (sum_i f_i e_i + F/2) / rho;
    f*_i = f_i - omega (f_i - f_eq_i) + (1 - omega/2) w_i [3 (e_i - u) + 9 (e_i.u) e_i] . F,
    the last term computed as 3 (1 - omega/2) w_i [(e_i.F)(1 + 3 e_i.u) - u.F].

    Returns the post-collision 9-vector and the moments (rho, ux, uy) of the node.
    """
    rho = density(f)
    m = momentum(f)
    ux = m[0] / rho
    uy = m[1] / rho
    c, uf = 0.0, 0.0
    if ti.static(with_force):
        ux += 0.5 * fx / rho
        uy += 0.5 * fy / rho
        # the source term as 3 c w_i [(e_i.F)(1 + 3 e_i.u) - u.F], c = 1 - omega/2: its
        # per-node parts once, and per direction only what e_i changes
        c = 3.0 * (1.0 - 0.5 * omega)
        uf = ux * fx + uy * fy
    usq = 1.5 * (ux * ux + uy * uy)
    out = ti.Vector([0.0] * 9)
    for i in ti.static(range(9)):
        eu = 3.0 * (EX[i] * ux + EY[i] * uy)
        fe = WT[i] * rho * (1.0 + eu + 0.5 * eu * eu - usq)
        out[i] = f[i] + omega * (fe - f[i])
        if ti.static(with_force):
            if ti.static(EX[i] == 0 and EY[i] == 0):
                out[i] -= c * WT[i] * uf
            else:
                out[i] += c * WT[i] * (_along(i, fx, fy) * (1.0 + eu) - uf)
    return out, rho, ux, uy


@ti.func
def _along(i: ti.template(), fx, fy):
    """e_i . (fx, fy), with the lattice vector's zero and unit components folded."""
    value = 0.0
    if ti.static(EX[i] != 0):
        value += EX[i] * fx
    if ti.static(EY[i] != 0):
        value += EY[i] * fy
    return value


@ti.func
def bouzidi_linear(q, f_out_here, f_out_behind, f_in_here, wall):
    """Bouzidi linear interpolated bounce-back for the population leaving the wall.

    q: fluid fraction of the link; f_out_here: post-collision population heading into the wall at
    the node; f_out_behind: the same direction one node further from the wall; f_in_here: the
    post-collision population of the reflected direction at the node; wall: the moving-wall term
    2 w_i rho (e_i . u_w)/cs^2 of Lallemand & Luo (2003), scaled here by the weight of the wall value.
    """
    result = 0.0
    if q < 0.5:
        result = 2.0 * q * f_out_here + (1.0 - 2.0 * q) * f_out_behind + wall
    else:
        result = (f_out_here + wall) / (2.0 * q) + (2.0 * q - 1.0) / (2.0 * q) * f_in_here
    return result


@ti.func
def bouzidi_quadratic(q, f_out_here, f_out_behind, f_out_behind2, f_in_here, f_in_behind, wall):
    """Bouzidi quadratic interpolated bounce-back (arguments as :func:`bouzidi_linear`, plus the
    values two nodes from the wall and the reflected direction one node from the wall)."""
    result = 0.0
    if q < 0.5:
        result = (
            q * (1.0 + 2.0 * q) * f_out_here
            + (1.0 - 4.0 * q * q) * f_out_behind
            - q * (1.0 - 2.0 * q) * f_out_behind2
            + wall
        )
    else:
        result = (
            (f_out_here + wall) / (q * (2.0 * q + 1.0))
            + (2.0 * q - 1.0) / q * f_in_here
            + (1.0 - 2.0 * q) / (1.0 + 2.0 * q) * f_in_behind
        )
    return result
