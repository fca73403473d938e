"""Rasterise declared boundaries into node types and link lists (numpy, once per solver).

Output (:class:`Raster`):

* ``flag`` (nx, ny): FLUID nodes stream and collide with no special case; BOUNDARY nodes are fluid
  nodes with at least one incoming population that needs a rule; SOLID nodes do nothing;
  PRESCRIBED nodes (inlet and outlet columns) are set from their inward neighbour after each step.
* boundary nodes, one row each: position, and per incoming direction i a rule ``code`` (PULL,
  BOUNCE, LINEAR, QUADRATIC), the link fraction ``q`` (wall at x - q e_i), the wall velocity and
  the ``owner`` whose force the link contributes to (obstacles 0..n-1, then the four sides).
* prescribed nodes: position, kind, inward neighbour, target velocity, target density.

A link into a solid node falls back from quadratic to linear to half-way bounce-back when the fluid
nodes its interpolation needs are missing (gaps of one or two nodes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tirbc.fluid.boundaries import (
    InletMethod,
    InletProfile,
    Interpolation,
    MovingWall,
    Outlet,
    OutletKind,
    PressureOutlet,
    Side,
    VelocityInlet,
    Wall,
)
from tirbc.fluid.config import FluidConfig
from tirbc.lattice import E, Q

# node types
FLUID, BOUNDARY, SOLID, PRESCRIBED = 0, 1, 2, 3
MOVING_BOUNDARY = 4
"""A boundary node (one with fixed links) next to a moving body (set and cleared every step by
the coupling, never by the raster); the coupling's kernel streams and collides it."""
MOVING_FLUID = 5
"""A fluid node next to a moving body (set and cleared every step by the coupling): the bulk
streams and collides it, pulling its links from inside the body, where the coupling put what
they bring across the body's surface before the bulk ran."""
# incoming-population rules
PULL, BOUNCE, LINEAR, QUADRATIC, EXTRAPOLATE = 0, 1, 2, 3, 4
# prescribed-node kinds
INLET_EQ, INLET_NEQ, OUTLET_CONVECTIVE, OUTLET_PRESSURE = 0, 1, 2, 3

FLOATING_DENSITY = -1.0
"""Marks an inlet whose density is taken from the next node inward."""

SIDES = (Side.LEFT, Side.RIGHT, Side.BOTTOM, Side.TOP)


@dataclass
class Raster:
    flag: np.ndarray  # (nx, ny) int
    solid_owner: np.ndarray  # (nx, ny) int, obstacle index or -1
    b_xy: np.ndarray  # (nb, 2) int
    b_code: np.ndarray  # (nb, 9) int
    b_q: np.ndarray  # (nb, 9) float
    b_uw: np.ndarray  # (nb, 9, 2) float
    b_owner: np.ndarray  # (nb, 9) int
    p_xy: np.ndarray  # (np, 2) int
    p_kind: np.ndarray  # (np,) int
    p_nb: np.ndarray  # (np, 2) int, inward neighbour
    p_u: np.ndarray  # (np, 2) float, prescribed velocity (inlets)
    p_rho: np.ndarray  # (np,) float, prescribed density (pressure outlets)
    p_normal: np.ndarray  # (np, 2) int, inward normal
    n_owners: int

    @property
    def n_boundary(self) -> int:
        return len(self.b_xy)

    @property
    def n_prescribed(self) -> int:
        return len(self.p_xy)


def side_owner(config: FluidConfig, side: Side) -> int:
    """Owner index of a domain side in force accounting."""
    return len(config.obstacles()) + SIDES.index(side)


def rasterize(config: FluidConfig) -> Raster:
    nx, ny = config.nx, config.ny
    sides = config.side_boundaries()
    obstacles = config.obstacles()
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    solid_owner = _solid_owner(config, gx, gy)
    solid = solid_owner >= 0
    prescribed, p_rows = _prescribed_nodes(sides, solid, nx, ny)
    if solid.all() or (solid | prescribed).all():
        raise ValueError("obstacles: leave no fluid node in the domain")

    flag = np.full((nx, ny), FLUID, dtype=np.int64)
    flag[solid] = SOLID
    flag[prescribed] = PRESCRIBED
    code = np.zeros((nx, ny, Q), dtype=np.int64)
    qf = np.full((nx, ny, Q), 0.5)
    uw = np.zeros((nx, ny, Q, 2))
    owner = np.full((nx, ny, Q), -1, dtype=np.int64)
    links = (code, qf, uw, owner)
    for i in range(1, Q):
        crossed_wall = _side_links(config, sides, flag, gx, gy, i, links)
        _obstacle_links(config, solid_owner, flag, gx, gy, i, crossed_wall, links)
    is_boundary = (flag == FLUID) & (code != PULL).any(axis=2)
    flag[is_boundary] = BOUNDARY
    bx, by = np.nonzero(is_boundary)

    p = _stack_prescribed(p_rows)
    return Raster(
        flag=flag,
        solid_owner=solid_owner,
        b_xy=np.stack([bx, by], axis=1).astype(np.int64),
        b_code=code[bx, by],
        b_q=qf[bx, by],
        b_uw=uw[bx, by],
        b_owner=owner[bx, by],
        n_owners=len(obstacles) + len(SIDES),
        **p,
    )


