"""The study's bookkeeping (tirbc.study): the Pareto front, the choice within a target, the
combined candidate, and the trends along a sweep."""

import pytest

from tirbc import study

BASE = {"reynolds": 0.2, "tau": 1.0, "precision": "f64", "resolution": 12.0}
"""A base the rows vary about (scripts/study.py uses the scenes' former defaults)."""


def row(setting, error, wall, updates, reference=False, **params):
    return {
        "setting": setting,
        "error": error,
        "wall_s": wall,
        "node_updates": updates,
        "reference": reference,
        "params": {**BASE, **params},
    }


ROWS = [
    row("defaults", 0.10, 10.0, 1e6),
    row("resolution=8.0", 0.30, 4.0, 4e5, resolution=8.0),
    row("tau=1.5", 0.04, 6.0, 5e5, tau=1.5),
    row("reynolds=0.4", 0.08, 3.0, 6e5, reynolds=0.4),
    row("precision=f32", 0.02, 12.0, 1e6, precision="f32"),
    row("reference", 0.0, 90.0, 1e8, reference=True, resolution=20.0),
]


def test_the_pareto_front_keeps_only_rows_no_other_beats_in_both():
    front = [r["setting"] for r in study.pareto(ROWS)]
    # by wall time: reynolds=0.4 (3 s) first; resolution=8.0 (4 s) is slower and worse
    assert front == ["reynolds=0.4", "tau=1.5", "precision=f32", "reference"]


def test_the_choice_is_the_least_work_within_the_target_and_never_the_reference():
    assert study.choose(ROWS, 0.05)["setting"] == "tau=1.5"  # 5e5 updates beats f32's 1e6
    assert study.choose(ROWS, 0.09)["setting"] == "tau=1.5"
    assert study.choose(ROWS, 0.01) is None  # only the reference is that close


def test_the_combined_candidate_takes_each_work_axis_within_half_the_target():
    settings = study.combined_candidate(ROWS, 0.2, BASE)
    # tau=1.5 (0.04) and reynolds=0.4 (0.08) are within 0.1; resolution=8 (0.3) is not;
    # precision is not a work axis
    assert settings == {**BASE, "tau": 1.5, "reynolds": 0.4}


@pytest.mark.parametrize(
    "values, towards, growing",
    [((1.03, 1.02, 1.01), True, False), ((0.99, 0.995, 0.999), True, True),
     ((1.0, 1.2, 1.5), False, True), ((1.0, None), False, False)],
)  # fmt: skip
def test_the_trend_helpers(values, towards, growing):
    assert study.towards_one(values) is towards
    assert study.increasing(values) is growing
    assert study.grows(values, 0.001) is growing
