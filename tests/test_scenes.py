"""The scenes as a user runs them: ``python scenes/<name>.py`` in a subprocess with tiny settings.

Each run must leave well-formed outputs (as many PNG frames as the summary says, all the same size,
a GIF with those frames, an MP4, a CSV with the scene's columns and one row per sample, a summary
and a config). Bad input must exit with code 2 and one message naming the parameter, before Taichi
starts, with no traceback.
"""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import imageio.v3 as iio
import numpy as np
import pytest
from console import last_line

from tirbc import checkpoint
from tirbc.scenes import registry
from tirbc.scenes.controls import CONTROL_COLUMNS

SLOW = pytest.mark.slow
"""The tests below that run a scene for long or several times are the slow tier; the smoke run of
every registered scene is in the everyday tier (and CI)."""

ROOT = Path(__file__).resolve().parents[1]

TINY = [
    "--resolution", "10", "--max-steps", "40", "--every", "20", "--sample-every", "10",
    "--image-width", "320", "--no-settle", "--quiet",
]  # fmt: skip
"""Ten nodes per cell diameter, 40 steps, a frame every 20 steps and a CSV row every 10."""

SCENES = registry.SCENES
"""Scene -> its registry entry: the options a tiny run needs (the channel and detachment widen
the channel so that ten nodes per diameter leave room between the cell and the walls), the
status it ends with and the summary keys it must report."""


def run_scene(name, *args, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, str(ROOT / "scenes" / f"{name}.py"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=env,
    )


@pytest.fixture(scope="module", params=sorted(SCENES))
def tiny_run(request, tmp_path_factory):
    name = request.param
    out = tmp_path_factory.mktemp(name)
    entry = SCENES[name]
    keys = entry.summary_keys
    result = run_scene(name, *TINY, *entry.smoke_options, "--out", str(out), "--vtk")
    return name, out, keys, result


def test_a_tiny_run_exits_cleanly(tiny_run):
    name, out, _, result = tiny_run
    assert result.returncode == SCENES[name].smoke_status[1], result.stderr[-3000:]
    assert "Traceback" not in result.stderr


def test_frames_gif_and_mp4_hold_the_same_frames(tiny_run):
    name, out, _, result = tiny_run
    summary = json.loads((out / "summary.json").read_text())
    pngs = sorted((out / "frames").glob("frame_*.png"))
    # a frame at step 0, 20 and 40
    assert summary["outputs"]["frames"] == len(pngs) == 3
    shapes = {iio.imread(p).shape for p in pngs}
    assert len(shapes) == 1
    h, w, c = shapes.pop()
    assert (w, c) == (320, 3) and h % 16 == 0 and h > 0
    gif = iio.imread(out / f"{name}.gif", index=None)
    assert gif.shape[0] == len(pngs)
    reader = imageio.get_reader(out / f"{name}.mp4", format="FFMPEG")
    try:
        movie = [frame for frame in reader]
    finally:
        reader.close()
    assert len(movie) == len(pngs)
    assert movie[0].shape[:2] == (h, w)


def test_csv_has_the_scene_columns_and_a_row_per_sample(tiny_run):
    name, out, _, result = tiny_run
    scene = registry.scene_class(name)
    with open(out / "series.csv") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0][: len(scene.COLUMNS)]) == scene.COLUMNS
    extra = rows[0][len(scene.COLUMNS) :]
    controls = list(CONTROL_COLUMNS)  # the live controls' values, last
    if name == "detachment":  # then a force column per bond, upstream first
        summary = json.loads((out / "summary.json").read_text())
        assert extra == [f"bond{k}_force_pn" for k in range(summary["bonds"])] + controls
    else:
        assert extra == controls
    assert [int(r[0]) for r in rows[1:]] == [0, 10, 20, 30, 40]


def test_summary_and_config_say_what_ran(tiny_run):
    name, out, keys, result = tiny_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == SCENES[name].smoke_status[0] and summary["steps"] == 40
    for key in keys:
        assert key in summary, key
    config = json.loads((out / "config.json").read_text())
    assert config["numerics"]["resolution"] == 10.0
    assert config["derived"]["dt_s"] > 0 and config["derived"]["reynolds_model"] > 0
    assert config["numerics"]["max_steps"] == 40 and config["parameters"]
    versions = config["versions"]
    import numpy
    import taichi

    assert versions["taichi"] == ".".join(map(str, taichi.__version__))
    assert versions["numpy"] == numpy.__version__
    commit = versions["git_commit"]
    assert commit == "unknown" or len(commit.removesuffix("+modified")) == 40, commit


