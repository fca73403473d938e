"""Errors and reports of a fluid run that went wrong."""

from __future__ import annotations


class DivergenceError(RuntimeError):
    """The lattice state is broken: NaN or infinite populations, or a non-positive density.

    Attributes:
        step: the step at which the check found it.
        location: (x, y) of the first bad node (lattice indices).
        reason: what is wrong.
        hint: which parameters usually cause it.
    """

    def __init__(self, step: int, location: tuple[int, int], reason: str, hint: str = ""):
        self.step = step
        self.location = location
        self.reason = reason
        self.hint = hint
        message = f"the fluid diverged at step {step}, node {location}: {reason}"
        if hint:
            message += f" ({hint})"
        super().__init__(message)


def run_checked(target, steps: int, check_every: int, callback=None) -> None:
    """Advance ``target`` (anything with ``step(n)`` and ``check_health()``) by ``steps`` steps in
    chunks of ``check_every``, checking its health and calling ``callback(target)`` after each."""
    if check_every < 1:
        raise ValueError(f"check_every={check_every!r}: must be >= 1")
    done = 0
    while done < steps:
        n = min(check_every, steps - done)
        target.step(n)
        done += n
        target.check_health()
        if callback is not None:
            callback(target)
