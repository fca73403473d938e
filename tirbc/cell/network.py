"""Link network of a cell: topology, rest lengths, and the per-body arrays a model is built from.

Pure numpy, SI units.

Particles of one cell: membrane particles 0 .. n−1 (counter-clockwise, 0 at the right tip), then the
cytosol particles n (left rim), n+1 (centre), n+2 (right rim). Links, in this order:

1. membrane ring: k — k+1 (mod n), link k; kind MEMBRANE;
2. cytosol–cytosol: left — centre and centre — right (the left — right link would run through the
   centre particle and add nothing but a collinear, redundant constraint); kind CYTOSOL;
3. cytosol–membrane: every membrane particle to its nearest cytosol particle (a fan from each
   cytosol particle over the part of the membrane it is nearest to); where two ring neighbours
   belong to different cytosol particles, the quadrilateral they span with those two is split by
   its shorter diagonal. Kind CYTOSOL.

Every face of the network is then a triangle, so the network is rigid: its stiffness matrix has only
the three zero modes of rigid motion (checked in the tests). All links lie inside the cell.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from tirbc.cell import reference
from tirbc.cell.geometry import cytosol_points, membrane_points, place, polygon_area
from tirbc.cell.laws import RingLaw, check_law
from tirbc.cell.params import N_CYTOSOL, CellParams


class LinkKind(enum.IntEnum):
    MEMBRANE = 0
    CYTOSOL = 1


@dataclass(frozen=True, eq=False)
class Topology:
    """Links of one cell as index pairs into its particles.

    Attributes:
        links: (m, 2) particle indices.
        kinds: (m,) LinkKind values.
        n_membrane, n_cytosol: particle counts.
    """

    links: np.ndarray
    kinds: np.ndarray
    n_membrane: int
    n_cytosol: int


def rbc_topology(rest_positions: np.ndarray, n_membrane: int) -> Topology:
    """The cell's links (see the module docstring) from its rest positions (n_membrane + 3, 2);
    for a ring alone (n_membrane, 2), its n_membrane ring links."""
    pos = np.asarray(rest_positions, dtype=float)
    n = n_membrane
    if pos.shape == (n, 2):
        ring = [(k, (k + 1) % n) for k in range(n)]
        return Topology(np.array(ring, dtype=np.int64), np.full(n, LinkKind.MEMBRANE), n, 0)
    if pos.shape != (n + N_CYTOSOL, 2):
        raise ValueError(f"rest_positions has shape {pos.shape}, expected ({n + N_CYTOSOL}, 2)")
    left, centre, right = n, n + 1, n + 2
    cyto_links = {frozenset((left, centre)), frozenset((centre, right))}
    links = [(k, (k + 1) % n) for k in range(n)]
    kinds = [LinkKind.MEMBRANE] * n
    links += [(left, centre), (centre, right)]
    kinds += [LinkKind.CYTOSOL] * 2

    d = np.linalg.norm(pos[:n, None, :] - pos[None, n:, :], axis=-1)
    owner = n + np.argmin(d, axis=1)
    for k in range(n):
        links.append((int(owner[k]), k))
        kinds.append(LinkKind.CYTOSOL)
    for k in range(n):
        a, b = int(owner[k]), int(owner[(k + 1) % n])
        if a == b:
            continue
        if frozenset((a, b)) not in cyto_links:
            raise ValueError(
                f"n_membrane={n}: membrane particles {k} and {(k + 1) % n} are nearest to cytosol "
                f"particles {a} and {b}, which are not linked; use more membrane particles"
            )
        k1 = (k + 1) % n
        # quadrilateral k, k1, b, a: diagonals k—b and k1—a
        if np.linalg.norm(pos[k] - pos[b]) <= np.linalg.norm(pos[k1] - pos[a]):
            links.append((b, k))
        else:
            links.append((a, k1))
        kinds.append(LinkKind.CYTOSOL)
    return Topology(np.array(links, dtype=np.int64), np.array(kinds, dtype=np.int64), n, N_CYTOSOL)


def _array(value, shape, name, dtype=float):
    arr = np.array(value, dtype=dtype)
    if arr.shape != shape:
        raise ValueError(f"{name} has shape {arr.shape}, expected {shape}")
    if dtype is float and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has non-finite entries")
    return arr


@dataclass(frozen=True, eq=False)
class Network:
    """One body of particles joined by Kelvin–Voigt links, in SI units: what a model is built from.

    Attributes:
        positions_m: (n, 2) initial positions [m].
        links: (m, 2) particle index pairs (local to this body).
        rest_length_m: (m,) rest lengths L0 [m].
        ks_n: (m,) link stiffness Ks [N] (force per unit strain).
        av_n_s: (m,) link damping Av [N s] (force per unit strain rate).
        drag_n_s_m: (n,) Stokes drag coefficient 3 pi eta d_p of each particle (0: no drag) [N s/m].
        mass_kg: (n,) particle masses (inertial integrator) [kg].
        n_membrane: the first n_membrane particles form the closed, counter-clockwise membrane ring
            (0 for a body without one).
        sample_offset_m: (n,) distance along the outward membrane normal at which the fluid velocity
            for the drag is sampled [m] (ignored for particles off the ring).
        velocities_m_s: (n, 2) initial velocities [m/s].
        kinds: (m,) LinkKind of each link.
        rest_area_m2: P0, the polygon area of the membrane ring at rest [m^2]; None: the area of
            the initial ring (0 without a ring).
        bending_stiffness_j: (n_membrane,) k_i of the bending energy Σ ½ k_i (θ_i − θ0_i)² at each
            ring vertex [J per rad²]; None: zeros (no bending).
        rest_angle_rad: (n_membrane,) rest turning angles θ0_i; None: those of the initial ring.
        area_stiffness_n_m3: k_A of the area energy ½ k_A (A − A0)², A0 = rest_area_m2 [N/m³];
            0: none.
        ring_law: tension law of the MEMBRANE links (:mod:`tirbc.cell.laws`); the others are
            linear.
        max_strain: the FENE law's largest strain ε_m (ignored by the other laws).
    """

    positions_m: np.ndarray
    links: np.ndarray
    rest_length_m: np.ndarray
    ks_n: np.ndarray
    av_n_s: np.ndarray
    drag_n_s_m: np.ndarray
    mass_kg: np.ndarray
    n_membrane: int = 0
    sample_offset_m: np.ndarray | None = None
    velocities_m_s: np.ndarray | None = None
    kinds: np.ndarray | None = None
    rest_area_m2: float | None = None
    bending_stiffness_j: np.ndarray | None = None
    rest_angle_rad: np.ndarray | None = None
    area_stiffness_n_m3: float = 0.0
    ring_law: RingLaw = RingLaw.LINEAR
    max_strain: float = math.inf

    def __post_init__(self):
        check_law(self.ring_law, self.max_strain)
        pos = np.array(self.positions_m, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 2 or len(pos) < 2:
            raise ValueError(f"positions_m has shape {pos.shape}, expected (n >= 2, 2)")
        n = len(pos)
        links = np.array(self.links, dtype=np.int64)
        if links.ndim != 2 or links.shape[1] != 2 or len(links) < 1:
            raise ValueError(f"links has shape {links.shape}, expected (m >= 1, 2)")
        m = len(links)
        if links.min() < 0 or links.max() >= n:
            raise ValueError(f"links index particles outside 0..{n - 1}")
        if np.any(links[:, 0] == links[:, 1]):
            raise ValueError("a link joins a particle to itself")
        set_ = object.__setattr__
        set_(self, "positions_m", _array(pos, (n, 2), "positions_m"))
        set_(self, "links", links)
        for name in ("rest_length_m", "ks_n", "av_n_s"):
            set_(self, name, _array(getattr(self, name), (m,), name))
        for name in ("drag_n_s_m", "mass_kg"):
            set_(self, name, _array(getattr(self, name), (n,), name))
        offset = np.zeros(n) if self.sample_offset_m is None else self.sample_offset_m
        set_(self, "sample_offset_m", _array(offset, (n,), "sample_offset_m"))
        vel = np.zeros((n, 2)) if self.velocities_m_s is None else self.velocities_m_s
        set_(self, "velocities_m_s", _array(vel, (n, 2), "velocities_m_s"))
        kinds = np.full(m, LinkKind.MEMBRANE) if self.kinds is None else self.kinds
        set_(self, "kinds", _array(kinds, (m,), "kinds", dtype=np.int64))
        for name, arr, strict in (
            ("rest_length_m", self.rest_length_m, True),
            ("ks_n", self.ks_n, False),
            ("av_n_s", self.av_n_s, False),
            ("drag_n_s_m", self.drag_n_s_m, False),
            ("mass_kg", self.mass_kg, True),
            ("sample_offset_m", self.sample_offset_m, False),
        ):
            bad = arr <= 0 if strict else arr < 0
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                limit = "> 0" if strict else ">= 0"
                raise ValueError(f"{name}[{i}]={float(arr[i])!r}: must be {limit}")
        if not (self.n_membrane == 0 or 3 <= self.n_membrane <= n):
            raise ValueError(f"n_membrane={self.n_membrane!r}: must be 0 or in 3..{n}")
        ring_area = polygon_area(pos[: self.n_membrane]) if self.n_membrane else 0.0
        if ring_area < 0:
            raise ValueError(
                f"the membrane ring (particles 0..{self.n_membrane - 1}) runs clockwise: it must "
                "run counter-clockwise (positive area) for outward normals"
            )
        if self.rest_area_m2 is None:
            set_(self, "rest_area_m2", ring_area)
        nm = self.n_membrane
        bend = np.zeros(nm) if self.bending_stiffness_j is None else self.bending_stiffness_j
        set_(self, "bending_stiffness_j", _array(bend, (nm,), "bending_stiffness_j"))
        angles = (
            (reference.turning_angles(pos[:nm]) if nm else np.zeros(0))
            if self.rest_angle_rad is None
            else self.rest_angle_rad
        )
        set_(self, "rest_angle_rad", _array(angles, (nm,), "rest_angle_rad"))
        if np.any(self.bending_stiffness_j < 0):
            i = int(np.flatnonzero(self.bending_stiffness_j < 0)[0])
            raise ValueError(
                f"bending_stiffness_j[{i}]={float(self.bending_stiffness_j[i])!r}: must be >= 0"
            )
        k_area = self.area_stiffness_n_m3
        if isinstance(k_area, bool) or not (np.isfinite(k_area) and k_area >= 0):
            raise ValueError(f"area_stiffness_n_m3={k_area!r}: must be a finite number >= 0")
        if k_area > 0 and nm == 0:
            raise ValueError("area_stiffness_n_m3 > 0 needs a membrane ring (n_membrane > 0)")
        set_(self, "area_stiffness_n_m3", float(k_area))

    @property
    def has_shape_terms(self) -> bool:
        """True when the ring has a bending or an area energy."""
        return bool(np.any(self.bending_stiffness_j > 0) or self.area_stiffness_n_m3 > 0)

    @property
    def n_particles(self) -> int:
        return len(self.positions_m)

    @property
    def ring_links(self) -> np.ndarray:
        """(m,) bool: the links that follow ``ring_law`` (the membrane ring's)."""
        return self.kinds == LinkKind.MEMBRANE

    @property
    def n_links(self) -> int:
        return len(self.links)


@dataclass(frozen=True)
class Placement:
    """Where a cell starts: its centre [m], the angle of its diameter from the x axis (counter-
    clockwise) [rad], the velocity of all its particles [m/s], and its size against its rest shape
    (below 1: its particles shrunk about the centre, its rest shape the full one; a packed start
    grows it back, ``CellModel.set_size_scale``)."""

    center_m: tuple[float, float] = (0.0, 0.0)
    angle_rad: float = 0.0
    velocity_m_s: tuple[float, float] = (0.0, 0.0)
    size: float = 1.0


def rbc_rest_positions(params: CellParams) -> np.ndarray:
    """Rest positions in the body frame, membrane then cytosol, (n_particles, 2) [m] (no cytosol
    particles when ``params.cytosol`` is False)."""
    ring = membrane_points(params.shape, params.n_membrane)
    return np.vstack([ring, cytosol_points(params.shape)]) if params.cytosol else ring


def adhered_rest_positions(params: CellParams) -> tuple[np.ndarray, np.ndarray]:
    """The rest shape of a cell lying on a flat surface, and the membrane particles of its contact
    patch.

    The biconcave rest positions (:func:`rbc_rest_positions`) are sheared vertically, column by
    column: between the two lowest membrane particles (the rims, |x| <= x_e), every particle moves
    down by h_e − h(x), where h is the Evans–Fung half thickness and h_e = h(x_e). The lower
    surface between the rims then lies on the line y = −h_e, the upper dimple deepens by as much,
    and every vertical column keeps its thickness, so the enclosed area is that of the biconcave
    polygon (exactly: the upper and lower particles share their x). Outside the rims nothing
    moves. With an even ``n_membrane`` the ring is symmetric about the vertical axis and the
    patch runs from rim to rim; with an odd one the lowest particle is one rim alone, and the
    patch is the particles that fall on its line.

    Returns:
        positions: (n_membrane + 3, 2) [m], body frame (diameter along x, the patch at the bottom).
        patch: indices of the membrane particles on the flat line, ordered by x (upstream first
            for a flow along +x).
    """
    rest = rbc_rest_positions(params)
    n = params.n_membrane
    ring = rest[:n]
    y_flat = float(ring[:, 1].min())
    x_edge = float(np.abs(ring[np.isclose(ring[:, 1], y_flat, rtol=0.0, atol=1e-12), 0]).max())
    h_edge = -y_flat
    inside = np.abs(rest[:, 0]) < x_edge * (1.0 - 1e-9)  # the rims themselves stay put
    shift = h_edge - params.shape.half_thickness(np.abs(rest[inside, 0]))
    adhered = rest.copy()
    adhered[inside, 1] -= shift
    lower = np.flatnonzero(np.isclose(adhered[:n, 1], y_flat, rtol=0.0, atol=1e-9 * h_edge))
    patch = lower[np.argsort(adhered[lower, 0])]
    return adhered, patch


def cell_network(
    params: CellParams,
    center_m=(0.0, 0.0),
    angle_rad: float = 0.0,
    velocity_m_s=(0.0, 0.0),
    rest_positions_m: np.ndarray | None = None,
    size: float = 1.0,
) -> Network:
    """A red cell at rest shape, its body frame rotated by ``angle_rad`` and centred at
    ``center_m``, every particle moving at ``velocity_m_s``; with ``size`` < 1 its particles start
    that much closer to the centre (the rest lengths, area and angles are still the rest shape's).

    Membrane ring links get (Ks, Av) of the membrane, all other links those of the cytosol. Membrane
    particles carry the drag 3 pi eta d_p; cytosol particles none (the seed: the fluid acts on the
    surface particles only). Each particle has mass cell_mass / (n_membrane + 3).

    ``rest_positions_m`` (n_membrane + 3, 2) [m], body frame: another stress-free shape (e.g.
    :func:`adhered_rest_positions`); the links are always those of the biconcave network, their
    rest lengths and the rest area those of this shape.
    """
    rest = rbc_rest_positions(params)
    topo = rbc_topology(rest, params.n_membrane)
    if rest_positions_m is not None:
        rest = _array(rest_positions_m, rest.shape, "rest_positions_m")
    if not (math.isfinite(size) and 0.0 < size <= 1.0):
        raise ValueError(f"size={size!r}: must be in (0, 1]")
    pos = place(rest if size == 1.0 else rest * size, center_m, angle_rad)
    i, j = topo.links.T
    rest_length = np.linalg.norm(rest[j] - rest[i], axis=1)
    membrane = topo.kinds == LinkKind.MEMBRANE
    n, nm = params.n_particles, params.n_membrane
    is_membrane_particle = np.arange(n) < nm
    ring = rest[:nm]
    rest_area = polygon_area(ring)
    segment = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)  # link k: k -> k+1
    vertex_length = 0.5 * (segment + np.roll(segment, 1))  # mean of the links at vertex k
    return Network(
        positions_m=pos,
        links=topo.links,
        rest_length_m=rest_length,
        ks_n=np.where(membrane, params.ks_membrane_n, params.ks_cytosol_n),
        av_n_s=np.where(membrane, params.av_membrane_n_s, params.av_cytosol_n_s),
        drag_n_s_m=np.where(is_membrane_particle, params.drag_coefficient_n_s_m, 0.0),
        mass_kg=np.full(n, params.particle_mass_kg),
        n_membrane=nm,
        sample_offset_m=np.where(
            is_membrane_particle, params.drag_sample_offset * params.particle_diameter_m, 0.0
        ),
        velocities_m_s=np.tile(np.asarray(velocity_m_s, dtype=float), (n, 1)),
        kinds=topo.kinds,
        rest_area_m2=rest_area,
        bending_stiffness_j=params.bending_modulus_j * params.depth_m / vertex_length,
        rest_angle_rad=reference.turning_angles(ring),
        area_stiffness_n_m3=params.area_modulus_pa * params.depth_m / rest_area,
        ring_law=params.ring_law,
        max_strain=params.max_strain,
    )


