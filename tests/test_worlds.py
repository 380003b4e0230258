"""Built-in world plugins: the paper scenario's detour, procedural worlds, mesh worlds."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.ndimage import maximum_filter

from bench.errors import UsageError, WorldError
from bench.plugins import load_registry
from bench.world import World
from worlds.mesh import MeshWorld
from worlds.paper import PaperWorld
from worlds.procedural import CanyonWorld, FractalWorld, SeamountsWorld

HAS_COLLISION = importlib.util.find_spec("bench.collision") is not None
needs_collision = pytest.mark.skipif(not HAS_COLLISION, reason="bench.collision not written yet")
RADIUS = 100.0
SLOW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- an independent, conservative lattice search ----------------------------------------------------
class DiscMax:
    """Upper bound of the seabed within `reach` of a point: max of the grid vertices near it."""

    def __init__(self, world: World, reach: float):
        hf = world.heightfield
        self.x0, self.y0 = hf.x[0], hf.y[0]
        self.dx, self.dy = hf.x[1] - hf.x[0], hf.y[1] - hf.y[0]
        half = int(np.ceil(reach / min(self.dx, self.dy))) + 1
        self.table = maximum_filter(hf.z, size=2 * half + 1, mode="nearest")

    def __call__(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        i = np.clip(np.rint((px - self.x0) / self.dx).astype(int), 0, self.table.shape[1] - 1)
        j = np.clip(np.rint((py - self.y0) / self.dy).astype(int), 0, self.table.shape[0] - 1)
        return self.table[j, i]


def conservative_forward_optimum(world: World, wy: int = 1, wz: int = 2) -> float:
    """Shortest forward lattice path (one plane per step) under a conservative free-space test.

    A sample is free if z - r exceeds every seabed vertex near it; edges are sampled every 25 m.
    Whatever this search finds is truly free, so its length bounds the exact optimum from above.
    """
    lam, origin, top = world.lattice_spacing, world.bounds[0], world.bounds[1, 2]
    shape = np.floor((world.bounds[1] - origin) / lam + 1e-9).astype(int) + 1
    s = np.rint((world.start - origin) / lam).astype(int)
    g = np.rint((world.goal - origin) / lam).astype(int)
    n_samples = int(np.ceil(np.linalg.norm(lam * [1, wy, wz]) / 25.0)) + 1
    disc = DiscMax(world, RADIUS + 12.5)
    jj, kk = np.meshgrid(np.arange(shape[1]), np.arange(shape[2]), indexing="ij")
    best = np.full((shape[1], shape[2]), np.inf)
    best[s[1], s[2]] = 0.0
    for i in range(s[0], g[0]):
        new = np.full_like(best, np.inf)
        for dj in range(-wy, wy + 1):
            for dk in range(-wz, wz + 1):
                tj, tk = jj + dj, kk + dk
                ok = (tj >= 0) & (tj < shape[1]) & (tk >= 0) & (tk < shape[2]) & np.isfinite(best)
                if not ok.any():
                    continue
                a = origin + np.column_stack([np.full(ok.sum(), i), jj[ok], kk[ok]]) * lam
                b = a + np.array([1, dj, dk]) * lam
                t = np.linspace(0.0, 1.0, n_samples)[None, :, None]
                p = a[:, None, :] + t * (b - a)[:, None, :]
                free = np.all(p[..., 2] - RADIUS > disc(p[..., 0], p[..., 1]), axis=1)
                free &= np.all(p[..., 2] <= top, axis=1)
                length = float(np.linalg.norm(b[0] - a[0]))
                cand = np.where(free, best[ok] + length, np.inf)
                np.minimum.at(new, (tj[ok], tk[ok]), cand)
        best = new
    return float(best[g[1], g[2]])


def exact_forward_optimum(world: World, wy: int = 1, wz: int = 2) -> float:
    """The same search on the lead's exact lattice edge feasibility."""
    lattice = world.lattice(RADIUS)
    edges = lattice.forward_edge_free(wy, wz)
    lam = world.lattice_spacing
    s, g = lattice.nearest_index(world.start), lattice.nearest_index(world.goal)
    ny, nz = lattice.shape[1], lattice.shape[2]
    jj, kk = np.meshgrid(np.arange(ny), np.arange(nz), indexing="ij")
    best = np.full((ny, nz), np.inf)
    best[s[1], s[2]] = 0.0
    for i in range(s[0], g[0]):
        new = np.full_like(best, np.inf)
        for dj in range(-wy, wy + 1):
            for dk in range(-wz, wz + 1):
                tj, tk = jj + dj, kk + dk
                ok = (
                    (tj >= 0) & (tj < ny) & (tk >= 0) & (tk < nz) & edges[i, :, :, dj + wy, dk + wz]
                )
                length = float(np.linalg.norm(lam * [1, dj, dk]))
                np.minimum.at(new, (tj[ok], tk[ok]), best[ok] + length)
        best = new
    return float(best[g[1], g[2]])


