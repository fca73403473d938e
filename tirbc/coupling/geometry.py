"""Polygon geometry for the moving boundary, as Taichi functions (lattice units).

A membrane polygon is a run of ``count`` vertices ``poly[start] .. poly[start + count - 1]`` of a
vector field, counter-clockwise, closed implicitly (segment k joins vertex k and k + 1 mod count).
"""

import taichi as ti

NO_SEGMENT = -1


@ti.func
def following(k, count):
    """k + 1 mod count, for 0 <= k < count, without an integer division (a division by a
    run-time count costs tens of cycles, and these loops run it for every edge)."""
    n = k + 1
    if n == count:
        n = 0
    return n


@ti.func
def inside_polygon(px, py, poly: ti.template(), start, count):
    """True if (px, py) is inside the polygon (crossing number; points on an edge may go either
    way, consistently for the same edge)."""
    inside = False
    for k in range(count):
        a = poly[start + k]
        b = poly[start + following(k, count)]
        if (a[1] > py) != (b[1] > py):
            x_cross = a[0] + (py - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            if px < x_cross:
                inside = not inside
    return inside


@ti.func
def segment_hit(px, py, dx, dy, a, b):
    """Whether the segment p + s d, 0 <= s <= 1, crosses the edge a-b, and where: (hit, s, t),
    t the fraction along the edge. Edges whose bounding box misses the segment's are rejected
    first (most edges are far from a link one lattice step long)."""
    hit = False
    s, t = 2.0, 0.0
    qx, qy = px + dx, py + dy
    x_lo, x_hi = (px, qx) if dx >= 0.0 else (qx, px)
    y_lo, y_hi = (py, qy) if dy >= 0.0 else (qy, py)
    # the boxes overlap, by plain comparisons: ti.min and ti.max of floats carry a test for
    # NaN each (the coordinates here are finite: a cell gone to NaN is not classified)
    if (
        (a[0] >= x_lo or b[0] >= x_lo)
        and (a[0] <= x_hi or b[0] <= x_hi)
        and (a[1] >= y_lo or b[1] >= y_lo)
        and (a[1] <= y_hi or b[1] <= y_hi)
    ):
        ex, ey = b[0] - a[0], b[1] - a[1]
        det = dx * ey - dy * ex
        if det != 0.0:
            wx, wy = a[0] - px, a[1] - py
            s = (wx * ey - wy * ex) / det
            t = (wx * dy - wy * dx) / det
            hit = s >= 0.0 and s <= 1.0 and t >= 0.0 and t <= 1.0
    return hit, s, t


@ti.func
def first_crossing(px, py, dx, dy, poly: ti.template(), start, count):
    """Where the segment p + s d, 0 <= s <= 1, first crosses the polygon.

    Returns (s, k, t): the fraction s along the segment, the segment index k (0 .. count-1) and
    the fraction t along it; k = NO_SEGMENT and s = 1/2 when there is no crossing (round-off at a
    vertex). Of crossings at the same s, the lowest k.
    """
    best_s = 2.0
    best_k = NO_SEGMENT
    best_t = 0.0
    for k in range(count):
        hit, s, t = segment_hit(px, py, dx, dy, poly[start + k], poly[start + following(k, count)])
        if hit and s < best_s:
            best_s, best_k, best_t = s, k, t
    if best_k == NO_SEGMENT:
        best_s = 0.5
    return best_s, best_k, best_t


@ti.func
def nearest_point(px, py, poly: ti.template(), start, count):
    """Nearest point of the polygon to (px, py).

    Returns (k, t, nx, ny): segment index, fraction along it, and the segment's outward unit
    normal (counter-clockwise polygon: the tangent turned clockwise).
    """
    best_d = 1e30
    best_k = 0
    best_t = 0.0
    for k in range(count):
        a = poly[start + k]
        b = poly[start + following(k, count)]
        ex, ey = b[0] - a[0], b[1] - a[1]
        length2 = ex * ex + ey * ey
        t = 0.0
        if length2 > 0.0:
            t = ti.min(ti.max(((px - a[0]) * ex + (py - a[1]) * ey) / length2, 0.0), 1.0)
        qx, qy = a[0] + t * ex - px, a[1] + t * ey - py
        d = qx * qx + qy * qy
        if d < best_d:
            best_d, best_k, best_t = d, k, t
    a = poly[start + best_k]
    b = poly[start + following(best_k, count)]
    ex, ey = b[0] - a[0], b[1] - a[1]
    norm = ti.sqrt(ex * ex + ey * ey)
    nx, ny = 0.0, 0.0
    if norm > 0.0:
        nx, ny = ey / norm, -ex / norm
    return best_k, best_t, nx, ny
