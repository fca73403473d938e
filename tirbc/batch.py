"""Headless sweeps over scene parameters: each case is one scene run (``scenes/<scene>.py`` in a
subprocess, no frames) in its own folder, run by a local pool of workers or by a Dask
distributed cluster.

A case's folder is named by a hash of its scene and parameters, and holds the scene's usual
outputs plus ``case.json``. A case whose ``summary.json`` says it finished (settled or at its step
limit) is skipped, so an interrupted sweep run again resumes where it stopped. ``index.csv`` in
the sweep folder lists every case with its status and chosen results, rewritten whole after each
case. On a cluster, the workers must see the same file system as the client.

    from tirbc.batch import Case, run_sweep
    cases = [Case("impact", {"ks_membrane": ks}) for ks in (5e5, 1e6, 2e6)]
    results = run_sweep(cases, "results/sweep", workers=2)              # this machine
    results = run_sweep(cases, "results/sweep", scheduler="tcp://host:8786")  # a Dask cluster
"""

import hashlib
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from tirbc.io_utils import atomic_write_text, ensure_writable_dir
from tirbc.scenes.params import SceneInputError
from tirbc.scenes.registry import names, scene_class

ROOT = Path(__file__).resolve().parents[1]
SCENES = names()
FINISHED = ("settled", "max_steps", "not_developed", "no_observable")
"""Statuses of a case that ran to its end (not run again): "not_developed" and "no_observable"
ended without a result, which a rerun would not change. A case that failed, diverged or was
stopped is run again."""


@dataclass(frozen=True)
class Case:
    """One scene run.

    Attributes:
        scene: a scene of :mod:`tirbc.scenes.registry`.
        params: parameter name (as in the scene's ``--help``, with ``_`` or ``-``) -> value.
    """

    scene: str
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.scene not in SCENES:
            raise ValueError(f"scene={self.scene!r}: must be one of {', '.join(SCENES)}")
        for name in ("out", "config", "gui", "vtk"):
            if name in self.normalised():
                raise ValueError(f"params[{name!r}]: set by the sweep, not by a case")

    def normalised(self) -> dict:
        return {k.replace("-", "_"): v for k, v in sorted(self.params.items())}

    @property
    def key(self) -> str:
        """12 hex digits naming the case: a hash of its scene and every parameter the run would
        take, the scene's defaults filled in for those the case leaves out, so that a case run
        before a default changed is not taken for the same case now. The values are those of the
        scene's spec (converted to each parameter's type: ``tau=1`` and ``tau=1.0`` are one
        case); a case the spec refuses is keyed by its values as given (its run then fails with
        the spec's message)."""
        resolved = {**scene_defaults(self.scene), **self.normalised()}
        try:
            resolved = scene_class(self.scene).Spec.of(resolved).as_dict()
        except (SceneInputError, TypeError):
            pass
        text = json.dumps([self.scene, resolved], sort_keys=True, default=str)
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    def arguments(self) -> list[str]:
        args = []
        for name, value in self.normalised().items():
            flag = "--" + name.replace("_", "-")
            if isinstance(value, bool):
                args.append(flag if value else "--no-" + flag[2:])
            else:
                args += [flag, str(value)]
        return args


def scene_defaults(scene: str) -> dict:
    """The default value of every parameter of ``scene`` (its class's ``PARAMS``)."""
    return {p.name: p.default for p in scene_class(scene).PARAMS}


