"""The convergence study's arithmetic (tirbc/convergence.py): Richardson extrapolation on values
of known order, the cases a study runs, the report, and the numerical error a summary gains only
at the settings a study ran at."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from tirbc.convergence import (
    STUDIES,
    TABLE,
    Observable,
    cases,
    entries,
    numerical_error,
    read_table,
    relative_change,
    report,
    richardson,
    solve_order,
    table_entry,
    with_entry,
)
from tirbc.scenes import registry
from tirbc.scenes.params import RUN_CONTROLS, build_parser, resolve


@pytest.mark.parametrize("order", [1.0, 1.5, 2.0, 3.0])
@pytest.mark.parametrize("resolutions", [(12, 18, 24), (20, 30, 40), (10, 20, 40)])
def test_richardson_recovers_the_limit_and_order_of_an_exact_power_law(order, resolutions):
    f0, c = 0.87, -2.3
    values = [f0 + c * (1.0 / n) ** order for n in resolutions]
    r = richardson(resolutions, values)
    # bisection to 1e-13 in p; the limit then to about 1e-12 of the values
    assert r["order"] == pytest.approx(order, abs=1e-9)
    assert r["extrapolated"] == pytest.approx(f0, rel=1e-10)
    assert r["basis"] == "richardson"
    assert r["default_error"] == pytest.approx(abs(values[0] - f0) / f0, rel=1e-8)


def test_an_oscillating_series_claims_no_order_and_bounds_the_error_by_its_spread():
    r = richardson((20, 30, 40), [42.14, 43.94, 42.86])  # u_p,max measured at 20 / 31 / 40 nodes
    assert r["order"] is None and r["extrapolated"] is None
    assert r["basis"] == "spread"
    assert r["default_error"] == pytest.approx((43.94 - 42.14) / 43.94)


def test_an_order_outside_the_accepted_range_is_not_claimed():
    # f_1 - f_2 much larger than f_0 - f_1: p would be below 0.5
    assert solve_order([1 / 10, 1 / 15, 1 / 20], [1.0, 1.01, 1.5]) is None
    assert richardson((10, 15, 20), [1.0, 1.01, 1.5])["basis"] == "spread"


def test_a_missing_value_leaves_every_key_none():
    r = richardson((12, 18, 24), [1.0, None, 1.1])
    assert all(v is None for v in r.values())


def test_resolutions_must_increase():
    with pytest.raises(ValueError, match="resolutions"):
        richardson((24, 18, 12), [1.0, 1.1, 1.2])


def test_the_cases_vary_one_setting_at_a_time_from_the_base():
    study = STUDIES["channel"]
    base = {"resolution": 20.0, "tau": 1.0, "reynolds": 0.2, "velocity_um_s": 750.0}
    runs = cases(study, base)
    assert list(runs) == [
        "resolution 20",
        "resolution 30",
        "resolution 40",
        "tau 1.5",
        "reynolds 0.05",
    ]
    for label, params in runs.items():
        changed = {k for k in base if params[k] != base[k]}
        assert len(changed) == (0 if label == "resolution 20" else 1)
        assert params["velocity_um_s"] == 750.0


def test_the_cases_at_seeds_are_each_case_at_every_seed_in_order():
    study = STUDIES["suspension"]
    base = {"resolution": 12.0, "tau": 1.0, "reynolds": 0.5}
    runs = cases(study, base, seeds=[1, 2])
    plain = cases(study, base)
    assert list(runs) == [f"{label} seed {s}" for label in plain for s in (1, 2)]
    for label, params in plain.items():
        for s in (1, 2):
            assert runs[f"{label} seed {s}"] == {**params, "seed": s}


def _suspension_summaries(values: dict, seeds) -> dict:
    """label -> summary for the suspension's cases: ``values[label][i]`` at ``seeds[i]``."""
    return {
        f"{label} seed {s}": {"status": "settled", "relative_apparent_viscosity": v}
        for label, per_seed in values.items()
        for s, v in zip(seeds, per_seed, strict=True)
    }


