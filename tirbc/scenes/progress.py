"""The progress bar of long runs, on stderr, drawn by tqdm.

The first stretch of a run compiles the kernels (or loads them from the cache), so its pace says
nothing about the rest: the bar says "compiling" until that stretch is done, and its rate and
time left count only the steps after it.
"""

from __future__ import annotations

import sys

from tqdm import tqdm


class Progress:
    """Reports ``step`` of ``total`` with a free-text status and the time left at this pace.

    ``total`` is the number of steps the run is expected to take (a scene's estimate, below its
    step limit); a run that goes on past it moves the total along with the step."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total = max(int(total), 1)
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.bar = None

    def update(self, step: int, status: str = "") -> None:
        if not self.enabled:
            return
        if self.bar is None:
            # the first stretch is done: the pace is measured from here on
            self.bar = tqdm(
                total=self.total, initial=step, file=self.stream, unit="step", dynamic_ncols=True,
                mininterval=0.5, smoothing=0.1, leave=True,
            )  # fmt: skip
            self.bar.set_postfix_str(f"{status}  (first stretch, with compilation, done)")
            return
        if step > self.bar.total:
            self.bar.total = step
        self.bar.update(max(0, step - self.bar.n))
        self.bar.set_postfix_str(status, refresh=False)

    def close(self, finished: bool = False) -> None:
        """Close the bar; ``finished``: the run ended where it was meant to (settled, say,
        before the estimate), so the bar shows it complete."""
        if self.bar is not None:
            if finished and self.bar.n < self.bar.total:
                self.bar.total = self.bar.n
                self.bar.refresh()
            self.bar.close()