def straight_line_margin(world: World) -> float:
    """Lowest height of the straight start-goal line above the seabed (negative: it cuts in)."""
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    p = world.start + t * (world.goal - world.start)
    return float((p[:, 2] - world.heightfield.height_at(p[:, 0], p[:, 1])).min())


def endpoint_clear(world: World, point: np.ndarray, gap: float) -> bool:
    """Conservative: the safety sphere is `gap` above every seabed vertex within reach."""
    disc = DiscMax(world, RADIUS + gap)
    seabed = disc(np.array([point[0]]), np.array([point[1]]))[0]
    return bool(point[2] - RADIUS - gap >= seabed and point[2] + RADIUS <= world.bounds[1, 2])


def is_node(world: World, point: np.ndarray) -> bool:
    idx = (point - world.bounds[0]) / world.lattice_spacing
    return bool(np.allclose(idx, np.rint(idx), atol=1e-9))


# -- registry ---------------------------------------------------------------------------------------
def test_all_builtin_worlds_are_registered() -> None:
    registry = load_registry()
    expected = {
        "paper": "worlds.paper:PaperWorld",
        "seamounts": "worlds.procedural:SeamountsWorld",
        "canyon": "worlds.procedural:CanyonWorld",
        "fractal": "worlds.procedural:FractalWorld",
        "grid": "worlds.grid:GridWorld",
        "mesh": "worlds.mesh:MeshWorld",
    }
    for world_id, entry in expected.items():
        assert registry.world_spec(world_id).entry_point == entry
        assert registry.sources[("world", world_id)] == entry.split(":")[0]
    assert registry.make_world_factory("paper", seed=3).build().params["seed"] == 3


# -- paper ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper() -> World:
    return PaperWorld().build()


def test_paper_matches_table_1(paper: World) -> None:
    np.testing.assert_array_equal(paper.bounds, [[0, 0, 0], [22000, 20000, 2000]])
    np.testing.assert_array_equal(paper.lattice_spacing, [1000, 1000, 200])
    np.testing.assert_array_equal(paper.start, [1000, 10000, 800])  # N(1, 10, 4)
    np.testing.assert_array_equal(paper.goal, [21000, 8000, 1000])  # N(21, 8, 5)
    np.testing.assert_allclose(np.diff(paper.heightfield.x), 200.0)
    z = paper.heightfield.z
    assert z.min() >= 100.0 and z.max() < 2000.0
    assert z.max() >= 1900.0  # ridges too high for a 100 m sphere under the surface


def test_paper_builds_fast() -> None:
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        PaperWorld().build()
        times.append(time.perf_counter() - t0)
    assert min(times) < 0.5, times


def test_paper_is_calm_around_start_and_goal(paper: World) -> None:
    for point in (paper.start, paper.goal):
        assert endpoint_clear(paper, point, gap=300.0)
        near = np.hypot(
            *np.meshgrid(paper.heightfield.x - point[0], paper.heightfield.y - point[1])
        )
        assert paper.heightfield.z[near < 1500.0].max() <= 350.0


def test_paper_forces_a_detour(paper: World) -> None:
    assert straight_line_margin(paper) < -500.0  # the straight line runs deep into a ridge
    straight = float(np.linalg.norm(paper.goal - paper.start))
    optimum = conservative_forward_optimum(paper)
    assert np.isfinite(optimum), "no forward lattice path exists"
    assert 1.10 <= optimum / straight <= 1.25, optimum / straight


@needs_collision
def test_paper_exact_lattice_optimum(paper: World) -> None:
    straight = float(np.linalg.norm(paper.goal - paper.start))
    exact = exact_forward_optimum(paper)
    assert exact <= conservative_forward_optimum(paper) + 1e-6
    assert 1.10 <= exact / straight <= 1.25, exact / straight
    paper.check_endpoints(RADIUS)


