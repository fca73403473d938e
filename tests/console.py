"""What a run printed, read as a user reads it."""

import re

TAICHI_LOG = re.compile(r"^\[(?:[TDIWEC] \d\d/\d\d/\d\d \d|Taichi\] )")
"""A line of Taichi's own logger (``[W 12/22/26 12:42:22.867 3789] [file.cpp:fn@95] ...``) or its
banner. Taichi writes to the same console as the run, at start and at exit, and under a parallel
test session its exit warnings (a kernel cache locked by another process) may follow the run's
last line."""


def last_line(text: str) -> str:
    """The run's own last line of ``text``: the last one that is not Taichi's."""
    lines = [line for line in text.strip().splitlines() if not TAICHI_LOG.match(line)]
    return lines[-1] if lines else ""
