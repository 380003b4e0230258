"""Compiled (numba) conservative tests behind `CollisionChecker`'s fast path.

A query (a sphere, or a sphere swept along a segment: a capsule) is classified as FREE, HIT or
UNSURE against the seabed, from the height grid alone:

- HIT when a centre sample has the sphere's lowest point at or below the seabed (the height test
  of the checker of record, same samples, same arithmetic as `Heightfield.height_at`), or when a
  seabed triangle comes closer to the axis than the radius minus a safety margin (FCL must see it);
- FREE when the capsule grown by the margin misses, for every cell (or block of cells of a max
  pyramid) under each piece of the segment, the box of the cell's rectangle below its highest
  vertex: with `d` the horizontal distance from the piece to the cell and `R = r + margin`, the
  cell's maximum must stay under `z_low - sqrt(R^2 - d^2)`; cells that fail at the finest level
  are cleared if both their triangles are farther than R from the axis (exact distances);
- UNSURE otherwise (a triangle within the margin of the radius): FCL decides. The margins keep every FREE and HIT far from FCL's tolerances,
  so the fast path and FCL agree on every query (tests/test_collision_fast.py).

A separate flag says whether the query's box touches an obstacle's box (then containment and FCL
decide the obstacle part). Everything here takes plain arrays; `TerrainKernels` packs them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numba import njit

FREE = 0
HIT = 1
UNSURE = 2
NEAR_OBSTACLE = 4  # flag added to FREE or UNSURE

# layout of the float parameter vector `fpar`
F_RADIUS, F_STEP, F_LOX, F_LOY, F_LOZ, F_HIX, F_HIY, F_HIZ, F_CELLX, F_CELLY = range(10)
N_FPAR = 10
BASE_MARGIN = 0.01  # metres: FREE and HIT keep this far from touching (FCL's tolerance is ~1e-6)
REL_MARGIN = 1e-7  # plus this fraction of the query's size
MAX_WORK = 20_000  # block tests per query before giving up to FCL (huge radius on a fine grid)
STACK = 512  # refinement stack entries (depth is about 2 * levels + log2(length / cell))
START_BLOCKS = 16  # the refinement starts at the finest level with at most this many blocks
SPARSE = 8  # the first pass of the height test visits about this many samples


@njit(cache=True)
def _cell_repair(xs: np.ndarray, v: float, i: int) -> int:
    """Move a guessed cell index to the one holding v (kept out of line: rarely needed)."""
    n = xs.shape[0]
    if xs[i] > v:
        i = max(i - 1, 0)
    elif xs[i + 1] <= v:
        i = min(i + 1, n - 2)
    if xs[i] > v or xs[i + 1] <= v:
        lo, hi = 0, n - 1  # invariant xs[lo] <= v < xs[hi]
        while hi - lo > 1:
            mid = (lo + hi) >> 1
            if xs[mid] <= v:
                lo = mid
            else:
                hi = mid
        i = lo
    return i


@njit(cache=True, inline="always")
def cell_of(xs: np.ndarray, step: float, v: float) -> int:
    """`searchsorted(xs, v, side="right") - 1` clipped to [0, n - 2], as `Heightfield.cell_index`.

    |step| is (xs[-1] - xs[0]) / (n - 1). Positive when `guess_is_exact(xs, step)`: then
    int((v - xs[0]) / step) is the answer; negative otherwise: the guess is checked, moved by one
    cell if needed, and a binary search repairs what is left.
    """
    n = xs.shape[0]
    if not v > xs[0]:  # also NaN
        return 0
    if v >= xs[n - 1]:
        return n - 2
    if step > 0.0:
        return min(int((v - xs[0]) / step), n - 2)
    i = min(max(int((v - xs[0]) / -step), 0), n - 2)
    if xs[i] > v or xs[i + 1] <= v:
        i = _cell_repair(xs, v, i)
    return i


@njit(cache=True)
def height(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, fpar: np.ndarray, px: float, py: float
) -> float:
    """`Heightfield.height_at` for one point, operation for operation (bitwise equal)."""
    px = min(max(px, x[0]), x[x.shape[0] - 1])
    py = min(max(py, y[0]), y[y.shape[0] - 1])
    i = cell_of(x, fpar[F_CELLX], px)
    j = cell_of(y, fpar[F_CELLY], py)
    u = (px - x[i]) / (x[i + 1] - x[i])
    v = (py - y[j]) / (y[j + 1] - y[j])
    h00, h10, h01, h11 = z[j, i], z[j, i + 1], z[j + 1, i], z[j + 1, i + 1]
    if u >= v:
        return h00 + u * (h10 - h00) + v * (h11 - h10)
    return h00 + v * (h01 - h00) + u * (h11 - h01)


@njit(cache=True)
def heights(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, fpar: np.ndarray, px: np.ndarray, py: np.ndarray
) -> np.ndarray:
    out = np.empty(px.shape[0])
    for n in range(px.shape[0]):
        out[n] = height(x, y, z, fpar, px[n], py[n])
    return out


@njit(cache=True, inline="always")
def _block_max(cm: np.ndarray, pyr: np.ndarray, meta: np.ndarray, level: int, bi: int, bj: int) -> float:
    if level == 0:
        return cm[bj, bi]
    return pyr[meta[1 + 3 * level] + bj * meta[2 + 3 * level] + bi]


@njit(cache=True)
def dist2_point_triangle(
    px: float, py: float, pz: float,
    ax: float, ay: float, az: float, bx: float, by: float, bz: float,
    cx: float, cy: float, cz: float,
) -> float:
    """Squared distance from p to the triangle abc (Ericson, Real-Time Collision Detection 5.1.5)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        qx, qy, qz = ax, ay, az
    else:
        bpx, bpy, bpz = px - bx, py - by, pz - bz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = px - cx, py - cy, pz - cz
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            qx, qy, qz = bx, by, bz
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            v = d1 / (d1 - d3)
            qx, qy, qz = ax + v * abx, ay + v * aby, az + v * abz
        elif d6 >= 0.0 and d5 <= d6:
            qx, qy, qz = cx, cy, cz
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            w = d2 / (d2 - d6)
            qx, qy, qz = ax + w * acx, ay + w * acy, az + w * acz
        elif va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            qx, qy, qz = bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz)
        else:
            denom = 1.0 / (va + vb + vc)
            v = vb * denom
            w = vc * denom
            qx = ax + abx * v + acx * w
            qy = ay + aby * v + acy * w
            qz = az + abz * v + acz * w
    ex, ey, ez = px - qx, py - qy, pz - qz
    return ex * ex + ey * ey + ez * ez


