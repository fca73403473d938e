"""A run's output folder while it runs: the lock that keeps a second run out of it, and the log
file of the run's warnings and errors."""

import logging
import os
import sys
from pathlib import Path

from tirbc.scenes.params import SceneInputError


class OutputLock:
    """An exclusive lock on an output folder for the life of a run (``.tirbc.lock`` in it, held
    with ``flock``, so a run that dies releases it). Taken at construction; a folder a live run
    holds is refused (SceneInputError naming --out)."""

    NAME = ".tirbc.lock"

    def __init__(self, out: Path):
        import fcntl

        path = Path(out) / self.NAME
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(self._fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            raise SceneInputError(
                f"--out={str(out)!r}: in use by a live run (pid {holder}); wait for it or choose "
                "another --out"
            ) from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, str(os.getpid()).encode(), 0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        os.close(self._fd)  # closing releases the flock
        return False


RUN_LOG = "run.log"
"""The run's log in its output folder: warnings, errors and the traceback of whatever broke."""


class RunLog:
    """Copies tirbc's log records (INFO and above) into the run folder's ``run.log`` for the life
    of the run."""

    def __init__(self, path: Path):
        self.handler = logging.FileHandler(path, mode="a", encoding="utf-8", delay=True)
        self.handler.setLevel(logging.INFO)
        self.handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
        )
        self.logger = logging.getLogger("tirbc")

    def __enter__(self):
        self.level = self.logger.level
        # with no handler of its own, Python prints warnings on stderr; keep that once ours is in
        self.console = None
        if not self.logger.hasHandlers():
            self.console = logging.StreamHandler(sys.stderr)
            self.console.setLevel(logging.WARNING)
            self.logger.addHandler(self.console)
        if self.logger.getEffectiveLevel() > logging.INFO:
            self.logger.setLevel(logging.INFO)
        self.logger.addHandler(self.handler)
        return self

    def __exit__(self, *exc):
        if self.console is not None:
            self.logger.removeHandler(self.console)
        self.logger.removeHandler(self.handler)
        self.logger.setLevel(self.level)
        self.handler.close()
        return False
