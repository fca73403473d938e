"""scripts/plot_cell_pressure.py on a run folder made by hand: a lattice at one density but for a
pocket of nodes at a higher one, next to a cell whose nodes are solid. Exact arithmetic: the
pocket's pressure is cs^2 times its density excess over the far fluid's."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from tirbc.fluid.rasterize import FLUID, MOVING_FLUID, SOLID

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "plot_cell_pressure.py"
DX = 0.5e-6


def _script():
    spec = importlib.util.spec_from_file_location("plot_cell_pressure", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(folder: Path, excess: float) -> Path:
    """A 40 x 20 lattice at density 0.99, a solid cell over x 10-29, y 0-7, and a pocket of 12
    fluid nodes (x 16-21, y 0-1, some flagged next to the cell) at 0.99 + excess."""
    folder.mkdir()
    rho = np.full((40, 20), 0.99)
    flag = np.full((40, 20), FLUID, dtype=np.int32)
    flag[10:30, 0:8] = SOLID
    flag[16:22, 0:2] = MOVING_FLUID
    flag[16:22, 0] = FLUID
    rho[16:22, 0:2] += excess
    ring = np.array([[10.0, 0.0], [30.0, 0.0], [30.0, 8.0], [10.0, 8.0]])
    np.savez(
        folder / "checkpoint.npz",
        **{
            "fluid/rho": rho,
            "fluid/flag": flag,
            "cells/position": np.vstack([ring, [[20.0, 4.0]]]) * DX,
            "cells/is_membrane": np.array([1, 1, 1, 1, 0], dtype=np.int32),
        },
    )
    (folder / "config.json").write_text(
        json.dumps({"scene": "impact", "derived": {"dx_m": DX}, "numerics": {"resolution": 20}})
    )
    (folder / "summary.json").write_text(json.dumps({"time_s": 0.01}))
    return folder


def test_the_pocket_pressure_is_the_sound_speed_squared_times_its_density_excess(tmp_path, capsys):
    run = _run(tmp_path / "run", excess=0.006)
    out = tmp_path / "pressure.png"
    assert _script().main([str(run), "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    row = result["runs"][str(run)]
    assert row["max_pressure_lu"] == pytest.approx(0.006 / 3.0, rel=1e-12)
    assert row["nodes_above_half_max"] == 12  # the pocket, whatever flag its nodes carry
    assert row["resolution"] == 20
    assert out.stat().st_size > 0


def test_a_folder_without_a_checkpoint_is_refused_naming_it(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _script().main([str(empty), "--out", str(tmp_path / "p.png")]) == 2
    assert str(empty) in capsys.readouterr().err
    assert not (tmp_path / "p.png").exists()
