"""The scenes' trends, each scene run as a user runs it (a subprocess, no frames):

- impact: E_min and E_max against Ks at Av = 100 (the seed's Fig. 8) and against Av at Ks = 5e5
  (Fig. 7), one (Ks, Av) for every link as in the seed's study;
- channel: DI against the mean flow velocity (Fig. 11), the seed's calibrated cell, 0.1-1.5 mm/s;
- detachment: u_p,max of the seed's "elastic", "0" and "stiff" cells (Table 1).

Writes <out>/trends.csv (one row per run), trends.png, and prints as its last line one JSON
object with the values and whether each trend holds. About 20 minutes on 2 cores, most of it the
detachment's three runs at its 60 nodes per diameter and the channel's five at its 40
(``--quick``: both at 20 nodes, the channel's reference density taken at once, about 5 minutes in
all).

    python scripts/scene_trends.py [--quick] [--out results/trends]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tirbc.io_utils import atomic_save_figure, atomic_write_text, ensure_writable_dir  # noqa: E402
from tirbc.study import grows, increasing, towards_one  # noqa: E402

IMPACT_KS = (5e5, 1e6, 2e6)
IMPACT_AV = (10.0, 50.0, 100.0)
CHANNEL_VELOCITIES = (100.0, 400.0, 700.0, 1000.0, 1500.0)
DI_TOLERANCE = 0.01
"""The channel scene's settle tolerance: DI is known to 1% of itself."""
SEED_U_P_MAX = {"elastic": 38.5, "0": 42.3, "stiff": 47.8}
"""The seed's Table 1 [µm/s]."""
DETACHMENT_CELLS = {
    "elastic": (1.0e6, 1.0e5, 25.0, 5.0),
    "0": (1.58e6, 2.38e5, 52.6, 11.3),
    "stiff": (2.0e6, 5.0e5, 100.0, 50.0),
}
"""The seed's Table 1 rows: Ks_mem, Ks_cyt, Av_mem, Av_cyt (paper units)."""


def run(scene: str, out: Path, args: list[str]) -> dict:
    out = out.resolve()  # the scene runs in the project's folder
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, str(ROOT / "scenes" / f"{scene}.py"), "--out", str(out), "--frames", "0", "--quiet", *args]  # fmt: skip
    started = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    path = out / "summary.json"
    summary = json.loads(path.read_text()) if path.exists() else {}
    if result.returncode != 0:
        print(f"{' '.join(cmd)} failed:\n{result.stderr[-2000:]}", file=sys.stderr)
        summary.setdefault("status", f"exit {result.returncode}")
    summary["wall_s"] = time.perf_counter() - started
    return summary


def cell_args(ks_mem, ks_cyt, av_mem, av_cyt) -> list[str]:
    return [
        "--ks-membrane", str(ks_mem), "--ks-cytosol", str(ks_cyt),
        "--av-membrane", str(av_mem), "--av-cytosol", str(av_cyt),
    ]  # fmt: skip


