"""The compiled fast path decides exactly as FCL does, on every query (no tolerance).

The fast path (single and batch queries) must equal the checker's own FCL path on every query.
That FCL path runs on seabed tiles; it must equal an independent reference with one BVH of the
whole seabed, except at exact tangencies (FCL distance under 1e-6 m), where two BVHs of the same
triangles may round FCL's bounding-volume tests differently.

The reference here shares nothing with `bench.collision` but the definition of the checker of
record: centre inside the bounds, the sphere's lowest point above the seabed at the centre
samples t = i / n (n = ceil(length / smallest cell)), no centre inside a closed obstacle, and no
FCL contact of the sphere or capsule with one BVH of the whole seabed mesh or with an obstacle.
Queries are random, near the surface, tangent to grid vertices within and just outside the fast
path's margin, zero-length and out of bounds, on every world kind, with radii 0-500 m.
"""

from __future__ import annotations

import functools
import math
import tempfile
from pathlib import Path

import fcl
import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench._collision_kernels import (
    BASE_MARGIN,
    dist2_point_triangle,
    dist2_segment_triangle,
    heights,
)
from bench.collision import CollisionChecker
from bench.plugins import load_registry
from bench.world import World
from tests.conftest import hill_world

RADII = st.one_of(st.sampled_from([0.0, 1.0, 50.0, 100.0, 250.0, 500.0]), st.floats(0.0, 500.0))
QUERIES = 150  # about this many points and segments of each kind per example


# -- the reference --------------------------------------------------------------------------------
def _bvh(mesh: trimesh.Trimesh) -> fcl.CollisionObject:
    model = fcl.BVHModel()
    model.beginModel(len(mesh.vertices), len(mesh.faces))
    model.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    model.endModel()
    return fcl.CollisionObject(model, fcl.Transform())


class Reference:
    """FCL and numpy only: one BVH for the whole seabed, trimesh containment for closed meshes."""

    def __init__(self, world: World):
        self.world = world
        self.seabed = _bvh(world.seabed_mesh)
        self.obstacles = [(_bvh(m), m, bool(m.is_watertight)) for m in world.obstacles]
        hf = world.heightfield
        self.step = float(min(np.diff(hf.x).min(), np.diff(hf.y).min()))

    def _shape(self, a: np.ndarray, b: np.ndarray, r: float) -> fcl.CollisionObject:
        d = b - a
        length = math.sqrt(float(d @ d))
        if length <= 1e-9:
            return fcl.CollisionObject(fcl.Sphere(r), fcl.Transform((a + b) / 2))
        w = d / length
        helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(helper, w)
        u /= np.linalg.norm(u)
        rot = np.column_stack([u, np.cross(w, u), w])  # the capsule's z axis onto the segment
        return fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(rot, (a + b) / 2))

    def segment_free(self, a: np.ndarray, b: np.ndarray, r: float) -> bool:
        lo, hi = self.world.bounds.copy()
        hi[2] -= r  # the whole sphere below the sea surface, the top of the bounds
        if np.any(a < lo) or np.any(a > hi) or np.any(b < lo) or np.any(b > hi):
            return False
        d = b - a
        n = max(1, math.ceil(math.sqrt(float(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)) / self.step))
        t = np.arange(n + 1) / n
        pts = a + t[:, None] * d
        if np.any(pts[:, 2] - r <= self.world.heightfield.height_at(pts[:, 0], pts[:, 1])):
            return False
        shape = self._shape(a, b, r)
        for obj, mesh, closed in self.obstacles:
            if closed and mesh.contains(np.array([a, b])).any():
                return False
            if fcl.collide(shape, obj, fcl.CollisionRequest(), fcl.CollisionResult()):
                return False
        return not fcl.collide(shape, self.seabed, fcl.CollisionRequest(), fcl.CollisionResult())

    def tangent(self, a: np.ndarray, b: np.ndarray, r: float) -> bool:
        """The sphere or capsule touches the seabed or an obstacle within 1e-6 m (or less)."""
        shape = self._shape(a, b, r)
        targets = [self.seabed, *(obj for obj, _, _ in self.obstacles)]
        return any(
            fcl.distance(shape, t, fcl.DistanceRequest(), fcl.DistanceResult()) < 1e-6 for t in targets
        )