@njit(cache=True)
def dist2_segment_segment(
    p1x: float, p1y: float, p1z: float, q1x: float, q1y: float, q1z: float,
    p2x: float, p2y: float, p2z: float, q2x: float, q2y: float, q2z: float,
) -> float:
    """Squared distance between segments p1 q1 and p2 q2 (Ericson 5.1.9)."""
    d1x, d1y, d1z = q1x - p1x, q1y - p1y, q1z - p1z
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-12
    if a <= eps and e <= eps:
        s = t = 0.0
    elif a <= eps:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 0.0 else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    ex = p1x + d1x * s - (p2x + d2x * t)
    ey = p1y + d1y * s - (p2y + d2y * t)
    ez = p1z + d1z * s - (p2z + d2z * t)
    return ex * ex + ey * ey + ez * ez


@njit(cache=True)
def dist2_segment_triangle(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float,
    v0x: float, v0y: float, v0z: float, v1x: float, v1y: float, v1z: float,
    v2x: float, v2y: float, v2z: float,
) -> float:
    """Squared distance between the segment ab and a triangle: the least of the ends to the
    triangle, the segment to each edge, and (if the segment crosses the triangle's plane) the
    crossing point to the triangle. Each is the distance of an actual pair of points, and the
    nearest pair is always among them."""
    best = dist2_point_triangle(ax, ay, az, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z)
    best = min(best, dist2_point_triangle(bx, by, bz, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z))
    best = min(best, dist2_segment_segment(ax, ay, az, bx, by, bz, v0x, v0y, v0z, v1x, v1y, v1z))
    best = min(best, dist2_segment_segment(ax, ay, az, bx, by, bz, v1x, v1y, v1z, v2x, v2y, v2z))
    best = min(best, dist2_segment_segment(ax, ay, az, bx, by, bz, v2x, v2y, v2z, v0x, v0y, v0z))
    e1x, e1y, e1z = v1x - v0x, v1y - v0y, v1z - v0z
    e2x, e2y, e2z = v2x - v0x, v2y - v0y, v2z - v0z
    nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
    da = nx * (ax - v0x) + ny * (ay - v0y) + nz * (az - v0z)
    db = nx * (bx - v0x) + ny * (by - v0y) + nz * (bz - v0z)
    if (da > 0.0 and db < 0.0) or (da < 0.0 and db > 0.0):
        t = da / (da - db)
        px, py, pz = ax + t * (bx - ax), ay + t * (by - ay), az + t * (bz - az)
        best = min(best, dist2_point_triangle(px, py, pz, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z))
    return best


