"""Sweep a scene's parameters, every combination of the values given, on this machine or on a
Dask cluster; an interrupted sweep run again skips the cases already done.

    python scripts/sweep.py impact --vary ks_membrane=5e5,1e6,2e6 --vary av_membrane=10,100 \\
        --set resolution=12 --workers 2 --out results/sweep_impact
    python scripts/sweep.py channel --vary velocity_um_s=100,400,1000 --scheduler tcp://host:8786

Each case's outputs go to <out>/<scene>_<hash>/, the list of cases to <out>/index.csv. The last
line printed is one JSON object: cases, done (with a result), no_result (ended not developed or
without its observable), failed (diverged, failed, stopped), index. Exit code 0 when every case has
a result, 3 when some ended without one but none failed, 1 when any failed.
"""

import argparse
import itertools
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tirbc.batch import SCENES, Case, parse_value, run_sweep  # noqa: E402


def _pair(text: str, option: str):
    name, sep, values = text.partition("=")
    if not sep or not name or not values:
        raise SystemExit(f"sweep: error: {option} {text!r}: expected name=value[,value...]")
    return name.replace("-", "_"), [parse_value(v) for v in values.split(",")]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", choices=SCENES)
    parser.add_argument("--vary", action="append", default=[], metavar="NAME=V1,V2",
                        help="a parameter and its values (repeat for a grid)")  # fmt: skip
    parser.add_argument("--set", action="append", default=[], metavar="NAME=V",
                        help="a parameter fixed for every case")  # fmt: skip
    parser.add_argument("--workers", type=int, default=1, help="cases at a time on this machine")
    parser.add_argument("--scheduler", help="address of a Dask distributed scheduler")
    parser.add_argument("--timeout", type=float, default=None, help="seconds per case")
    parser.add_argument("--out", default=None, help="sweep folder (default results/sweep_<scene>)")
    a = parser.parse_args(argv)
    fixed = {}
    for text in a.set:
        name, values = _pair(text, "--set")
        fixed[name] = values[0]
    grid = [_pair(text, "--vary") for text in a.vary]
    names = [n for n, _ in grid]
    cases = [
        Case(a.scene, {**fixed, **dict(zip(names, combo, strict=True))})
        for combo in itertools.product(*[v for _, v in grid])
    ]
    out = a.out or f"results/sweep_{a.scene}"
    try:
        results = run_sweep(
            cases, out, workers=a.workers, scheduler=a.scheduler, timeout_s=a.timeout
        )
    except ValueError as err:
        print(f"sweep: error: {err}", file=sys.stderr)
        return 2
    statuses = [r.get("status") for r in results]
    done = sum(s in ("settled", "max_steps") for s in statuses)
    no_result = sum(s in ("not_developed", "no_observable") for s in statuses)
    failed = len(results) - done - no_result
    print(json.dumps({"cases": len(results), "done": done, "no_result": no_result,
                      "failed": failed, "index": str(Path(out) / "index.csv")}))  # fmt: skip
    return 1 if failed else 3 if no_result else 0


if __name__ == "__main__":
    sys.exit(main())
