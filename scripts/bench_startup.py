"""Time how long the impact scene takes to start and finish, with the kernel cache empty and warm.

    python scripts/bench_startup.py [--repeat 3] [--tau 1.02] [--scene scenes/impact.py]

Runs ``scenes/impact.py`` at its defaults (frames, GIF and MP4 included; only ``--out`` is set, to
a temporary folder) in fresh Python processes, each timed whole, from the process's start to its
exit, on this machine's cores:

* ``cold_s``: with an empty Taichi kernel cache (a new temporary cache folder, through Taichi's
  ``TI_OFFLINE_CACHE_FILE_PATH``), so every kernel is compiled;
* ``warm_s``: again with the cache that run filled (median of ``--repeat`` runs);
* ``new_parameter_s``: warm, with a tau that cache has never seen (median of ``--repeat`` runs,
  each with a tau of its own: ``--tau``, then ``--tau`` + 0.01, ...). The parameters reach the
  kernels at run time, so this should cost what a warm run costs; a value compiled into a kernel
  would show here as compilation;
* ``cold_first_frame_s`` (and ``warm_first_frame_s``): from the start of the process to the first
  frame file in the run's ``frames/`` folder;
* ``compile_s``: ``cold_s - warm_s``, the time the empty cache cost: compiling kernels that a warm
  run loads from the cache.

Each run's own ``summary.json`` is checked: a run that did not settle, or whose E_min differs from
the cold run's by more than round-off (the new tau changes it, and is not compared), fails the
benchmark. The user's own kernel cache is never touched. The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
POLL_S = 0.05
"""How often the first frame file is looked for [s]."""
NEW_TAU_STEP = 0.01
"""Each new-parameter run takes a tau this much above the last, so that none was seen before."""
ROUND_OFF = 1e-9
"""Largest relative difference of E_min between runs at the same parameters: the runs are the
same computation; the membrane forces' atomic sums may differ in order between threads."""


def run_scene(scene: Path, cache: Path, out: Path, extra: list[str]) -> dict:
    """Run the scene once in a fresh process; returns its wall time, the time to its first frame
    and its summary."""
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    cmd = [sys.executable, str(scene), "--out", str(out), "--quiet", *extra]
    frames = out / "frames"
    start = time.perf_counter()
    first_frame = None
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
        while proc.poll() is None:
            if first_frame is None and frames.is_dir() and any(frames.iterdir()):
                first_frame = time.perf_counter() - start
            time.sleep(POLL_S)
        wall = time.perf_counter() - start
        if proc.returncode != 0:
            log.seek(0)
            tail = log.read().decode(errors="replace")[-3000:]
            raise RuntimeError(f"{' '.join(cmd)} exited with {proc.returncode}:\n{tail}")
    if first_frame is None and frames.is_dir() and any(frames.iterdir()):
        first_frame = wall
    summary = json.loads((out / "summary.json").read_text())
    if summary.get("status") != "settled":
        raise RuntimeError(f"{' '.join(cmd)}: status {summary.get('status')!r}, not settled")
    return {"wall_s": wall, "first_frame_s": first_frame, "summary": summary}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeat", type=int, default=3, help="warm runs of each kind (median)")
    parser.add_argument(
        "--tau",
        type=float,
        default=1.02,
        help="the relaxation time of the new-parameter runs (near the default 1.0, so that the "
        "impact still settles within its steps: at 1.37 it does not)",
    )
    parser.add_argument(
        "--scene", type=Path, default=ROOT / "scenes" / "impact.py", help="the scene script"
    )
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat={args.repeat}: must be >= 1")
    if not args.scene.is_file():
        parser.error(f"--scene={args.scene}: no such file")

    with tempfile.TemporaryDirectory(prefix="tirbc-bench-startup-") as tmp:
        tmp = Path(tmp)
        cache = tmp / "kernel-cache"

        def timed(label: str, extra: list[str]) -> dict:
            result = run_scene(args.scene, cache, tmp / label, extra)
            first = result["first_frame_s"]
            first = "no frame" if first is None else f"first frame at {first:.2f} s"
            print(f"{label}: {result['wall_s']:.2f} s, {first}", flush=True)
            return result

        cold = timed("cold", [])
        warm = [timed(f"warm{k}", []) for k in range(args.repeat)]
        taus = [round(args.tau + NEW_TAU_STEP * k, 6) for k in range(args.repeat)]
        new = [timed(f"new_tau{k}", ["--tau", repr(tau)]) for k, tau in enumerate(taus)]

    e_min = cold["summary"]["E_min"]
    for run in warm:
        other = run["summary"]["E_min"]
        if abs(other - e_min) > ROUND_OFF * abs(e_min):
            raise RuntimeError(f"a warm run gave E_min {other!r}, the cold run {e_min!r}")
    warm_s = statistics.median(r["wall_s"] for r in warm)
    report = {
        "cold_s": cold["wall_s"],
        "warm_s": warm_s,
        "new_parameter_s": statistics.median(r["wall_s"] for r in new),
        "cold_first_frame_s": cold["first_frame_s"],
        "warm_first_frame_s": statistics.median(
            r["first_frame_s"] for r in warm if r["first_frame_s"] is not None
        ),
        "compile_s": cold["wall_s"] - warm_s,
        "warm_runs_s": [r["wall_s"] for r in warm],
        "new_parameter_runs_s": [r["wall_s"] for r in new],
        "taus_new": taus,
        "E_min": e_min,
        "E_min_new_tau": new[0]["summary"]["E_min"],
        "scene": str(args.scene),
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "python": platform.python_version(),
    }
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
