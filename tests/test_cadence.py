"""The impact's extremes do not depend on how often it writes a row.

E_max, E_min, the least height, the largest spread and perimeter and the peak link strain are
taken at every step (:class:`tirbc.cell.extremes.ShapeExtremes`), the first contact in the wall's
kernel. Runs of the same length that differ only in ``--sample-every`` must then report the same
numbers, to the round-off of one float (1e-12 relative; with one thread a run repeats to the bit,
so they are in fact equal). At a row every step the rows' own extremes must agree with them to
the CSV's nine digits. The detachment's breaks, dated in the bond kernel, have the same test in
tests/test_scenes.py (``--sample-every`` 1 and 50).
"""

import csv
import json

import numpy as np
import pytest
from test_scenes import run_scene

CADENCES = (1, 50)
"""A row every step, and one every 50 steps (the impact's default is every 8)."""
IMPACT = ["--frames", "0", "--quiet", "--threads", "1", "--no-settle", "--max-steps", "1500"]
"""The default impact, past its E_max (about step 840) and into the cell's rest on the wall."""
CSV_RELATIVE_DIGITS = 5e-9
"""series.csv writes nine significant digits: half a unit in the ninth."""


def _runs(tmp_path, scene, args):
    out = {}
    for every in CADENCES:
        folder = tmp_path / f"{scene}_{every}"
        result = run_scene(scene, *args, "--sample-every", str(every), "--out", str(folder))
        assert result.returncode == 0, result.stderr[-2000:]
        rows = list(csv.DictReader((folder / "series.csv").open()))
        out[every] = (json.loads((folder / "summary.json").read_text()), rows)
    return out


def _column(rows, name):
    return np.array([float(r[name]) for r in rows])


@pytest.mark.slow
def test_the_impacts_extremes_do_not_depend_on_the_rows(tmp_path):
    runs = _runs(tmp_path, "impact", IMPACT)
    keys = ("E_max", "E_min", "t_E_max_s", "t_E_min_s", "contact_time_s", "H_min_over_H0")
    keys += ("L_max_over_D0", "perimeter_ratio_max", "peak_link_strain", "max_area_change")
    (every_step, rows_1), (coarse, rows_50) = runs[1], runs[50]
    for key in keys:
        assert coarse[key] == pytest.approx(every_step[key], rel=1e-12, abs=0), key
    e = _column(rows_1, "area_ratio")
    assert e.max() == pytest.approx(every_step["E_max"], rel=CSV_RELATIVE_DIGITS, abs=0)
    assert e.min() == pytest.approx(every_step["E_min"], rel=CSV_RELATIVE_DIGITS, abs=0)
    strain = _column(rows_1, "max_strain").max()
    assert strain == pytest.approx(every_step["peak_link_strain"], rel=CSV_RELATIVE_DIGITS, abs=0)
    # the contact is the end of the first step whose row shows the wall's push
    touching = _column(rows_1, "contact_force_n") > 0
    first = _column(rows_1, "time_s")[np.argmax(touching)]
    assert touching.any() and every_step["contact_time_s"] == pytest.approx(
        first, rel=CSV_RELATIVE_DIGITS, abs=0
    )
    # the coarse rows miss the peak: read from them, E_max would have moved with the cadence
    assert _column(rows_50, "area_ratio").max() < every_step["E_max"] * (1 - 1e-5)