def test_a_study_over_seeds_extrapolates_the_means_and_reports_their_scatter():
    study = STUDIES["suspension"]
    base = {"resolution": 12.0, "tau": 1.0, "reynolds": 0.5}
    seeds = [1, 2, 3]
    # an exact second-order series plus a scatter of mean zero at every case
    noise = [-0.02, 0.005, 0.015]
    exact = {12: 1.05 - 3.0 / 144, 18: 1.05 - 3.0 / 324, 24: 1.05 - 3.0 / 576}
    values = {f"resolution {n:g}": [f + e for e in noise] for n, f in exact.items()}
    values["tau 1.5"] = [1.1 + e for e in noise]
    values["reynolds 0.125"] = [1.0, 1.0, None]  # a seed that gave no result
    r = report(study, base, _suspension_summaries(values, seeds), seeds)
    o = r["observables"]["relative_apparent_viscosity"]
    assert o["values"]["12"] == pytest.approx(exact[12], rel=1e-14)
    assert o["order"] == pytest.approx(2.0, abs=1e-8)
    assert o["extrapolated"] == pytest.approx(1.05, rel=1e-10)
    assert o["seed_values"]["resolution 12"] == pytest.approx(values["resolution 12"])
    sd = (sum(e * e for e in noise) / 2) ** 0.5  # the noise has mean zero
    assert o["standard_errors"]["resolution 12"] == pytest.approx(sd / 3**0.5, rel=1e-9)
    assert o["run_scatter"] == pytest.approx(sd / exact[12], rel=1e-9)
    assert o["statistical_error"] == pytest.approx(sd / 3**0.5 / exact[12], rel=1e-9)
    assert o["tau"]["change"] == pytest.approx(1.1 / exact[12] - 1.0, rel=1e-12)
    assert o["reynolds"]["0.125"] is None and o["reynolds"]["change"] is None
    assert r["seeds"] == seeds and len(r["runs"]) == 15
    assert r["runs"]["tau 1.5 seed 2"]["seed"] == 2
    # the table keeps the scatter and applies to a run at any of the study's seeds
    physics = {"resolution": 12.0, "tau": 1.0, "reynolds": 0.5, "seed": 1}
    entry = table_entry(r, physics, "cmd")
    assert "seed" not in entry["applies_to"] and entry["seeds"] == seeds
    assert entry["errors"]["relative_apparent_viscosity"]["run_scatter"] == o["run_scatter"]
    for seed, found in ((1, True), (3, True), (4, False)):
        got = numerical_error_at({**physics, "seed": seed}, entry)
        assert bool(got) == found
        if found:
            assert got["numerical_error"]["seeds_studied"] == seeds


def test_the_detachment_is_studied_over_sub_node_offsets_and_applies_at_them():
    """The detachment's starts are the cell's shifts against the lattice, not seeds: the cases
    carry ``offset_nodes``, and the recorded study applies to a run at a studied shift only."""
    study = STUDIES["detachment"]
    assert study.scatter == "offset_nodes"
    base = {"resolution": 20.0, "tau": 1.0, "reynolds": 0.2}
    offsets = [0.0, 0.5]
    runs = cases(study, base, seeds=offsets)
    plain = cases(study, base)
    assert list(runs) == [f"{label} offset_nodes {x:g}" for label in plain for x in offsets]
    assert runs["tau 1.5 offset_nodes 0.5"] == {**plain["tau 1.5"], "offset_nodes": 0.5}
    exact = {20: 42.0 + 2e3 / 400, 30: 42.0 + 2e3 / 900, 40: 42.0 + 2e3 / 1600}
    summaries = {}
    for label in plain:
        n = float(label.split()[1]) if label.startswith("resolution") else 20.0
        for x, e in zip(offsets, (-1.0, 1.0), strict=True):
            summaries[f"{label} offset_nodes {x:g}"] = {
                "status": "settled",
                "u_p_max_um_s": exact[round(n)] + e,
                "u_last_break_um_s": 50.0 + e,
            }
    r = report(study, base, summaries, offsets)
    o = r["observables"]["u_p_max_um_s"]
    assert o["order"] == pytest.approx(2.0, abs=1e-8)
    assert o["extrapolated"] == pytest.approx(42.0, rel=1e-12)
    assert o["run_scatter"] == pytest.approx(2**0.5 / exact[20], rel=1e-12)
    assert r["scatter_parameter"] == "offset_nodes"
    assert r["runs"]["resolution 30 offset_nodes 0.5"]["offset_nodes"] == 0.5
    physics = {**base, "offset_nodes": 0.0}
    entry = table_entry(r, physics, "cmd")
    assert "offset_nodes" not in entry["applies_to"]
    assert entry["scatter_parameter"] == "offset_nodes"
    table = {"detachment": entry}
    for x, found in ((0.0, True), (0.5, True), (0.25, False)):
        got = numerical_error_at_table("detachment", {**physics, "offset_nodes": x}, table)
        assert bool(got) == found
        if found:
            assert got["numerical_error"]["scatter_parameter"] == "offset_nodes"