def grown(net: Network, factor: float) -> Network:
    """``net`` as :func:`cell_network` builds it from a rest shape ``factor`` times larger: rest
    lengths × factor, rest area × factor², and the shape terms' stiffnesses, which the build
    divides by the rest lengths and the area (k_i = κ d / L_i, k_A = K d / A_0), ÷ factor and
    ÷ factor²; positions, links and everything else as they are. Ks and Av are per unit strain and
    strain rate, independent of the size."""
    factor = float(factor)
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f"factor={factor!r}: must be a finite number > 0")
    return replace(
        net,
        rest_length_m=net.rest_length_m * factor,
        rest_area_m2=net.rest_area_m2 * factor**2,
        bending_stiffness_j=net.bending_stiffness_j / factor,
        area_stiffness_n_m3=net.area_stiffness_n_m3 / factor**2,
    )


def placed_size(net: Network) -> float:
    """The size a cell was placed at against its rest shape (``cell_network``'s ``size``): the
    square root of its membrane ring's area over the rest area, rounded to 9 digits (1 for a cell
    placed at rest shape)."""
    ring = net.positions_m[: net.n_membrane]
    return round(math.sqrt(polygon_area(ring) / net.rest_area_m2), 9)


@dataclass(frozen=True, eq=False)
class Layout:
    """Several bodies as flat arrays with global particle indices (what a model's fields hold).

    Body c owns particles ``particle_start[c] .. particle_start[c+1]-1`` (its membrane ring first,
    ``membrane_count[c]`` of them) and links ``link_start[c] .. link_start[c+1]-1``. ``ring_prev``
    and ``ring_next`` give each membrane particle's ring neighbours (-1 off the ring).
    """

    particle_start: np.ndarray
    link_start: np.ndarray
    membrane_count: np.ndarray
    positions_m: np.ndarray
    velocities_m_s: np.ndarray
    drag_n_s_m: np.ndarray
    mass_kg: np.ndarray
    sample_offset_m: np.ndarray
    is_membrane: np.ndarray
    cell_of: np.ndarray
    ring_prev: np.ndarray
    ring_next: np.ndarray
    links: np.ndarray
    rest_length_m: np.ndarray
    ks_n: np.ndarray
    av_n_s: np.ndarray
    bending_stiffness_j: np.ndarray
    rest_angle_rad: np.ndarray
    area_stiffness_n_m3: np.ndarray
    rest_area_m2: np.ndarray
    ring_link: np.ndarray
    ring_law: RingLaw = RingLaw.LINEAR
    max_strain: float = math.inf

    @property
    def n_cells(self) -> int:
        return len(self.membrane_count)

    @property
    def segment_links(self) -> np.ndarray:
        """(n_links,) bool: the links between ring neighbours (the membranes' segments)."""
        i, j = self.links.T
        return (self.ring_next[i] == j) | (self.ring_prev[i] == j)

    @property
    def n_particles(self) -> int:
        return int(self.particle_start[-1])

    @property
    def n_links(self) -> int:
        return int(self.link_start[-1])