def _solid_owner(config: FluidConfig, gx, gy) -> np.ndarray:
    """(nx, ny) the obstacle covering each node, or -1 (the first obstacle listed wins)."""
    nx, ny = config.nx, config.ny
    periodic = config.periodic_axes()
    solid_owner = np.full((nx, ny), -1, dtype=np.int64)
    for k, obstacle in enumerate(config.obstacles()):
        _check_obstacle_in_domain(k, obstacle, nx, ny, periodic)
        inside = obstacle.shape.inside(gx.astype(float), gy.astype(float)) & (solid_owner < 0)
        if not inside.any():
            raise ValueError(
                f"Obstacle {k} ({obstacle.name or type(obstacle.shape).__name__}): covers no lattice "
                f"node; it is smaller than the node spacing or lies between nodes"
            )
        solid_owner[inside] = k
    return solid_owner


def _prescribed_nodes(sides: dict, solid: np.ndarray, nx: int, ny: int):
    """(mask (nx, ny), rows) of the nodes of the open sides (inlets and outlets), each side's
    nodes once; an open node inside an obstacle is refused."""
    prescribed = np.zeros((nx, ny), dtype=bool)
    p_rows = []
    for side, b in sides.items():
        if isinstance(b, Wall | MovingWall) or _is_zero_gradient(b):
            continue
        for x, y in _side_nodes(side, nx, ny):
            if prescribed[x, y]:
                continue
            if solid[x, y]:
                raise ValueError(
                    f"{type(b).__name__}({side.value}): node ({x}, {y}) of the open boundary is "
                    f"inside an obstacle; keep obstacles off the inlet and outlet columns"
                )
            prescribed[x, y] = True
            p_rows.append(_prescribed_row(b, side, x, y, nx, ny))
    return prescribed, p_rows


def _side_links(config: FluidConfig, sides: dict, flag, gx, gy, i: int, links) -> np.ndarray:
    """Set the rule of direction ``i``'s links that leave the domain through a side (walls
    first: a corner link that also crosses a wall bounces; then zero-gradient sides) in
    ``links`` = (code, q, u_w, owner); returns the (nx, ny) mask of the nodes so set."""
    code, _, uw, owner = links
    nx, ny = config.nx, config.ny
    fluid = flag == FLUID
    ex, ey = E[i]
    sx, sy = gx - ex, gy - ey  # source node of incoming population i (unwrapped)
    crossings = (
        (Side.LEFT, sx < 0),
        (Side.RIGHT, sx >= nx),
        (Side.BOTTOM, sy < 0),
        (Side.TOP, sy >= ny),
    )
    crossed_wall = np.zeros((nx, ny), dtype=bool)
    for side, crossing in crossings:
        b = sides.get(side)
        hit = crossing & fluid & ~crossed_wall
        if isinstance(b, Wall | MovingWall) and hit.any():
            code[hit, i] = BOUNCE
            owner[hit, i] = side_owner(config, side)
            if isinstance(b, MovingWall):
                tangent = (1.0, 0.0) if side.axis == 1 else (0.0, 1.0)
                uw[hit, i] = np.multiply(tangent, b.velocity)
            crossed_wall |= hit
    for side, crossing in crossings:
        hit = crossing & fluid & ~crossed_wall
        if _is_zero_gradient(sides.get(side)) and hit.any():
            code[hit, i] = EXTRAPOLATE
            crossed_wall |= hit
    return crossed_wall


