"""VTK files of the fluid and the cells for ParaView, written through meshio (.vtu, SI units).

The fluid is the lattice as a quad mesh whose points are the nodes, with point data ``velocity``
(m/s, 3 components, z = 0), ``speed`` (m/s) and ``covered`` (1 inside a cell). The cells are their
particles as points and their links as lines, with point data ``velocity`` (m/s). ParaView groups
``fluid_00000.vtu, fluid_00001.vtu, ...`` into a time series by itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tirbc.io_utils import atomic_write_bytes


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


class VtkWriter:
    """Writes ``fluid_NNNNN.vtu`` and ``cells_NNNNN.vtu`` into ``folder``."""

    def __init__(self, folder, nx: int, ny: int, dx_m: float):
        meshio = require_meshio()
        self.meshio = meshio
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        self.points = np.stack([i.ravel() * dx_m, j.ravel() * dx_m, np.zeros(i.size)], axis=1)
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
        self.count = 0

    def write(
        self, velocity_m_s: np.ndarray, covered: np.ndarray, particles_m, velocities_m_s, links
    ) -> None:
        """One time: fluid (nx, ny, 2) velocity and (nx, ny) covered mask; particles (n, 2),
        their velocities (n, 2) and links (m, 2)."""
        m = self.meshio
        u = velocity_m_s.reshape(-1, 2)
        u3 = np.concatenate([u, np.zeros((len(u), 1))], axis=1)
        fluid = m.Mesh(
            self.points,
            [("quad", self.quads)],
            point_data={
                "velocity": u3,
                "speed": np.linalg.norm(u, axis=1),
                "covered": covered.reshape(-1).astype(np.int32),
            },
        )
        _write(fluid, self.folder / f"fluid_{self.count:05d}.vtu")
        p = np.asarray(particles_m, dtype=float)
        v = np.asarray(velocities_m_s, dtype=float)
        cells = m.Mesh(
            np.concatenate([p, np.zeros((len(p), 1))], axis=1),
            [("line", np.asarray(links, dtype=np.int64))],
            point_data={"velocity": np.concatenate([v, np.zeros((len(v), 1))], axis=1)},
        )
        _write(cells, self.folder / f"cells_{self.count:05d}.vtu")
        self.count += 1
