"""Worlds from mesh files (anything trimesh loads: STL, OBJ, PLY, GLB).

A `seabed` mesh is rasterised to a height grid (the highest surface over each grid column),
because collision checking and the lattice need a 2.5-D seabed; `obstacles` (a wreck, a pillar)
stay true meshes in `World.obstacles`. `scale` then `offset` apply to every mesh file. With a
seabed mesh, the frame is shifted so that its bounding box starts at the origin (obstacles move
with it); without one, the seabed and frame come from the `base` world and obstacles are placed
in its coordinates.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from bench.errors import WorldError
from bench.hookspecs import hookimpl
from bench.input_files import readable_file
from bench.params import Constraint, Interval, Text
from bench.registry import WorldSpec
from bench.terrain import Heightfield
from bench.world import World, WorldFactory, parse_point
from worlds._terrain_gen import (
    DEFAULT_RADIUS,
    ENDPOINTS,
    POINT,
    SEED,
    assemble,
    feasible_nodes,
    grid_axes,
    parse_spacing,
)
from worlds.grid import fill_nearest

if TYPE_CHECKING:
    import trimesh

FLAT = {"extent": (22000.0, 20000.0, 2000.0), "seabed": 100.0}  # the `base="flat"` world
MAX_PAIRS = 2_000_000  # (triangle, grid point) candidates handled per rasterisation chunk


def load_mesh(path: str | Path, label: str) -> trimesh.Trimesh:
    """The mesh of a file, its vertices merged as trimesh does by default, after checking them:
    trimesh's own processing silently drops NaN vertices and their faces (a box with a hole)."""
    import trimesh

    file = readable_file(path, f"{label} mesh", WorldError)
    try:
        mesh = trimesh.load(file, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise WorldError(f"cannot read {label} mesh {file}: {reason}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise WorldError(f"{label} mesh {file} has no triangles")
    bad = ~np.isfinite(mesh.vertices).all(axis=1)
    if bad.any():
        raise WorldError(f"{label} mesh {file} has {int(bad.sum())} of {len(bad)} vertices with NaN "
                         f"or infinite coordinates (the first is vertex {int(np.argmax(bad))})")
    mesh.process()
    return mesh


def load_obstacle(path: str | Path) -> trimesh.Trimesh:
    """An obstacle mesh file, checked as `World` checks every obstacle; a closed mesh wound
    inward or inconsistently is turned outward (`fix_normals`: the same surface, so nothing the
    checker sees changes), anything else wrong is refused naming the file."""
    from bench.world import obstacle_problem

    mesh = load_mesh(path, "obstacle")
    if mesh.is_watertight and (not mesh.is_winding_consistent or not mesh.volume > 0):
        mesh.fix_normals()
    problem = obstacle_problem(mesh)
    if problem:
        raise WorldError(f"obstacle mesh {Path(path).expanduser()} {problem}")
    return mesh


def rasterise_top(mesh: trimesh.Trimesh, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Highest z of the triangles covering each grid point (-inf where none), shape (ny, nx).

    Vectorised over (triangle, grid point) pairs from each triangle's bounding box, with a
    barycentric inside test; near-vertical triangles are skipped (their neighbours cover them).
    """
    tri = mesh.vertices[mesh.faces]  # (m, 3, 3)
    dx, dy = x[1] - x[0], y[1] - y[0]
    lo, hi = tri[:, :, :2].min(axis=1), tri[:, :, :2].max(axis=1)
    i0 = np.clip(np.ceil((lo[:, 0] - x[0]) / dx - 1e-9), 0, len(x)).astype(np.int64)
    i1 = np.clip(np.floor((hi[:, 0] - x[0]) / dx + 1e-9), -1, len(x) - 1).astype(np.int64)
    j0 = np.clip(np.ceil((lo[:, 1] - y[0]) / dy - 1e-9), 0, len(y)).astype(np.int64)
    j1 = np.clip(np.floor((hi[:, 1] - y[0]) / dy + 1e-9), -1, len(y) - 1).astype(np.int64)
    wi, wj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    area = np.abs(det) > 1e-9 * np.maximum(1.0, (hi - lo).prod(axis=1))
    counts = np.where(area, wi * wj, 0)
    top = np.full((len(y), len(x)), -np.inf)
    bounds = np.concatenate([[0], np.cumsum(counts)])
    start = 0
    while start < len(tri):
        stop = int(np.searchsorted(bounds, bounds[start] + MAX_PAIRS, side="right")) - 1
        stop = max(stop, start + 1)
        sel = np.arange(start, min(stop, len(tri)))
        start = int(sel[-1]) + 1
        n = counts[sel]
        if n.sum() == 0:
            continue
        t = np.repeat(sel, n)
        local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        gi = i0[t] + local % wi[t]
        gj = j0[t] + local // wi[t]
        px, py = x[gi], y[gj]
        ax, ay = a[t, 0], a[t, 1]
        u = ((px - ax) * (c[t, 1] - ay) - (c[t, 0] - ax) * (py - ay)) / det[t]
        v = ((b[t, 0] - ax) * (py - ay) - (px - ax) * (b[t, 1] - ay)) / det[t]
        inside = (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1.0 + 1e-9)
        z = a[t, 2] + u * (b[t, 2] - a[t, 2]) + v * (c[t, 2] - a[t, 2])
        np.maximum.at(top, (gj[inside], gi[inside]), z[inside])
    return top


def mesh_heightfield(mesh: trimesh.Trimesh, resolution: float | None) -> Heightfield:
    """The seabed mesh as a height grid over its bounding box (gaps filled from the nearest)."""
    lo, hi = mesh.bounds
    size = hi - lo
    if size[0] <= 0 or size[1] <= 0:
        raise WorldError("the seabed mesh is flat in x or y: it covers no area")
    res = float(resolution) if resolution is not None else float(max(size[:2]) / 200.0)
    x, y = grid_axes(size[0], size[1], res)
    top = rasterise_top(mesh, x + lo[0], y + lo[1])
    covered = np.isfinite(top)
    if not covered.any():
        raise WorldError("the seabed mesh has no upward surface to rasterise")
    top[~covered] = np.nan
    return Heightfield(x + lo[0], y + lo[1], fill_nearest(top))


def _transform(mesh: trimesh.Trimesh, scale: float, offset: np.ndarray) -> trimesh.Trimesh:
    mesh = mesh.copy()
    mesh.apply_scale(scale)
    mesh.apply_translation(offset)
    return mesh


def _paths(value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, (str, Path)):
        return [p.strip() for p in str(value).split(",") if p.strip()]
    return [str(p) for p in value]


class MeshWorld(WorldFactory):
    """A seabed mesh and/or obstacle meshes; see the module docstring for the frame.

    `base` is a world id (`flat`, `paper`, `seamounts`, ... or any registered world) used for the
    seabed when `seabed` is not given; `seed` is passed on to it. `top` is the sea surface in the
    world frame (default: the highest seabed point plus half the relief, at least 500 m).
    """

    param_constraints: ClassVar[dict[str, Constraint]] = {
        "seabed": Text(),
        "obstacles": Text(many=True),
        "base": Text(100),
        "scale": Interval(0.0, 1e6, closed="right"),
        "offset": POINT,
        "resolution": Interval(1e-3, 1e6),
        "top": Interval(0.0, 1e5, closed="right"),
        "seed": SEED,
        **ENDPOINTS,
    }

    def __init__(
        self,
        seabed: str | None = None,
        obstacles: Any = None,
        base: str = "flat",
        scale: float = 1.0,
        offset: Any = None,
        resolution: float | None = None,
        top: float | None = None,
        seed: int = 0,
        start: Any = None,
        goal: Any = None,
        lattice_spacing: Any = None,
    ):
        self.seabed = seabed
        self.obstacles = obstacles
        self.base = base
        self.scale = scale
        self.offset = offset
        self.resolution = resolution
        self.top = top
        self.seed = seed
        self.start = start
        self.goal = goal
        self.lattice_spacing = lattice_spacing

    def build(self) -> World:
        self.validate_params()
        offset = parse_point(self.offset, "offset")
        offset = np.zeros(3) if offset is None else offset
        scale = float(self.scale)
        meshes = [
            _transform(load_obstacle(p), scale, offset) for p in _paths(self.obstacles)
        ]
        if self.seabed is not None:
            world = self._mesh_seabed(
                _transform(load_mesh(self.seabed, "seabed"), scale, offset), meshes
            )
        else:
            world = self._base_world()
        for i, mesh in enumerate(meshes):
            lo, hi = mesh.bounds
            if np.any(hi < world.bounds[0]) or np.any(lo > world.bounds[1]):
                raise WorldError(
                    f"obstacle {_paths(self.obstacles)[i]} lies outside the world bounds "
                    f"{world.bounds.tolist()}; use offset=x,y,z to place it"
                )
        world.obstacles = meshes
        world.params = self.get_params()
        world.name = "mesh"
        if meshes:
            self._clear_endpoints(world)
        return world

    def _mesh_seabed(self, seabed: trimesh.Trimesh, obstacles: list[trimesh.Trimesh]) -> World:
        shift = -seabed.bounds[0]
        seabed.apply_translation(shift)
        for mesh in obstacles:
            mesh.apply_translation(shift)
        hf = mesh_heightfield(seabed, self.resolution)
        relief = float(hf.z.max() - hf.z.min())
        top = (
            float(self.top) if self.top is not None else float(hf.z.max()) + max(500.0, relief / 2)
        )
        lx, ly = hf.x[-1], hf.y[-1]
        planes_y = max(2, int(round(ly / (lx / 20.0))))
        spacing = parse_spacing(self.lattice_spacing, (lx / 20.0, ly / planes_y, top / 10.0))
        return assemble(
            "mesh",
            hf,
            top,
            spacing,
            self.start,
            self.goal,
            {},
            f"seabed mesh {Path(self.seabed).name}",
        )

    def _base_world(self) -> World:
        if self.base == "flat":
            lx, ly, lz = FLAT["extent"]
            hf = Heightfield([0.0, lx], [0.0, ly], np.full((2, 2), FLAT["seabed"]))
            top = float(self.top) if self.top is not None else lz
            spacing = parse_spacing(self.lattice_spacing, (1000.0, 1000.0, 200.0))
            return assemble("mesh", hf, top, spacing, self.start, self.goal, {}, "flat seabed")
        overrides: dict[str, Any] = {"start": self.start, "goal": self.goal}
        if self.lattice_spacing is not None:
            overrides["lattice_spacing"] = self.lattice_spacing
        from bench.plugins import load_registry

        registry = load_registry()
        spec = registry.world_spec(self.base)
        if "seed" in spec.load().param_names():
            overrides["seed"] = self.seed
        world = registry.make_world_factory(self.base, **overrides).build()
        if self.top is not None:
            world.bounds[1, 2] = float(self.top)
        world.description = f"{world.description} + obstacles"
        return world

    def _clear_endpoints(self, world: World) -> None:
        """Move default endpoints that an obstacle covers to the nearest node clear of it."""
        from bench.collision import CollisionChecker

        checker = CollisionChecker(world, 2 * DEFAULT_RADIUS)
        for label, given in (("start", self.start), ("goal", self.goal)):
            current = getattr(world, label)
            if given is not None or checker.points_free(current[None])[0]:
                continue
            cand = feasible_nodes(world.heightfield, world.bounds, world.lattice_spacing, current)[
                :400
            ]
            free = checker.points_free(cand) if len(cand) else np.zeros(0, bool)
            if not free.any():
                raise WorldError(
                    f"obstacles cover every candidate default {label}; pass {label}=x,y,z"
                )
            setattr(world, label, cand[int(np.argmax(free))])


@hookimpl
def bench_register_worlds() -> list[WorldSpec]:
    return [
        WorldSpec(
            id="mesh",
            entry_point="worlds.mesh:MeshWorld",
            description="seabed and obstacle meshes from files (STL, OBJ, PLY, GLB)",
        )
    ]