# -- worlds of every kind (built once) ---------------------------------------------------------------
_TMP = Path(tempfile.mkdtemp(prefix="seabench-collision-"))


def _obstacle_files() -> str:
    box = trimesh.creation.box(extents=(900.0, 700.0, 600.0))  # closed
    box.export(_TMP / "box.stl")
    shell = trimesh.creation.box(extents=(800.0, 800.0, 800.0))
    shell.update_faces(np.arange(len(shell.faces)) >= 2)  # one side open: not watertight
    shell.apply_translation([2500.0, 1200.0, 200.0])
    shell.export(_TMP / "shell.stl")
    return f"{_TMP / 'box.stl'},{_TMP / 'shell.stl'}"


def _grid_file() -> str:
    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0:50, 0:61]
    z = -900.0 + 500.0 * np.sin(xx / 7.0) * np.cos(yy / 5.0) + 40.0 * rng.standard_normal(xx.shape)
    np.save(_TMP / "grid.npy", z)
    return str(_TMP / "grid.npy")


@functools.cache
def world_of(kind: str) -> World:
    registry = load_registry()
    small = {"extent": "8000,6000,2500"}
    if kind == "hills":
        return hill_world(3)
    if kind == "paper":
        return registry.make_world_factory("paper", resolution=500.0).build()
    if kind == "seamounts":
        return registry.make_world_factory("seamounts", count=5, resolution=250.0, **small).build()
    if kind == "canyon":
        return registry.make_world_factory("canyon", resolution=200.0, **small).build()
    if kind == "fractal":
        return registry.make_world_factory("fractal", resolution=250.0, **small).build()
    if kind == "grid":  # 37.5 m cells: the cell index takes the checked path, not the exact guess
        return registry.make_world_factory("grid", path=_grid_file(), cell_size=37.5).build()
    if kind == "mesh":  # a closed and an open obstacle on a procedural seabed
        return registry.make_world_factory(
            "mesh", base="seamounts", obstacles=_obstacle_files(), offset="4000,3000,300",
            seed=2, start="1000,1000,2000", goal="25000,15000,2000",
        ).build()
    raise KeyError(kind)


KINDS = ["hills", "paper", "seamounts", "canyon", "fractal", "grid", "mesh"]


@functools.cache
def reference_of(kind: str) -> Reference:
    return Reference(world_of(kind))


# -- query generators ---------------------------------------------------------------------------
def near_surface(world: World, r: float, rng: np.random.Generator, n: int) -> np.ndarray:
    """Centres a random height above or below `r` over the seabed, some within the margin."""
    lo, hi = world.bounds
    xy = rng.uniform(lo[:2], hi[:2], size=(n, 2))
    h = world.heightfield.height_at(xy[:, 0], xy[:, 1])
    tiny = rng.choice([0.0, 1e-4, -1e-4, 0.5 * BASE_MARGIN, -0.5 * BASE_MARGIN, 2 * BASE_MARGIN,
                       -2 * BASE_MARGIN], size=n)  # fmt: skip
    wide = rng.normal(0.0, 0.5 * r + 5.0, size=n)
    gap = np.where(rng.random(n) < 0.4, tiny, wide)
    return np.column_stack([xy, h + r + gap])