def test_every_key_of_the_summary_has_its_unit(tiny_run):
    name, out, _, result = tiny_run
    summary = json.loads((out / "summary.json").read_text())
    units = summary["units"]
    assert sorted(units) == sorted(summary), set(summary) ^ set(units)
    assert all(isinstance(u, str) and u for u in units.values()), units


def test_a_run_without_a_result_prints_no_number_as_one(tiny_run):
    """The smoke runs end before their observables are results (40 steps): the console's last
    line says how the run ended, and gives no observable."""
    name, out, _, result = tiny_run
    status, code = SCENES[name].smoke_status
    assert code == 3
    last = result.stdout.strip().splitlines()[-1]
    assert last.startswith(f"{name}: {status} after 40 steps") and "no result" in last, last
    scene = registry.scene_class(name)
    assert not any(re.search(rf"{key}\s*[=:]?\s*[-+\d.]", last) for key in scene.OBSERVABLES), last


def test_vtk_files_are_readable(tiny_run):
    import xml.etree.ElementTree as ET

    meshio = pytest.importorskip("meshio")
    name, out, _, result = tiny_run
    fluid = sorted((out / "vtk").glob("fluid_*.vtu"))
    cells = sorted((out / "vtk").glob("cells_*.vtu"))
    assert len(fluid) == len(cells) == 3
    mesh = meshio.read(fluid[-1])
    assert mesh.point_data["velocity"].shape == (len(mesh.points), 3)
    cell_mesh = meshio.read(cells[-1])
    summary = json.loads((out / "summary.json").read_text())
    per_cell = 20 + (3 if summary["cytosol"] else 0)  # membrane (+ cytosol)
    n_cells = summary.get("cells", 1)
    assert len(cell_mesh.points) == n_cells * per_cell
    for field in ("pressure", "vorticity", "covered"):
        assert mesh.point_data[field].shape == (len(mesh.points),), field
        assert np.all(np.isfinite(mesh.point_data[field])), field
    cell_id = cell_mesh.point_data["cell_id"]
    assert cell_id.tolist() == np.repeat(np.arange(n_cells), per_cell).tolist()
    kinds = [block.type for block in cell_mesh.cells]
    assert kinds == ["line", "polygon"]  # every ring has 20 particles: one polygon block
    assert len(cell_mesh.cells[1].data) == n_cells
    strain = cell_mesh.cell_data["link_strain"]
    assert np.all(np.isfinite(strain[0])) and np.all(np.isnan(strain[1]))
    for kind, files in (("fluid", fluid), ("cells", cells)):
        entries = list(ET.parse(out / "vtk" / f"{kind}.pvd").getroot().iter("DataSet"))
        times = [float(d.get("timestep")) for d in entries]
        assert len(set(times)) == len(times) == len(files) and times == sorted(times)
        assert [d.get("file") for d in entries] == [p.name for p in files]


def test_vtk_files_keep_their_own_cadence_without_frames(tmp_path):
    """--vtk-every writes the VTK files at its own cadence, with no frames drawn: 40 steps
    every 15 are the files at steps 0, 15 and 30."""
    pytest.importorskip("meshio")
    args = [*TINY, "--frames", "0", "--vtk", "--vtk-every", "15", "--out", str(tmp_path)]
    result = run_scene("impact", *[a for a in args if a not in ("--every", "20")])
    assert result.returncode == SCENES["impact"].smoke_status[1], result.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["outputs"]["vtk_files"] == 3 and summary["outputs"]["frames"] == 0
    assert len(list((tmp_path / "vtk").glob("fluid_*.vtu"))) == 3
    steps = [int(row["step"]) for row in csv.DictReader(open(tmp_path / "series.csv"))]
    assert steps == [0, 10, 20, 30, 40]  # the rows keep theirs


@pytest.mark.parametrize(
    "name, args, flag",
    [
        ("impact", ["--ks-membrane", "-1"], "--ks-membrane"),
        ("impact", ["--tau", "0.5"], "--tau"),
        ("impact", ["--velocity-um-s", "fast"], "--velocity-um-s"),
        ("channel", ["--width-um", "7"], "--width-um"),
        ("detachment", ["--break-nm", "5"], "--break-nm"),
        ("channel", ["--out", "/proc/no-such-folder"], "--out"),
        ("impact", ["--frames", "0", "--vtk"], "--vtk"),
        ("impact", ["--vtk-every", "10"], "--vtk-every"),
        ("impact", ["--launch-time", "20"], "--launch-time"),
    ],
)
def test_bad_input_exits_2_with_one_message_naming_the_parameter(name, args, flag):
    result = run_scene(name, *args, "--quiet", timeout=120)
    assert result.returncode == 2, result.stderr
    assert flag in result.stderr
    assert "Traceback" not in result.stderr
    assert "Starting on arch" not in result.stdout + result.stderr  # refused before ti.init


