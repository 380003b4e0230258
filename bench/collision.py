"""Collision queries for the AUV's safety sphere against the seabed and obstacle meshes.

FCL sees a mesh as a surface, so the checker of record combines FCL with a height test: a sphere
(or a sphere swept along a segment, a capsule) is free when its centre is inside the bounds with
the whole sphere below the sea surface (the top of the bounds: z + r <= surface_z), the
sphere's lowest point stays above the seabed at the centre samples (`t = i / n`, `n = ceil(L /
cell)`), it is outside every closed obstacle, and FCL finds no contact with a seabed triangle or
an obstacle.

Queries first go through a compiled fast path (`bench._collision_kernels`): conservative height
bounds decide the clear cases exactly (definitely free / definitely hitting), and only the rest
goes to FCL. The seabed is never one BVH: `SeabedTiles` builds FCL models of square tiles of the
height grid where queries land. `point_free_fcl` / `segment_free_fcl` skip the bounds (the
reference the fast path is tested against), and `validate_path` / `inspect_path` audit whole
paths with FCL alone.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import fcl
import numpy as np
import trimesh

from bench._collision_kernels import (
    BASE_MARGIN,
    FREE,
    HIT,
    N_FPAR,
    NEAR_OBSTACLE,
    STACK,
    UNSURE,
    box_max,
    cell_step,
    classify,
    classify_arrays,
    classify_many,
    compiled_entry,
    max_pyramid,
)
from bench.effort import EffortCounter
from bench.seabed_tiles import DEFAULT_CACHE_BYTES, TILE_CELLS, SeabedTiles, bvh_object

if TYPE_CHECKING:
    from bench.world import World

Point = np.ndarray | tuple[float, float, float]  # a tuple skips making an array per query
_CHUNK = 200_000  # segments per compiled batch: bounds the memory of the effort bookkeeping

# x, y, z, cell_max, pyramid, meta, fpar, stack, boxes: what the kernels take after the query
KernelArgs = tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
    np.ndarray,
]


def _xyz_list(p: object) -> list[float]:
    return np.asarray(p, dtype=float).reshape(3).tolist()


@dataclass
class _Obstacle:
    obj: fcl.CollisionObject
    lo: np.ndarray
    hi: np.ndarray
    mesh: trimesh.Trimesh
    closed: bool


@dataclass(frozen=True)
class PathInspection:
    """One FCL audit of a path: validity and clearance from the same segments and samples.

    `min_clearance_m` is the smallest FCL distance between the swept sphere and the seabed or an
    obstacle over the whole path (each segment's capsule, so no gap between samples); 0 when the
    path collides, NaN for an empty or malformed path.
    """

    collision_free: bool
    first_bad_segment: int | None
    min_clearance_m: float


class CollisionChecker:
    """Exact sphere and swept-sphere queries for one world and one safety radius."""

    def __init__(
        self,
        world: World,
        radius: float,
        tile_cells: int = TILE_CELLS,
        tile_cache_bytes: int = DEFAULT_CACHE_BYTES,
    ):
        self.world = world
        self.radius = float(radius)
        if not (self.radius >= 0 and math.isfinite(self.radius)):
            raise ValueError(f"the safety radius must be >= 0 metres, got {radius!r}")
        # where the sphere's centre may be: inside the world, and low enough that the whole sphere
        # stays below the sea surface (z + r <= surface_z; the surface is the top of the bounds)
        self.bounds = world.bounds.copy()
        self.bounds[1, 2] = float(world.bounds[1, 2]) - self.radius
        self.heightfield = hf = world.heightfield
        self._min_cell = float(min(np.diff(hf.x).min(), np.diff(hf.y).min()))
        self._sample_step = self._min_cell  # centre samples of the height test along a segment
        self.tiles = SeabedTiles(hf, tile_cells, tile_cache_bytes)
        self._obstacles = [
            _Obstacle(bvh_object(m.vertices, m.faces), m.bounds[0], m.bounds[1], m, bool(m.is_watertight))
            for m in world.obstacles
        ]
        fpar = np.zeros(N_FPAR)
        fpar[:8] = [self.radius, self._sample_step, *self.bounds[0], *self.bounds[1]]
        fpar[8], fpar[9] = cell_step(hf.x), cell_step(hf.y)
        pyramid, meta = max_pyramid(hf.cell_max)
        boxes = np.array([[*ob.lo, *ob.hi] for ob in self._obstacles], dtype=float).reshape(-1, 6)
        # everything the kernels need after the query itself, in their argument order
        self._k = (
            np.ascontiguousarray(hf.x), np.ascontiguousarray(hf.y), np.ascontiguousarray(hf.z),
            np.ascontiguousarray(hf.cell_max), pyramid, meta, fpar, np.empty(3 * STACK), boxes,
        )
        self._box_args = self._k[:2] + self._k[3:7]  # x, y, cm, pyramid, meta, fpar
        self._sphere = fcl.CollisionObject(fcl.Sphere(self.radius), fcl.Transform())
        self._capsule_shape = fcl.Capsule(self.radius, 1.0)
        self._capsule = fcl.CollisionObject(self._capsule_shape, fcl.Transform())
        self._request = fcl.CollisionRequest()
        self._distance_request = fcl.DistanceRequest()
        self._fcl_lock = threading.Lock()  # the shared sphere / capsule: one placement at a time
        self.fcl_calls = 0  # queries the fast path could not decide (sent to FCL)
        self.effort = EffortCounter()  # rebound per trial by `Problem.checker`
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load) the kernels now, so forked trials never pay for it."""
        p = np.asarray(self.bounds[0], dtype=float)
        x, y, z = p.tolist()
        self._classify = compiled_entry(classify, x, y, z, x, y, z, *self._k)
        classify_arrays(p, p, *self._k)
        classify_many(p[None], p[None], *self._k)
        box_max(p[0], p[0], p[1], p[1], *self._box_args)
        nowhere = (np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf)
        self.tiles.touching(*nowhere)
        self.tiles.nearest(*nowhere, 0.0)

    @property
    def has_obstacles(self) -> bool:
        return bool(self._obstacles)

    # -- for compiled callers (lattice, grid search) ---------------------------------------------
    @property
    def kernel_args(self) -> KernelArgs:
        """What `bench._collision_kernels.classify` takes after the query, in order, for compiled
        loops that classify many queries themselves (and then `decide` the few left open)."""
        return self._k

    def classify(self, a: np.ndarray, b: np.ndarray) -> int:
        """The compiled verdict on the segment a -> b: FREE, HIT or a code for `decide`.

        Not counted as effort: callers count the queries they make.
        """
        a = np.ascontiguousarray(a, dtype=float).reshape(3)
        b = np.ascontiguousarray(b, dtype=float).reshape(3)
        return int(classify_arrays(a, b, *self._k))

    def decide(self, a: np.ndarray, b: np.ndarray, code: int) -> bool:
        """The exact verdict on a query given its compiled code (FCL where the code is open)."""
        if code == FREE:
            return True
        if code == HIT:
            return False
        return self._resolve(tuple(np.asarray(a, float).tolist()), tuple(np.asarray(b, float).tolist()), code)

    # -- FCL primitives ----------------------------------------------------------------------------
    def _placed(self, a: tuple[float, float, float], b: tuple[float, float, float]) -> fcl.CollisionObject:
        """The shared sphere (a == b) or capsule object, moved onto the segment a -> b."""
        dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]))
        if length <= 1e-9:
            self._sphere.setTransform(fcl.Transform(mid))
            return self._sphere
        ux, uy, uz = dx / length, dy / length, dz / length
        w = 1.0 + uz  # quaternion (w, x, y, z) rotating the z axis onto u
        if w < 1e-12:
            q = (0.0, 1.0, 0.0, 0.0)  # u = -z: half turn about x
        else:
            s = math.sqrt(w * w + uy * uy + ux * ux)
            q = (w / s, -uy / s, ux / s, 0.0)
        self._capsule_shape.lz = length
        self._capsule_shape.computeLocalAABB()
        self._capsule.setTransform(fcl.Transform(q, mid))
        return self._capsule

    def _query_box(
        self, a: tuple[float, float, float], b: tuple[float, float, float], grow: float = 0.0
    ) -> tuple[float, float, float, float, float, float]:
        g = self.radius + BASE_MARGIN + grow  # the margin keeps FCL's tolerance inside the box
        return (
            min(a[0], b[0]) - g, min(a[1], b[1]) - g, min(a[2], b[2]) - g,
            max(a[0], b[0]) + g, max(a[1], b[1]) + g, max(a[2], b[2]) + g,
        )

    def _seabed_hit(self, a: tuple, b: tuple) -> bool:
        """FCL: the sphere or capsule a -> b touches a seabed triangle (tiles by broad phase)."""
        with self._fcl_lock:
            obj = self._placed(a, b)
            for tile in self.tiles.touching(*self._query_box(a, b)):
                if fcl.collide(obj, self.tiles.get(tile), self._request, fcl.CollisionResult()):
                    return True
            return False

    def _obstacle_hit(self, a: tuple, b: tuple) -> bool:
        """Containment of the ends in a closed obstacle, or FCL contact with an obstacle."""
        lox, loy, loz, hix, hiy, hiz = self._query_box(a, b)
        lo, hi = np.array([lox, loy, loz]), np.array([hix, hiy, hiz])
        near = [ob for ob in self._obstacles if np.all(hi >= ob.lo) and np.all(lo <= ob.hi)]
        if not near:
            return False
        ends = np.array([a, b]) if a != b else np.array([a])
        if any(ob.closed and ob.mesh.contains(ends).any() for ob in near):
            return True
        with self._fcl_lock:
            obj = self._placed(a, b)
            return any(fcl.collide(obj, ob.obj, self._request, fcl.CollisionResult()) for ob in near)

    def _inside_obstacle(self, points: np.ndarray) -> np.ndarray:
        """Centres inside a closed obstacle: FCL cannot see them (it tests surfaces only)."""
        inside = np.zeros(len(points), dtype=bool)
        for ob in self._obstacles:
            if not ob.closed:
                continue
            near = np.all((points >= ob.lo) & (points <= ob.hi), axis=1)
            if near.any():
                inside[near] |= ob.mesh.contains(points[near])
        return inside

    def _in_bounds(self, points: np.ndarray) -> np.ndarray:
        return np.all((points >= self.bounds[0]) & (points <= self.bounds[1]), axis=-1)

    def _resolve(self, a: tuple, b: tuple, code: int) -> bool:
        """Finish a query the bounds left open: FCL for the seabed, containment + FCL for obstacles."""
        self.fcl_calls += 1
        if code & NEAR_OBSTACLE and self._obstacle_hit(a, b):
            return False
        return not (code & UNSURE and self._seabed_hit(a, b))

    # -- points ------------------------------------------------------------------------------------
    def points_free(self, points: np.ndarray) -> np.ndarray:
        """Exact: the sphere at each point is inside the bounds and touches nothing."""
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        self.effort.point_checks += len(p)
        codes = classify_many(p, p, *self._k)
        free = codes == FREE
        for idx in np.flatnonzero((codes != FREE) & (codes != HIT)):
            q = tuple(p[idx].tolist())
            free[idx] = self._resolve(q, q, int(codes[idx]))
        return free

    def point_free(self, p: Point) -> bool:
        """Exact: the sphere at `p` is inside the bounds and touches nothing. `p` is an array or
        a tuple of three floats (what the OMPL adapter passes: no array per state)."""
        x, y, z = p if p.__class__ is tuple and len(p) == 3 else _xyz_list(p)
        self.effort.point_checks += 1
        code = self._classify(x, y, z, x, y, z, *self._k)
        if code == FREE:
            return True
        if code == HIT:
            return False
        q = (float(x), float(y), float(z))
        return self._resolve(q, q, code)

    # -- segments ----------------------------------------------------------------------------------
    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Exact: the sphere swept from a[i] to b[i] (a capsule) stays in bounds and free."""
        a = np.ascontiguousarray(np.atleast_2d(np.asarray(a, dtype=float)))
        b = np.ascontiguousarray(np.atleast_2d(np.asarray(b, dtype=float)))
        self.effort.segment_checks += len(a)
        out = np.empty(len(a), dtype=bool)
        swept = 0.0
        for s in range(0, len(a), _CHUNK):
            aa, bb = a[s : s + _CHUNK], b[s : s + _CHUNK]
            swept += float(np.sqrt(((bb - aa) ** 2).sum(axis=1)).sum())
            codes = classify_many(aa, bb, *self._k)
            free = codes == FREE
            for idx in np.flatnonzero((codes != FREE) & (codes != HIT)):
                free[idx] = self._resolve(
                    tuple(aa[idx].tolist()), tuple(bb[idx].tolist()), int(codes[idx])
                )
            out[s : s + _CHUNK] = free
        self.effort.swept_length_m += swept
        return out

    def segment_free(self, a: Point, b: Point) -> bool:
        """Exact: the sphere swept from `a` to `b` stays in bounds and free (points as in
        `point_free`)."""
        ax, ay, az = a if a.__class__ is tuple and len(a) == 3 else _xyz_list(a)
        bx, by, bz = b if b.__class__ is tuple and len(b) == 3 else _xyz_list(b)
        effort = self.effort
        effort.segment_checks += 1
        effort.swept_length_m += math.dist((ax, ay, az), (bx, by, bz))
        code = self._classify(ax, ay, az, bx, by, bz, *self._k)
        if code == FREE:
            return True
        if code == HIT:
            return False
        return self._resolve((float(ax), float(ay), float(az)), (float(bx), float(by), float(bz)), code)

    # -- FCL only: the checker of record -----------------------------------------------------------
    def _buried(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The height test at the fast path's centre samples, in numpy (`Heightfield.height_at`)."""
        dx, dy, dz = (b - a).tolist()
        n = max(1, int(math.ceil(math.sqrt(dx * dx + dy * dy + dz * dz) / self._sample_step)))
        t = np.arange(n + 1) / n
        pts = a + t[:, None] * (b - a)
        return bool(np.any(pts[:, 2] - self.radius <= self.heightfield.height_at(pts[:, 0], pts[:, 1])))

    def segment_free_fcl(self, a: np.ndarray, b: np.ndarray) -> bool:
        """`segment_free` without the height bounds: bounds, height samples, containment, FCL.

        Not counted as planning effort: it is the reference the fast path is tested against.
        """
        a = np.asarray(a, dtype=float).reshape(3)
        b = np.asarray(b, dtype=float).reshape(3)
        if not (self._in_bounds(a) and self._in_bounds(b)) or self._buried(a, b):
            return False
        ta, tb = tuple(a.tolist()), tuple(b.tolist())
        if self._obstacles and self._obstacle_hit(ta, tb):
            return False
        return not self._seabed_hit(ta, tb)

    def point_free_fcl(self, p: np.ndarray) -> bool:
        """`point_free` without the height bounds (see `segment_free_fcl`)."""
        return self.segment_free_fcl(p, p)

    # -- distances and independent path checks ------------------------------------------------------
    def _distance(self, a: tuple, b: tuple, upper: float) -> float:
        """FCL distance from the sphere or capsule a -> b to the seabed and obstacles.

        `upper` bounds the seabed part of the answer from above (a vertical gap to the seabed, or
        inf): tiles are visited nearest box first and only while their box gap can still beat it.
        """
        best = math.inf
        request = self._distance_request
        box = self._query_box(a, b)
        reach = upper if math.isfinite(upper) else 1e30
        with self._fcl_lock:
            obj = self._placed(a, b)
            for gap, tile in self.tiles.nearest(*box, reach):
                if gap > best or gap > upper:
                    break
                d = fcl.distance(obj, self.tiles.get(tile), request, fcl.DistanceResult())
                best = min(best, max(float(d), 0.0))
                if best <= 0.0:
                    return 0.0
            for ob in self._obstacles:
                if _box_gap(box, ob.lo, ob.hi) > best:
                    continue
                d = fcl.distance(obj, ob.obj, request, fcl.DistanceResult())
                best = min(best, max(float(d), 0.0))
        return best

    def _vertical_gap(self, pts: np.ndarray) -> np.ndarray:
        """Sphere bottom minus seabed at each point: an upper bound of the clearance (inf where the
        point is off the grid, where the seabed's flat extension is not part of the mesh)."""
        hf = self.heightfield
        gap = pts[:, 2] - self.radius - hf.height_at(pts[:, 0], pts[:, 1])
        x0, x1, y0, y1 = hf.extent
        on = (pts[:, 0] >= x0) & (pts[:, 0] <= x1) & (pts[:, 1] >= y0) & (pts[:, 1] <= y1)
        return np.where(on, gap, np.inf)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance from the sphere's surface to the nearest triangle; 0 when colliding."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.zeros(len(p))
        gap = self._vertical_gap(p)
        below = gap <= 0
        below |= self._inside_obstacle(p) if self._obstacles else False
        for idx in np.flatnonzero(~below):
            q = tuple(p[idx].tolist())
            out[idx] = self._distance(q, q, float(gap[idx]))
        return out

    def _audit(self, path: np.ndarray, resolution: float | None) -> tuple[bool, int | None, list]:
        """FCL audit of a path: (collision free, first bad segment, per-segment vertical gaps)."""
        step = float(resolution or (self.radius if self.radius > 0 else self._min_cell))
        a, b = path[:-1], path[1:]
        n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(np.int64))
        seg = np.repeat(np.arange(len(a)), n + 1)
        t = np.arange(len(seg)) - np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)
        pts = a[seg] + (t / n[seg])[:, None] * (b - a)[seg]
        gap = self._vertical_gap(pts)
        bad = ~self._in_bounds(pts) | (gap <= 0)
        if self._obstacles:
            bad |= self._inside_obstacle(pts)
        first = int(seg[np.argmax(bad)]) if bad.any() else len(a)
        for s in range(first):
            if self._seabed_hit(tuple(a[s].tolist()), tuple(b[s].tolist())):
                return False, s, []
            if self._obstacles and self._obstacle_hit(tuple(a[s].tolist()), tuple(b[s].tolist())):
                return False, s, []
        if first < len(a):
            return False, first, []
        gaps = np.full(len(a), np.inf)
        np.minimum.at(gaps, seg, gap)
        return True, None, gaps.tolist()

    def validate_path(
        self, path: np.ndarray, resolution: float | None = None
    ) -> tuple[bool, int | None]:
        """Independent check of a whole path: FCL capsule per segment plus height tests.

        Bounds, the height test and closed-obstacle containment at samples `resolution` apart
        (default: the radius), and one FCL capsule per segment against the seabed tiles and the
        obstacles; no height-bound shortcut, so it also audits the fast path. Returns
        (collision_free, index of the first bad segment or None).
        """
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 3 or len(path) < 1 or not np.all(np.isfinite(path)):
            return False, 0
        if len(path) == 1:
            return (True, None) if self.point_free_fcl(path[0]) else (False, 0)
        ok, bad, _ = self._audit(path, resolution)
        return ok, bad

    def inspect_path(self, path: np.ndarray, resolution: float | None = None) -> PathInspection:
        """`validate_path` and the path's minimum clearance in one pass over the same segments.

        The clearance is the FCL distance of each segment's capsule, taken best first and skipped
        when a height bound proves a segment farther than the best so far.
        """
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 3 or len(path) < 1 or not np.all(np.isfinite(path)):
            return PathInspection(False, 0, float("nan"))
        if len(path) == 1:
            q = tuple(path[0].tolist())
            if not self.point_free_fcl(path[0]):
                return PathInspection(False, 0, 0.0)
            gap = float(self._vertical_gap(path[:1])[0])
            return PathInspection(True, None, self._distance(q, q, gap))
        ok, bad, gaps = self._audit(path, resolution)
        if not ok:
            return PathInspection(False, bad, 0.0)
        r = self.radius
        best = math.inf
        for s in np.argsort(gaps, kind="stable").tolist():
            a, b = tuple(path[s].tolist()), tuple(path[s + 1].tolist())
            if math.isfinite(best):
                reach = r + best  # a triangle closer than `best` lies within this of the axis
                top = box_max(
                    min(a[0], b[0]) - reach, max(a[0], b[0]) + reach,
                    min(a[1], b[1]) - reach, max(a[1], b[1]) + reach, *self._box_args,
                )
                if min(a[2], b[2]) - r - top >= best and not self._obstacles:
                    continue
            best = min(best, self._distance(a, b, min(gaps[s], best)))
        return PathInspection(True, None, best)

    def make_validity_fn(self) -> Callable[[np.ndarray], bool]:
        return self.point_free


def _box_gap(box: tuple, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance between the box (lo x, y, z, hi x, y, z) and the box [lo, hi]: a lower bound of
    the distance between anything inside them."""
    d = np.maximum(0.0, np.maximum(lo - np.array(box[3:]), np.array(box[:3]) - hi))
    return float(np.sqrt((d * d).sum()))