def parse_value(text: str):
    """A command-line value: int, float, true/false, or the text itself."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def case_dir(root, case: Case) -> Path:
    return Path(root) / f"{case.scene}_{case.key}"


def read_summary(root, case: Case) -> dict | None:
    path = case_dir(root, case) / "summary.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def is_done(root, case: Case) -> bool:
    summary = read_summary(root, case)
    return summary is not None and summary.get("status") in FINISHED


def run_case(root, case: Case, timeout_s: float | None = None) -> dict:
    """Run one case (blocking) and return its summary with ``case``, ``key`` and ``exit_code``
    added. A run that fails returns what it wrote, or a summary saying why it wrote nothing.
    A relative ``root`` is taken from the caller's working directory (the scene runs in the
    project's)."""
    out = case_dir(Path(root).resolve(), case)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        out / "case.json", json.dumps({"scene": case.scene, "params": case.params}, indent=2)
    )
    cmd = [sys.executable, str(ROOT / "scenes" / f"{case.scene}.py"), "--out", str(out)]
    cmd += ["--frames", "0", "--quiet", *case.arguments()]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    started = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=timeout_s
        )
        code, stderr = proc.returncode, proc.stderr
    except subprocess.TimeoutExpired:
        code, stderr = -1, f"timed out after {timeout_s} s"
    summary = read_summary(out.parent, case) or {
        "status": "failed",
        "message": stderr.strip()[-500:],
    }
    summary.update(
        case=case.params,
        scene=case.scene,
        key=case.key,
        exit_code=code,
        wall_s=time.perf_counter() - started,
    )
    if code != 0 and not summary.get("message"):
        summary["message"] = stderr.strip()[-500:]
    return summary


def _write_index(root: Path, rows: dict) -> None:
    keys = ["key", "scene", "status", "exit_code", "wall_s", "case"]
    extra = sorted(
        {k for r in rows.values() for k, v in r.items() if k not in keys and _scalar(v)}
        - {"message", "time_s", "wall_time_s", "steps"}
    )
    lines = [",".join(keys + extra)]
    for key in sorted(rows):
        r = rows[key]
        cells = [str(r.get("key", "")), r.get("scene", ""), str(r.get("status", ""))]
        cells += [str(r.get("exit_code", "")), f"{r.get('wall_s', 0):.1f}"]
        cells += [json.dumps(r.get("case", {}), sort_keys=True).replace(",", ";")]
        cells += [str(r.get(k, "")) for k in extra]
        lines.append(",".join(cells))
    atomic_write_text(root / "index.csv", "\n".join(lines) + "\n")


def _scalar(v) -> bool:
    return isinstance(v, int | float | str | bool) or v is None


def run_sweep(
    cases,
    root,
    workers: int = 1,
    scheduler=None,
    timeout_s: float | None = None,
    progress: bool = True,
) -> list[dict]:
    """Run every case not yet done, ``workers`` at a time on this machine, or on the Dask
    cluster at ``scheduler`` (an address such as "tcp://host:8786", or a
    ``distributed.Client``); returns the summaries of all cases, finished earlier or now, in
    the order given.

    Raises:
        ValueError: an unwritable ``root``, workers < 1, or a case given twice.
    """
    cases = list(cases)
    root = ensure_writable_dir(root)
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers={workers!r}: must be an integer >= 1")
    keys = [c.key for c in cases]
    if len(set(keys)) != len(keys):
        raise ValueError("cases: the same case is given twice")
    rows = {c.key: read_summary(root, c) for c in cases if is_done(root, c)}
    for c in cases:
        if c.key in rows:
            rows[c.key].update(case=c.params, scene=c.scene, key=c.key)
    pending = [c for c in cases if c.key not in rows]
    total, done = len(cases), len(rows)

    def report(summary):
        nonlocal done
        done += 1
        rows[summary["key"]] = summary
        _write_index(root, rows)
        if progress:
            print(
                f"[{done}/{total}] {summary['scene']} {summary['key']}: {summary.get('status')} "
                f"({summary['wall_s']:.0f} s)",
                file=sys.stderr,
                flush=True,
            )

    if progress and total - len(pending):
        print(f"{total - len(pending)} of {total} cases already done", file=sys.stderr)
    if pending and scheduler is None:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(run_case, str(root), c, timeout_s) for c in pending]
            for future in as_completed(futures):
                report(future.result())
    elif pending:
        from distributed import Client
        from distributed import as_completed as dask_completed

        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            futures = [
                client.submit(run_case, str(root), c, timeout_s, pure=False) for c in pending
            ]
            for future in dask_completed(futures):
                report(future.result())
        finally:
            if client is not scheduler:
                client.close()
    _write_index(root, rows)
    return [rows[c.key] for c in cases]