def near_vertex(world: World, r: float, rng: np.random.Generator, n: int) -> np.ndarray:
    """Centres at distance r + eps from a grid vertex, eps within and just outside the margin."""
    hf = world.heightfield
    i = rng.integers(0, len(hf.x), n)
    j = rng.integers(0, len(hf.y), n)
    v = np.column_stack([hf.x[i], hf.y[j], hf.z[j, i]])
    direction = rng.normal(size=(n, 3))
    direction[:, 2] = np.abs(direction[:, 2]) + 0.5  # mostly from above
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    eps = rng.choice([0.0, 1e-4, -1e-4, 0.5 * BASE_MARGIN, -0.5 * BASE_MARGIN, 3 * BASE_MARGIN,
                      -3 * BASE_MARGIN, 1.0], size=n)  # fmt: skip
    return v + direction * (r + eps)[:, None]


def along_normal(world: World, r: float, rng: np.random.Generator, n: int) -> np.ndarray:
    """Centres r + eps along the normal of a random point of a random seabed triangle."""
    mesh = world.seabed_mesh
    face = rng.integers(0, len(mesh.faces), n)
    tri = mesh.vertices[mesh.faces[face]]
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1.0
    u[flip], w[flip] = 1.0 - u[flip], 1.0 - w[flip]
    foot = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + w[:, None] * (tri[:, 2] - tri[:, 0])
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal *= np.sign(normal[:, 2:3]) / np.linalg.norm(normal, axis=1, keepdims=True)
    eps = rng.choice([0.0, 1e-4, -1e-4, 0.5 * BASE_MARGIN, -0.5 * BASE_MARGIN, 3 * BASE_MARGIN,
                      -3 * BASE_MARGIN], size=n)  # fmt: skip
    return foot + normal * (r + eps)[:, None]


def anywhere(world: World, rng: np.random.Generator, n: int) -> np.ndarray:
    lo, hi = world.bounds
    pad = 0.03 * (hi - lo)
    return rng.uniform(lo - pad, hi + pad, size=(n, 3))


def near_obstacles(world: World, r: float, rng: np.random.Generator, n: int) -> np.ndarray:
    if not world.obstacles:
        return anywhere(world, rng, n)
    boxes = [m.bounds for m in world.obstacles]
    pick = rng.integers(0, len(boxes), n)
    lo = np.array([boxes[k][0] for k in pick]) - r - 50.0
    hi = np.array([boxes[k][1] for k in pick]) + r + 50.0
    return rng.uniform(lo, hi)


