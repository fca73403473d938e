"""Taichi's CPU worker threads, each pinned to a CPU of its own (Linux).

Taichi runs a parallel loop on a pool of worker threads that sleep on one condition variable
between loops, and wakes them for each loop. Where the kernel places a woken thread on the CPU of
the thread that woke it (a virtual machine's guest that packs threads onto few virtual CPUs does,
docs/performance.md, "Few rows, one thread"), the workers share one CPU until the scheduler moves
one, and a loop of a few hundred microseconds runs on one core: at 256² the fluid step gained
nothing from a second thread. A worker pinned to a CPU of its own is woken there.

The pool is found among the threads that ``ti.init`` started: its workers are the ones asleep in
``futex`` on one address, as many as the pool has threads (Taichi 1.7 starts another pool, for
compiling, whose threads wait on an address of their own; of two such groups the later one is
the workers'). Where the threads cannot be read (another system, a restricted ``/proc``), nothing
is pinned.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

log = logging.getLogger(__name__)

PIN_ENV = "TIRBC_PIN_THREADS"
"""``0``: leave Taichi's worker threads where the system puts them."""
FUTEX_NUMBERS = ("202", "98")
"""The futex system call's number on x86-64 and on 64-bit ARM Linux, as
``/proc/<pid>/task/<tid>/syscall`` gives it."""
WAIT_S = 0.05
"""How long to wait for the workers to fall asleep after the start."""


def thread_ids() -> set[int]:
    """This process's threads (Linux thread ids); empty where ``/proc`` cannot be read."""
    try:
        return {int(t) for t in os.listdir("/proc/self/task")}
    except OSError:
        return set()


def _futex_address(tid: int) -> str | None:
    """The address thread ``tid`` sleeps on in ``futex``, or None (running, or another call)."""
    try:
        fields = Path(f"/proc/self/task/{tid}/syscall").read_text().split()
    except OSError:
        return None
    return fields[1] if len(fields) > 1 and fields[0] in FUTEX_NUMBERS else None


def worker_pool(started: set[int], threads: int) -> list[int]:
    """The thread ids of the pool of ``threads`` workers among the ``started`` threads, oldest
    first; empty if no such group is found within ``WAIT_S``."""
    deadline = time.monotonic() + WAIT_S
    while True:
        groups: dict[str, list[int]] = {}
        for tid in sorted(started):
            address = _futex_address(tid)
            if address is not None:
                groups.setdefault(address, []).append(tid)
        pools = [group for group in groups.values() if len(group) == threads]
        if pools:
            return max(pools, key=max)
        if time.monotonic() > deadline:
            return []
        time.sleep(0.002)


def pin_workers(started: set[int], threads: int) -> list[int]:
    """Pin the workers of Taichi's pool (``threads`` of them, among the ``started`` threads) one
    to a CPU, over the CPUs this process may use, in turn. Returns the workers pinned: none with
    fewer than two threads or CPUs, with fewer threads than CPUs (the default, a thread a core,
    has as many), with ``TIRBC_PIN_THREADS=0``, or where the pool is not found."""
    if os.environ.get(PIN_ENV, "1") == "0" or not hasattr(os, "sched_setaffinity"):
        return []
    cpus = sorted(os.sched_getaffinity(0))
    if threads < 2 or len(cpus) < 2:
        return []
    if threads < len(cpus):
        # pinned to the first CPUs, the pools of several such runs at once would share them
        # while the others idle: only a pool that covers every CPU this process may use is pinned
        return []
    pool = worker_pool(started, threads)
    if not pool:
        log.info("Taichi's %d worker threads not found: left unpinned", threads)
        return []
    for k, tid in enumerate(pool):
        try:
            os.sched_setaffinity(tid, {cpus[k % len(cpus)]})
        except OSError as error:  # the thread ended, or the system refuses
            log.info("could not pin thread %d: %s", tid, error)
            return pool[:k]
    return pool