def test_help_lists_every_parameter_with_its_unit():
    result = run_scene("detachment", "--help", timeout=120)
    assert result.returncode == 0
    from tirbc.scenes.detachment import Detachment

    text = " ".join(result.stdout.split())  # argparse wraps lines
    for p in Detachment.PARAMS:
        assert p.flag in text, p.flag
        if p.unit not in ("-", ""):
            assert f"[{p.unit}]" in text, (p.flag, p.unit)


def test_a_config_file_sets_parameters_and_the_command_line_overrides_it(tmp_path):
    from tirbc.scenes.impact import Impact
    from tirbc.scenes.params import build_parser, resolve

    toml = tmp_path / "run.toml"
    toml.write_text('velocity-um-s = 500.0\ntau = 0.8\nfield = "vorticity"\n')
    parser = build_parser("impact", "", Impact.PARAMS)
    values = resolve(Impact.PARAMS, parser.parse_args(["--config", str(toml), "--tau", "0.9"]))
    assert values["velocity_um_s"] == 500.0 and values["field"] == "vorticity"
    assert values["tau"] == 0.9
    bad = tmp_path / "bad.toml"
    bad.write_text("no_such_parameter = 1\n")
    result = run_scene("impact", "--config", str(bad), timeout=120)
    assert result.returncode == 2 and "no_such_parameter" in result.stderr


_IMPACT_RUNS = {}
"""(E_min, E_max, noise) of each (Ks, Av) run so far: the two sweeps share a cell."""