def _obstacle_links(config, solid_owner, flag, gx, gy, i: int, crossed_wall, links) -> None:
    """Set the rule and wall fraction q of direction ``i``'s links whose source node is inside an
    obstacle, in ``links`` = (code, q, u_w, owner): the obstacle's interpolation where the nodes
    it needs are fluid, else the next simpler rule (quadratic, linear, half-way)."""
    code, qf, _, owner = links
    nx, ny = config.nx, config.ny
    periodic = config.periodic_axes()
    obstacles = config.obstacles()
    ex, ey = E[i]
    wx, wy = (gx - ex) % nx, (gy - ey) % ny
    into_solid = (flag == FLUID) & ~crossed_wall & (solid_owner[wx, wy] >= 0)
    if not into_solid.any():
        return
    xs, ys = np.nonzero(into_solid)
    owners = solid_owner[wx[xs, ys], wy[xs, ys]]
    for k in np.unique(owners):
        sel = owners == k
        x, y = xs[sel], ys[sel]
        obstacle = obstacles[k]
        q = obstacle.shape.link_fraction(
            x.astype(float),
            y.astype(float),
            -float(ex) * np.ones(len(x)),
            -float(ey) * np.ones(len(x)),
        )
        q = np.clip(q, 1e-6, 1.0)
        rule = {
            Interpolation.HALFWAY: BOUNCE,
            Interpolation.LINEAR: LINEAR,
            Interpolation.QUADRATIC: QUADRATIC,
        }[obstacle.interpolation]
        rules = np.full(len(x), rule)
        ok1 = _usable(x + ex, y + ey, flag, periodic)
        ok2 = _usable(x + 2 * ex, y + 2 * ey, flag, periodic)
        quad_ok = np.where(q < 0.5, ok1 & ok2, ok1)
        rules = np.where((rules == QUADRATIC) & ~quad_ok, LINEAR, rules)
        lin_ok = np.where(q < 0.5, ok1, True)
        rules = np.where((rules == LINEAR) & ~lin_ok, BOUNCE, rules)
        code[x, y, i] = rules
        qf[x, y, i] = np.where(rules == BOUNCE, 0.5, q)
        owner[x, y, i] = k


def _is_zero_gradient(b) -> bool:
    return isinstance(b, Outlet) and b.kind is OutletKind.ZERO_GRADIENT


def _usable(x, y, flag, periodic) -> np.ndarray:
    """Nodes with valid populations: inside the domain (or wrapped across a periodic axis), not solid."""
    nx, ny = flag.shape
    ok = np.ones(len(x), dtype=bool)
    if not periodic[0]:
        ok &= (x >= 0) & (x < nx)
    if not periodic[1]:
        ok &= (y >= 0) & (y < ny)
    xw, yw = np.asarray(x) % nx, np.asarray(y) % ny
    return ok & (flag[xw, yw] != SOLID)


def _side_nodes(side: Side, nx: int, ny: int):
    if side is Side.LEFT:
        return [(0, y) for y in range(ny)]
    if side is Side.RIGHT:
        return [(nx - 1, y) for y in range(ny)]
    if side is Side.BOTTOM:
        return [(x, 0) for x in range(nx)]
    return [(x, ny - 1) for x in range(nx)]


def _prescribed_row(b, side: Side, x: int, y: int, nx: int, ny: int) -> dict:
    n = side.inward
    row = dict(xy=(x, y), nb=(x + n[0], y + n[1]), normal=n, u=(0.0, 0.0), rho=1.0)
    if isinstance(b, VelocityInlet):
        row["kind"] = INLET_EQ if b.method is InletMethod.EQUILIBRIUM else INLET_NEQ
        speed = b.velocity
        if b.profile is InletProfile.PARABOLIC:
            # walls half-way outside the outermost nodes: s in (0, 1) across the channel
            s = (y + 0.5) / ny if side.axis == 0 else (x + 0.5) / nx
            speed = 6.0 * b.velocity * s * (1.0 - s)
        row["u"] = (n[0] * speed, n[1] * speed)
        row["rho"] = b.density if b.density is not None else FLOATING_DENSITY
    elif isinstance(b, Outlet):
        row["kind"] = OUTLET_CONVECTIVE
    elif isinstance(b, PressureOutlet):
        row["kind"] = OUTLET_PRESSURE
        row["rho"] = b.density
    else:  # pragma: no cover - config validation admits nothing else
        raise ValueError(f"{b!r}: not an open boundary")
    return row


def _stack_prescribed(rows) -> dict:
    if not rows:
        return dict(
            p_xy=np.zeros((0, 2), np.int64),
            p_kind=np.zeros(0, np.int64),
            p_nb=np.zeros((0, 2), np.int64),
            p_u=np.zeros((0, 2)),
            p_rho=np.zeros(0),
            p_normal=np.zeros((0, 2), np.int64),
        )
    return dict(
        p_xy=np.array([r["xy"] for r in rows], np.int64),
        p_kind=np.array([r["kind"] for r in rows], np.int64),
        p_nb=np.array([r["nb"] for r in rows], np.int64),
        p_u=np.array([r["u"] for r in rows], float),
        p_rho=np.array([r["rho"] for r in rows], float),
        p_normal=np.array([r["normal"] for r in rows], np.int64),
    )


def _check_obstacle_in_domain(k, obstacle, nx, ny, periodic):
    xmin, xmax, ymin, ymax = obstacle.shape.bounds()
    label = f"Obstacle {k} ({obstacle.name or type(obstacle.shape).__name__})"
    for axis, lo, hi, n in ((0, xmin, xmax, nx), (1, ymin, ymax, ny)):
        name = "xy"[axis]
        if hi < 0 or lo > n - 1:
            raise ValueError(
                f"{label}: spans {name} in [{lo:.4g}, {hi:.4g}], outside the domain [0, {n - 1}]"
            )