def test_other_factors_give_the_resolutions_they_name():
    study = replace(STUDIES["detachment"], resolution_factors=(1.0, 2.0, 3.0))
    runs = cases(study, {"resolution": 20.0, "tau": 1.0, "reynolds": 0.2})
    assert [k for k in runs if k.startswith("resolution")] == [
        "resolution 20",
        "resolution 40",
        "resolution 60",
    ]
    assert runs["resolution 60"]["resolution"] == 60.0


def test_factors_may_be_fractions_and_name_whole_resolutions():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / "convergence.py"
    spec = importlib.util.spec_from_file_location("convergence_script", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    factors = script._factors("1, 7/6, 4/3")
    study = replace(STUDIES["detachment"], resolution_factors=factors)
    runs = cases(study, {"resolution": 60.0, "tau": 1.0, "reynolds": 0.2})
    assert [runs[k]["resolution"] for k in runs if k.startswith("resolution")] == [60, 70, 80]


def numerical_error_at(physics: dict, entry: dict) -> dict:
    return numerical_error_at_table("suspension", physics, {"suspension": entry})


@pytest.mark.parametrize(
    "args, message",
    [
        (["impact", "--seeds", "1,2"], "study does not vary seed"),
        (["detachment", "--seeds", "1,2"], "study does not vary seed"),
        (["suspension", "--offsets", "0,0.5"], "study does not vary offset_nodes"),
        (["detachment", "--offsets", "0.5"], "two or more distinct shifts in [0, 1)"),
        (["detachment", "--offsets", "0,1"], "two or more distinct shifts in [0, 1)"),
        (["detachment", "--offsets", "0,x"], "expected numbers"),
        (["detachment", "--offsets", "0,0.5", "--set", "offset_nodes=0.25"], "give the values"),
        (["detachment", "--offsets", "0,0.5", "--seeds", "1,2"], "give one of them"),
        (["channel", "--factors", "1,2"], "give three increasing factors"),
        (["channel", "--factors", "1.5,2,3"], "give three increasing factors"),
        (["channel", "--factors", "1,3,2"], "give three increasing factors"),
        (["channel", "--factors", "1,x,3"], "expected numbers"),
        (["channel", "--factors", "1,2/0,3"], "expected numbers"),
        (["suspension", "--seeds", "1"], "two or more distinct seeds"),
        (["suspension", "--seeds", "1,x"], "expected integers"),
        (["suspension", "--seeds", "1,2", "--set", "seed=3"], "give the values in --seeds"),
    ],
)
def test_bad_seeds_are_refused_before_any_run(tmp_path, args, message):
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "scripts" / "convergence.py"
    cmd = [sys.executable, str(script), *args, "--out", str(tmp_path / "study")]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode != 0 and message in proc.stderr
    assert not (tmp_path / "study" / "runs").exists()


def test_the_impact_of_the_realistic_cell_is_studied_by_its_shape():
    study = STUDIES["impact"]
    assert study.for_model("seed") is study and study.for_model(None) is study
    shape = study.for_model("red-cell")
    assert [o.name for o in shape.observables] == ["H_min_over_H0 - 1", "L_max_over_D0 - 1"]
    assert shape.other_tau == study.other_tau and shape.scene == "impact"


def _summary(value, status="settled"):
    return {"status": status, "E_min": value, "E_max": 2.0 - value, "key": "k", "steps": 1}


def test_the_report_measures_e_min_from_one_and_the_tau_and_reynolds_changes():
    study = STUDIES["impact"]
    base = {"resolution": 12.0, "tau": 1.5, "reynolds": 0.2}
    loss = {12: 8e-4, 18: 6e-4, 24: 5.2e-4}
    summaries = {f"resolution {n}": _summary(1.0 - x) for n, x in loss.items()}
    summaries["tau 1"] = _summary(1.0 - 4e-3)
    summaries["reynolds 0.05"] = _summary(1.0 - 9e-4, status="diverged")
    r = report(study, base, summaries)
    e_min = r["observables"]["E_min - 1"]
    assert e_min["values"]["12"] == pytest.approx(-8e-4)
    assert e_min["tau"]["change"] == pytest.approx((-4e-3 + 8e-4) / 8e-4)
    assert e_min["reynolds"]["0.05"] is None  # a diverged run has no value
    assert e_min["reynolds"]["change"] is None
    assert r["runs"]["reynolds 0.05"]["status"] == "diverged"


def test_observable_value_needs_a_finished_run():
    obs = Observable("E_min", 1.0)
    assert obs.value({"status": "not_developed", "E_min": 0.9}) is None
    assert obs.value({"status": "max_steps", "E_min": 0.9}) == pytest.approx(-0.1)
    assert obs.value({"status": "settled", "E_min": float("nan")}) is None
    assert relative_change(2.0, 2.5) == pytest.approx(0.25)


def test_a_summary_gains_the_error_only_at_the_settings_studied(tmp_path):
    study = STUDIES["channel"]
    base = {"resolution": 20.0, "tau": 1.0, "reynolds": 0.2}
    di = {20: 0.868, 30: 0.863, 40: 0.861}
    summaries = {
        f"resolution {n}": {"status": "settled", "deformation_index": v} for n, v in di.items()
    }
    result = report(study, base, summaries)
    physics = {"resolution": 20.0, "tau": 1.0, "reynolds": 0.2, "model": "red-cell"}
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"channel": table_entry(result, physics, "cmd")}))
    got = numerical_error("channel", dict(physics), table)["numerical_error"]
    expected = result["observables"]["deformation_index"]["default_error"]
    assert got["observables"]["deformation_index"]["relative"] == expected
    assert got["resolution"] == 20.0 and got["resolutions_studied"] == [20.0, 30.0, 40.0]
    assert numerical_error("channel", {**physics, "resolution": 30.0}, table) == {}
    assert numerical_error("impact", physics, table) == {}
    assert numerical_error("channel", physics, tmp_path / "absent.json") == {}
    # a parameter added after the study: the same model at its default, another one not
    defaults = {"film": 0.0, "resolution": 12.0}
    at_default = {**physics, "film": 0.0}
    assert numerical_error("channel", at_default, table, defaults=defaults)["numerical_error"]
    assert numerical_error("channel", {**physics, "film": 1.0}, table, defaults=defaults) == {}
    assert numerical_error("channel", at_default, table) == {}  # no defaults: not known to match