@njit(cache=True)
def _triangle_distance2(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, len2: float, grown: float,
    v0x: float, v0y: float, v0z: float, v1x: float, v1y: float, v1z: float,
    v2x: float, v2y: float, v2z: float,
) -> float:
    """Squared distance from the segment ab (a point if len2 == 0) to a triangle, or any value
    above grown^2 when both ends lie more than `grown` above the triangle's plane (then so does
    the whole segment: the cheap answer for most segments over a slope)."""
    e1x, e1y, e1z = v1x - v0x, v1y - v0y, v1z - v0z
    e2x, e2y, e2z = v2x - v0x, v2y - v0y, v2z - v0z
    nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
    if nz < 0.0:
        nx, ny, nz = -nx, -ny, -nz  # the upward normal (the seabed is a graph z(x, y))
    reach = grown * math.sqrt(nx * nx + ny * ny + nz * nz)
    above_a = nx * (ax - v0x) + ny * (ay - v0y) + nz * (az - v0z)
    above_b = nx * (bx - v0x) + ny * (by - v0y) + nz * (bz - v0z)
    # (the relative slack covers rounding; distances here are far above 1e-6 of the coordinates)
    if above_a > reach * (1.0 + 1e-6) and above_b > reach * (1.0 + 1e-6):
        return 4.0 * grown * grown + 1.0
    if len2 == 0.0:
        return dist2_point_triangle(ax, ay, az, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z)
    return dist2_segment_triangle(
        ax, ay, az, bx, by, bz, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z
    )


@njit(cache=True)
def _in_bounds(fpar: np.ndarray, px: float, py: float, pz: float) -> bool:
    return (
        fpar[F_LOX] <= px <= fpar[F_HIX]
        and fpar[F_LOY] <= py <= fpar[F_HIY]
        and fpar[F_LOZ] <= pz <= fpar[F_HIZ]
    )


