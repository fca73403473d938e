"""The order of the test files (tests/file_order.py): longest first, and the record it reads."""

import json
from types import SimpleNamespace

from file_order import Recorder, longest_first


def items(*nodeids):
    return [SimpleNamespace(nodeid=n) for n in nodeids]


def test_files_run_longest_first_and_keep_their_own_order():
    collected = items("a.py::x", "a.py::y", "b.py::x", "c.py::x", "c.py::y", "c.py::z")
    times = {"a.py": 1.0, "b.py": 30.0}  # c.py unrecorded: 0.5 s a test
    order = [i.nodeid for i in longest_first(collected, times)]
    assert order == ["b.py::x", "c.py::x", "c.py::y", "c.py::z", "a.py::x", "a.py::y"]


def test_the_recorder_adds_up_each_files_phases_and_writes_them_whole(tmp_path):
    path = tmp_path / "times" / "file_seconds.json"
    recorder = Recorder(path)
    for nodeid, seconds in [("a.py::x", 1.0), ("a.py::x", 0.5), ("b.py::y", 2.0)]:
        recorder.pytest_runtest_logreport(SimpleNamespace(nodeid=nodeid, duration=seconds))
    recorder.pytest_sessionfinish()
    assert json.loads(path.read_text()) == {"a.py": 1.5, "b.py": 2.0}
    assert [p.name for p in path.parent.iterdir()] == ["file_seconds.json"]
