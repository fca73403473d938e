"""Validate the fluid solver against analytic flows and the Schaefer-Turek 2D-1 cylinder.

    python scripts/validate_fluid.py [--out results/validate_fluid] [--cylinder-diameter 20]
                                     [--streaming auto|pull|aa]

Cases (lattice units; formulas in shared/reference/analytic_formulas.md):
  * Couette flow between a fixed and a moving half-way wall (exact for BGK bounce-back);
  * Taylor-Green decay in a periodic box: measured viscosity against nu = cs^2 (tau - 1/2);
  * body-force Poiseuille between half-way walls, at several widths: observed order;
  * Poiseuille between walls cutting the links at q = 0.2, 0.5, 0.8 (Bouzidi linear and
    quadratic), at several widths: observed order;
  * Schaefer & Turek (1996) 2D-1, Re = 20: drag and lift coefficients at the named resolution
    (nodes per diameter), mean inlet velocity 0.025 (peak Mach 0.065; c_D rises about 2% at 0.05).
Prints a table, writes convergence.png and validation.json to --out, and prints one JSON object as its
last line. Runs in f64 (the ordering of errors near 1e-6 needs it); about 5 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tirbc.io_utils import atomic_write_text, ensure_writable_dir  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", default="results/validate_fluid", help="output folder")
    parser.add_argument(
        "--cylinder-diameter",
        type=int,
        default=20,
        help="cylinder nodes per diameter (4.1 x it must be whole)",
    )
    parser.add_argument(
        "--cylinder-velocity", type=float, default=0.025, help="mean inlet velocity, lattice units"
    )
    parser.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[8, 16, 32, 64],
        help="channel widths (nodes) for the order studies",
    )
    parser.add_argument("--skip-cylinder", action="store_true", help="analytic cases only")
    parser.add_argument(
        "--streaming",
        choices=("auto", "pull", "aa"),
        default="auto",
        help="the lattices' streaming (FluidConfig.streaming)",
    )
    parser.add_argument("--arch", default="cpu", help="cpu, cuda, vulkan or auto")
    args = parser.parse_args(argv)
    try:
        out = ensure_writable_dir(args.out)
    except ValueError as err:
        parser.error(str(err))
    if abs(round(4.1 * args.cylinder_diameter) - 4.1 * args.cylinder_diameter) > 1e-9:
        parser.error(
            f"--cylinder-diameter {args.cylinder_diameter}: 4.1 x diameter must be a whole number (try 10, 20, 30, 40)"
        )

    from tirbc import runtime

    info = runtime.init(args.arch, "f64")
    from tirbc.fluid import cases
    from tirbc.fluid.boundaries import Interpolation

    start = time.perf_counter()
    rows = []

    def report(name, value, note=""):
        rows.append((name, value, note))
        print(f"{name:<44} {value:>14.6g}  {note}", flush=True)

    print(f"backend {info.arch}, precision f64")
    stream = {"streaming": args.streaming}
    couette = cases.couette(**stream)
    report(
        "couette max rel err",
        couette["max_rel_err"],
        "half-way walls, tau=0.8, exact up to round-off",
    )

    tg = {tau: cases.taylor_green(64, tau, **stream) for tau in (0.6, 0.8, 1.0)}
    for tau, r in tg.items():
        report(f"taylor-green nu rel err (64^2, tau={tau})", r["nu_rel_err"])
    tg_err = max(r["nu_rel_err"] for r in tg.values())

    sizes = sorted(args.sizes)
    halfway = [cases.poiseuille_halfway(n, **stream)["l2_rel_err"] for n in sizes]
    halfway_order = cases.observed_order(sizes, halfway)
    report(
        "poiseuille half-way order",
        halfway_order,
        f"L2 errors {', '.join(f'{e:.2e}' for e in halfway)}",
    )

    bouzidi = {}
    for interp in (Interpolation.LINEAR, Interpolation.QUADRATIC):
        for q in (0.2, 0.5, 0.8):
            errors = [cases.poiseuille_bouzidi(n, q, interp, **stream)["l2_rel_err"] for n in sizes]
            order = cases.observed_order(sizes, errors)
            bouzidi[f"{interp.value}_q{q}"] = {"errors": errors, "order": order}
            report(
                f"poiseuille bouzidi {interp.value} q={q} order",
                order,
                f"L2 errors {', '.join(f'{e:.2e}' for e in errors)}",
            )
    min_order = min(v["order"] for v in bouzidi.values())

    cylinder = None
    if not args.skip_cylinder:
        print(f"cylinder 2D-1 at {args.cylinder_diameter} nodes per diameter ...", flush=True)
        cylinder = cases.cylinder_2d1(
            args.cylinder_diameter,
            args.cylinder_velocity,
            Interpolation.QUADRATIC,
            progress=lambda t, cd, cl: (
                print(f"  step {t:>7}: c_D {cd:.5f}  c_L {cl:.5f}", flush=True)
                if t % 20000 == 0
                else None
            ),
            **stream,
        )
        report("cylinder c_D", cylinder["cd"], "benchmark [5.5700, 5.5900]")
        report("cylinder c_L", cylinder["cl"], "benchmark [0.0104, 0.0110]")

    _plot(out / "convergence.png", sizes, halfway, bouzidi)
    seconds = time.perf_counter() - start
    summary = {
        "poiseuille_bouzidi_order": min_order,
        "poiseuille_halfway_order": halfway_order,
        "taylor_green_nu_rel_err": tg_err,
        "couette_max_rel_err": couette["max_rel_err"],
        "cylinder_cd": cylinder["cd"] if cylinder else None,
        "cylinder_cl": cylinder["cl"] if cylinder else None,
        "cylinder_resolution": args.cylinder_diameter if cylinder else None,
        "cylinder_u_mean_lu": args.cylinder_velocity if cylinder else None,
        "cylinder_steps": cylinder["steps"] if cylinder else None,
        "streaming": args.streaming,
        "seconds": seconds,
    }
    detail = dict(
        summary,
        bouzidi=bouzidi,
        sizes=sizes,
        halfway_errors=halfway,
        taylor_green={str(k): v for k, v in tg.items()},
        cylinder=cylinder,
        backend=info.arch,
        cpu_count=os.cpu_count(),
    )
    atomic_write_text(out / "validation.json", json.dumps(detail, indent=2, default=float))
    print(f"wrote {out / 'convergence.png'} and {out / 'validation.json'}")
    print(json.dumps(summary))
    return 0


def _plot(path, sizes, halfway, bouzidi):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tirbc.io_utils import atomic_save_figure

    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.loglog(sizes, halfway, "k-o", label="half-way walls (q = 0.5)")
    for key, v in bouzidi.items():
        style = "--" if key.startswith("linear") else ":"
        ax.loglog(
            sizes,
            v["errors"],
            style,
            marker="s",
            label=f"{key.replace('_', ' ')} (order {v['order']:.2f})",
        )
    ref = [halfway[0] * (sizes[0] / n) ** 2 for n in sizes]
    ax.loglog(sizes, ref, color="0.6", lw=3, alpha=0.5, label="slope -2")
    ax.set_xlabel("channel width [nodes]")
    ax.set_ylabel("relative L2 error of u(y)")
    ax.set_title("Body-force Poiseuille flow, BGK tau = 0.8")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    atomic_save_figure(fig, path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