@njit(cache=True)
def seabed_bound(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float,
    x: np.ndarray, y: np.ndarray, z: np.ndarray, cm: np.ndarray, pyr: np.ndarray,
    meta: np.ndarray, fpar: np.ndarray, stack: np.ndarray,
) -> int:
    """FREE, HIT (a grid vertex inside the capsule) or UNSURE, by refining pieces and levels.

    An item (level, t0, t1) is the piece a + [t0, t1] (b - a) against the blocks of that pyramid
    level under its footprint. A failing item is retried one level finer (split in two when the
    piece is longer than the finer blocks) down to single cells and pieces of one cell length;
    those leaves get exact triangle distances, and a triangle within the margin band of the
    radius makes the answer UNSURE.
    """
    r = fpar[F_RADIUS]
    leaf_len = fpar[F_STEP]
    dx, dy, dz = bx - ax, by - ay, bz - az
    len2 = dx * dx + dy * dy + dz * dz
    length = math.sqrt(len2)
    margin = BASE_MARGIN + REL_MARGIN * (length + r + abs(az) + abs(bz))
    grown = r + margin  # FREE: the capsule grown by the margin misses every cell's box
    g2 = grown * grown
    inner = r - margin  # HIT: a vertex closer than this to the axis is surely inside
    inner2 = inner * inner if inner > 0.0 else -1.0
    ncx = x.shape[0] - 1
    n_levels = meta[0]
    ivx, ivy = fpar[F_CELLX], fpar[F_CELLY]
    # start at the finest level whose blocks cover the footprint about START_BLOCKS times
    wx = (abs(dx) + 2.0 * grown) / abs(ivx)  # footprint in (average) cells
    wy = (abs(dy) + 2.0 * grown) / abs(ivy)
    level = 0
    while level < n_levels - 1 and (wx / (1 << level) + 2.0) * (wy / (1 << level) + 2.0) > START_BLOCKS:
        level += 1
    stack[0], stack[1], stack[2] = level, 0.0, 1.0
    sp = 1
    work = 0
    unsure = False
    while sp > 0:
        sp -= 1
        level = int(stack[3 * sp])
        t0 = stack[3 * sp + 1]
        t1 = stack[3 * sp + 2]
        p0x, p0y, p0z = ax + t0 * dx, ay + t0 * dy, az + t0 * dz
        p1x, p1y, p1z = ax + t1 * dx, ay + t1 * dy, az + t1 * dz
        zlow = min(p0z, p1z)
        qx0, qx1 = min(p0x, p1x), max(p0x, p1x)
        qy0, qy1 = min(p0y, p1y), max(p0y, p1y)
        piece_len = (t1 - t0) * length
        leaf = level == 0 and piece_len <= 2.0 * leaf_len
        bi0 = cell_of(x, ivx, qx0 - grown) >> level
        bi1 = cell_of(x, ivx, qx1 + grown) >> level
        bj0 = cell_of(y, ivy, qy0 - grown) >> level
        bj1 = cell_of(y, ivy, qy1 + grown) >> level
        failed = False
        for bj in range(bj0, bj1 + 1):
            ry0 = y[bj << level]
            ry1 = y[min((bj + 1) << level, y.shape[0] - 1)]
            ddy = max(0.0, ry0 - qy1, qy0 - ry1)
            for bi in range(bi0, bi1 + 1):
                work += 1
                rx0 = x[bi << level]
                rx1 = x[min((bi + 1) << level, ncx)]
                ddx = max(0.0, rx0 - qx1, qx0 - rx1)
                d2 = ddx * ddx + ddy * ddy
                if d2 >= g2:
                    continue
                if _block_max(cm, pyr, meta, level, bi, bj) < zlow - math.sqrt(g2 - d2):
                    continue
                failed = True
                if not leaf:
                    break
                # a leaf cell: each of its two triangles (00, 10, 11) and (00, 11, 01), as in
                # terrain.py, is cleared by its own highest vertex or else measured exactly
                floor = zlow - math.sqrt(g2 - d2)
                z00, z10, z01, z11 = z[bj, bi], z[bj, bi + 1], z[bj + 1, bi], z[bj + 1, bi + 1]
                for tri in range(2):
                    zu = z10 if tri == 0 else z01
                    if max(z00, zu, z11) < floor:
                        continue
                    ux = x[bi + 1] if tri == 0 else x[bi]
                    uy = y[bj] if tri == 0 else y[bj + 1]
                    d2t = _triangle_distance2(
                        ax, ay, az, bx, by, bz, len2, grown,
                        x[bi], y[bj], z00, ux, uy, zu, x[bi + 1], y[bj + 1], z11,
                    )
                    if d2t < inner2:
                        return HIT
                    if d2t <= g2:
                        unsure = True
            if failed and not leaf:
                break
        if work > MAX_WORK:
            return UNSURE
        if not failed or leaf:
            continue
        child = level - 1 if level > 0 else 0
        block_len = leaf_len * (1 << child)
        if sp + 2 > STACK:
            return UNSURE
        if piece_len > block_len:
            tm = 0.5 * (t0 + t1)
            stack[3 * sp], stack[3 * sp + 1], stack[3 * sp + 2] = child, t0, tm
            stack[3 * sp + 3], stack[3 * sp + 4], stack[3 * sp + 5] = child, tm, t1
            sp += 2
        else:
            stack[3 * sp], stack[3 * sp + 1], stack[3 * sp + 2] = child, t0, t1
            sp += 1
    return UNSURE if unsure else FREE


