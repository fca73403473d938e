"""Resident memory of a scene run that draws a frame at every step, against the same run
without frames: what the frames, the GIF and the MP4 cost above the lattice.

    python scripts/measure_memory.py [--steps 800] [--scene impact]

Each run is a fresh process (its peak resident set, ``ru_maxrss``); the last line printed is
one JSON object with both peaks, their difference in MB and the frame count.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import resource, runpy, sys
script = sys.argv[1]
sys.argv = [script] + sys.argv[2:]
try:
    runpy.run_path(script, run_name="__main__")
except SystemExit:
    pass
print("maxrss_kb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_mb(scene: str, args: list[str]) -> float:
    cmd = [sys.executable, "-c", PROBE, str(ROOT / "scenes" / f"{scene}.py"), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("maxrss_kb")]
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"measure_memory: the run failed:\n{proc.stderr[-2000:]}")
    return int(lines[-1].split()[1]) / 1024


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="impact", choices=("impact", "channel", "detachment"))
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--resolution", type=float, default=8.0)
    a = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        common = ["--resolution", str(a.resolution), "--max-steps", str(a.steps), "--no-settle",
                  "--quiet", "--threads", "1"]  # fmt: skip
        plain = peak_mb(a.scene, [*common, "--frames", "0", "--out", f"{tmp}/plain"])
        drawn = peak_mb(a.scene, [*common, "--every", "1", "--out", f"{tmp}/drawn"])
        frames = json.loads(Path(f"{tmp}/drawn/summary.json").read_text())["outputs"]["frames"]
    print(json.dumps({"scene": a.scene, "steps": a.steps, "frames": frames,
                      "peak_without_frames_mb": round(plain, 1),
                      "peak_every_step_mb": round(drawn, 1),
                      "frames_cost_mb": round(drawn - plain, 1)}))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
