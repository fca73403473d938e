"""scripts/reproduce.py's own numbers: the rest cell's DI beside the Evans–Fung shape, and the rule
that sets the channel's cell lengths beside Hochmuth et al. (1970), on synthetic data whose line
and scatter are known."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from tirbc.cell.geometry import EvansFung, particle_spacing

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("reproduce", ROOT / "scripts" / "reproduce.py")
reproduce = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reproduce)

SEED_ROW0 = reproduce.cell(1.58e6, 2.38e5, 52.6, 11.3)


def test_the_rest_DI_is_the_evans_fung_cells_thickness_over_its_diameter():
    """At rest, across the flow, DI is the particle polygon's thickness over its diameter. The
    tips are particles, so the diameter is exact; the particles (d_p apart in arc length) can miss
    the rim's crest by up to d_p / 2, which thins the polygon by at most |h''| (d_p / 2)^2 / 2
    (h the thickness near the rim, nearly flat along x there): DI lies in that band below the
    smooth contour's h_rim / D. The band is the sampling's worst case, 8% of DI: it still tells
    the rest cell across the flow (0.33) from one along it (3.05) or from the dimple's thickness
    over the diameter (0.10)."""
    shape = EvansFung()
    _, rim_thickness = shape.rim()
    smooth = rim_thickness / shape.diameter_m
    rho, _ = shape.rim()
    x, step = rho * shape.radius_m, 1e-3 * shape.radius_m
    curvature = (
        abs(shape.thickness(x + step) - 2 * shape.thickness(x) + shape.thickness(x - step))
        / step**2
    )
    half_spacing = 0.5 * particle_spacing(shape, 20)
    deficit = 0.5 * curvature * half_spacing**2 / shape.diameter_m
    di = reproduce.rest_deformation_index(SEED_ROW0)
    assert smooth - deficit <= di <= smooth * (1 + 1e-12)
    assert deficit < 0.1 * smooth  # the band is narrow enough to be a test


def write_curve(path, tubes):
    """A CSV in Hochmuth's format: comment lines, then D_um, v_mm_s, l_um."""
    lines = ["# synthetic", "D_um,v_mm_s,l_um"]
    for tube, cells in tubes.items():
        lines += [f"{tube},{v / 1e3:.9g},{length:.9g}" for v, length in cells]
    path.write_text("\n".join(lines) + "\n")
    return path


LINE = (6.0, 1.0e-3)
"""The synthetic 9.7 µm tube's line: l = 6 µm + 1e-3 µm per µm/s."""
OFFSET = 0.5
"""Its cells sit in pairs at LINE +- OFFSET, so the least-squares line is LINE exactly and the
scatter about it is OFFSET sqrt(n / (n - 2)) (n cells, two degrees of freedom spent on the
line)."""
VELOCITIES = (500.0, 700.0, 900.0, 1100.0, 1300.0, 1500.0)


def synthetic(tmp_path):
    near = [(v, LINE[0] + LINE[1] * v + sign * OFFSET) for v in VELOCITIES for sign in (1, -1)]
    far = [(v, 20.0 + 0.01 * v + d) for v in (100.0, 300.0, 3000.0) for d in (1, -1)]  # unused
    path = write_curve(tmp_path / "curve.csv", {8.5: far, 9.7: near, 10.7: far})
    return reproduce.read_hochmuth(path)


def line(v):
    return LINE[0] + LINE[1] * v


def test_a_length_within_the_scatter_passes_and_one_beyond_it_fails(tmp_path):
    data = synthetic(tmp_path)
    scatter = OFFSET * math.sqrt(12 / 10)
    inside = line(1000.0) + 1.5 * scatter
    outside = line(1200.0) - 2.5 * scatter
    both = reproduce.hochmuth_comparison([inside, outside], [1000.0, 1200.0], data, 9.3)
    assert both["tube_um"] == 9.7  # the closest tube to the 9.3 µm channel
    assert both["scatter_um"] == pytest.approx(scatter, rel=1e-9)
    assert both["line_intercept_um"] == pytest.approx(LINE[0], rel=1e-9)
    assert both["line_slope_um_per_um_s"] == pytest.approx(LINE[1], rel=1e-9)
    assert both["deviation_in_scatters"] == pytest.approx([1.5, -2.5], rel=1e-9)
    assert both["within"] is False
    assert reproduce.hochmuth_comparison([inside], [1000.0], data, 9.3)["within"] is True


def test_lengths_outside_the_measured_velocities_are_not_compared(tmp_path):
    data = synthetic(tmp_path)
    far_off = reproduce.hochmuth_comparison([1.0, line(800.0)], [200.0, 800.0], data, 9.3)
    assert far_off["compared"] == [False, True]
    assert far_off["within"] is True
    nothing = reproduce.hochmuth_comparison([1.0], [2000.0], data, 9.3)
    assert nothing["within"] is False  # nothing compared: no agreement shown
    assert reproduce.hochmuth_comparison([None], [800.0], data, 9.3)["within"] is None
    # a 10.5 µm channel takes the 10.7 µm tube, whose cells are far longer
    assert reproduce.hochmuth_comparison([line(800.0)], [800.0], data, 10.5)["tube_um"] == 10.7


@pytest.mark.skipif(not reproduce.HOCHMUTH_CSV.exists(), reason="no ../shared/reference beside")
def test_hochmuths_file_gives_the_tube_closest_to_the_channel():
    data = reproduce.read_hochmuth(reproduce.HOCHMUTH_CSV)
    beside = reproduce.hochmuth_comparison([7.0], [1000.0], data, 9.3)
    assert beside["tube_um"] == 9.7
    assert beside["velocity_range_um_s"] == pytest.approx([491.58, 1734.5])
    assert 0.3 < beside["scatter_um"] < 1.5  # the file's header: a scatter of about +-1 µm
    assert np.isfinite([beside["line_intercept_um"], beside["line_slope_um_per_um_s"]]).all()