@njit(cache=True)
def buried_sample(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float,
    x: np.ndarray, y: np.ndarray, z: np.ndarray, fpar: np.ndarray, part: int,
) -> bool:
    """The height test of the checker of record: a centre sample at t = i / n, n = ceil(L / step),
    whose sphere bottom is at or below the seabed.

    part 0 visits the ends and about SPARSE samples evenly spread (cheap, finds most crossings),
    part 1 the others. `height` is written out here: as a call in this loop it costs twice as much.
    """
    r = fpar[F_RADIUS]
    sx, sy = fpar[F_CELLX], fpar[F_CELLY]
    xlo, xhi, ylo, yhi = x[0], x[x.shape[0] - 1], y[0], y[y.shape[0] - 1]
    dx, dy, dz = bx - ax, by - ay, bz - az
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    n = max(1, int(math.ceil(length / fpar[F_STEP])))
    stride = max(1, n // SPARSE)
    for k in range(n + 1):
        sparse = k % stride == 0 or k == n
        if (part == 0 and not sparse) or (part == 1 and sparse):
            continue
        if k == n and length == 0.0:
            break  # a point: t = 1 repeats t = 0
        t = k / n
        px = min(max(ax + t * dx, xlo), xhi)
        py = min(max(ay + t * dy, ylo), yhi)
        i = cell_of(x, sx, px)
        j = cell_of(y, sy, py)
        u = (px - x[i]) / (x[i + 1] - x[i])
        v = (py - y[j]) / (y[j + 1] - y[j])
        h00, h10, h01, h11 = z[j, i], z[j, i + 1], z[j + 1, i], z[j + 1, i + 1]
        if u >= v:
            h = h00 + u * (h10 - h00) + v * (h11 - h10)
        else:
            h = h00 + v * (h01 - h00) + u * (h11 - h01)
        if az + t * dz - r <= h:
            return True
    return False


@njit(cache=True)
def near_obstacle(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, r: float, obs: np.ndarray
) -> bool:
    """The capsule's box overlaps an obstacle's box (obs rows: lo x, y, z, hi x, y, z)."""
    lox, loy, loz = min(ax, bx) - r, min(ay, by) - r, min(az, bz) - r
    hix, hiy, hiz = max(ax, bx) + r, max(ay, by) + r, max(az, bz) + r
    for m in range(obs.shape[0]):
        if (
            hix >= obs[m, 0] and hiy >= obs[m, 1] and hiz >= obs[m, 2]
            and lox <= obs[m, 3] and loy <= obs[m, 4] and loz <= obs[m, 5]
        ):
            return True
    return False


@njit(cache=True)
def classify(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float,
    x: np.ndarray, y: np.ndarray, z: np.ndarray, cm: np.ndarray, pyr: np.ndarray,
    meta: np.ndarray, fpar: np.ndarray, stack: np.ndarray, obs: np.ndarray,
) -> int:
    """The segment a -> b (a point when a == b): HIT, or FREE / UNSURE plus NEAR_OBSTACLE."""
    if not (_in_bounds(fpar, ax, ay, az) and _in_bounds(fpar, bx, by, bz)):
        return HIT
    # sparse samples first (most rejected motions cross the seabed), then the bounds; FREE
    # implies every sample passes, so the other samples are needed only when UNSURE
    if buried_sample(ax, ay, az, bx, by, bz, x, y, z, fpar, 0):
        return HIT
    code = seabed_bound(ax, ay, az, bx, by, bz, x, y, z, cm, pyr, meta, fpar, stack)
    if code == HIT:
        return HIT
    # FREE implies the other samples pass where the seabed is a mesh; off the grid (bounds wider
    # than the grid) the height test's flat extension is not, so they are checked there too
    on_grid = (
        min(ax, bx) >= x[0] and max(ax, bx) <= x[x.shape[0] - 1]
        and min(ay, by) >= y[0] and max(ay, by) <= y[y.shape[0] - 1]
    )
    if (code == UNSURE or not on_grid) and buried_sample(ax, ay, az, bx, by, bz, x, y, z, fpar, 1):
        return HIT
    if obs.shape[0] and near_obstacle(ax, ay, az, bx, by, bz, fpar[F_RADIUS], obs):
        code |= NEAR_OBSTACLE
    return code


def compiled_entry(dispatcher: Any, *example: Any) -> Callable[..., Any]:
    """The machine-code entry of `dispatcher` for the argument types of `example` (compiled, or
    loaded from numba's cache, now). Calling it skips numba's dispatch, which resolves the type
    of every argument on every call: for a point check with fifteen arguments that is most of
    the call. The entry still checks each argument as it converts it (a wrong type raises
    TypeError); the dispatcher itself is returned where numba offers no entry."""
    dispatcher(*example)
    try:
        return dispatcher.overloads[tuple(numba.typeof(v) for v in example)].entry_point
    except (AttributeError, KeyError, TypeError):
        return dispatcher


@njit(cache=True)
def classify_arrays(
    a: np.ndarray, b: np.ndarray,
    x: np.ndarray, y: np.ndarray, z: np.ndarray, cm: np.ndarray, pyr: np.ndarray,
    meta: np.ndarray, fpar: np.ndarray, stack: np.ndarray, obs: np.ndarray,
) -> int:
    """`classify` for two (3,) arrays (saves the caller six float conversions)."""
    return classify(a[0], a[1], a[2], b[0], b[1], b[2], x, y, z, cm, pyr, meta, fpar, stack, obs)


@njit(cache=True)
def classify_many(
    a: np.ndarray, b: np.ndarray,
    x: np.ndarray, y: np.ndarray, z: np.ndarray, cm: np.ndarray, pyr: np.ndarray,
    meta: np.ndarray, fpar: np.ndarray, stack: np.ndarray, obs: np.ndarray,
) -> np.ndarray:
    """`classify` for rows a[i] -> b[i] of two (n, 3) arrays."""
    out = np.empty(a.shape[0], dtype=np.uint8)
    for n in range(a.shape[0]):
        out[n] = classify(
            a[n, 0], a[n, 1], a[n, 2], b[n, 0], b[n, 1], b[n, 2],
            x, y, z, cm, pyr, meta, fpar, stack, obs,
        )
    return out


@njit(cache=True)
def box_max(
    x0: float, x1: float, y0: float, y1: float,
    x: np.ndarray, y: np.ndarray, cm: np.ndarray, pyr: np.ndarray, meta: np.ndarray,
    fpar: np.ndarray,
) -> float:
    """Upper bound of the seabed over [x0, x1] x [y0, y1] from at most ~16 pyramid blocks."""
    ci0, ci1 = cell_of(x, fpar[F_CELLX], x0), cell_of(x, fpar[F_CELLX], x1)
    cj0, cj1 = cell_of(y, fpar[F_CELLY], y0), cell_of(y, fpar[F_CELLY], y1)
    level = 0
    while level < meta[0] - 1 and (
        ((ci1 >> level) - (ci0 >> level) + 1) * ((cj1 >> level) - (cj0 >> level) + 1) > START_BLOCKS
    ):
        level += 1
    best = -np.inf
    for bj in range(cj0 >> level, (cj1 >> level) + 1):
        for bi in range(ci0 >> level, (ci1 >> level) + 1):
            best = max(best, _block_max(cm, pyr, meta, level, bi, bj))
    return best


def guess_is_exact(xs: np.ndarray, step: float) -> bool:
    """Whether min(int((v - xs[0]) / step), n - 2) is the cell of every v in (xs[0], xs[-1]).

    The guess is monotonic in v, so the first and the last double of every cell decide.
    """
    xs = np.asarray(xs, dtype=np.float64)
    n = len(xs)
    k = np.arange(n - 1)
    first = xs[:-1].copy()
    first[0] = np.nextafter(xs[0], np.inf)  # cell_of returns 0 for v <= xs[0] before guessing
    last = np.nextafter(xs[1:], -np.inf)
    with np.errstate(invalid="ignore", over="ignore"):
        g_first = np.minimum(((first - xs[0]) / step).astype(np.int64), n - 2)
        g_last = np.minimum(((last - xs[0]) / step).astype(np.int64), n - 2)
    return bool(np.all((g_first == k) & (g_last == k)))


def cell_step(xs: np.ndarray) -> float:
    """The `step` argument of `cell_of` for this axis (see there)."""
    step = (xs[-1] - xs[0]) / (len(xs) - 1)
    return step if guess_is_exact(xs, step) else -step


def max_pyramid(cell_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coarser levels of the cell-max grid (2 x 2 blocks per step) flattened, and their layout.

    meta = [n_levels, then per level: offset into the flat array, blocks along x, blocks along y]
    (level 0 is `cell_max` itself and is passed separately, so it is not copied).
    """
    levels = []
    current = cell_max
    while current.shape[0] > 1 or current.shape[1] > 1:
        ny, nx = current.shape
        padded = np.full((ny + ny % 2, nx + nx % 2), -np.inf)
        padded[:ny, :nx] = current
        current = padded.reshape(padded.shape[0] // 2, 2, padded.shape[1] // 2, 2).max(axis=(1, 3))
        levels.append(current)
    meta = [len(levels) + 1, 0, cell_max.shape[1], cell_max.shape[0]]
    offset = 0
    for level in levels:
        meta += [offset, level.shape[1], level.shape[0]]
        offset += level.size
    flat = np.concatenate([lv.ravel() for lv in levels]) if levels else np.zeros(0)
    return np.ascontiguousarray(flat, dtype=np.float64), np.array(meta, dtype=np.int64)


@njit(cache=True)
def tile_ranges(z: np.ndarray, cells: int) -> np.ndarray:
    """(n_tiles_y, n_tiles_x, 2) lowest and highest vertex of each square tile of `cells` cells."""
    ny, nx = z.shape
    nty = (ny - 2) // cells + 1
    ntx = (nx - 2) // cells + 1
    out = np.empty((nty, ntx, 2))
    out[:, :, 0] = np.inf
    out[:, :, 1] = -np.inf
    for j in range(ny):
        tj0 = min(max(j - 1, 0) // cells, nty - 1)  # vertex row j borders cell rows j - 1 and j
        tj1 = min(j // cells, nty - 1)
        for i in range(nx):
            ti0 = min(max(i - 1, 0) // cells, ntx - 1)
            ti1 = min(i // cells, ntx - 1)
            v = z[j, i]
            for tj in range(tj0, tj1 + 1):
                for ti in range(ti0, ti1 + 1):
                    out[tj, ti, 0] = min(out[tj, ti, 0], v)
                    out[tj, ti, 1] = max(out[tj, ti, 1], v)
    return out


@njit(cache=True)
def tiles_touching(
    lox: float, loy: float, loz: float, hix: float, hiy: float, hiz: float,
    x: np.ndarray, y: np.ndarray, cells: int, ranges: np.ndarray, out: np.ndarray,
) -> int:
    """Ids (tj * ntx + ti) of the tiles whose box overlaps the query box; returns how many.

    If `out` is too small the count is still returned (the caller retries with a bigger `out`).
    """
    ntx = ranges.shape[1]
    if hix < x[0] or lox > x[x.shape[0] - 1] or hiy < y[0] or loy > y[y.shape[0] - 1]:
        return 0
    ivx = -(x[x.shape[0] - 1] - x[0]) / (x.shape[0] - 1)  # negative: guess, then check
    ivy = -(y[y.shape[0] - 1] - y[0]) / (y.shape[0] - 1)
    ti0, ti1 = cell_of(x, ivx, lox) // cells, cell_of(x, ivx, hix) // cells
    tj0, tj1 = cell_of(y, ivy, loy) // cells, cell_of(y, ivy, hiy) // cells
    n = 0
    for tj in range(tj0, tj1 + 1):
        for ti in range(ti0, ti1 + 1):
            if ranges[tj, ti, 1] >= loz and ranges[tj, ti, 0] <= hiz:
                if n < out.shape[0]:
                    out[n] = tj * ntx + ti
                n += 1
    return n


@njit(cache=True)
def tiles_by_gap(
    lox: float, loy: float, loz: float, hix: float, hiy: float, hiz: float, reach: float,
    x: np.ndarray, y: np.ndarray, cells: int, ranges: np.ndarray,
    out_ids: np.ndarray, out_gaps: np.ndarray,
) -> int:
    """Tiles whose box comes within `reach` of the query box, nearest first: ids and box gaps
    (lower bounds of the distance to their triangles). Returns how many (see `tiles_touching`)."""
    n = tiles_touching(
        lox - reach, loy - reach, loz - reach, hix + reach, hiy + reach, hiz + reach,
        x, y, cells, ranges, out_ids,
    )
    if n > out_ids.shape[0]:
        return n
    ntx = ranges.shape[1]
    nxv, nyv = x.shape[0] - 1, y.shape[0] - 1
    for m in range(n):
        tj, ti = out_ids[m] // ntx, out_ids[m] % ntx
        tx0, tx1 = x[ti * cells], x[min((ti + 1) * cells, nxv)]
        ty0, ty1 = y[tj * cells], y[min((tj + 1) * cells, nyv)]
        gx = max(0.0, tx0 - hix, lox - tx1)
        gy = max(0.0, ty0 - hiy, loy - ty1)
        gz = max(0.0, ranges[tj, ti, 0] - hiz, loz - ranges[tj, ti, 1])
        out_gaps[m] = math.sqrt(gx * gx + gy * gy + gz * gz)
    order = np.argsort(out_gaps[:n])
    out_ids[:n] = out_ids[:n][order]
    out_gaps[:n] = out_gaps[:n][order]
    return n