def test_a_scene_studied_at_two_settings_reports_the_study_of_each_run():
    study = STUDIES["impact"]
    base = {"resolution": 12.0, "tau": 1.5, "reynolds": 0.2}
    seed_model = {
        f"resolution {n}": _summary(1.0 - x) for n, x in {12: 8e-4, 18: 6e-4, 24: 5e-4}.items()
    }
    first = table_entry(report(study, base, seed_model), {**base, "model": "seed"}, "cmd seed")
    shape = study.for_model("red-cell")
    flat = {
        f"resolution {n}": {"status": "settled", "H_min_over_H0": h, "L_max_over_D0": 1.05}
        for n, h in {12: 0.90, 18: 0.95, 24: 0.91}.items()
    }
    second = table_entry(report(shape, base, flat), {**base, "model": "red-cell"}, "cmd cell")
    table = with_entry(with_entry({}, "impact", first), "impact", second)
    assert [e["command"] for e in entries(table, "impact")] == ["cmd seed", "cmd cell"]
    again = with_entry(table, "impact", {**second, "command": "cmd cell again"})
    assert [e["command"] for e in entries(again, "impact")] == ["cmd seed", "cmd cell again"]
    assert with_entry({}, "impact", first)["impact"] == first  # one study: one entry, no list
    found = numerical_error_at_table("impact", {**base, "model": "red-cell"}, table)
    assert found["numerical_error"]["measured_by"] == "cmd cell"
    assert "H_min_over_H0 - 1" in found["numerical_error"]["observables"]
    found = numerical_error_at_table("impact", {**base, "model": "seed"}, table)
    assert found["numerical_error"]["measured_by"] == "cmd seed"
    assert numerical_error_at_table("impact", {**base, "model": "network"}, table) == {}