def make_points(world: World, r: float, rng: np.random.Generator, n: int) -> np.ndarray:
    parts = [
        near_surface(world, r, rng, n), near_vertex(world, r, rng, n),
        along_normal(world, r, rng, n), anywhere(world, rng, n // 2),
    ]  # fmt: skip
    if world.obstacles:
        parts.append(near_obstacles(world, r, rng, n))
    return np.concatenate(parts)


def make_segments(world: World, r: float, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    a = make_points(world, r, rng, n)
    m = len(a)
    length = rng.choice([0.0, 1.0, 30.0, 250.0, 1000.0, 4000.0], size=m) * rng.uniform(0.5, 1.5, m)
    direction = rng.normal(size=(m, 3))
    direction[:, 2] *= rng.choice([0.0, 0.2, 1.0], size=m)  # many level or gently sloping
    direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-12)
    b = a + direction * length[:, None]
    # grazing: the midpoint of a level segment passes at r + eps over a grid vertex
    k = m // 3
    over = near_vertex(world, r, rng, k)
    half = np.column_stack([rng.normal(size=(k, 2)), np.zeros(k)])
    half *= (rng.uniform(20.0, 800.0, k) / np.maximum(np.linalg.norm(half, axis=1), 1e-12))[:, None]
    return np.concatenate([a, over - half]), np.concatenate([b, over + half])


def _disagreements(kind: str, r: float, seed: int, tile_cells: int) -> tuple[list, CollisionChecker]:
    """Queries where the fast path (single and batch) differs from the checker's FCL path, or the
    checker's FCL path (seabed tiles) from the independent reference (one BVH) other than at a
    tangency FCL itself rounds either way (distance within 1e-6 m of touching)."""
    world = world_of(kind)
    ref = reference_of(kind)
    checker = CollisionChecker(world, r, tile_cells=tile_cells)
    rng = np.random.default_rng(seed)
    bad = []
    pts = make_points(world, r, rng, QUERIES // 4)
    a, b = make_segments(world, r, rng, QUERIES // 4)
    a, b = np.concatenate([pts, a]), np.concatenate([pts, b])
    batch = np.concatenate([checker.points_free(pts), checker.segments_free(a[len(pts) :], b[len(pts) :])])
    for n, (p, q) in enumerate(zip(a, b, strict=True)):
        fast = checker.point_free(p) if n < len(pts) else checker.segment_free(p, q)
        tp, tq = tuple(p.tolist()), tuple(q.tolist())  # as the OMPL adapter passes them
        as_tuples = checker.point_free(tp) if n < len(pts) else checker.segment_free(tp, tq)
        record = checker.segment_free_fcl(p, q)
        if not (fast == as_tuples == batch[n] == record):
            bad.append(("fast path", p.tolist(), q.tolist(), bool(fast), bool(as_tuples), bool(batch[n]), record))
        if record != ref.segment_free(p, q, r) and not ref.tangent(p, q, r):
            bad.append(("fcl tiles", p.tolist(), q.tolist(), record))
    return bad, checker


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(KINDS), r=RADII, seed=st.integers(0, 2**31), tiles=st.sampled_from([3, 32]))
def test_fast_path_agrees_with_fcl_everywhere(kind: str, r: float, seed: int, tiles: int) -> None:
    bad, _ = _disagreements(kind, r, seed, tiles)
    assert bad == []


def test_margin_band_goes_to_fcl_and_agrees() -> None:
    """Tangent queries inside the margin reach FCL (so that path is exercised) and agree."""
    fcl_calls = 0
    for kind in KINDS:
        bad, checker = _disagreements(kind, 100.0, 11, 8)
        assert bad == [], kind
        fcl_calls += checker.fcl_calls
    assert fcl_calls > 20


def test_radius_zero_edge_cases() -> None:
    world = world_of("hills")
    ref = reference_of("hills")
    checker = CollisionChecker(world, 0.0)
    hf = world.heightfield
    i, j = 17, 9
    v = np.array([hf.x[i], hf.y[j], hf.z[j, i]])
    cases = [
        (v, v),  # on the surface: the height test says collision
        (v + [0, 0, 1e-9], v + [0, 0, 1e-9]),
        (v + [-300.0, 0, 0.005], v + [300.0, 0, 0.005]),  # grazing a vertex within the margin
        (v + [-300.0, 40.0, -50.0], v + [300.0, 40.0, 80.0]),  # crossing the surface
        (v + [0, 0, 500.0], v + [0, 0, 500.0]),
    ]
    for a, b in cases:
        a, b = np.asarray(a, float), np.asarray(b, float)
        assert checker.segment_free(a, b) == ref.segment_free(a, b, 0.0), (a, b)
    assert not checker.point_free(v)
    assert checker.point_free(v + [0, 0, 500.0])


# -- the exact distances of the fast path --------------------------------------------------------
finite = st.floats(-1000.0, 1000.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(finite, min_size=15, max_size=15))
def test_segment_triangle_distance_is_the_minimum(c: list[float]) -> None:
    """Exact distance <= every sampled pair's distance, and >= the sampled minimum minus the
    sampling step (the distance is 1-Lipschitz in the segment parameter times its length)."""
    a, b, v0, v1, v2 = (np.array(c[3 * k : 3 * k + 3]) for k in range(5))
    if np.linalg.norm(np.cross(v1 - v0, v2 - v0)) < 1e-3:
        return  # degenerate triangle
    exact = math.sqrt(dist2_segment_triangle(*a, *b, *v0, *v1, *v2))
    n = 400
    t = np.linspace(0.0, 1.0, n + 1)
    samples = [math.sqrt(dist2_point_triangle(*(a + s * (b - a)), *v0, *v1, *v2)) for s in t]
    step = np.linalg.norm(b - a) / n
    assert exact <= min(samples) + 1e-9 * (1 + min(samples))
    assert exact >= min(samples) - step / 2 - 1e-9


@settings(max_examples=200, deadline=None)
@given(st.lists(finite, min_size=12, max_size=12))
def test_point_triangle_distance_matches_barycentric_search(c: list[float]) -> None:
    p, v0, v1, v2 = (np.array(c[3 * k : 3 * k + 3]) for k in range(4))
    if np.linalg.norm(np.cross(v1 - v0, v2 - v0)) < 1e-3:
        return
    exact = math.sqrt(dist2_point_triangle(*p, *v0, *v1, *v2))
    u, w = np.meshgrid(np.linspace(0, 1, 301), np.linspace(0, 1, 301))
    keep = u + w <= 1.0
    q = v0 + u[keep, None] * (v1 - v0) + w[keep, None] * (v2 - v0)
    brute = np.linalg.norm(q - p, axis=1).min()
    spacing = (np.linalg.norm(v1 - v0) + np.linalg.norm(v2 - v0)) / 300
    assert exact <= brute + 1e-9 * (1 + brute)
    assert exact >= brute - spacing - 1e-9


def test_heights_are_bitwise_those_of_height_at() -> None:
    for kind in ("paper", "grid"):
        world = world_of(kind)
        checker = world.checker(50.0)
        x, y, z, *_, fpar, _stack, _obs = checker.kernel_args
        rng = np.random.default_rng(3)
        lo, hi = world.bounds
        px = np.concatenate([rng.uniform(lo[0] - 100, hi[0] + 100, 20000), x, np.nextafter(x, -np.inf)])
        py = np.concatenate([rng.uniform(lo[1] - 100, hi[1] + 100, 20000), y[: len(x) % len(y)],
                             rng.choice(y, len(x) * 2 - len(x) % len(y))])  # fmt: skip
        np.testing.assert_array_equal(heights(x, y, z, fpar, px, py), world.heightfield.height_at(px, py))


def test_single_queries_count_effort() -> None:
    checker = CollisionChecker(world_of("hills"), 100.0)
    a, b = np.array([1000.0, 4000.0, 1400.0]), np.array([2000.0, 4500.0, 1450.0])
    checker.point_free(a)
    checker.segment_free(a, b)
    checker.segments_free(np.array([a, a]), np.array([b, a]))
    assert checker.effort.point_checks == 1
    assert checker.effort.segment_checks == 3
    assert checker.effort.swept_length_m == pytest.approx(2 * np.linalg.norm(b - a))


def test_seabed_tiles_grow_with_the_queried_area_only() -> None:
    world = world_of("paper")
    checker = CollisionChecker(world, 100.0, tile_cells=4)
    total = checker.tiles.shape[0] * checker.tiles.shape[1]
    hf = world.heightfield
    corner = np.array([hf.x[2], hf.y[2], hf.z[2, 2] + 101.0])  # 1 m over a vertex
    checker.point_free_fcl(corner)
    assert 0 < len(checker.tiles) <= 4 < total
    built = len(checker.tiles)
    high = corner + [0.0, 0.0, 1000.0]  # the broad phase skips tiles far below the capsule
    assert checker.segment_free_fcl(high, high + [400.0, 300.0, 0.0])
    assert len(checker.tiles) == built


# -- path inspection ----------------------------------------------------------------------------
def _random_path(world: World, r: float, rng: np.random.Generator, n: int) -> np.ndarray:
    lo, hi = world.bounds
    xy = np.sort(rng.uniform(lo[:2], hi[:2], size=(n, 2)), axis=0)
    h = world.heightfield.height_at(xy[:, 0], xy[:, 1])
    z = np.minimum(h + r + rng.uniform(20.0, 900.0, n), hi[2] - r)
    return np.column_stack([xy, z])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["hills", "paper", "mesh", "grid"]), r=st.sampled_from([0.0, 50.0, 100.0]),
       seed=st.integers(0, 2**31))  # fmt: skip
