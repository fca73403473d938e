"""A red cell through a stenosis: the channel narrowed by two half-way blocks on its walls, run
until the cell is a diameter past them. The drive is the straight channel's (--velocity-um-s).
A worked example of a scene, checked against no measurement: it keeps the channel's former cheap
defaults, 20 nodes per diameter and the cell's interior reference density taken at once."""

import numpy as np

from tirbc.fluid.boundaries import Interpolation, Obstacle
from tirbc.fluid.shapes import rectangle
from tirbc.scenes.base import CELL_DIAMETER_M
from tirbc.scenes.channel import Channel
from tirbc.scenes.params import SceneInputError, positive, with_defaults

UM = 1e-6


class Stenosis(Channel):
    """A red cell carried through a narrowing; reports its largest DI and its transit time."""

    NAME = TITLE = "stenosis"
    OBSERVABLES = ("deformation_index_max", "transit_time_ms")
    SUMMARY_UNITS = {**Channel.SUMMARY_UNITS, "deformation_index_max": "- (largest DI of a row)",
                     "transit_time_ms": "ms (centroid from the narrowing's start to its end)"}  # fmt: skip
    PARAMS = with_defaults(
        Channel.PARAMS, width_um=12.0, length=5.0, resolution=20.0, reference_travel=0.0
    ) + (
        positive("throat_um", 9.0, "µm", "the channel's width in the narrowing"),
        positive("throat_length_um", 6.0, "µm", "length of the narrowing along the flow"),
    )  # fmt: skip

    @classmethod
    def check(cls, v):
        super().check(v)
        throat, width = v["throat_um"], v["width_um"]
        if not throat < width:
            raise SceneInputError(f"--throat-um={throat}: must be below --width-um={width}")

    def obstacles(self, v, plan):
        dx, ny = plan.flow.units.dx_m, plan.ny
        self.throat_m = 0.55 * plan.nx * dx + np.array([-0.5, 0.5]) * v["throat_length_um"] * UM
        x0, x1 = self.throat_m / dx
        h = 0.5 * (v["width_um"] - v["throat_um"]) * UM / dx  # each block's height [nodes]
        return tuple(
            Obstacle(rectangle(x0, y0, x1, y1), Interpolation.HALFWAY, name)
            for name, y0, y1 in (("bottom", -2.0, h - 0.5), ("top", ny - 0.5 - h, ny + 1.0))
        )

    def settled(self, log):
        return log.rows[-1]["centroid_x_um"] * UM > self.throat_m[1] + CELL_DIAMETER_M

    def undeveloped(self, log):
        return None if self.settled(log) else "the cell had not passed the narrowing"

    def summary(self, log):
        x, t = log.column("centroid_x_um") * UM, log.column("time_s")
        crossed = x[-1] > self.throat_m[1]
        times = np.interp(self.throat_m, x, t) if crossed else None
        return {
            **super().summary(log),
            "deformation_index_max": float(log.column("deformation_index").max()),
            "transit_time_ms": float(times[1] - times[0]) * 1e3 if crossed else None,
        }