def test_of_two_studies_at_a_runs_settings_the_one_recorded_last_is_reported():
    one_seed = {"applies_to": {"resolution": 12.0, "seed": 1}, "command": "one seed"}
    three = {"applies_to": {"resolution": 12.0}, "seeds": [1, 2, 3], "command": "three seeds"}
    for entry in (one_seed, three):
        entry.update(resolution=12.0, resolutions=[12.0, 18.0, 24.0], errors={})
    run = {"resolution": 12.0, "seed": 1}
    table = with_entry(with_entry({}, "suspension", one_seed), "suspension", three)
    found = numerical_error_at_table("suspension", run, table)["numerical_error"]
    assert found["measured_by"] == "three seeds"
    table = with_entry(with_entry({}, "suspension", three), "suspension", one_seed)
    found = numerical_error_at_table("suspension", run, table)["numerical_error"]
    assert found["measured_by"] == "one seed"


def numerical_error_at_table(scene: str, physics: dict, table: dict) -> dict:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "table.json"
        path.write_text(json.dumps(table))
        return numerical_error(scene, physics, path)


@pytest.mark.parametrize("name", sorted(read_table(TABLE)))
def test_each_scene_at_its_defaults_is_what_its_recorded_study_ran(name):
    """The shipped table holds each studied scene's default settings, parameters added since
    the study at their defaults: a default run reports its error."""
    scene = registry.scene_class(name)
    args = build_parser(name, "", scene.PARAMS).parse_args([])
    values = resolve(scene.PARAMS, args, scene.Spec)
    values, _ = scene.preflight(values, scene.plan(values))  # as a run resolves them
    physics = values.physics()
    defaults = {p.name: p.default for p in scene.PARAMS}
    assert numerical_error(name, physics, TABLE, defaults=defaults), name


@pytest.mark.parametrize("name", sorted(read_table(TABLE)))
def test_each_recorded_study_names_every_parameter_its_scene_has(name):
    """A study that leaves a parameter out is taken to have run at its default, so a later
    change of that default would hand the study to settings it never ran (the channel's
    --reference-travel was 0 when its studies at 20 nodes ran, and is 1 now): the shipped
    table names each parameter, or holds it as the study's scatter over starts."""
    scene = registry.scene_class(name)
    wanted = {p.name for p in scene.PARAMS} - set(RUN_CONTROLS)
    for entry in entries(read_table(TABLE), name):
        named = set(entry["applies_to"])
        if "seeds" in entry:
            named.add(entry.get("scatter_parameter", "seed"))
        assert sorted(wanted - named) == [], (name, entry["command"])


class _Series:
    rows = [{"step": 0}]
    columns = ("step",)


class _Scene:
    NAME = "channel"
    OBSERVABLES = ("deformation_index",)
    PARAMS = ()

    def summary(self, series):
        return {"deformation_index": 0.59}

    def undeveloped(self, series):
        return None