def flatten(networks) -> Layout:
    """Concatenate bodies into one :class:`Layout`; their ring laws must agree (one law per
    model, compiled into its kernels)."""
    laws = {(net.ring_law, net.max_strain if net.ring_law is RingLaw.FENE else 0.0)
            for net in networks}  # fmt: skip
    if len(laws) > 1:
        raise ValueError(f"the bodies have different ring laws {sorted(map(str, laws))}: one "
                         "model steps one law")  # fmt: skip
    p_start = np.concatenate([[0], np.cumsum([net.n_particles for net in networks])])
    l_start = np.concatenate([[0], np.cumsum([net.n_links for net in networks])])
    n = int(p_start[-1])
    ring_prev, ring_next = np.full(n, -1), np.full(n, -1)
    for c, net in enumerate(networks):
        if net.n_membrane:
            k = np.arange(net.n_membrane)
            ring_prev[p_start[c] + k] = p_start[c] + (k - 1) % net.n_membrane
            ring_next[p_start[c] + k] = p_start[c] + (k + 1) % net.n_membrane

    def cat(name):
        return np.concatenate([getattr(net, name) for net in networks])

    def per_particle(name):  # ring values, 0 off the ring
        out = np.zeros(n)
        for c, net in enumerate(networks):
            out[p_start[c] : p_start[c] + net.n_membrane] = getattr(net, name)
        return out

    return Layout(
        particle_start=p_start,
        link_start=l_start,
        membrane_count=np.array([net.n_membrane for net in networks]),
        positions_m=cat("positions_m"),
        velocities_m_s=cat("velocities_m_s"),
        drag_n_s_m=cat("drag_n_s_m"),
        mass_kg=cat("mass_kg"),
        sample_offset_m=cat("sample_offset_m"),
        is_membrane=(ring_prev >= 0).astype(np.int64),
        cell_of=np.repeat(np.arange(len(networks)), np.diff(p_start)),
        ring_prev=ring_prev,
        ring_next=ring_next,
        links=np.concatenate([net.links + p_start[c] for c, net in enumerate(networks)]),
        rest_length_m=cat("rest_length_m"),
        ks_n=cat("ks_n"),
        av_n_s=cat("av_n_s"),
        bending_stiffness_j=per_particle("bending_stiffness_j"),
        rest_angle_rad=per_particle("rest_angle_rad"),
        area_stiffness_n_m3=np.array([net.area_stiffness_n_m3 for net in networks], dtype=float),
        rest_area_m2=np.array([net.rest_area_m2 for net in networks], dtype=float),
        ring_link=np.concatenate([net.ring_links for net in networks]).astype(np.int64),
        ring_law=networks[0].ring_law,
        max_strain=float(networks[0].max_strain),
    )