@SLOW
@given(seed=st.integers(0, 2**32 - 1))
@example(seed=4169540224)  # its first terrain draw closed the passage (PaperWorld draws again)
def test_paper_detour_holds_for_every_seed(seed: int) -> None:
    world = PaperWorld(seed=seed).build()
    assert straight_line_margin(world) < 0.0
    # the exact lattice test: the cautious search can miss a narrow but real passage
    optimum = exact_forward_optimum(world)
    straight = float(np.linalg.norm(world.goal - world.start))
    assert 1.05 <= optimum / straight <= 1.35, (seed, optimum / straight)


def test_paper_other_lattice_snaps_endpoints() -> None:
    world = PaperWorld(lattice_spacing="500,500,100").build()
    np.testing.assert_array_equal(world.start, [1000, 10000, 800])
    assert is_node(world, world.goal)
    world = PaperWorld(lattice_spacing=(700.0, 900.0, 300.0)).build()
    assert is_node(world, world.start) and is_node(world, world.goal)
    assert endpoint_clear(world, world.start, 75.0) and endpoint_clear(world, world.goal, 75.0)


# -- determinism ------------------------------------------------------------------------------------
@pytest.mark.parametrize("factory", [PaperWorld, SeamountsWorld, CanyonWorld, FractalWorld])
def test_seed_determines_heights(factory: type) -> None:
    a, b, c = (factory(seed=s).build().heightfield.z for s in (5, 5, 6))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 10.0


# -- procedural worlds ------------------------------------------------------------------------------
def check_endpoints_feasible(world: World) -> None:
    for point in (world.start, world.goal):
        assert is_node(world, point)
        assert endpoint_clear(world, point, gap=75.0)
    if HAS_COLLISION:
        world.check_endpoints(RADIUS)
    assert world.goal[0] - world.start[0] > 0.5 * (world.bounds[1, 0] - world.bounds[0, 0])


@pytest.mark.parametrize("factory", [SeamountsWorld, CanyonWorld, FractalWorld])
def test_procedural_defaults(factory: type) -> None:
    world = factory().build()
    check_endpoints_feasible(world)
    assert endpoint_clear(world, world.start, 300.0) and endpoint_clear(world, world.goal, 300.0)
    assert world.heightfield.z.max() < world.bounds[1, 2]
    assert np.isfinite(conservative_forward_optimum(world))


@SLOW
@given(
    seed=st.integers(0, 10_000),
    count=st.integers(0, 40),
    h=st.tuples(st.floats(0, 2000), st.floats(0, 2000)).map(sorted),
    w=st.tuples(st.floats(300, 3000), st.floats(300, 3000)).map(sorted),
    lx=st.floats(5000, 40000),
)
def test_seamounts_any_valid_input(seed: int, count: int, h: list, w: list, lx: float) -> None:
    world = SeamountsWorld(
        seed=seed,
        count=count,
        height_range=h,
        width_range=w,
        extent=(lx, 15000, 2500),
        resolution=400.0,
    ).build()
    check_endpoints_feasible(world)


@SLOW
@given(
    seed=st.integers(0, 10_000),
    width=st.floats(500, 5000),
    depth=st.floats(100, 1500),
    wall=st.floats(0, 800),
    meander=st.floats(0, 5000),
)
def test_canyon_any_valid_input(
    seed: int, width: float, depth: float, wall: float, meander: float
) -> None:
    world = CanyonWorld(
        seed=seed, width=width, depth=depth, wall_height=wall, meander=meander, resolution=400.0
    ).build()
    check_endpoints_feasible(world)


@SLOW
@given(
    seed=st.integers(0, 10_000),
    hurst=st.floats(0.05, 0.99),
    amplitude=st.floats(0, 2800),
    octaves=st.integers(1, 12),
)
def test_fractal_any_valid_input(seed: int, hurst: float, amplitude: float, octaves: int) -> None:
    world = FractalWorld(
        seed=seed, hurst=hurst, amplitude=amplitude, octaves=octaves, resolution=400.0
    ).build()
    check_endpoints_feasible(world)
    relief = world.heightfield.z.max() - world.heightfield.z.min()
    assert relief == pytest.approx(amplitude, abs=1e-6)


def test_canyon_endpoints_are_in_the_trench() -> None:
    world = CanyonWorld().build()
    plateau = 100.0 + world.params["depth"]
    for point in (world.start, world.goal):
        assert world.heightfield.height_at(point[0], point[1]) < plateau / 2


