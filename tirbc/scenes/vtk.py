"""VTK files of the fluid and the cells for ParaView and meshio: one ``.vtu`` of each per frame
(written through meshio) and a ``.pvd`` collection of each that gives every frame its time.

Files, in the writer's folder::

    fluid_NNNNN.vtu, cells_NNNNN.vtu   frame NNNNN (0, 1, ...)
    fluid.pvd, cells.pvd               the frames written so far, each with its simulated time [s]

Open ``fluid.pvd`` and ``cells.pvd`` in ParaView: the time bar then shows the simulated time. Each
``.pvd`` is rewritten whole after every frame (temporary file and rename), so a run that stops
early leaves a valid collection of the frames it wrote.

Fluid (``fluid_NNNNN.vtu``): the lattice as a quad mesh whose points are the nodes, at
(i dx, j dx, 0) [m]. Point data:

    velocity   (n, 3)  m/s   the fluid velocity, z = 0 (0 at covered and solid nodes)
    speed      (n,)    m/s   |velocity|
    pressure   (n,)    Pa    p − p0 = cs² (ρ − 1) in lattice units (cs² = 1/3), converted to SI by
                             :meth:`tirbc.units.LatticeUnits.pressure_to_si`; the pressure against
                             the reference density
    vorticity  (n,)    1/s   ω = ∂u_y/∂x − ∂u_x/∂y of the velocity above, central differences
                             (one-sided at the domain's edges, also across a periodic one)
    covered    (n,)    int   1 at nodes inside a cell, else 0

At covered nodes (and solid ones) the velocity is 0 and ``pressure`` is whatever density the
lattice holds there, not a flow quantity; the vorticity there and at their neighbours is taken
with that zero velocity. Mask them with ``covered`` (ParaView: Threshold on covered = 0).

Cells (``cells_NNNNN.vtu``): the particles as points at (x, y, 0) [m]; point data

    velocity   (n, 3)  m/s   the particle velocity, z = 0
    cell_id    (n,)    int   the cell (0, 1, ...) the particle belongs to

and two kinds of VTK cells: first every link as a "line" (global particle indices, the model's
link order), then every cell's membrane ring as one closed "polygon" (its membrane particles in
ring order, counter-clockwise; rings of different sizes go in separate polygon blocks). Cell data:

    link_strain  (m,)  -     |l| / l0 − 1 of each link (l0 its rest length); NaN on the polygons,
                             which are outlines, not links

Resuming into the same folder with ``count`` kept frames keeps the collections' entries of frames
0 .. count−1 (read back from the existing ``.pvd``) and deletes the writer's files of later frames,
which the resumed run writes again.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tirbc.io_utils import atomic_write_bytes, atomic_write_text
from tirbc.lattice import vorticity
from tirbc.units import CS2, LatticeUnits

log = logging.getLogger(__name__)

KINDS = ("fluid", "cells")
"""The two series a writer keeps: ``<kind>_NNNNN.vtu`` and ``<kind>.pvd``."""


def require_meshio():
    """Import meshio, or raise ValueError saying how to install it."""
    try:
        import meshio
    except ImportError:
        raise ValueError(
            "--vtk: the VTK writer needs meshio; install it with python -m pip install meshio"
        ) from None
    return meshio


def _write(mesh, path: Path) -> None:
    meshio = require_meshio()
    tmp = path.with_name(f".{path.stem}.tmp.vtu")
    meshio.write(tmp, mesh, file_format="vtu")
    atomic_write_bytes(path, tmp.read_bytes())
    tmp.unlink()


def pressure_pa(density_lu: np.ndarray, units: LatticeUnits) -> np.ndarray:
    """p − p0 [Pa] of a lattice density: cs² (ρ − 1) in lattice units, converted to SI."""
    return units.pressure_to_si(CS2 * (np.asarray(density_lu, dtype=float) - 1.0))


@dataclass(frozen=True)
class CellTopology:
    """What stays fixed in the cells' mesh over a run.

    Attributes:
        links: (m, 2) global particle indices of each link.
        rest_length_m: (m,) rest length l0 of each link [m].
        cell_id: (n,) int32, the cell each particle belongs to.
        rings: one (k,) index array per cell with a membrane ring (k >= 3), in ring order.
    """

    links: np.ndarray
    rest_length_m: np.ndarray
    cell_id: np.ndarray
    rings: tuple[np.ndarray, ...]

    @classmethod
    def from_slices(cls, slices, links, rest_length_m) -> CellTopology:
        """From per-cell slices (each with ``.particles`` and ``.membrane``, as
        ``CellModel.slices``) and the flat links and rest lengths (as ``CellModel.layout``)."""
        links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
        rest = np.asarray(rest_length_m, dtype=float).reshape(-1)
        if len(rest) != len(links):
            raise ValueError(f"{len(links)} links but {len(rest)} rest lengths")
        n = max(s.particles.stop for s in slices)
        cell_id = np.full(n, -1, dtype=np.int32)
        rings = []
        for c, s in enumerate(slices):
            cell_id[s.particles] = c
            ring = np.arange(n)[s.membrane]
            if len(ring) >= 3:
                rings.append(ring)
        if np.any(cell_id < 0):
            raise ValueError(f"particles {np.flatnonzero(cell_id < 0)} belong to no cell")
        return cls(links, rest, cell_id, tuple(rings))

    def strains(self, positions_m: np.ndarray) -> np.ndarray:
        """(m,) link strains |l| / l0 − 1 at ``positions_m`` (n, 2) [m]."""
        d = positions_m[self.links[:, 1]] - positions_m[self.links[:, 0]]
        return np.linalg.norm(d, axis=1) / self.rest_length_m - 1.0

    def blocks(self) -> list[tuple[str, np.ndarray]]:
        """meshio cell blocks: the links as lines, then the rings as polygons, one block per
        ring size (in the order the sizes first appear)."""
        blocks = [("line", self.links)]
        for size in dict.fromkeys(len(r) for r in self.rings):
            blocks.append(("polygon", np.stack([r for r in self.rings if len(r) == size])))
        return blocks


def _read_pvd(path: Path) -> dict[str, float]:
    """file name -> time of the data sets a ``.pvd`` lists; {} when it is absent or unreadable."""
    try:
        root = ET.parse(path).getroot()
        return {d.get("file"): float(d.get("timestep")) for d in root.iter("DataSet")}
    except FileNotFoundError:
        return {}
    except (ET.ParseError, OSError, TypeError, ValueError) as err:
        log.warning("%s is unreadable (%s); its frames are left out of the new one", path, err)
        return {}


def _pvd_text(entries: list[tuple[str, float]]) -> str:
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    lines += [
        f'    <DataSet timestep="{t!r}" group="" part="0" file="{name}"/>' for name, t in entries
    ]
    lines += ["  </Collection>", "</VTKFile>", ""]
    return "\n".join(lines)


class VtkWriter:
    """Writes ``fluid_NNNNN.vtu``, ``cells_NNNNN.vtu``, ``fluid.pvd`` and ``cells.pvd`` into
    ``folder`` (see the module docstring for their content).

    Args:
        folder: where the files go (created if needed).
        units: the lattice's units (dx, dt and density scale).
        nx, ny: lattice size.
        cells: the cells' links, rest lengths, cell of each particle and membrane rings.
        count: frames already written into ``folder`` and kept (a resumed run); their
            collection entries are read back from the ``.pvd`` files there.
    """

    def __init__(
        self, folder, units: LatticeUnits, nx: int, ny: int, cells: CellTopology, count: int = 0
    ):
        self.meshio = require_meshio()
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.units, self.cells = units, cells
        dx = units.dx_m
        i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        self.points = np.stack([i.ravel() * dx, j.ravel() * dx, np.zeros(i.size)], axis=1)
        node = np.arange(nx * ny).reshape(nx, ny)
        self.quads = np.stack(
            [
                node[:-1, :-1].ravel(),
                node[1:, :-1].ravel(),
                node[1:, 1:].ravel(),
                node[:-1, 1:].ravel(),
            ],
            axis=1,
        )
        self.count = int(count)
        self.entries: dict[str, list[tuple[str, float]]] = {}
        for kind in KINDS:
            self.entries[kind] = self._kept(kind)
            self._write_pvd(kind)

    def _name(self, kind: str, index: int) -> str:
        return f"{kind}_{index:05d}.vtu"

    def _kept(self, kind: str) -> list[tuple[str, float]]:
        """The entries of frames 0 .. count−1 from the folder's ``<kind>.pvd`` (those whose file
        is there); the writer's files of later frames are deleted."""
        for path in self.folder.glob(f"{kind}_*.vtu"):
            index = path.stem.removeprefix(f"{kind}_")
            if index.isdigit() and int(index) >= self.count:
                path.unlink(missing_ok=True)
        listed = _read_pvd(self.folder / f"{kind}.pvd") if self.count else {}
        kept = []
        for k in range(self.count):
            name = self._name(kind, k)
            if name in listed and (self.folder / name).exists():
                kept.append((name, listed[name]))
        if len(kept) < self.count:
            log.warning(
                "%s.pvd: %d of the %d kept frames were not found with their time; the collection "
                "leaves them out",
                kind,
                self.count - len(kept),
                self.count,
            )
        return kept

    def _write_pvd(self, kind: str) -> None:
        path = self.folder / f"{kind}.pvd"
        if self.entries[kind]:
            atomic_write_text(path, _pvd_text(self.entries[kind]))
        else:
            path.unlink(missing_ok=True)  # no frames yet: no collection of another run's

    def write(
        self,
        time_s: float,
        density_lu: np.ndarray,
        velocity_lu: np.ndarray,
        covered: np.ndarray,
        particles_m: np.ndarray,
        velocities_m_s: np.ndarray,
    ) -> None:
        """One frame at simulated time ``time_s`` [s]: the fluid's (nx, ny) density and
        (nx, ny, 2) velocity in lattice units and (nx, ny) covered mask; the particles' (n, 2)
        positions [m] and velocities [m/s]. Then both collections, rewritten whole."""
        m, units = self.meshio, self.units
        u = units.velocity_to_si(np.asarray(velocity_lu, dtype=float))
        flat = u.reshape(-1, 2)
        fluid = m.Mesh(
            self.points,
            [("quad", self.quads)],
            point_data={
                "velocity": np.concatenate([flat, np.zeros((len(flat), 1))], axis=1),
                "speed": np.linalg.norm(flat, axis=1),
                "pressure": pressure_pa(density_lu, units).reshape(-1),
                "vorticity": vorticity(u, units.dx_m).reshape(-1),
                "covered": np.asarray(covered).reshape(-1).astype(np.int32),
            },
        )
        p = np.asarray(particles_m, dtype=float)
        v = np.asarray(velocities_m_s, dtype=float)
        blocks = self.cells.blocks()
        strain = [self.cells.strains(p)] + [np.full(len(c), np.nan) for _, c in blocks[1:]]
        cells = m.Mesh(
            np.concatenate([p, np.zeros((len(p), 1))], axis=1),
            blocks,
            point_data={
                "velocity": np.concatenate([v, np.zeros((len(v), 1))], axis=1),
                "cell_id": self.cells.cell_id,
            },
            cell_data={"link_strain": strain},
        )
        for kind, mesh in (("fluid", fluid), ("cells", cells)):
            name = self._name(kind, self.count)
            _write(mesh, self.folder / name)
            self.entries[kind].append((name, float(time_s)))
        for kind in KINDS:
            self._write_pvd(kind)
        self.count += 1
