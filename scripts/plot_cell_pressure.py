"""The fluid's pressure around the cells of finished runs, from their checkpoints: where the
fluid, not the cells' links or contact, carries a load (a pocket of plasma sealed under a cell
pressed on a wall, say).

    python scripts/plot_cell_pressure.py RUN [RUN ...] --out pressure.png

Each RUN is a scene's output folder holding ``checkpoint.npz`` (the state at the end of the run)
and ``config.json``. One panel a run: p - p_far = cs^2 (rho - rho_far) in lattice units, rho_far
the median density of the fluid nodes, on the nodes within a few of the cells' membranes; the
membrane rings (dots, in their order) and the other particles (rings). The last line printed is
one JSON object: per run, the resolution, p - p_far at its highest and the fluid nodes above half
of that.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tirbc.fluid.rasterize import PRESCRIBED, SOLID  # noqa: E402
from tirbc.io_utils import atomic_save_figure, ensure_writable_dir  # noqa: E402

CS2 = 1.0 / 3.0
"""The D2Q9 lattice's sound speed squared [lattice units]: p = cs^2 rho."""
MARGIN_NODES = 4
"""Nodes shown beyond the cells' particles on each side."""


def load(run: Path) -> dict:
    """The fluid's density and flags, the particles' positions [nodes] and the run's numbers."""
    try:
        state = np.load(run / "checkpoint.npz", allow_pickle=False)
        config = json.loads((run / "config.json").read_text())
        summary = json.loads((run / "summary.json").read_text())
        dx = config["derived"]["dx_m"]
        return {
            "rho": state["fluid/rho"],
            "fluid": ~np.isin(state["fluid/flag"], (SOLID, PRESCRIBED)),
            "positions": state["cells/position"] / dx,
            "membrane": state["cells/is_membrane"].astype(bool),
            "resolution": config["numerics"]["resolution"],
            "time_ms": summary.get("time_s", float("nan")) * 1e3,
            "scene": config["scene"],
        }
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{run}: not a finished run's folder ({err!r})") from None


def pressure(run: dict) -> np.ndarray:
    """p - p_far on the fluid nodes, NaN elsewhere, (nx, ny) [lattice units]."""
    far = np.median(run["rho"][run["fluid"]])
    return np.where(run["fluid"], CS2 * (run["rho"] - far), np.nan)


def draw(ax, run: dict, fig) -> dict:
    p = pressure(run)
    xy, ring = run["positions"], run["membrane"]
    x0 = max(int(xy[:, 0].min()) - MARGIN_NODES, 0)
    x1 = min(int(xy[:, 0].max()) + MARGIN_NODES + 1, p.shape[0])
    y1 = min(int(xy[:, 1].max()) + MARGIN_NODES + 1, p.shape[1])
    y0 = max(int(xy[:, 1].min()) - MARGIN_NODES, 0)
    window = p[x0:x1, y0:y1]
    peak = float(np.nanmax(np.abs(window)))
    lim = peak if peak > 0 else 1.0
    image = ax.imshow(window.T, origin="lower", cmap="coolwarm", vmin=-lim, vmax=lim,
                      extent=(x0 - 0.5, x1 - 0.5, y0 - 0.5, y1 - 0.5))  # fmt: skip
    closed = np.vstack([xy[ring], xy[ring][:1]])
    ax.plot(closed[:, 0], closed[:, 1], "k.-", lw=1, ms=3)
    ax.plot(xy[~ring, 0], xy[~ring, 1], "ko", ms=3, mfc="none")
    ax.set_title(f"{run['scene']}, {run['resolution']:g} nodes/D, t = {run['time_ms']:.0f} ms",
                 fontsize=9)  # fmt: skip
    ax.set_xlabel("x [nodes]")
    ax.set_ylabel("y [nodes]")
    fig.colorbar(image, ax=ax, shrink=0.8, label="p − p_far [lattice]")
    top = float(np.nanmax(window))
    return {
        "resolution": run["resolution"],
        "max_pressure_lu": top,
        "nodes_above_half_max": int(np.sum(window > 0.5 * top)) if top > 0 else 0,
    }


def main(argv=None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="scene output folders")
    parser.add_argument("--out", type=Path, default=Path("cell_pressure.png"), help="the figure")
    a = parser.parse_args(argv)
    try:
        ensure_writable_dir(a.out.resolve().parent)
    except ValueError as err:
        print(f"plot_cell_pressure: error: --out: {err}", file=sys.stderr)
        return 2
    try:
        runs = [load(r) for r in a.runs]
    except ValueError as err:
        print(f"plot_cell_pressure: error: {err}", file=sys.stderr)
        return 2
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 3.6), squeeze=False)
    rows = {
        str(path): draw(ax, run, fig) for path, ax, run in zip(a.runs, axes[0], runs, strict=True)
    }
    fig.tight_layout()
    atomic_save_figure(fig, a.out, dpi=90)
    print(json.dumps({"figure": str(a.out), "runs": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