# -- user mistakes ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "factory, kwargs",
    [
        (PaperWorld, {"lattice_spacing": "1000,1000"}),
        (PaperWorld, {"lattice_spacing": "1000,-1,200"}),
        (PaperWorld, {"start": "1,2"}),
        (PaperWorld, {"start": "30000,10000,800"}),  # outside the bounds
        (PaperWorld, {"goal": (7000, 1000, 500)}),  # inside ridge A near the south edge
        (PaperWorld, {"resolution": 0}),
        (SeamountsWorld, {"height_range": "500,3000"}),  # above the surface
        (SeamountsWorld, {"height_range": "900,100"}),
        (SeamountsWorld, {"extent": "30000,20000"}),
        (CanyonWorld, {"depth": 2000, "wall_height": 600}),
        (FractalWorld, {"amplitude": 5000}),
    ],
)
def test_bad_values_raise_one_line(factory: type, kwargs: dict) -> None:
    with pytest.raises(UsageError) as info:
        factory(**kwargs).build()
    assert "\n" not in str(info.value) and str(info.value)


def test_user_endpoints_are_kept() -> None:
    world = PaperWorld(start="1500,9000,900", goal=[20000, 9000, 1100]).build()
    np.testing.assert_array_equal(world.start, [1500, 9000, 900])
    np.testing.assert_array_equal(world.goal, [20000, 9000, 1100])


# -- mesh worlds ------------------------------------------------------------------------------------
@pytest.fixture()
def pillar(tmp_path: Path) -> Path:
    box = trimesh.creation.box(extents=(400.0, 400.0, 1500.0))
    box.apply_translation((11000.0, 9000.0, 750.0))
    path = tmp_path / "pillar.stl"
    box.export(path)
    return path


@needs_collision
def test_mesh_pillar_blocks(pillar: Path) -> None:
    world = MeshWorld(obstacles=str(pillar)).build()
    assert len(world.obstacles) == 1
    checker = world.checker(RADIUS)
    inside = [11000.0, 9000.0, 800.0]
    next_to = [11000.0, 9280.0, 800.0]  # 80 m from the side face
    above = [11000.0, 9000.0, 1580.0]  # 80 m above the top
    clear = [[11000.0, 9320.0, 800.0], [11000.0, 9000.0, 1620.0]]
    assert not checker.points_free(np.array([inside, next_to, above])).any()
    assert checker.points_free(np.array(clear)).all()
    valid, bad = checker.validate_path(np.array([[9000.0, 9000.0, 800], [13000.0, 9000.0, 800]]))
    assert not valid and bad == 0


@needs_collision
def test_mesh_obstacle_on_default_start_moves_it(tmp_path: Path) -> None:
    box = trimesh.creation.box(extents=(600.0, 600.0, 3000.0))
    box.apply_translation((1000.0, 10000.0, 1000.0))  # covers the paper start
    path = tmp_path / "block.obj"
    box.export(path)
    world = MeshWorld(obstacles=[str(path)], base="paper").build()
    assert world.heightfield.z.max() > 1900  # the paper seabed
    assert not np.array_equal(world.start, [1000, 10000, 800])
    world.check_endpoints(RADIUS)


def test_mesh_seabed_rasterises_exactly(tmp_path: Path, paper: World) -> None:
    path = tmp_path / "seabed.ply"
    paper.heightfield.to_mesh().export(path)
    world = MeshWorld(seabed=str(path), resolution=70.0).build()
    hf = world.heightfield
    gx, gy = np.meshgrid(hf.x, hf.y)
    expected = paper.heightfield.height_at(gx, gy) - paper.heightfield.z.min()
    np.testing.assert_allclose(hf.z, expected, atol=1e-3)
    assert world.bounds[1, 2] > hf.z.max()
    for point in (world.start, world.goal):
        assert endpoint_clear(world, point, 75.0)


def test_mesh_scale_and_offset_move_obstacles(tmp_path: Path) -> None:
    path = tmp_path / "unit.glb"
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(path)
    world = MeshWorld(obstacles=str(path), scale=200.0, offset="5000,5000,300").build()
    np.testing.assert_allclose(world.obstacles[0].bounds, [[4900, 4900, 200], [5100, 5100, 400]])


@pytest.mark.parametrize(
    "content, name",
    [
        (b"", "empty.stl"),
        (b"\x00\x01garbage\xff" * 50, "junk.glb"),
        (b"solid x\nendsolid x\n", "e.stl"),
    ],
)
def test_mesh_bad_files(tmp_path: Path, content: bytes, name: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    for kwargs in ({"obstacles": str(path)}, {"seabed": str(path)}):
        with pytest.raises(WorldError) as info:
            MeshWorld(**kwargs).build()
        assert name in str(info.value) and "\n" not in str(info.value)


def _obj(path: Path, vertices, faces) -> Path:
    """An OBJ file written by hand: trimesh would not export a NaN vertex."""
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices, float).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces).tolist()]
    path.write_text("\n".join(lines) + "\n")
    return path