def _impact(tmp_path, ks, av):
    if (ks, av) in _IMPACT_RUNS:
        return _IMPACT_RUNS[ks, av]
    out = tmp_path / f"impact_{ks:g}_{av:g}"
    cell = ["--model", "seed", "--ks-membrane", str(ks), "--ks-cytosol", str(ks)]
    cell += ["--av-membrane", str(av), "--av-cytosol", str(av)]
    result = run_scene("impact", *cell, "--frames", "0", "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "settled"
    with open(out / "series.csv") as fh:
        area = [float(r["area_ratio"]) for r in csv.DictReader(fh)]
    tail = area[-max(10, len(area) // 10) :]
    mean = sum(tail) / len(tail)
    noise = (sum((a - mean) ** 2 for a in tail) / len(tail)) ** 0.5
    _IMPACT_RUNS[ks, av] = summary["E_min"], summary["E_max"], noise
    return _IMPACT_RUNS[ks, av]


@pytest.mark.slow
@pytest.mark.parametrize(
    "sweep",
    [
        [(5e5, 100.0), (1e6, 100.0), (2e6, 100.0)],  # the seed's Fig. 8: Ks at Av = 100
        [(5e5, 10.0), (5e5, 50.0), (5e5, 100.0)],  # the seed's Fig. 7: Av at Ks = 5e5
    ],
    ids=["Ks", "Av"],
)
def test_impact_E_max_moves_towards_1_as_the_cell_stiffens(tmp_path, sweep):
    """The seed's pure network (``--model seed``): each step of the sweep must bring E_max closer
    to 1 by more than twice the noise of E measured at the end of either run (the scatter of the area of the cell at rest on the wall,
    from cover and refill events: up to 7e-4 here).

    E_min is not checked: the resting shape has two branches (the dimple bowed up, or snapped
    through towards the wall; the network has no bending stiffness), and the Ks = 2e6 cell takes
    the second, so E_min is not monotone in Ks (docs/scenes.md)."""
    runs = [_impact(tmp_path, ks, av) for ks, av in sweep]
    for (_, max_a, noise_a), (_, max_b, noise_b) in zip(runs, runs[1:], strict=False):
        floor = 2 * max(noise_a, noise_b)
        assert (max_a - 1) - (max_b - 1) > floor, runs


@SLOW
def test_a_run_that_breaks_exits_1_and_keeps_what_it_wrote(tmp_path):
    """A cell 1e7 times too soft for its drive collapses soon after the launch; the run must stop
    with exit 1 and a message naming the step and a node, and leave its frames, animations, CSV
    and a summary that says it diverged."""
    out = tmp_path / "broken"
    result = run_scene(
        "impact", "--model", "seed", "--resolution", "10", "--force-scale", "1e-24", "--every", "50",
        "--checkpoint-every", "50", "--image-width", "320", "--quiet", "--out", str(out),
    )  # fmt: skip
    assert result.returncode == 1, result.stderr[-2000:]
    assert "step" in result.stderr and "node" in result.stderr
    assert "Traceback" not in result.stderr
    last = last_line(result.stderr)  # says it broke, and gives no E as a result
    assert last.startswith("impact: error: diverged after") and "no result" in last, last
    assert "E_min" not in last and "E_max" not in last, last
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged" and summary["steps"] > 0
    frames = sorted((out / "frames").glob("frame_*.png"))
    assert len(frames) == summary["outputs"]["frames"] > 1
    assert (out / "impact.gif").stat().st_size > 0 and (out / "impact.mp4").stat().st_size > 0
    with open(out / "series.csv") as fh:
        assert len(list(csv.reader(fh))) > 2
    assert summary["outputs"]["checkpoint"] == "checkpoint.npz"  # the last periodic one, listed
    assert checkpoint.read(out / "checkpoint.npz")
    report = summary["report"]
    assert report["step"] > 0 and len(report["location"]) == 2 and report["reason"]
    # the last state that passed the health check, before the failure, loadable and sound
    assert report["last_good_state"] == "last_good.npz"
    good = checkpoint.read(out / "last_good.npz")
    assert 0 < report["last_good_step"] < report["step"]
    buffers = good["fluid/f"]  # both population buffers, (2, nx, ny, 9)
    assert np.all(np.isfinite(buffers)) and np.all(buffers.sum(axis=-1) > 0)
    assert np.all(np.isfinite(good["cells/position"]))


RUPTURE = [
    "--resolution", "10", "--width-um", "12", "--ramp", "40", "--bond-stiffness", "3e-6",
    "--max-velocity", "200", "--image-width", "160", "--quiet",
]  # fmt: skip
"""A detachment whose first bond breaks near step 90: a ramp 160 times the default's (no longer
quasi-static, which does not matter here) and bonds 8 times softer."""


@SLOW
def test_how_often_the_detachment_writes_does_not_change_when_it_lets_go(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    first = run_scene(
        "detachment", *RUPTURE, "--frames", "0", "--sample-every", "1", "--out", str(a)
    )
    second = run_scene(
        "detachment", *RUPTURE, "--every", "3", "--sample-every", "50", "--out", str(b)
    )
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sa["first_rupture_step"] is not None and sa["first_rupture_step"] > 0
    assert sb["outputs"]["frames"] > 10 and sa["outputs"]["frames"] == 0
    for key in ("first_rupture_step", "last_rupture_step", "u_p_max_um_s", "u_last_break_um_s"):
        assert sa[key] == sb[key], key
    assert sa["steps"] == sb["steps"]
    # with a row every step, the first row with a bond gone is that of the step of the break
    # (the break is dated by the number of steps done before the one that found it)
    rows = list(csv.DictReader((a / "series.csv").open()))
    gone = next(r for r in rows if int(r["bonds_intact"]) < int(rows[0]["bonds_intact"]))
    assert int(gone["step"]) == sa["first_rupture_step"] + 1


def test_the_bond_laws_reach_the_bonds(tmp_path):
    """--bond-law membrane scales k_b with the membrane's Ks, kelvin-voigt adds the membrane's
    damper (c_b = k_b Av/Ks), --bond-break energy scales the breaking stretch as (k_ref/k_b)^½;
    read from each run's config.json (derived, in the scaled model) after a few steps. The values
    are of order 1e-9 to 1e-13: pytest.approx's absolute tolerance is turned off."""
    derived = {}
    for name, extra in (
        ("spring", []),
        (
            "kv",
            ["--bond-law", "kelvin-voigt", "--bond-break", "energy", "--integrator", "inertial"],
        ),
    ):
        out = tmp_path / name
        args = [*RUPTURE, "--ks-membrane", "1.74e6", "--max-steps", "20", "--frames", "0"]
        run = run_scene("detachment", *args, *extra, "--out", str(out))
        assert run.returncode != 2, run.stderr  # ends before its observable, not refused
        derived[name] = json.loads((out / "config.json").read_text())["derived"]
    spring, kv = derived["spring"], derived["kv"]
    ratio = 1.74e6 / 1.58e6  # the membrane's Ks over the reference (row "0")
    assert spring["bond_damping_model_n_s_m"] == 0.0
    assert spring["bond_breaking_stretch_nm"] == pytest.approx(10.0, rel=1e-12, abs=0)
    k = kv["bond_stiffness_model_n_m"]
    assert k == pytest.approx(spring["bond_stiffness_model_n_m"] * ratio, rel=1e-12, abs=0)
    assert kv["bond_damping_model_n_s_m"] == pytest.approx(k * 52.6 / 1.74e6, rel=1e-12, abs=0)
    assert kv["bond_breaking_stretch_nm"] == pytest.approx(10.0 / ratio**0.5, rel=1e-12, abs=0)