def write_csv(rows, path) -> None:
    keys = sorted({k for r in rows for k in r})
    lines = [",".join(keys)] + [",".join(str(r.get(k, "")) for k in keys) for r in rows]
    atomic_write_text(path, "\n".join(lines) + "\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/trends", help="output folder")
    parser.add_argument("--quick", action="store_true", help="coarser detachment and channel runs")
    a = parser.parse_args(argv)
    try:
        out = ensure_writable_dir(a.out)
    except ValueError as err:
        print(f"scene_trends: error: {err}", file=sys.stderr)
        return 2
    coarse = ["--resolution", "20"] if a.quick else []
    coarse_channel = [*coarse, "--reference-travel", "0"] if a.quick else []
    rows = []

    def record(group, label, scene, summary, **values):
        rows.append({"group": group, "label": label, "scene": scene, "status": summary["status"],
                     "wall_s": round(summary["wall_s"], 1), **values})  # fmt: skip
        print(f"{group:12s} {label:14s} {values}  ({summary['status']}, {summary['wall_s']:.0f} s)",
              flush=True)  # fmt: skip
        write_csv(rows, out / "trends.csv")

    for ks in IMPACT_KS:
        s = run("impact", out / f"impact_ks_{ks:g}", cell_args(ks, ks, 100.0, 100.0))
        record(
            "impact_ks", f"Ks={ks:g}", "impact", s, x=ks, E_min=s.get("E_min"), E_max=s.get("E_max")
        )
    for av in IMPACT_AV:
        s = run("impact", out / f"impact_av_{av:g}", cell_args(5e5, 5e5, av, av))
        record(
            "impact_av", f"Av={av:g}", "impact", s, x=av, E_min=s.get("E_min"), E_max=s.get("E_max")
        )
    for u in CHANNEL_VELOCITIES:
        s = run("channel", out / f"channel_{u:g}", ["--velocity-um-s", str(u), *coarse_channel])
        record("channel", f"U={u:g}", "channel", s, x=u, DI=s.get("deformation_index"))
    for name, cell in DETACHMENT_CELLS.items():
        s = run("detachment", out / f"detachment_{name}", [*cell_args(*cell), *coarse])
        record("detachment", name, "detachment", s, x=cell[0], u_p_max=s.get("u_p_max_um_s"),
               u_p_max_seed=SEED_U_P_MAX[name])  # fmt: skip

    def column(group, key):
        return [r[key] for r in rows if r["group"] == group]

    checks = {
        "impact_E_min_towards_1_with_Ks": towards_one(column("impact_ks", "E_min")),
        "impact_E_max_towards_1_with_Ks": towards_one(column("impact_ks", "E_max")),
        "impact_E_min_towards_1_with_Av": towards_one(column("impact_av", "E_min")),
        "impact_E_max_towards_1_with_Av": towards_one(column("impact_av", "E_max")),
        "channel_DI_grows_with_velocity": grows(column("channel", "DI"), DI_TOLERANCE),
        "channel_DI_rises_over_the_top_three": increasing(column("channel", "DI")[-3:]),
        "detachment_stiff_above_elastic": (
            None not in column("detachment", "u_p_max")
            and column("detachment", "u_p_max")[2] > column("detachment", "u_p_max")[0]
        ),
    }
    _figure(rows, out / "trends.png")
    result = {"checks": checks, "rows": rows, "all_hold": all(checks.values())}
    atomic_write_text(out / "trends.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps({"checks": checks, "all_hold": result["all_hold"]}))
    return 0


def _figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(15, 3.4))
    for ax, group, xlabel, log in (
        (axes[0], "impact_ks", "Ks [paper units], Av = 100", True),
        (axes[1], "impact_av", "Av [paper units], Ks = 5e5", False),
    ):
        r = [row for row in rows if row["group"] == group]
        x = [row["x"] for row in r]
        ax.plot(x, [row["E_max"] for row in r], "o-", label="E_max")
        ax.plot(x, [row["E_min"] for row in r], "s-", label="E_min")
        ax.axhline(1.0, color="grey", lw=0.8)
        ax.set_xscale("log" if log else "linear")
        ax.set_xlabel(xlabel)
        ax.set_title("impact")
        ax.legend(fontsize=8)
    r = [row for row in rows if row["group"] == "channel"]
    axes[2].plot([row["x"] for row in r], [row["DI"] for row in r], "o-")
    axes[2].set_xlabel("mean flow velocity [µm/s]")
    axes[2].set_ylabel("DI = L / D")
    axes[2].set_title("channel")
    r = [row for row in rows if row["group"] == "detachment"]
    labels = [row["label"] for row in r]
    axes[3].bar(labels, [row["u_p_max"] or 0 for row in r], label="tirbc")
    axes[3].plot(labels, [SEED_U_P_MAX[x] for x in labels], "kD", label="seed, Table 1")
    axes[3].legend(fontsize=8, loc="lower right")
    axes[3].set_ylabel("u_p,max [µm/s]")
    axes[3].set_title("detachment")
    fig.tight_layout()
    atomic_save_figure(fig, path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