def _block() -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=(2000.0, 2000.0, 1000.0))
    box.apply_translation((11000.0, 10000.0, 600.0))
    return box


@pytest.mark.parametrize("case, needle", [
    ("nan", "NaN or infinite"), ("inf", "NaN or infinite"), ("flat", "flat"),
    ("triangle", "3 vertices"), ("zero_area", "zero area"),
])
def test_degenerate_obstacle_files_are_refused_naming_them(tmp_path: Path, case: str, needle: str) -> None:
    """A NaN corner used to be dropped by trimesh with its faces: a box with a hole, flown through."""
    box = _block()
    v, f = box.vertices.copy(), box.faces.copy()
    if case in ("nan", "inf"):
        v[0, 2] = np.nan if case == "nan" else np.inf
    elif case == "flat":
        v[:, 2] = 600.0
    elif case == "triangle":
        v, f = v[:3], np.array([[0, 1, 2]])
    else:
        f = np.vstack([f, [[0, 1, 1]]])
    path = _obj(tmp_path / f"{case}.obj", v, f)
    with pytest.raises(WorldError, match=needle) as info:
        MeshWorld(obstacles=str(path)).build()
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@needs_collision
def test_an_inside_out_obstacle_file_is_turned_outward(tmp_path: Path) -> None:
    box = _block()
    path = _obj(tmp_path / "inside_out.obj", box.vertices, box.faces[:, ::-1])
    assert trimesh.load(path, force="mesh").volume < 0  # as the file says
    world = MeshWorld(obstacles=str(path)).build()
    (mesh,) = world.obstacles
    assert mesh.volume == pytest.approx(box.volume) and mesh.is_volume
    assert not world.checker(RADIUS).points_free(np.array([[11000.0, 10000.0, 600.0]]))[0]  # solid


def test_every_worlds_obstacles_are_checked(hills: World) -> None:
    """A world plugin's own meshes (not files) and meshes set after the world is made."""
    box = _block()
    mesh = lambda v, f: trimesh.Trimesh(np.asarray(v, float), np.asarray(f), process=False)  # noqa: E731
    corner = box.vertices.copy()
    corner[3] = [np.nan, 0.0, 0.0]
    mixed = np.vstack([box.faces[:6], box.faces[6:, ::-1]])
    bad = {
        "NaN or infinite": mesh(corner, box.faces),
        "wound inward": mesh(box.vertices, box.faces[:, ::-1]),
        "inconsistently": mesh(box.vertices, mixed),
        "flat": mesh([[0, 0, 0], [900, 0, 0], [0, 900, 0], [900, 900, 0]], [[0, 1, 2], [1, 3, 2]]),
        "zero area": mesh(box.vertices, np.vstack([box.faces, [[2, 2, 5]]])),
        "not a trimesh.Trimesh": "box.stl",
    }
    for needle, obstacle in bad.items():
        with pytest.raises(WorldError, match=needle) as info:
            World("w", hills.heightfield, hills.bounds, hills.start, hills.goal,
                  hills.lattice_spacing, [box, obstacle])
        assert str(info.value).startswith("world 'w': obstacle 2 ") and "\n" not in str(info.value)
        world = World("w", hills.heightfield, hills.bounds, hills.start, hills.goal, hills.lattice_spacing)
        with pytest.raises(WorldError, match=needle):
            world.obstacles = [obstacle]
    shell = box.copy()
    shell.update_faces(np.arange(len(shell.faces)) >= 2)  # open: FCL tests its surface
    world = World("w", hills.heightfield, hills.bounds, hills.start, hills.goal,
                  hills.lattice_spacing, [box, shell])
    assert len(world.obstacles) == 2 and not world.obstacles[0].vertices.flags.writeable


def test_mesh_missing_or_misplaced(tmp_path: Path, pillar: Path) -> None:
    with pytest.raises(WorldError, match="not found"):
        MeshWorld(obstacles=str(tmp_path / "nope.stl")).build()
    with pytest.raises(WorldError, match="outside the world bounds"):
        MeshWorld(obstacles=str(pillar), offset="90000,0,0").build()
