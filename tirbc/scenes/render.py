"""Off-screen frames of a coupled run: flow field with a colour bar, walls, membrane outline,
particles and links, bonds, a scale bar in µm and the physical time. matplotlib's Agg canvas, no
display needed; the same image feeds the PNGs, the animations and the live window.

The artists are built once per run and updated per frame (a frame costs tens of milliseconds).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tirbc.lattice import vorticity

UM = 1e6
"""Metres to micrometres."""
AUTO_PERCENTILE = 99.5
"""Without a fixed colour scale, each frame's scale tops at this percentile of its field."""
BOND_COLOURS = "RdYlGn_r"
"""Colour map of an intact bond's stretch: green at rest, yellow half-way, red about to break."""


@dataclass(frozen=True)
class Scene2D:
    """What does not change during a run.

    Attributes:
        nx, ny: lattice size [nodes]; node (i, j) at (i dx, j dx).
        dx_m: node spacing [m].
        walls: which sides are walls ("bottom", "top", "left", "right"); drawn on the frame edge.
        solid: (nx, ny) bool, fixed obstacle nodes (drawn grey), or None.
        field: "speed" (|u| in µm/s) or "vorticity" (in 1/s).
        scale: colour-scale maximum (µm/s for speed, 1/s for vorticity); None: each frame's own
            (AUTO_PERCENTILE of the field's magnitude over the fluid).
        title: the scene's name, shown in the header.
        periodic_x: the domain repeats along x every nx dx; cells (whose coordinates keep
            growing as they travel) are drawn at their image inside it, and again across the
            edge they straddle.
    """

    nx: int
    ny: int
    dx_m: float
    walls: tuple[str, ...] = ()
    solid: np.ndarray | None = None
    field: str = "speed"
    scale: float | None = None
    title: str = ""
    periodic_x: bool = False


@dataclass
class FrameState:
    """One instant.

    Attributes:
        time_s: physical time [s].
        velocity_m_s: (nx, ny, 2) fluid velocity [m/s].
        covered: (nx, ny) bool, nodes inside cells.
        cells: per cell, a dict with ``membrane_m`` (n_m, 2), ``particles_m`` (n, 2) and
            ``links`` (m, 2) indices into ``particles_m``.
        bond_anchors_m: (k, 2) anchor points of bonds; ``bond_intact`` (k,) bool;
            ``bond_stretch`` (k,) stretch over the stretch that breaks the bond (0: at rest, 1:
            breaking), drawn as the colour of an intact bond (empty: one colour);
            ``bond_points_m`` (k, 2) the bonded membrane points, where intact bonds are drawn
            (empty: at the anchors; a bond of nanometres is invisible at a frame's scale).
        label: extra text for the header (the scene's observable now).
    """

    time_s: float
    velocity_m_s: np.ndarray
    covered: np.ndarray
    cells: list[dict]
    bond_anchors_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    bond_intact: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    bond_stretch: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_points_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    label: str = ""


def _round16(n: float) -> int:
    return int(16 * max(1, round(n / 16)))


def _time_text(t_s: float) -> str:
    if t_s < 1e-3:
        return f"t = {t_s * 1e6:8.2f} µs"
    return f"t = {t_s * 1e3:8.3f} ms"