def test_inspect_path_is_validate_path_plus_exact_clearance(kind: str, r: float, seed: int) -> None:
    world = world_of(kind)
    ref = reference_of(kind)
    checker = CollisionChecker(world, r)
    rng = np.random.default_rng(seed)
    path = _random_path(world, r, rng, int(rng.integers(2, 12)))
    got = checker.inspect_path(path, 50.0)
    assert (got.collision_free, got.first_bad_segment) == checker.validate_path(path, 50.0)
    if not got.collision_free:
        assert got.min_clearance_m == 0.0
        return
    # the least FCL distance of every segment's capsule to the one-BVH seabed and the obstacles
    targets = [ref.seabed, *(obj for obj, _, _ in ref.obstacles)]
    want = min(
        fcl.distance(ref._shape(a, b, r), t, fcl.DistanceRequest(), fcl.DistanceResult())
        for a, b in zip(path[:-1], path[1:], strict=True)
        for t in targets
    )
    assert got.min_clearance_m == pytest.approx(max(want, 0.0), rel=1e-6, abs=1e-6)
    pairs = zip(path[:-1], path[1:], strict=True)
    samples = np.concatenate([a + np.linspace(0, 1, 20)[:, None] * (b - a) for a, b in pairs])
    # no gap between samples (FCL's capsule distance is GJK: accurate to about 1e-5 m)
    assert got.min_clearance_m <= checker.clearance(samples).min() + 1e-4


