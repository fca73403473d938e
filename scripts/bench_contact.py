"""Cost of the cell–cell repulsion (:class:`tirbc.cell.contact.CellContact`) against the number of
cells, at the suspension scene's density: its pass (bin the membrane particles, try each against
the segments in the bins around it, add the forces) run alone, per cell.

    python scripts/bench_contact.py [--counts 8,32,128,512] [--threads 2] [--arch cpu]

The cells lie along x in staggered rows 1.3 µm apart (the scene's start at 12 nodes per diameter)
in a periodic box whose length keeps the area fraction at 0.2 for every count; a quarter of the
rows are pressed to half the repulsion's range, so that pairs are found. The cells are held still,
so each particle's list of nearby segments, once built, serves every later pass; the passes are
timed so, and again with the lists built at every pass (as after a move of half the lists' skin;
this includes setting the flag that asks for it from Python, a few µs). The last line printed is
one JSON object: per count, the pass's median time [µs] over ``--repeat`` rounds of ``--calls``
calls with the lists kept and built, the former per cell, and the pairs within range.
"""

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

UM = 1e-6
WIDTH_M = 20 * UM
HAEMATOCRIT = 0.2
RANGE_M = 1.75 * 0.6517 * UM
"""The suspension's range: 1.75 nodes at 12 nodes per cell diameter."""


def build(n_cells: int):

    from tirbc.cell.contact import CellContact
    from tirbc.cell.forces import ForceSet
    from tirbc.cell.geometry import polygon_area
    from tirbc.cell.model import CellModel
    from tirbc.cell.network import Placement, cell_network
    from tirbc.cell.params import CellParams, Dynamics

    params = CellParams(cytosol=False, area_modulus_pa=1000.0)
    ring = cell_network(params).positions_m[:20]
    area = abs(polygon_area(ring))
    length = n_cells * area / (HAEMATOCRIT * WIDTH_M)
    rows = 4
    per_row = math.ceil(n_cells / rows)
    pitch = length / per_row
    placements = []
    for k in range(n_cells):
        row, column = divmod(k, per_row)
        # rows 0 and 1 pressed together to half the range, the others 1.3 µm apart
        gap = 0.5 * RANGE_M if row == 1 else 1.3 * UM
        y0 = -0.5 * WIDTH_M + 2 * UM + row * (2.57 * UM + 1.3 * UM) - (1.3 * UM - gap) * (row >= 1)
        x0 = (column + 0.5 + 0.5 * (row % 2)) * pitch
        placements.append(Placement(center_m=(x0, y0), angle_rad=0.0))
    cells = CellModel.from_cells(params, placements, Dynamics(dt_s=1e-7), check_stability=False)
    contact = CellContact(
        cells, RANGE_M, 1e-6, (0.0, -0.5 * WIDTH_M), (length, WIDTH_M), (True, False)
    )
    return ForceSet(cells, [contact]), contact


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="8,32,128,512", help="cell counts, comma-separated")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--precision", default="f64", choices=("f32", "f64"))
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=5)
    a = parser.parse_args(argv)
    import taichi as ti

    from tirbc import runtime

    info = runtime.init(arch=a.arch, precision=a.precision, threads=a.threads)
    results = {}
    for n in (int(c) for c in a.counts.split(",")):
        forces, contact = build(n)
        forces.apply()  # compiles
        ti.sync()
        kept, built = [], []
        for _ in range(a.repeat):
            for rounds, building in ((kept, False), (built, True)):
                start = time.perf_counter()
                for _ in range(a.calls):
                    if building:
                        contact.build[None] = 1
                    forces.apply()
                ti.sync()
                rounds.append((time.perf_counter() - start) / a.calls * 1e6)
        median = statistics.median(kept)
        results[str(n)] = {
            "us_per_pass": median,
            "us_per_cell": median / n,
            "us_per_pass_building": statistics.median(built),
            "pairs": int(contact.pair_count[None]),
            "serial": contact.serial,
        }
        print(f"{n:5d} cells: {median:9.1f} µs a pass, {median / n:6.2f} µs a cell "
              f"({statistics.median(built):.1f} µs building the lists), "
              f"{results[str(n)]['pairs']} pairs within range")  # fmt: skip
    print(json.dumps({"arch": info.arch, "threads": info.threads, "precision": info.precision,
                      "counts": results}))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
