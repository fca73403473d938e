"""Draw the red-cell network at rest: the Evans–Fung contour, the particles and links, numbered.

    python scripts/cell_figure.py [--out docs/img/cell_network.png] [--n-membrane 20]

The figure is drawn from :func:`tirbc.cell.network.cell_network`, the same function the model is
built from, so it shows exactly the network the code uses. Numpy and matplotlib only (no Taichi).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tirbc.cell.network import LinkKind, cell_network  # noqa: E402
from tirbc.cell.params import CellParams  # noqa: E402

UM = 1e-6
COLOURS = {LinkKind.MEMBRANE: "#1f5fa8", LinkKind.CYTOSOL: "#d9822b"}


def draw(params: CellParams, out: Path) -> None:
    net = cell_network(params)
    pos = net.positions_m / UM
    nm = net.n_membrane
    # outward unit normals of the membrane ring at each particle (from its two neighbours)
    tangent = np.roll(pos[:nm], -1, axis=0) - np.roll(pos[:nm], 1, axis=0)
    normal = np.c_[tangent[:, 1], -tangent[:, 0]] / np.linalg.norm(tangent, axis=1)[:, None]
    fig, ax = plt.subplots(figsize=(11, 5.2), dpi=150)
    theta = np.linspace(0, 2 * np.pi, 721)
    contour = params.shape.point(theta) / UM
    ax.plot(*contour.T, color="0.75", lw=3, zorder=0, label="Evans–Fung contour")

    for k, ((i, j), kind) in enumerate(zip(net.links, net.kinds, strict=True)):
        a, b = pos[i], pos[j]
        ax.plot(*np.c_[a, b], color=COLOURS[LinkKind(kind)], lw=1.4, zorder=1)
        mid = 0.5 * (a + b)
        if kind == LinkKind.MEMBRANE:  # ring link numbers just outside the ring
            d = b - a
            mid = mid + 0.22 * np.array([d[1], -d[0]]) / np.linalg.norm(d)
        ax.text(
            *mid,
            str(k),
            fontsize=6.5,
            ha="center",
            va="center",
            color=COLOURS[LinkKind(kind)],
            bbox=dict(boxstyle="round,pad=0.12", fc="white", ec="none", alpha=0.85),
            zorder=3,
        )

    ax.scatter(*pos[:nm].T, s=36, color="#0b2e59", zorder=4, label="membrane particle")
    ax.scatter(*pos[nm:].T, s=60, color="#b2182b", marker="s", zorder=4, label="cytosol particle")
    for i, p in enumerate(pos):
        q = p + 0.5 * normal[i] if i < nm else p + np.array([-0.2, -0.2])
        ax.text(
            *q,
            str(i),
            fontsize=9,
            weight="bold",
            ha="center",
            va="center",
            zorder=5,
            bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.9),
        )

    ax.plot([], [], color=COLOURS[LinkKind.MEMBRANE], label="membrane link (Ks, Av membrane)")
    ax.plot([], [], color=COLOURS[LinkKind.CYTOSOL], label="cytosol link (Ks, Av cytosol)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [µm]")
    ax.set_ylabel("y [µm]")
    ax.set_title(
        f"Red-cell network at rest: {nm} membrane + {net.n_particles - nm} cytosol particles, "
        f"{net.n_links} links (bold: particle numbers; small: link numbers)",
        fontsize=10,
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=5, fontsize=8, frameon=False)
    ax.set_xlim(-5.2, 5.2)
    ax.set_ylim(-2.2, 2.2)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img/cell_network.png"))
    parser.add_argument("--n-membrane", type=int, default=20, help="membrane particles")
    args = parser.parse_args(argv)
    draw(CellParams(n_membrane=args.n_membrane), args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
