"""The VTK writer on small synthetic data: the ``.pvd`` collections (times, files, resume), the
cells' ``cell_id``, membrane polygons and ``link_strain``, and the fluid's pressure and vorticity
against hand-computed values. No simulation runs."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tirbc.cell.model import CellSlices
from tirbc.scenes.vtk import CellTopology, VtkWriter
from tirbc.units import LatticeUnits

meshio = pytest.importorskip("meshio")

UNITS = LatticeUnits(dx_m=0.5e-6, dt_s=2e-8, rho_kg_m3=1025.0)
NX, NY = 6, 5
L0 = 1e-6
"""Rest length of every link [m]."""


def two_cells():
    """Cell 0: a square ring 0-3 and a centre particle 4; cell 1: a triangle ring 5-7. Links: the
    rings, then the centre to each corner of cell 0."""
    slices = (
        CellSlices(slice(0, 5), slice(0, 4), slice(0, 8)),
        CellSlices(slice(5, 8), slice(5, 8), slice(8, 11)),
    )
    links = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 0), (4, 1), (4, 2), (4, 3)]
    links += [(5, 6), (6, 7), (7, 5)]
    topology = CellTopology.from_slices(slices, links, np.full(len(links), L0))
    square = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]]) * (L0 / np.sqrt(2))
    triangle = np.array([[0, 0], [L0, 0], [0.5 * L0, 0.5 * np.sqrt(3) * L0]]) + [5e-6, 0]
    positions = np.vstack([square, [[0, 0]], triangle])
    return topology, positions


def fluid(density=None, velocity=None):
    rho = np.ones((NX, NY)) if density is None else density
    u = np.zeros((NX, NY, 2)) if velocity is None else velocity
    return rho, u, np.zeros((NX, NY), dtype=bool)


def write_frames(writer, positions, times):
    for t in times:
        writer.write(t, *fluid(), positions, np.zeros_like(positions))


def pvd_entries(path):
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection"
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


@pytest.fixture
def cells():
    return two_cells()


def test_each_pvd_lists_every_frame_with_its_time_and_the_files_open(tmp_path, cells):
    topology, positions = cells
    writer = VtkWriter(tmp_path, UNITS, NX, NY, topology)
    times = [0.0, 2e-6, 4e-6, 6e-6]
    write_frames(writer, positions, times)
    for kind in ("fluid", "cells"):
        entries = pvd_entries(tmp_path / f"{kind}.pvd")
        assert [t for t, _ in entries] == times  # N distinct, increasing
        assert [f for _, f in entries] == [f"{kind}_{k:05d}.vtu" for k in range(len(times))]
        for _, name in entries:
            assert len(meshio.read(tmp_path / name).points) > 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_a_resume_keeps_the_entries_of_the_kept_frames_and_drops_the_later_ones(tmp_path, cells):
    topology, positions = cells
    write_frames(VtkWriter(tmp_path, UNITS, NX, NY, topology), positions, [0.0, 1e-6, 2e-6])
    resumed = VtkWriter(tmp_path, UNITS, NX, NY, topology, count=2)
    assert [t for t, _ in pvd_entries(tmp_path / "fluid.pvd")] == [0.0, 1e-6]
    assert not (tmp_path / "fluid_00002.vtu").exists()
    write_frames(resumed, positions, [1.5e-6, 2.5e-6])
    for kind in ("fluid", "cells"):
        entries = pvd_entries(tmp_path / f"{kind}.pvd")
        assert [t for t, _ in entries] == [0.0, 1e-6, 1.5e-6, 2.5e-6]
        assert sorted(p.name for p in tmp_path.glob(f"{kind}_*.vtu")) == [f for _, f in entries]
    VtkWriter(tmp_path, UNITS, NX, NY, topology)  # a fresh run into the folder
    assert list(tmp_path.glob("*.pvd")) == list(tmp_path.glob("*.vtu")) == []


def read_cells(tmp_path, topology, positions, velocities=None):
    writer = VtkWriter(tmp_path, UNITS, NX, NY, topology)
    v = np.zeros_like(positions) if velocities is None else velocities
    writer.write(0.0, *fluid(), positions, v)
    return meshio.read(tmp_path / "cells_00000.vtu")


def test_cell_id_says_which_cell_each_particle_belongs_to(tmp_path, cells):
    mesh = read_cells(tmp_path, *cells)
    assert mesh.point_data["cell_id"].tolist() == [0, 0, 0, 0, 0, 1, 1, 1]
    assert np.issubdtype(mesh.point_data["cell_id"].dtype, np.integer)


def test_membranes_are_closed_polygons_of_the_ring_in_order(tmp_path, cells):
    topology, positions = cells
    mesh = read_cells(tmp_path, topology, positions)
    polygons = [b.data.tolist() for b in mesh.cells if b.type == "polygon"]
    assert polygons == [[[0, 1, 2, 3]], [[5, 6, 7]]]  # the centre particle 4 is no vertex
    lines = [b.data for b in mesh.cells if b.type == "line"]
    assert len(lines) == 1 and lines[0].tolist() == topology.links.tolist()
    assert np.allclose(mesh.points[:, :2], positions) and np.all(mesh.points[:, 2] == 0)


def test_link_strain_is_the_stretch_of_each_link_and_nan_on_the_polygons(tmp_path, cells):
    topology, positions = cells
    positions = positions.copy()
    positions[6] = positions[5] + [1.3 * L0, 0]  # link 5-6 stretched by 30 %
    v = np.arange(16.0).reshape(8, 2) * 1e-6
    mesh = read_cells(tmp_path, topology, positions, v)
    blocks = [b.type for b in mesh.cells]
    strain = mesh.cell_data["link_strain"]
    line = strain[blocks.index("line")]
    assert line[8] == pytest.approx(0.3, rel=1e-12)  # link (5, 6)
    assert np.allclose(line[:4], 0.0, atol=1e-12)  # the square's sides are L0 long
    assert np.allclose(line[4:8], np.sqrt(0.5) - 1.0)  # centre to corner: L0 / sqrt(2)
    assert line[10] == pytest.approx(np.hypot(0.5 * L0, 0.5 * np.sqrt(3) * L0) / L0 - 1.0)
    for k, kind in enumerate(blocks):
        if kind == "polygon":
            assert np.all(np.isnan(strain[k]))
    assert np.allclose(mesh.point_data["velocity"][:, :2], v)


def read_fluid(tmp_path, cells, density=None, velocity=None):
    topology, positions = cells
    writer = VtkWriter(tmp_path, UNITS, NX, NY, topology)
    writer.write(0.0, *fluid(density, velocity), positions, np.zeros_like(positions))
    mesh = meshio.read(tmp_path / "fluid_00000.vtu")
    return mesh, {k: v.reshape(NX, NY, -1).squeeze() for k, v in mesh.point_data.items()}


def test_vorticity_of_a_solid_body_rotation_is_twice_its_rate(tmp_path, cells):
    omega_lu = 1e-3  # rad per time step
    i, j = np.meshgrid(np.arange(NX), np.arange(NY), indexing="ij")
    u = omega_lu * np.stack([-(j - 2.0), i - 2.5], axis=-1)
    _, data = read_fluid(tmp_path, cells, velocity=u)
    omega_s = omega_lu / UNITS.dt_s  # [1/s]
    assert np.allclose(data["vorticity"], 2.0 * omega_s, rtol=1e-12)  # edges included
    speed_si = np.hypot(u[..., 0], u[..., 1]) * UNITS.dx_m / UNITS.dt_s
    assert np.allclose(data["speed"], speed_si)


def test_pressure_is_the_density_offset_over_three_in_pascal(tmp_path, cells):
    rho = np.ones((NX, NY))
    rho[2, 3] = 1.0 + 3e-3
    rho[4, 1] = 1.0 - 6e-4
    _, data = read_fluid(tmp_path, cells, density=rho)
    pa_per_lu = 1025.0 * (0.5e-6) ** 2 / (2e-8) ** 2  # rho dx^2 / dt^2
    expected = np.zeros((NX, NY))
    expected[2, 3] = 1e-3 * pa_per_lu
    expected[4, 1] = -2e-4 * pa_per_lu
    assert np.allclose(data["pressure"], expected, rtol=1e-9, atol=1e-9 * pa_per_lu)
    assert data["covered"].dtype.kind == "i" and not data["covered"].any()
