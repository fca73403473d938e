"""Bad input, as a hostile user gives it: every refusal exits 2 with one line naming the
parameter, before Taichi starts, and leaves an earlier run's results in the same --out untouched.

The corpus is generated from the scenes' parameter tables (every limit, type and choice of every
flag and TOML key) plus the cases found by hand; each case runs the scene's command line in this
process with Taichi's start replaced by a failure, so a case that gets as far as starting Taichi
fails loudly.
"""

import hashlib
import os
from pathlib import Path

import pytest

from tirbc.scenes import registry, runner
from tirbc.scenes.params import MAX_THREADS

SCENES = {name: registry.scene_class(name) for name in registry.names()}

EARLIER = {
    "summary.json": '{"status": "settled", "E_min": 0.95}\n',
    "series.csv": "step,time_s\n0,0.0\n",
    "config.json": "{}\n",
    "frames/frame_00000.png": "not really a png",
    "impact.gif": "GIF89a",
    "checkpoint.npz": "PK",
}
"""An earlier run's outputs, planted in --out before each case."""


def _bad_values(p):
    """(value, what the message must name) pairs a parameter refuses."""
    if p.type is bool:
        return []
    if p.choices:
        return [("no_such_choice", p.flag)]
    if p.type is str:
        return [("", p.flag)] if p.unit == "path" else []
    out = [("abc", p.flag), ("nan", p.flag), ("inf", p.flag)]
    if p.type is int:
        out.append(("1.5", p.flag))
    if p.low is not None:
        out.append((repr(p.low if p.low_open else p.low - 1), p.flag))
    if p.high is not None:
        out.append((repr(p.high if p.high_open else (p.high + 1) * 10), p.flag))
    return out


def _toml_value(p):
    """A TOML value of the wrong type for ``p``."""
    if p.type is bool:
        return '"yes please"'
    if p.type is str:
        return "5"
    return "true"


def corpus():
    cases = []
    for name, scene in SCENES.items():
        for p in scene.PARAMS:
            if p.name in ("out", "resume"):
                continue
            for value, named in _bad_values(p):
                cases.append((name, [f"{p.flag}={value}"], None, named))
            if p.name != "config":
                cases.append((name, [], f"{p.name} = {_toml_value(p)}\n", p.flag))
        cases += [
            (name, ["--out="], None, "--out"),
            (name, [], "out = 5\n", "--out"),
            (name, [], 'out = ""\n', "--out"),
            (name, ["--threads", str(10 * MAX_THREADS)], None, "--threads"),
            (name, ["--threads", "100000"], None, "--threads"),
            (name, ["--reso", "10"], None, "--reso"),
            (name, ["--no-such-flag"], None, "--no-such-flag"),
            (name, [], "no_such_key = 1\n", "no_such_key"),
            (name, [], "tau = [1.0\n", "--config"),
            (name, [], b"\xff\xfetau = 1.0\n", "--config"),
            (name, ["--config", "/no/such/file.toml"], None, "--config"),
            (name, ["--resume", "/no/such/checkpoint.npz"], None, "--resume"),
            (name, ["--frames", "0", "--gui"], None, "--gui"),
            (name, ["--frames", "0", "--vtk"], None, "--vtk"),
        ]
    cases += [
        ("channel", ["--max-time-ms", "1e-9"], None, "--max-time-ms"),
        ("channel", ["--width-um", "1e7"], None, "--width-um"),
        ("channel", ["--width-um", "8"], None, "--width-um"),
        ("detachment", ["--ramp", "1e9"], None, "--ramp"),
        ("detachment", ["--max-velocity", "1e-4"], None, "--max-velocity"),
        ("detachment", ["--gap-nm", "20", "--break-nm", "15"], None, "--break-nm"),
        ("detachment", ["--width-um", "1"], None, "--width-um"),
        ("detachment", ["--coupling", "drag"], None, "--coupling"),
        ("impact", ["--coupling", "drag"], None, "--coupling"),
        ("impact", ["--max-time-us", "1e-3"], None, "--max-time-us"),
        ("impact", ["--length", "1.0"], None, "--length"),
        ("impact", ["--launch-time", "5", "--gap-um", "0.5"], None, "--launch-time"),
        (
            "impact",
            ["--length", "49", "--headroom", "49", "--resolution", "199"],
            None,
            "--resolution",
        ),
        ("impact", ["--velocity-um-s", "1e9"], None, "--velocity-um-s"),
        ("impact", ["--ks-membrane", "1e30"], None, "--ks-membrane"),
        (
            "channel",
            ["--model", "membrane", "--cytosol", "--ks-cytosol", "1e30"],
            None,
            "--ks-cytosol",
        ),
        ("channel", ["--cytosol"], None, "--cytosol"),
        ("channel", ["--membrane-modulus", "-1"], None, "--membrane-modulus"),
        ("impact", ["--membrane-modulus", "3e-6"], None, "--membrane-modulus"),
        ("detachment", ["--ks-membrane", "1e30"], None, "--ks-membrane"),
        ("impact", ["--resolution", "0.5"], None, "--resolution"),
        ("channel", ["--resolution", "0.5"], None, "--resolution"),
        ("detachment", ["--gap-nm", "1e6", "--break-nm", "2e6"], None, "--gap-nm"),
        ("detachment", ["--bond-stiffness", "1e3"], None, "--bond-stiffness"),
        ("channel", ["--velocity-um-s", "1e9"], None, "--velocity-um-s"),
        ("detachment", ["--velocity-ref", "1e9"], None, "--velocity-ref"),
    ]
    return cases


