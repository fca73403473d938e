"""When a suspension run's phases end: a packed start's growth, the start-up left out of the
averages, the averaging windows and the stop of a run that does not settle. Times in seconds of
simulated time, lengths in channel widths of travel at the plasma's mean velocity U_0."""

from dataclasses import dataclass

DEVELOP_WIDTHS = {"rows": 10.0, "columns": 30.0}
"""Default start-up left out of the averages [channel widths of travel at U_0], by the start's
layout. Measured (8 cells, 20 µm): from rows, the layers and the viscosity reach their plateau
within 10 widths; columns across the channel jam, hold steady for 12 (H_T 0.2) to 25 (H_T 0.3)
widths, then break up into the same core as from rows within 10 more."""
GROWTH_WIDTHS = 5.0
"""A packed start's cells grow to full size over this many channel widths of travel at U_0,
before the start-up (``--develop``) begins: many times the time a cell takes to relax its shape
(its membrane viscosity over its shear modulus, about a millisecond), so that it grows at rest."""
STOP_WINDOWS = 6
"""Without ``--max-time-ms``, an unsettled run stops after its start-up (a packed start's growth
and ``--develop``) and this many ``--window``: three times the least a settled run takes."""


@dataclass(frozen=True)
class Schedule:
    """The phases of one run [s]: ``growth_s`` the packed start's growth (0 at full size),
    ``develop_s`` the end of the start-up (the growth included), ``window_s`` one averaging
    window, ``stop_s`` the stop of a run that has not settled."""

    growth_s: float
    develop_s: float
    window_s: float
    stop_s: float


def schedule(values: dict, layout: str | None, packed: bool) -> Schedule:
    """The phases of a run of the suspension ``values`` (its parameters) started in ``layout``
    ("rows" or "columns"; None: the one whose start-up is the longest), ``packed`` when its cells
    start shrunk (and grow)."""
    travel_s = values["width_um"] / values["velocity_um_s"]  # one channel width at U_0
    develop = values["develop"]
    if develop is None:
        develop = DEVELOP_WIDTHS[layout] if layout else max(DEVELOP_WIDTHS.values())
    growth_s = GROWTH_WIDTHS * travel_s if packed else 0.0
    develop_s = growth_s + develop * travel_s
    window_s = values["window"] * travel_s
    if values["max_time_ms"] is None:
        stop_s = develop_s + STOP_WINDOWS * window_s
    else:
        stop_s = values["max_time_ms"] * 1e-3
    return Schedule(growth_s, develop_s, window_s, stop_s)
