"""A progress line on stderr for long runs: a bar on a terminal, a line every tenth otherwise."""

from __future__ import annotations

import sys
import time


class Progress:
    """Reports ``step`` of ``total`` with a free-text status and the time left at this pace."""

    def __init__(self, total: int, enabled: bool = True, stream=None, min_interval_s: float = 0.5):
        self.total = max(int(total), 1)
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_interval_s = min_interval_s
        self.start = time.perf_counter()
        self._last = 0.0
        self._decile = -1

    def update(self, step: int, status: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        frac = min(step / self.total, 1.0)
        if self.tty:
            if now - self._last < self.min_interval_s and step < self.total:
                return
        else:
            decile = int(frac * 10)
            if decile == self._decile:
                return
            self._decile = decile
        self._last = now
        elapsed = now - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(frac * 24)
        line = (
            f"[{bar:<24}] {100 * frac:5.1f}%  step {step}/{self.total}  "
            f"{elapsed:6.1f} s, at most {eta:5.0f} s left  {status}"
        )
        if self.tty:
            self.stream.write("\r" + line[:160].ljust(160))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
