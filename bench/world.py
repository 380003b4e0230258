"""A built world: seabed, extra obstacles, bounds, default start and goal, lattice spacing.

World plugins are `WorldFactory` subclasses (constructor parameters are the configuration) whose
`build()` returns a `World`. Collision checkers and lattices are cached per safety radius.

The top of the bounds is the sea surface (`surface_z`): a vehicle's safety sphere must stay
below it (z + r <= surface_z), and seabed at or above it is land. Worlds built from geographic
data carry their projection (`geo`) and may carry the currents of the same ocean model
(`currents`, a current factory the harness uses when the experiment chooses none).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar, cast

import numpy as np

from bench.effort import EffortCounter
from bench.errors import WorldError
from bench.geo import in_convention
from bench.params import Parameterized
from bench.terrain import Heightfield, read_only

if TYPE_CHECKING:
    import trimesh

    from bench.collision import CollisionChecker
    from bench.currents import CurrentFactory
    from bench.geo import GeoFrame
    from bench.lattice import Lattice
    from bench.vehicle import Vehicle

T = TypeVar("T")


@dataclass
class CacheLedger:
    """Build times and collision queries of a world's shared caches (collision model, lattice
    tables) and which of them the current planner used: so preparation is charged to every planner
    that needs it, whoever happened to build it first."""

    build_s: dict[str, float] = field(default_factory=dict)  # exclusive of nested builds
    build_checks: dict[str, int] = field(default_factory=dict)  # queries of each build, exclusive
    depends: dict[str, set[str]] = field(default_factory=dict)  # caches used to build each one
    uses: set[str] = field(default_factory=set)
    _stack: list[float] = field(default_factory=list)  # nested build time of open builds

    @contextlib.contextmanager
    def building(self, key: str) -> Iterator[EffortCounter]:
        """Time the build of cache `key`, minus the caches built inside it (no double charge).

        Yields the counter the build's collision queries must go to (the caller routes them: see
        `Lattice._shared`); nested builds route theirs to their own counters, so each build's
        count is its own."""
        counter = EffortCounter()
        t0 = time.perf_counter()
        outer_uses, self.uses = self.uses, set()
        self._stack.append(0.0)
        try:
            yield counter
        finally:
            nested = self._stack.pop()
            total = time.perf_counter() - t0
            self.build_s[key] = max(total - nested, 0.0)
            self.build_checks[key] = counter.checks
            self.depends[key] = self.uses  # what it was built from (transitively)
            self.uses = outer_uses | self.depends[key] | {key}
            if self._stack:
                self._stack[-1] += total

    def used(self, key: str) -> None:
        """A planner used cache `key`: it is charged for it and for what it was built from."""
        self.uses.add(key)
        self.uses |= self.depends.get(key, set())

    def building_now(self) -> bool:
        return bool(self._stack)

    def charge(self, keys: set[str]) -> float:
        return float(sum(self.build_s.get(k, 0.0) for k in keys))

    def charge_checks(self, keys: set[str]) -> int:
        """Collision queries made to build the caches `keys`."""
        return int(sum(self.build_checks.get(k, 0) for k in keys))


# A start and goal closer than this (metres) are refused: the default goal tolerance is 1 m, so
# such a problem is solved before planning starts and would record a free 0 m "success".
MIN_START_GOAL_DISTANCE = 1.0


_SHAPES = {"bounds": (2, 3), "start": (3,), "goal": (3,), "lattice_spacing": (3,)}


@dataclass(eq=False)
class World:
    name: str
    heightfield: Heightfield
    bounds: np.ndarray  # (2, 3): low corner, high corner (metres)
    start: np.ndarray  # (3,)
    goal: np.ndarray  # (3,)
    lattice_spacing: np.ndarray  # lambda = (lambda1, lambda2, lambda3), metres
    obstacles: list[trimesh.Trimesh] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    geo: GeoFrame | None = None  # lon/lat <-> world x/y, for worlds from geographic data
    currents: CurrentFactory | None = None  # the world's own currents (e.g. its ocean model)
    endpoint_problem: str = ""  # why the default start/goal could not be placed ("" if fine)
    info: dict[str, Any] = field(default_factory=dict)  # extra summary lines (source, distortion)
    ledger: CacheLedger = field(default_factory=CacheLedger, repr=False)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    def __setattr__(self, name: str, value: Any) -> None:
        """Its arrays are read-only (`bench.terrain.read_only`), also when replaced later (a
        suite problem's own start and goal): a plugin cannot change what another trial sees."""
        if name in _SHAPES:
            value = read_only(np.asarray(value, dtype=float).reshape(_SHAPES[name]))
        if name == "obstacles":  # when the world is made and when a plugin sets them later
            value = list(value)
            for n, mesh in enumerate(value, start=1):
                problem = obstacle_problem(mesh)
                if problem:
                    raise WorldError(f"world {self.name!r}: obstacle {n}{_mesh_name(mesh)} {problem}")
                mesh.vertices.flags.writeable = False  # the checker's containment test reads them
                mesh.faces.flags.writeable = False
        super().__setattr__(name, value)

    def __post_init__(self) -> None:
        # unset (NaN) endpoints are allowed only with the reason they could not be placed, so
        # `summary` still describes the world; `check_endpoints` then refuses it
        labels = ("bounds", "lattice_spacing") if self.endpoint_problem else (
            "bounds", "start", "goal", "lattice_spacing")
        for label in labels:
            if not np.all(np.isfinite(getattr(self, label))):
                raise WorldError(f"world {self.name!r}: {label} must be finite, got {_fmt(getattr(self, label))}")
        if np.any(self.bounds[1] <= self.bounds[0]):
            raise WorldError(f"world {self.name!r} has empty bounds {self.bounds.tolist()}")
        if np.any(self.lattice_spacing <= 0):
            raise WorldError("lattice spacing must be positive")
        if not self.endpoint_problem:
            check_start_goal(self.start, self.goal, self.name)
        from bench.lattice import check_lattice_size

        check_lattice_size(self.bounds, self.lattice_spacing, f"the lattice of world {self.name!r}")

    @property
    def identity(self) -> str:
        """The terrain's identity, from its content: seabed grid, bounds, obstacles and
        geographic frame (not the endpoints, which the problems of one terrain change). Computed
        once (shared by the problems of a suite terrain, whose copies share the cache)."""
        if "identity" not in self._cache:
            import hashlib

            sha = hashlib.sha256()
            hf = self.heightfield
            for array in (hf.x, hf.y, hf.z, self.bounds):
                sha.update(np.ascontiguousarray(array, dtype=float).tobytes())
            for mesh in self.obstacles:
                sha.update(np.ascontiguousarray(mesh.vertices, dtype=float).tobytes())
                sha.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
            if self.geo is not None:
                sha.update(repr(sorted(self.geo.to_dict().items())).encode())
            self._cache["identity"] = f"{self.name}:{sha.hexdigest()[:16]}"
        return self._cache["identity"]

    @property
    def surface_z(self) -> float:
        """World z of the sea surface (the top of the bounds)."""
        return float(self.bounds[1, 2])

    def depth_below_surface(self, z: float) -> float:
        return self.surface_z - float(z)

    def land_mask(self) -> np.ndarray:
        """(ny, nx) True where the seabed reaches the sea surface: land."""
        return self.heightfield.z >= self.surface_z

    @property
    def seabed_mesh(self) -> trimesh.Trimesh:
        return self.heightfield.to_mesh()

    def cached(self, key: str, build: Callable[[], T]) -> T:
        """A shared cache entry of this world, built once; its build time goes in the ledger."""
        if key in self._cache:
            self.ledger.used(key)
            return self._cache[key]
        with self.ledger.building(key):
            value = build()
        self._cache[key] = value
        return value

    def checker(self, radius: float) -> CollisionChecker:
        from bench.collision import CollisionChecker

        r = float(radius)
        return self.cached(f"checker(r={r:g})", lambda: CollisionChecker(self, r))

    def lattice(self, radius: float) -> Lattice:
        from bench.lattice import Lattice

        r = float(radius)
        return self.cached(f"lattice(r={r:g})", lambda: Lattice(self, self.checker(r)))

    def check_endpoints(self, radius: float) -> None:
        """Reject a start or goal that is not in the water with room for the safety sphere.

        The rule: inside the bounds, not on land, the sphere below the sea surface
        (z + r <= surface_z) and free of the seabed and obstacles. Messages speak of depths below
        sea level, which is what a user of real data knows.
        """
        if self.endpoint_problem:
            raise WorldError(self.endpoint_problem)
        check_start_goal(self.start, self.goal, self.name)
        checker = self.checker(radius)
        for label, point in (("start", self.start), ("goal", self.goal)):
            problem = self.endpoint_issue(point, radius, label)
            if problem:
                raise WorldError(problem)
            if not checker.points_free(point[None])[0]:
                seabed = float(self.heightfield.height_at(point[0], point[1]))
                raise WorldError(
                    f"{label} {_fmt(point)} collides with the seabed or an obstacle: it is "
                    f"{self.depth_below_surface(point[2]):.0f} m below sea level where the "
                    f"seabed is {self.depth_below_surface(seabed):.0f} m deep (safety radius "
                    f"{radius:g} m)"
                )

    def endpoint_issue(self, point: np.ndarray, radius: float, label: str) -> str:
        """Why `point` cannot be an endpoint by the bounds, land and surface rules ("" if it can)."""
        if not np.all(np.isfinite(point)):
            return f"{label} is not set"
        if np.any(point[:2] < self.bounds[0, :2]) or np.any(point[:2] > self.bounds[1, :2]):
            return (
                f"{label} {_fmt(point)} is outside the world, which spans x "
                f"{self.bounds[0, 0]:.0f}..{self.bounds[1, 0]:.0f} m and y "
                f"{self.bounds[0, 1]:.0f}..{self.bounds[1, 1]:.0f} m"
            )
        seabed = float(self.heightfield.height_at(point[0], point[1]))
        if seabed >= self.surface_z:
            return f"{label} {_fmt(point)} is on land"
        depth = self.depth_below_surface(point[2])
        if point[2] + radius > self.surface_z:
            return (
                f"{label} {_fmt(point)} is {depth:.0f} m below sea level: the {radius:g} m "
                f"safety sphere must stay below the surface (depth >= {radius:g} m)"
            )
        if point[2] < self.bounds[0, 2] or point[2] - radius <= seabed:
            return (
                f"{label} {_fmt(point)} is {depth:.0f} m below sea level, inside the seabed, "
                f"which is {self.depth_below_surface(seabed):.0f} m deep there (safety radius "
                f"{radius:g} m): collides with the seabed"
            )
        return ""

    def all_meshes(self) -> trimesh.Trimesh:
        """Seabed plus obstacles as one mesh, for export and display."""
        import trimesh

        # trimesh annotates concatenate with its base class; meshes concatenate to a Trimesh
        return cast("trimesh.Trimesh", trimesh.util.concatenate([self.seabed_mesh, *self.obstacles]))

    def summary(self, radius: float) -> dict[str, Any]:
        """Plain values describing the world; computed even when its endpoints are unusable."""
        lattice = self.lattice(radius)
        z = self.heightfield.z
        land = self.land_mask()
        extent = self.bounds[1] - self.bounds[0]
        out: dict[str, Any] = {
            "world": self.name,
            "extent_m": self.bounds.tolist(),
            "extent_km": [float(v) / 1000.0 for v in extent[:2]],
            "surface_z_m": self.surface_z,
            "seabed_z_range_m": [float(z.min()), float(z.max())],
            "depth_range_m": [
                float(self.surface_z - z[~land].max()) if (~land).any() else float("nan"),
                float(self.surface_z - z.min()),
            ],
            "water_fraction": float(1.0 - land.mean()),
            "land_fraction": float(land.mean()),
            "height_grid": [len(self.heightfield.x), len(self.heightfield.y)],
            "obstacles": len(self.obstacles),
            "lattice_spacing_m": self.lattice_spacing.tolist(),
            "lattice_shape": list(lattice.shape),
            "free_node_fraction": float(lattice.node_free.mean()),
        }
        if self.geo is not None:
            out.update(self.geo_summary())
        out.update(self.info)
        if self.currents is not None:
            out["currents"] = repr(self.currents)
        if self.endpoint_problem:
            out["endpoints"] = self.endpoint_problem
        else:
            out["start_m"] = self.start.tolist()
            out["goal_m"] = self.goal.tolist()
            out["start_depth_m"] = self.depth_below_surface(self.start[2])
            out["goal_depth_m"] = self.depth_below_surface(self.goal[2])
            out["straight_line_m"] = float(np.linalg.norm(self.goal - self.start))
        return out

    def geo_summary(self) -> dict[str, Any]:
        """Projection, lon/lat extent and the projection's largest scale error over the grid.

        All three are taken on the world's outer edge: with no pole inside (`bench.geo` refuses
        grids that reach one) the extremes of longitude and latitude lie on it, and so does the
        point farthest from the centre, where the azimuthal projection's scale error is largest.
        `lon_range` is [west, east] in the data's longitude convention (`lon_convention`); west >
        east means it crosses the antimeridian (or, in 0..360, the prime meridian).
        """
        if self.geo is None:
            return {}
        hf = self.heightfield
        ex = np.concatenate([hf.x, hf.x, np.full(len(hf.y), hf.x[0]), np.full(len(hf.y), hf.x[-1])])
        ey = np.concatenate([np.full(len(hf.x), hf.y[0]), np.full(len(hf.x), hf.y[-1]), hf.y, hf.y])
        lon, lat = self.geo.to_lonlat(ex, ey)
        out = {
            "projection": self.geo.description,
            "lon_convention": self.geo.convention,
            "lon_range": self.geo.lon_range(lon),
            "lat_range": [float(lat.min()), float(lat.max())],
            "max_scale_error_pct": 100.0 * self.geo.scale_error(lon, lat),
        }
        if self.endpoint_problem == "":
            for label, point in (("start", self.start), ("goal", self.goal)):
                plon, plat = self.geo.to_lonlat(point[0], point[1])
                plon = in_convention(plon, self.geo.lon_west)
                out[f"{label}_geo"] = [float(plon), float(plat), self.depth_below_surface(point[2])]
        return out


class WorldFactory(Parameterized):
    """Base class of world plugins: parameters in `__init__`, terrain built in `build()`.

    A subclass's `build` may take the experiment's vehicle, `build(self, vehicle=None)` (a
    parameter named `vehicle`): `build_world` then passes it, so the default endpoints can leave
    room for that vehicle (its safety radius, minimum altitude and depth band). A `build(self)`
    without it keeps working.
    """

    def build(self) -> World:
        raise NotImplementedError


class ClearProblemWarning(UserWarning):
    """A world's default problem is trivial: the straight line from start to goal is free."""


def takes_vehicle(factory: WorldFactory) -> bool:
    """Whether the factory's `build` has a parameter named `vehicle` (passable by keyword)."""
    import inspect

    try:
        params = inspect.signature(factory.build).parameters
    except (TypeError, ValueError):  # a builtin or an odd callable: call it the old way
        return False
    param = params.get("vehicle")
    return param is not None and param.kind in (
        inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY
    )


def build_world(factory: WorldFactory, vehicle: Vehicle | None = None) -> World:
    """`factory.build(vehicle=vehicle)` when its `build` takes a vehicle, else `factory.build()`:
    the one way every caller (harness, CLI, suites, remote workers) builds a world."""
    if vehicle is not None and takes_vehicle(factory):
        build: Callable[..., World] = factory.build  # its signature is read at run time
        return build(vehicle=vehicle)
    return factory.build()


FLAT_TOLERANCE = 1e-9  # relative to the mesh's size: thinner than this encloses no volume


def obstacle_problem(mesh: Any) -> str:
    """Why `mesh` cannot be an obstacle ("" if it can), as the end of a sentence naming it.

    An obstacle is a `trimesh.Trimesh` with finite vertices, faces that index them, no face of
    zero area and some thickness (not all its vertices in one plane); a closed one must be wound
    outward (positive volume), which its containment test and `is_volume` assume. An open mesh
    (a shell) is allowed: FCL tests its surface. Nothing is repaired here (docs/worlds.md)."""
    import trimesh

    if not isinstance(mesh, trimesh.Trimesh):
        return f"is a {type(mesh).__name__}, not a trimesh.Trimesh"
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if faces.size == 0:
        return "has no faces"
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        return f"has vertices of shape {vertices.shape} and faces of shape {faces.shape}, not (n, 3)"
    if faces.min() < 0 or faces.max() >= len(vertices):
        return f"has faces that index vertices outside its {len(vertices)} vertices"
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        return (f"has {_count(int(bad.sum()), 'vertex', 'vertices')} with NaN or infinite coordinates "
                f"(the first is vertex {int(np.argmax(bad))})")
    used = vertices[np.unique(faces)]
    if len(used) < 4:
        return f"has {len(used)} vertices: a solid needs at least 4"
    zero = ~mesh.nondegenerate_faces()
    if zero.any():
        return (f"has {_count(int(zero.sum()), 'face', 'faces')} of zero area (the first is face "
                f"{int(np.argmax(zero))}): "
                "remove them (trimesh: mesh.update_faces(mesh.nondegenerate_faces()))")
    size = float(np.ptp(used, axis=0).max())
    thickness = np.linalg.svd(used - used.mean(axis=0), compute_uv=False)[-1] / np.sqrt(len(used))
    if not thickness > FLAT_TOLERANCE * size:
        return "is flat (all its vertices lie in one plane): it encloses no volume; give it a thickness"
    if mesh.is_watertight:
        if not mesh.is_winding_consistent:
            return "is closed but its faces are wound inconsistently (trimesh: mesh.fix_normals())"
        if not mesh.volume > 0:
            return (f"is closed with volume {mesh.volume:.6g} m^3: its faces are wound inward "
                    "(trimesh: mesh.fix_normals() turns them outward)")
    return ""


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _mesh_name(mesh: Any) -> str:
    """" (name)" from the mesh's metadata (a file name), "" without one; one short line."""
    metadata = getattr(mesh, "metadata", None)
    name = metadata.get("name") if isinstance(metadata, dict) else None
    if not isinstance(name, str) or not name.isprintable() or not name.strip():
        return ""
    return f" ({name[:60]})"


def parse_point(value: Any, label: str) -> np.ndarray | None:
    """Accept `None`, a 3-sequence or an "x,y,z" string (metres)."""
    if value is None:
        return None
    if isinstance(value, str):
        parts = [p for p in value.replace(" ", "").split(",") if p]
    else:
        parts = list(value)
    try:
        point = np.array([float(p) for p in parts], dtype=float)
    except (TypeError, ValueError):
        raise WorldError(f"{label} must be x,y,z in metres, got {value!r}") from None
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise WorldError(f"{label} must be three finite numbers x,y,z in metres, got {value!r}")
    return point


def check_start_goal(start: np.ndarray, goal: np.ndarray, name: str = "") -> None:
    """A start and goal at least `MIN_START_GOAL_DISTANCE` apart, else a one-line WorldError."""
    gap = float(np.linalg.norm(np.asarray(goal, float) - np.asarray(start, float)))
    if not gap >= MIN_START_GOAL_DISTANCE:
        where = f"world {name!r}: " if name else ""
        raise WorldError(
            f"{where}start {_fmt(start)} and goal {_fmt(goal)} are {gap:.3g} m apart; they must be "
            f"at least {MIN_START_GOAL_DISTANCE:g} m apart (a trivial problem measures nothing)"
        )


def _fmt(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.0f}" for v in np.ravel(p)) + ")"
