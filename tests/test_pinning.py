"""Taichi's CPU worker threads pinned one to a CPU (tirbc.pinning): found among the threads that
Taichi starts, pinned only where the pool covers every CPU the process may use."""

import json
import os
import subprocess
import sys

import pytest

from tirbc import pinning

REPORT = """
import json, os
from tirbc import runtime
info = runtime.init("cpu", "f32", threads={threads})
print(json.dumps({{"pinned": info.pinned,
                  "cpus": [sorted(os.sched_getaffinity(t)) for t in runtime._pinned]}}))
"""


def started_with(threads, **env):
    """What a new process reports after runtime.init with ``threads``: the workers pinned and
    each one's CPUs."""
    environment = {**os.environ, **env}
    environment.pop("TIRBC_THREADS", None)
    out = subprocess.run(
        [sys.executable, "-c", REPORT.format(threads=threads)],
        capture_output=True, text=True, env=environment, timeout=120, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def usable_cpus():
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1


@pytest.mark.skipif(usable_cpus() < 2, reason="pinning needs two CPUs or more")
def test_a_pool_of_a_thread_a_cpu_is_pinned_one_worker_to_each_cpu():
    cpus = usable_cpus()
    report = started_with(cpus)
    assert report["pinned"] == cpus
    assert sorted(c for one in report["cpus"] for c in one) == sorted(os.sched_getaffinity(0))


@pytest.mark.skipif(usable_cpus() < 2, reason="pinning needs two CPUs or more")
def test_one_thread_fewer_threads_than_cpus_or_the_switch_off_leave_the_threads_alone():
    assert started_with(1)["pinned"] == 0
    assert started_with(usable_cpus(), TIRBC_PIN_THREADS="0")["pinned"] == 0
    if usable_cpus() > 2:
        assert started_with(2)["pinned"] == 0


def test_the_pool_is_the_latest_group_asleep_on_one_address_with_as_many_threads(monkeypatch):
    waits = {11: "0xa", 12: "0xa", 13: "0xb", 14: "0xb", 15: None, 16: "0xc", 17: "0xc"}
    monkeypatch.setattr(pinning, "_futex_address", waits.get)
    assert pinning.worker_pool(set(waits), 2) == [16, 17]
    assert pinning.worker_pool(set(waits), 3) == []  # none: given up after WAIT_S