class Renderer:
    """Draws :class:`FrameState` s of one :class:`Scene2D` into (H, W, 3) uint8 images; W and H
    are multiples of 16."""

    def __init__(self, scene: Scene2D, width_px: int = 800):
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure
        from matplotlib.patches import Polygon

        self.scene = scene
        self.width_px = width_px
        w = _round16(width_px)
        left, right, top, bottom = 12, 110, 34, 12
        aw = w - left - right
        ah = aw * scene.ny / scene.nx
        h = _round16(ah + top + bottom)
        ah = h - top - bottom
        self.size = (h, w)
        fig = Figure(figsize=(w / 100, h / 100), dpi=100)
        self.canvas = FigureCanvasAgg(fig)
        self.fig = fig
        # axes keep the domain's aspect inside the box; the box is sized for it
        ax = fig.add_axes((left / w, bottom / h, aw / w, ah / h))
        cax = fig.add_axes(((left + aw + 10) / w, bottom / h + 0.05 * ah / h, 12 / w, 0.9 * ah / h))
        dx = scene.dx_m * UM
        self.extent = (-0.5 * dx, (scene.nx - 0.5) * dx, -0.5 * dx, (scene.ny - 0.5) * dx)
        top = 1.0 if scene.scale is None else scene.scale
        if scene.field == "speed":
            cmap, vmin, vmax, label = "viridis", 0.0, top, "|u| [µm/s]"
        else:
            cmap, vmin, vmax, label = "RdBu_r", -top, top, "vorticity [1/s]"
        import matplotlib.pyplot as plt

        cm = plt.get_cmap(cmap).copy()
        cm.set_bad("#f2f2f2")
        blank = np.full((scene.ny, scene.nx), np.nan)
        self.image = ax.imshow(
            blank,
            origin="lower",
            extent=self.extent,
            cmap=cm,
            vmin=vmin,
            vmax=vmax,
            interpolation="bilinear",
            aspect="equal",
        )
        cb = fig.colorbar(self.image, cax=cax)
        cb.set_label(label, fontsize=8)
        cb.ax.tick_params(labelsize=7)
        ax.set_xlim(self.extent[0], self.extent[1])
        ax.set_ylim(self.extent[2], self.extent[3])
        ax.set_xticks([])
        ax.set_yticks([])
        self._draw_walls(ax, scene)
        self.links = LineCollection([], colors="#303030", linewidths=0.6, zorder=6)
        ax.add_collection(self.links)
        self.cell_patches: list = []
        self._polygon = Polygon
        self._add_markers(ax)
        self.header = fig.text(left / w, 1 - 8 / h, "", fontsize=9, va="top", family="monospace")
        self.ax = ax

    def _draw_walls(self, ax, scene: Scene2D) -> None:
        """The walls as thick grey lines along their sides, and the obstacles' nodes in grey."""
        x0, x1, y0, y1 = self.extent
        edges = {
            "bottom": ((x0, y0), (x1, y0)),
            "top": ((x0, y1), (x1, y1)),
            "left": ((x0, y0), (x0, y1)),
            "right": ((x1, y0), (x1, y1)),
        }
        for side in scene.walls:
            (a, b), (c, d) = edges[side]
            ax.plot([a, c], [b, d], color="#404040", lw=5, solid_capstyle="butt", zorder=5)
        if scene.solid is not None and scene.solid.any():
            solid = np.where(scene.solid.T, 1.0, np.nan)
            ax.imshow(
                solid, origin="lower", extent=self.extent, cmap="gray", vmin=0, vmax=2, zorder=2
            )

    def _add_markers(self, ax) -> None:
        """The particles' dots, the bonds' marks and their key, and a scale bar (empty until a
        frame fills them)."""
        from matplotlib import patheffects

        x0, x1, y0, y1 = self.extent
        self.membrane_dots = ax.scatter([], [], s=9, c="#b2182b", zorder=8)
        self.cytosol_dots = ax.scatter([], [], s=9, c="#2166ac", zorder=8)
        self.bonds_intact = ax.scatter(
            [], [], s=42, marker="v", c=[], cmap=BOND_COLOURS, vmin=0.0, vmax=1.0,
            edgecolors="black", linewidths=0.5, zorder=9, clip_on=False,
        )  # fmt: skip
        self.bonds_broken = ax.scatter(
            [], [], s=36, marker="x", c="#d9d9d9", zorder=9, clip_on=False
        )
        outline = [patheffects.withStroke(linewidth=2.5, foreground="black")]  # reads on any field
        self.bond_key = ax.text(
            x1 - 0.01 * (x1 - x0), y1 - 0.04 * (y1 - y0), "", color="white", fontsize=7,
            ha="right", va="top", zorder=10, path_effects=outline,
        )  # fmt: skip
        # scale bar: a round length near a fifth of the domain width
        width_um = x1 - x0
        bar = max(v for v in (0.5, 1, 2, 5, 10, 20, 50, 100) if v <= max(width_um / 5, 0.5))
        bx, by = x0 + 0.03 * width_um, y0 + 0.06 * (y1 - y0)
        ax.plot([bx, bx + bar], [by, by], color="white", lw=3, zorder=10, solid_capstyle="butt",
                path_effects=[patheffects.withStroke(linewidth=5, foreground="black")])  # fmt: skip
        ax.text(bx + bar / 2, by + 0.02 * (y1 - y0), f"{bar:g} µm", color="white", fontsize=8,
                ha="center", va="bottom", zorder=10, path_effects=outline)  # fmt: skip

    def _field(self, state: FrameState) -> np.ndarray:
        u = state.velocity_m_s
        if self.scene.field == "speed":
            f = np.linalg.norm(u, axis=-1) * UM
        else:
            f = vorticity(u, self.scene.dx_m)
        f = np.where(state.covered, np.nan, f)
        if self.scene.solid is not None:
            f = np.where(self.scene.solid, np.nan, f)
        return f.T

    def _images(self, cells):
        """(cell, shift in µm) pairs to draw: each cell moved into the periodic domain, plus
        its image across an edge it straddles."""
        if not self.scene.periodic_x:
            return [(c, np.zeros(2)) for c in cells]
        x0, x1 = self.extent[0], self.extent[1]
        period = x1 - x0
        out = []
        for cell in cells:
            ring = np.asarray(cell["membrane_m"]) * UM
            k = np.floor((ring[:, 0].mean() - x0) / period)
            base = np.array([-k * period, 0.0])
            out.append((cell, base))
            lo, hi = ring[:, 0].min() + base[0], ring[:, 0].max() + base[0]
            if lo < x0:
                out.append((cell, base + [period, 0.0]))
            if hi > x1:
                out.append((cell, base - [period, 0.0]))
        return out

    def render(self, state: FrameState) -> np.ndarray:
        """The frame as an (H, W, 3) uint8 array."""
        field = self._field(state)
        self.image.set_data(field)
        if self.scene.scale is None:
            magnitude = np.abs(field[np.isfinite(field)])
            top = float(np.percentile(magnitude, AUTO_PERCENTILE)) if magnitude.size else 0.0
            top = top if top > 0 else 1.0
            self.image.set_clim(0.0 if self.scene.field == "speed" else -top, top)
        for patch in self.cell_patches:
            patch.remove()
        self.cell_patches = []
        segments, membrane, cytosol = [], [], []
        for cell, shift in self._images(state.cells):
            pts = np.asarray(cell["particles_m"]) * UM + shift
            ring = np.asarray(cell["membrane_m"]) * UM + shift
            patch = self._polygon(
                ring, closed=True, facecolor="#f4a582", edgecolor="#67001f", lw=1.8, alpha=0.9,
                zorder=4,
            )  # fmt: skip
            self.ax.add_patch(patch)
            self.cell_patches.append(patch)
            links = np.asarray(cell["links"], dtype=int)
            segments.extend(np.stack([pts[links[:, 0]], pts[links[:, 1]]], axis=1))
            membrane.append(ring)
            cytosol.append(pts[len(ring) :])
        self.links.set_segments(segments)
        self.membrane_dots.set_offsets(np.vstack(membrane) if membrane else np.zeros((0, 2)))
        self.cytosol_dots.set_offsets(np.vstack(cytosol) if cytosol else np.zeros((0, 2)))
        anchors = np.asarray(state.bond_anchors_m, dtype=float).reshape(-1, 2) * UM
        intact = np.asarray(state.bond_intact, dtype=bool)
        points = np.asarray(state.bond_points_m, dtype=float).reshape(-1, 2) * UM
        self.bonds_intact.set_offsets((points if len(points) == len(anchors) else anchors)[intact])
        stretch = np.asarray(state.bond_stretch, dtype=float)
        if stretch.shape != intact.shape:
            stretch = np.zeros(intact.shape)
        self.bonds_intact.set_array(np.clip(stretch[intact], 0.0, 1.0))
        self.bonds_broken.set_offsets(anchors[~intact])
        if len(anchors):
            self.bond_key.set_text(
                f"bonds ▼ {intact.sum()} intact, coloured by stretch / breaking stretch "
                "(green 0, red 1); × broken"
            )
        title = f"{self.scene.title}   {_time_text(state.time_s)}"
        if state.label:
            title += f"   {state.label}"
        self.header.set_text(title)
        self.canvas.draw()
        rgba = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])