CORPUS = corpus()


def test_the_corpus_is_large():
    assert len(CORPUS) >= 150


def _hashes(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != runner.OutputLock.NAME
    }


@pytest.mark.parametrize(
    "scene,argv,toml,named", CORPUS, ids=[f"{c[0]}-{i}" for i, c in enumerate(CORPUS)]
)
def test_bad_input_exits_2_in_one_line_before_taichi_and_keeps_earlier_results(
    scene, argv, toml, named, tmp_path, monkeypatch, capsys
):
    out = tmp_path / "run"
    before = _plant(out)
    args = list(argv)
    if toml is not None:
        config = tmp_path / "run.toml"
        config.write_bytes(toml if isinstance(toml, bytes) else toml.encode())
        args += ["--config", str(config)]
    if not any(a.startswith("--out") for a in args) and "out" not in str(toml):
        args += ["--out", str(out)]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    line = _refused(scene, args, monkeypatch, capsys)
    assert line.startswith(f"scenes/{scene}.py: error: ")
    assert named in line, line
    assert _hashes(out) == before


def _plant(out: Path) -> dict:
    for rel, text in EARLIER.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text(text)
    return _hashes(out)


def _refused(scene, args, monkeypatch, capsys) -> str:
    """Run ``scene`` in this process with ``args``; assert it exits 2 before Taichi starts, in
    one line; return the line."""

    def no_taichi(**kw):
        raise AssertionError("Taichi was started")

    monkeypatch.setattr(runner.runtime, "init", no_taichi)
    try:
        code = runner.main(SCENES[scene], args)
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_a_folder_held_by_a_live_run_is_refused(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    before = _plant(out)
    with runner.OutputLock(out):
        line = _refused("impact", ["--out", str(out)], monkeypatch, capsys)
    assert "--out" in line and "in use by a live run" in line and f"pid {os.getpid()}" in line
    assert _hashes(out) == before
    with runner.OutputLock(out):  # released when the holder let go
        pass


def test_an_unreachable_display_is_refused_and_nothing_is_deleted(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    before = _plant(out)
    free = next(n for n in range(90, 200) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    for env in ({"DISPLAY": f":{free}"}, {"WAYLAND_DISPLAY": "wayland-0"}):
        monkeypatch.delenv("DISPLAY", raising=False)
        for key, value in env.items():
            monkeypatch.setenv(key, value)
        line = _refused("impact", ["--gui", "--out", str(out)], monkeypatch, capsys)
        assert "--gui" in line
        assert _hashes(out) == before


def test_a_truncated_checkpoint_is_refused_naming_resume(tmp_path, monkeypatch, capsys):
    import numpy as np

    whole = tmp_path / "whole.npz"
    np.savez(whole, format=np.array(2), meta=np.frombuffer(b'{"numbers": {}}', np.uint8),
             big=np.arange(10000.0))  # fmt: skip
    data = whole.read_bytes()
    for k, cut in enumerate((len(data) // 2, 100, 0)):
        path = tmp_path / f"cut{k}.npz"
        path.write_bytes(data[:cut])
        line = _refused("impact", ["--resume", str(path), "--out", str(tmp_path / "o")],
                        monkeypatch, capsys)  # fmt: skip
        assert "--resume" in line and "cannot read" in line


class _Payload:
    """Unpickling this creates a file: what a crafted checkpoint could carry."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def test_a_checkpoint_carrying_a_pickle_is_refused_and_never_unpickled(
    tmp_path, monkeypatch, capsys
):
    import pickle

    import numpy as np

    from tirbc.checkpoint import FORMAT

    proof = tmp_path / "payload_ran"
    blob = pickle.dumps({"numbers": {}, "extra": _Payload(proof)})
    crafted = {
        # the metadata as pickled bytes (what format 1 held), under this format's number
        "meta_pickle.npz": {"format": np.array(FORMAT), "meta": np.frombuffer(blob, np.uint8)},
        # an object array, which only pickle can read
        "object_array.npz": {
            "format": np.array(FORMAT),
            "meta": np.frombuffer(b'{"numbers": {}, "extra": {}}', np.uint8),
            "fluid/f": np.array([_Payload(proof)], dtype=object),
        },
        # the old format, whose metadata was pickled
        "format1.npz": {"format": np.array(1), "meta": np.frombuffer(blob, np.uint8)},
    }
    for name, arrays in crafted.items():
        path = tmp_path / name
        np.savez(path, **arrays)
        line = _refused("impact", ["--resume", str(path), "--out", str(tmp_path / "o")],
                        monkeypatch, capsys)  # fmt: skip
        assert "--resume" in line, line
        assert not proof.exists(), name