@pytest.mark.parametrize(
    "status, attached", [("settled", True), ("max_steps", True), ("diverged", False)]
)
def test_the_run_loop_attaches_the_error_to_a_result_at_the_studied_settings(
    tmp_path, monkeypatch, status, attached
):
    from tirbc.convergence import TABLE_VARIABLE
    from tirbc.scenes.runner import _results

    physics = {"resolution": 20.0, "tau": 1.0}
    entry = {"resolution": 20.0, "resolutions": [20.0, 30.0, 40.0], "errors": {"x": 1}}
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"channel": {**entry, "applies_to": physics, "command": "c"}}))
    monkeypatch.setenv(TABLE_VARIABLE, str(table))
    _, _, result = _results(_Scene(), _Series(), status, [], physics)
    assert ("numerical_error" in result) == attached
    _, _, other = _results(_Scene(), _Series(), status, [], {**physics, "tau": 1.5})
    assert "numerical_error" not in other


def test_the_script_runs_every_case_and_ends_with_one_json_line(tmp_path):
    """The whole path (cases, sweep, report, chart, last line, exit code) on runs the impact
    refuses at once (a step limit shorter than its approach), so that it costs seconds."""
    import os
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "scripts" / "convergence.py"
    table = tmp_path / "table.json"
    env = {**os.environ, "TIRBC_NUMERICAL_ERROR_TABLE": str(table)}
    args = [sys.executable, str(script), "impact", "--resolution", "8", "--set", "max_time_us=300"]
    args += ["--out", str(tmp_path / "study"), "--workers", "2", "--record"]
    proc = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600)
    assert proc.returncode == 1, proc.stderr[-2000:]
    last = json.loads(proc.stdout.strip().splitlines()[-1])
    assert list(last["runs"]) == [
        "resolution 8", "resolution 12", "resolution 16", "tau 1", "reynolds 0.05"
    ]  # fmt: skip
    assert all(
        r["status"] == "failed" and "max-time-us" in r["message"] for r in last["runs"].values()
    )
    for o in last["observables"].values():
        assert set(o) >= {"values", "extrapolated", "order", "default_error"}
        assert o["default_error"] is None
    assert (tmp_path / "study" / "convergence.json").exists()
    assert (tmp_path / "study" / "convergence.png").exists()
    assert "not recorded" in proc.stderr and not table.exists()


def test_the_last_line_names_the_lattice_error_of_an_observable_that_has_one():
    from tirbc.scenes.runner import _lattice_error

    errors = {"E_min - 1": {"relative": 0.66}, "deformation_index": {"relative": 0.027}}
    assert _lattice_error("E_min", errors) == " (lattice error 66% of E_min - 1)"
    assert _lattice_error("deformation_index", errors) == " (lattice error 2.7%)"
    assert _lattice_error("E_max", errors) == ""
    assert _lattice_error("H_min_over_H0", {"H_min_over_H0 - 1": {"relative": 1.026}}) == (
        " (lattice error 103% of H_min_over_H0 - 1)"
    )
    seeds = {"relative_apparent_viscosity": {"relative": 0.0083, "run_scatter": 0.0069}}
    assert _lattice_error("relative_apparent_viscosity", seeds) == (
        " (lattice error 0.83%, one run's scatter over seeds 0.69%)"
    )
    offsets = {"u_p_max_um_s": {"relative": 0.062, "run_scatter": 0.04}}
    assert _lattice_error("u_p_max_um_s", offsets, "offset_nodes") == (
        " (lattice error 6.2%, one run's scatter over the cell's sub-node placements 4%)"
    )


def test_the_last_line_adds_the_studied_observables_the_scene_does_not_name():
    from tirbc.scenes.runner import _studied_keys

    errors = {"H_min_over_H0 - 1": {"relative": 1.0}, "L_max_over_D0 - 1": {"relative": 0.6}}
    summary = {"E_min": 0.9998, "E_max": 1.0003, "H_min_over_H0": 0.90, "L_max_over_D0": 1.05}
    assert _studied_keys(_Impact, summary, errors) == (
        "E_min", "E_max", "H_min_over_H0", "L_max_over_D0"
    )  # fmt: skip
    assert _studied_keys(_Impact, {"E_min": 0.95}, errors) == ("E_min", "E_max")
    assert _studied_keys(_Impact, summary, {"E_min - 1": {"relative": 0.66}}) == ("E_min", "E_max")


class _Impact:
    OBSERVABLES = ("E_min", "E_max")