def test_inspect_path_of_a_colliding_and_a_degenerate_path() -> None:
    world = world_of("hills")
    checker = CollisionChecker(world, 100.0)
    hf = world.heightfield
    j, i = np.unravel_index(np.argmax(hf.z), hf.z.shape)
    inside = np.array([hf.x[i], hf.y[j], hf.z[j, i] - 50.0])  # in the highest hill
    path = np.array([[500.0, 500.0, 1490.0], [1500.0, 500.0, 1490.0], inside])  # 1500 m: the surface - r
    assert checker.segment_free(path[0], path[1])
    got = checker.inspect_path(path)
    assert got == checker.inspect_path(path) and not got.collision_free
    assert got.first_bad_segment == 1 and got.min_clearance_m == 0.0
    assert checker.inspect_path(np.zeros((0, 3))).collision_free is False
    one = checker.inspect_path(path[:1])
    assert one.collision_free and one.min_clearance_m == pytest.approx(checker.clearance(path[:1])[0])


def test_single_queries_take_arrays_and_tuples_and_refuse_garbage() -> None:
    checker = CollisionChecker(world_of("hills"), 100.0)
    above = np.array([1000.0, 4000.0, 1000.0])  # the seabed is at 342 m there, the top at 1600 m
    assert checker.point_free(above) and checker.point_free(tuple(above.tolist()))
    assert checker.point_free([1000, 4000, 1000])  # anything numpy reads as three numbers
    assert not checker.point_free((1000.0, 4000.0, 400.0))  # 58 m above the seabed: too close
    for bad in [(math.nan, 4000.0, 1000.0), (1000.0, math.inf, 1000.0), (1e308, 1e308, 1e308)]:
        assert not checker.point_free(bad) and not checker.segment_free(bad, tuple(above.tolist()))
    for garbage in [("a", 1.0, 2.0), (None, 1.0, 2.0), (1.0, 2.0), [1.0, 2.0, 3.0, 4.0], "abc"]:
        with pytest.raises((TypeError, ValueError)):
            checker.point_free(garbage)
        with pytest.raises((TypeError, ValueError)):
            checker.segment_free(above, garbage)
