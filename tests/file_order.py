"""The order in which the test files run: the longest first.

Under ``pytest -n N --dist loadfile`` each worker runs whole files and takes the next file from
one queue when it finishes one. pytest-xdist orders that queue by the number of tests in a file,
so the files that hold a single long test (a sweep of scene runs) come last and one worker runs
them alone while the others have nothing left. Here the queue is the collection order, sorted by
each file's measured time, longest first (the longest-processing-time rule): the workers then
finish close together.

The times are ``tests/file_seconds.json``: seconds per file, as one worker of a
``pytest -n 2 --dist loadfile`` run spent on it (set-up, call and tear-down of its tests), written
by running the suite with ``--record-file-seconds tests/file_seconds.json``. A file not in it
counts ``SECONDS_PER_TEST`` for each of its tests. The order changes when a test runs, never what
it checks.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections import defaultdict
from pathlib import Path

TIMES = Path(__file__).resolve().parent / "file_seconds.json"
SECONDS_PER_TEST = 0.5
"""A file with no recorded time: about what the everyday tier's tests take each."""


def file_of(nodeid: str) -> str:
    """The test file of a pytest node id, as the times key it (``tests/test_x.py``)."""
    return nodeid.split("::", 1)[0]


def load_times(path: Path = TIMES) -> dict[str, float]:
    """Recorded seconds per file; empty when there is no record."""
    try:
        return {str(k): float(v) for k, v in json.loads(path.read_text()).items()}
    except FileNotFoundError:
        return {}


def longest_first(items: list, times: dict[str, float]) -> list:
    """``items`` (pytest items) grouped by file, the files by recorded time, longest first;
    within a file, the collection's order. Files of equal time keep the collection's order."""
    groups: dict[str, list] = defaultdict(list)
    for item in items:
        groups[file_of(item.nodeid)].append(item)

    def seconds(name: str) -> float:
        return times.get(name, SECONDS_PER_TEST * len(groups[name]))

    order = sorted(groups, key=lambda name: -seconds(name))
    return [item for name in order for item in groups[name]]


class Recorder:
    """A pytest plugin that adds up each file's seconds and writes them at the end of the run
    (whole: a temporary file renamed over the target)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.seconds: dict[str, float] = defaultdict(float)

    def pytest_runtest_logreport(self, report) -> None:
        self.seconds[file_of(report.nodeid)] += report.duration

    def pytest_sessionfinish(self) -> None:
        record = {k: round(v, 1) for k, v in sorted(self.seconds.items())}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as out:
            json.dump(record, out, indent=1)
            out.write("\n")
        os.replace(tmp, self.path)
