"""Compare the results of two runs of a scene, key by key: did a change move a number?

    python scripts/compare_runs.py RUN_A RUN_B [--rel 1e-10]

RUN_A and RUN_B are output folders of a scene (each with its summary.json). Prints every number
that differs, with both values and the relative difference, then one JSON line: ``differs`` (keys
beyond ``--rel``), ``worst_rel`` and ``same_status``. Wall times, outputs and units are not results
and are left out. Exits 1 when a number differs beyond ``--rel`` or the statuses differ.
"""

import argparse
import json
import sys
from pathlib import Path

NOT_RESULTS = frozenset(
    ("wall_time_s", "stepping_s", "stepping_without_compile_s", "outputs", "units", "message")
)
"""summary.json keys that say how the run went on this machine, not what it computed."""


def relative(a: float, b: float) -> float:
    """|a - b| / max(|a|, |b|), 0 for two equal values."""
    return 0.0 if a == b else abs(a - b) / max(abs(a), abs(b))


def differences(a: dict, b: dict) -> list[tuple[str, object, object, float | None]]:
    """(key, value in a, value in b, relative difference or None for non-numbers) of every key of
    either summary whose values differ, :data:`NOT_RESULTS` left out."""
    out = []
    for key in sorted(set(a) | set(b)):
        if key in NOT_RESULTS:
            continue
        x, y = a.get(key), b.get(key)
        numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (x, y))
        if numbers and x != y:
            out.append((key, x, y, relative(float(x), float(y))))
        elif not numbers and x != y:
            out.append((key, x, y, None))
    return out


def read_summary(folder: str) -> dict:
    """The summary.json of the run in ``folder`` (ValueError when there is none to read)."""
    path = Path(folder) / "summary.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"{folder!r}: no readable summary.json ({err})") from None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_a", help="output folder of the first run")
    parser.add_argument("run_b", help="output folder of the second run")
    parser.add_argument("--rel", type=float, default=1e-10, help="relative tolerance [-]")
    args = parser.parse_args(argv)
    if not args.rel >= 0:
        parser.error(f"--rel={args.rel}: must be >= 0")
    try:
        a, b = read_summary(args.run_a), read_summary(args.run_b)
    except ValueError as err:
        parser.error(str(err))
    diffs = differences(a, b)
    beyond = [d[0] for d in diffs if d[3] is None or d[3] > args.rel]
    for key, x, y, rel in diffs:
        print(f"{key}: {x!r} -> {y!r}" + ("" if rel is None else f" (relative {rel:.3g})"))
    worst = max((d[3] for d in diffs if d[3] is not None), default=0.0)
    same_status = a.get("status") == b.get("status")
    print(json.dumps({"differs": beyond, "worst_rel": worst, "same_status": same_status}))
    return 0 if same_status and not beyond else 1


if __name__ == "__main__":
    sys.exit(main())
