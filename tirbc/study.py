"""Choosing settings from measured runs, and reading trends along a sweep (pure Python).

A study row is a dict with ``error`` (relative error against the reference, or None when the run
gave no value), ``wall_s``, ``node_updates``, ``params`` (the settings that differ from the
defaults) and ``reference`` (true for the reference run itself). ``scripts/study.py`` makes them;
``scripts/reproduce.py`` and ``scripts/scene_trends.py`` read trends of scene observables.
"""

import math

WORK_AXES = ("resolution", "reynolds", "tau")
"""The settings that trade accuracy for work: nodes per diameter, the model Reynolds number, tau."""


def pareto(rows: list[dict]) -> list[dict]:
    """The rows no other row beats in both error and wall time."""
    ok = sorted(
        (r for r in rows if r["error"] is not None), key=lambda r: (r["wall_s"], r["error"])
    )
    front, best = [], math.inf
    for r in ok:
        if r["error"] < best:
            front.append(r)
            best = r["error"]
    return front


def cost(row: dict) -> tuple:
    """Node updates first (the work, which repeats exactly), wall time second (two runs share
    the two cores, so it carries their noise)."""
    return (row["node_updates"] or math.inf, row["wall_s"] or math.inf)


def choose(rows: list[dict], target: float) -> dict | None:
    """The cheapest row (:func:`cost`) within ``target`` of the reference, the reference itself
    left out; None when none is."""
    within = [
        r
        for r in rows
        if r["error"] is not None and r["error"] <= target and not r.get("reference")
    ]
    return min(within, key=cost) if within else None


def combined_candidate(rows: list[dict], target: float, defaults: dict, axes=WORK_AXES) -> dict:
    """Per work axis, the cheapest value within half the target (the default where none is)."""
    settings = dict(defaults)
    for axis in axes:
        mine = [
            r for r in rows
            if r["error"] is not None and not r.get("reference")
            and set(k for k, v in r["params"].items() if defaults.get(k) != v) <= {axis}
            and r["error"] <= 0.5 * target
        ]  # fmt: skip
        if mine:
            settings[axis] = min(mine, key=cost)["params"][axis]
    return settings


def trend(values) -> str | None:
    """'towards 1', 'away from 1' or 'mixed': how |v - 1| moves along the sweep (None when a
    value is missing)."""
    if None in values:
        return None
    steps = [abs(b - 1) - abs(a - 1) for a, b in zip(values, values[1:], strict=False)]
    if all(d < 0 for d in steps):
        return "towards 1"
    return "away from 1" if all(d > 0 for d in steps) else "mixed"


def towards_one(values) -> bool:
    """True when every step of the sweep brings |v - 1| down (:func:`trend`)."""
    return trend(values) == "towards 1"


def increasing(values) -> bool:
    """Strictly increasing along the sweep (False when a value is missing)."""
    if None in values:
        return False
    return all(b > a for a, b in zip(values, values[1:], strict=False))


def grows(values, tolerance) -> bool:
    """Never falls by more than ``tolerance`` (relative) from one value to the next, and ends
    higher than it starts by more than that."""
    if None in values:
        return False
    steps_ok = all(b > a * (1 - tolerance) for a, b in zip(values, values[1:], strict=False))
    return steps_ok and values[-1] > values[0] * (1 + tolerance)
