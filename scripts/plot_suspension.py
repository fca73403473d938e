"""The suspension's observables against haematocrit, from a sweep's folder, beside the 3D tube
correlations of Pries et al.

    python scripts/sweep.py suspension --vary haematocrit=0.1,0.2,0.3 --workers 2 \\
        --out results/sweep_suspension
    python scripts/plot_suspension.py results/sweep_suspension --out docs/img/suspension_haematocrit.png

Reads every ``suspension_*/summary.json`` (and ``case.json``) under the folder; writes the figure
and, beside it, a JSON of the numbers plotted. The last line printed is that JSON.

The correlations are for human blood in glass tubes of diameter D (here the channel's width), at
the discharge haematocrit H_D the run measured (H_D = H_T / (H_T / H_D)):
- relative apparent viscosity (Pries, Neuhaus & Gaehtgens 1992, Am. J. Physiol. 263:H1770):
  1 + (η_0.45 − 1) ((1 − H_D)^C − 1) / ((1 − 0.45)^C − 1), with
  η_0.45 = 220 e^(−1.3 D) + 3.2 − 2.44 e^(−0.06 D^0.645) and
  C = (0.8 + e^(−0.075 D)) (−1 + 1 / (1 + 1e-11 D^12)) + 1 / (1 + 1e-11 D^12), D in µm;
- tube over discharge haematocrit (Pries, Secomb, Gaehtgens & Gross 1990, Circ. Res. 67:826):
  H_D + (1 − H_D) (1 + 1.7 e^(−0.415 D) − 0.6 e^(−0.011 D)).
They are 3D: a plane channel of the same width is a different geometry (docs/scenes.md).

Beside them, the 2D plug-core model: the cells as a rigid plug filling the channel but for the
measured cell-free layers (β = 1 − 2 δ / W, δ the mean layer), in plane Poiseuille flow at the same
gradient: relative viscosity 1 / (1 − β³) (an upper bound for a core that can shear) and
H_T / H_D = (2/3) (1 − β³) / (1 − β²) (never below 2/3, the plane flow's mean over its peak).
"""

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tirbc.io_utils import atomic_write_text  # noqa: E402


def pries_viscosity(diameter_um: float, discharge: float) -> float:
    """Relative apparent viscosity of blood in a tube (Pries et al. 1992)."""
    d = diameter_um
    eta45 = 220.0 * math.exp(-1.3 * d) + 3.2 - 2.44 * math.exp(-0.06 * d**0.645)
    s = 1.0 / (1.0 + 1e-11 * d**12)
    c = (0.8 + math.exp(-0.075 * d)) * (-1.0 + s) + s
    return 1.0 + (eta45 - 1.0) * ((1.0 - discharge) ** c - 1.0) / ((1.0 - 0.45) ** c - 1.0)


def pries_tube_over_discharge(diameter_um: float, discharge: float) -> float:
    """H_T / H_D in a tube (Pries et al. 1990)."""
    d = diameter_um
    return discharge + (1.0 - discharge) * (
        1.0 + 1.7 * math.exp(-0.415 * d) - 0.6 * math.exp(-0.011 * d)
    )


def plug_core(layer_um: float, width_um: float) -> tuple[float, float]:
    """(relative viscosity, H_T / H_D) of a rigid core between cell-free layers ``layer_um`` thick
    in a plane channel ``width_um`` wide (module docstring)."""
    beta = 1.0 - 2.0 * layer_um / width_um
    return 1.0 / (1.0 - beta**3), (2.0 / 3.0) * (1.0 - beta**3) / (1.0 - beta**2)


def collect(folder: Path) -> list[dict]:
    rows = []
    for summary_path in sorted(folder.glob("suspension_*/summary.json")):
        summary = json.loads(summary_path.read_text())
        if summary.get("relative_apparent_viscosity") is None:
            continue
        ratio = summary["tube_over_discharge_haematocrit"]
        tube = summary["tube_haematocrit"]
        discharge = tube / ratio
        width = summary["width_um"]
        plug_viscosity, plug_ratio = plug_core(summary["cell_free_layer_um"], width)
        rows.append(
            {
                "case": summary_path.parent.name,
                "status": summary["status"],
                "tube_haematocrit": tube,
                "discharge_haematocrit": discharge,
                "cell_free_layer_um": summary["cell_free_layer_um"],
                "cell_free_layer_bottom_um": summary["cell_free_layer_bottom_um"],
                "cell_free_layer_top_um": summary["cell_free_layer_top_um"],
                "relative_apparent_viscosity": summary["relative_apparent_viscosity"],
                "tube_over_discharge_haematocrit": ratio,
                "min_membrane_gap_nodes": summary["min_membrane_gap_nodes"],
                "steps": summary["steps"],
                "wall_time_s": summary["wall_time_s"],
                "width_um": width,
                "pries_viscosity": pries_viscosity(width, discharge),
                "pries_tube_over_discharge": pries_tube_over_discharge(width, discharge),
                "plug_core_viscosity": plug_viscosity,
                "plug_core_tube_over_discharge": plug_ratio,
            }
        )
    return sorted(rows, key=lambda r: r["tube_haematocrit"])


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = [r["tube_haematocrit"] for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    ax = axes[0]
    ax.plot(h, [r["cell_free_layer_bottom_um"] for r in rows], "v-", label="bottom wall")
    ax.plot(h, [r["cell_free_layer_top_um"] for r in rows], "^-", label="top wall")
    ax.set_ylabel("cell-free layer [µm]")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(h, [r["relative_apparent_viscosity"] for r in rows], "o-", label="tirbc (2D channel)")
    ax.plot(h, [r["pries_viscosity"] for r in rows], "k--", label="Pries 1992 (3D tube, same H_D)")
    ax.plot(h, [r["plug_core_viscosity"] for r in rows], "k:", label="rigid core, same layers (2D)")
    ax.set_ylabel("relative apparent viscosity")
    ax.legend(fontsize=8)
    ax = axes[2]
    ax.plot(
        h, [r["tube_over_discharge_haematocrit"] for r in rows], "o-", label="tirbc (2D channel)"
    )
    ax.plot(h, [r["pries_tube_over_discharge"] for r in rows], "k--", label="Pries 1990 (3D tube)")
    ax.plot(
        h,
        [r["plug_core_tube_over_discharge"] for r in rows],
        "k:",
        label="rigid core, same layers (2D)",
    )
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.axhline(2.0 / 3.0, color="grey", lw=0.8, ls="-.")
    ax.set_ylabel("H_T / H_D")
    ax.legend(fontsize=8)
    for ax in axes:
        ax.set_xlabel("tube haematocrit H_T")
    width = rows[0]["width_um"]
    fig.suptitle(f"Suspension of red cells in a {width:g} µm channel (python scenes/suspension.py)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="a sweep's --out folder")
    parser.add_argument("--out", default=None, help="figure path (default <folder>/suspension.png)")
    a = parser.parse_args(argv)
    folder = Path(a.folder)
    if not folder.is_dir():
        print(f"plot_suspension: error: {folder}: not a folder", file=sys.stderr)
        return 2
    rows = collect(folder)
    if not rows:
        print(f"plot_suspension: error: no finished suspension run under {folder}", file=sys.stderr)
        return 2
    figure = Path(a.out) if a.out else folder / "suspension.png"
    plot(rows, figure)
    numbers = json.dumps({"figure": str(figure), "runs": rows}, indent=1)
    atomic_write_text(figure.with_suffix(".json"), numbers + "\n")
    print(json.dumps({"figure": str(figure), "runs": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
