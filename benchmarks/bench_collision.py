"""Collision core: what users pay per query, per planner iteration, per world and per trial.

Every figure is CPU time unless named otherwise, and every ratio is measured side by side in one
run: the fast path and the FCL-only path on the same recorded queries, RRT* through the real
adapter and through an empty validity callback on the same world, one and two worker processes
on the same aco_pso campaign. Targets (issue 11) are printed beside the figures.

- `segment_check_us`, `point_check_us`: one motion / state check as the OMPL adapter makes it
  (`segment_free((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2]))` on real OMPL states), replaying the motions RRT* (default
  range) asked on `paper`, and uniform states for the point checks; `fcl_only_segment_check_us`
  the same motions through `segment_free_fcl` (no height bounds);
- `disagreements` between the fast path and the FCL-only path over `queries` queries (the
  recorded motions, uniform states, and tangent and near-surface queries);
- `rrtstar_iterations_per_cpu_s` vs `empty_callback_iterations_per_cpu_s` (validity callbacks
  that return True at once); `rrtstar_checker_cpu_share`: the part of an RRT* run's CPU spent
  in seabench's checker (its point and motion checks at the per-query CPU measured above);
- `astar_2m_nodes_s`: A* on `paper` at lattice spacing 125,125,25 m (2.3 M nodes; issue 11 says
  "lambda = 125 m (2.3 M nodes)": 125 m in all three axes gives 0.48 M nodes, also reported);
- `grid_2000_prepare_s`, `grid_2000_peak_rss_mb`: a 2000 x 2000-cell `grid` world in a fresh
  child process: the checker, endpoint checks, the lattice's node and forward-edge tables and one
  validated path (the world build is reported apart); peak RSS of that child;
- `large_world_prepare_s`: aco_pso's `prepare` on bench_planners.py's large world;
- `parent_overhead_ms`: the campaign parent's CPU per trial (slope between two campaign sizes)
  and `speedup_2_jobs_aco_pso`, on a real aco_pso campaign (`bench.harness.run_experiment`);
  `inspect_path_ms` is `CollisionChecker.inspect_path` on a real aco_pso path;
  `speedup_2_procs_ceiling` is what pure CPU work gains from a second process on this machine at
  that moment (shared vCPUs can give far less than 2x), and `speedup_2_jobs_share_of_ceiling` the
  share of that gain the campaign gets: (speed-up - 1) / (ceiling - 1).

    python benchmarks/bench_collision.py [--json] [--quick] [--grid-cells 2000]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.effort import EffortCounter  # noqa: E402
from bench.plugins import load_registry  # noqa: E402
from bench.problem import Budget, Problem  # noqa: E402
from bench.world import World  # noqa: E402

RADIUS = 100.0
TARGETS = {  # key: (comparison, target, unit)
    "segment_check_us": ("<=", 10.0, "us"),
    "point_check_us": ("<=", 3.0, "us"),
    "fcl_only_segment_check_us": ("", None, "us"),
    "disagreements": ("==", 0, ""),
    "queries": (">=", 100_000, ""),
    "rrtstar_iterations_per_cpu_s": (">=", "50 % of the empty callback's", "/s"),
    "empty_callback_iterations_per_cpu_s": ("", None, "/s"),
    "rrtstar_checker_cpu_share": ("<=", 0.5, ""),
    "astar_2m_nodes_s": ("<=", 10.0, "CPU s"),
    "grid_2000_prepare_s": ("<=", 10.0, "CPU s"),
    "grid_2000_peak_rss_mb": ("<=", 2048.0, "MB"),
    "large_world_prepare_s": ("<=", 3.0, "CPU s"),
    "parent_overhead_ms": ("<=", 3.0, "CPU ms"),
    "speedup_2_jobs_aco_pso": (">=", 1.7, "x"),
}


# -- per query ------------------------------------------------------------------------------------
class _Recorder:
    """Stands in for the checker during one RRT* run and keeps every query it forwards."""

    def __init__(self, checker):
        self.checker = checker
        self.points: list[tuple] = []
        self.segments: list[tuple] = []

    def __getattr__(self, name):
        return getattr(self.checker, name)

    def point_free(self, p):
        self.points.append(tuple(map(float, p)))
        return self.checker.point_free(p)

    def segment_free(self, a, b):
        self.segments.append((tuple(map(float, a)), tuple(map(float, b))))
        return self.checker.segment_free(a, b)


class _EmptyChecker:
    """Validity callbacks that cost nothing: the ceiling the adapter allows."""

    radius = RADIUS

    def __init__(self):
        self.effort = EffortCounter()

    def point_free(self, p):
        return True

    def segment_free(self, a, b):
        return True


def _with_checker(world: World, checker, fn):
    """Run `fn` with `checker` as the world's checker (an instance attribute shadows the method)."""
    world.checker = lambda radius: checker  # type: ignore[method-assign]
    try:
        return fn()
    finally:
        del world.checker


def rrtstar_rate(registry, world: World, checker, seconds: float) -> tuple[float, dict[str, float]]:
    """RRT* iterations per CPU second through the real adapter, with `checker` behind it, and
    the run's CPU seconds and query counts."""

    def run():
        problem = Problem(world, world.start, world.goal, budget=Budget(time_limit=seconds, clock="cpu"))
        ptc = problem.termination()
        c0 = time.process_time()
        registry.make_planner("rrtstar").solve(problem, ptc)
        cpu = time.process_time() - c0
        return ptc.iterations / cpu, {"cpu_s": cpu, "points": problem.effort.point_checks,
                                      "segments": problem.effort.segment_checks}

    return _with_checker(world, checker, run)


def ompl_states(pairs: list[tuple]) -> list:
    """Real OMPL states holding the given coordinates (what the validators receive)."""
    import ompl.base as ob

    space = ob.RealVectorStateSpace(3)
    out = []
    for xyz in pairs:
        s = space.allocState()
        s[0], s[1], s[2] = xyz
        out.append(s)
    return out, space


def time_per_call(fn, args: list[tuple], repeats: int = 3) -> float:
    """Median over `repeats` passes of the CPU microseconds per call fn(*args[i])."""
    passes = []
    for _ in range(repeats):
        c0 = time.process_time()
        for a in args:
            fn(*a)
        passes.append((time.process_time() - c0) / len(args) * 1e6)
    return float(np.median(passes))


def tangent_queries(world: World, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Points and short level segments r + eps over seabed triangles (eps around the margin)."""
    mesh = world.seabed_mesh
    face = rng.integers(0, len(mesh.faces), n)
    tri = mesh.vertices[mesh.faces[face]]
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    foot = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + w[:, None] * (tri[:, 2] - tri[:, 0])
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal *= np.sign(normal[:, 2:3]) / np.linalg.norm(normal, axis=1, keepdims=True)
    eps = rng.choice([0.0, 1e-4, -1e-4, 5e-3, -5e-3, 0.03, -0.03, 5.0, -5.0], size=n)
    a = foot + normal * (RADIUS + eps)[:, None]
    step = np.column_stack([rng.normal(size=(n, 2)), np.zeros(n)]) * rng.choice([0.0, 20.0, 200.0], n)[:, None]
    return a - step, a + step


def query_figures(registry, world: World, seconds: float, max_fcl: int) -> dict[str, float]:
    from planners._ompl_backend import _xyz

    checker = world.checker(RADIUS)
    recorder = _Recorder(checker)
    rrtstar_rate(registry, world, recorder, seconds)
    segments = recorder.segments
    rng = np.random.default_rng(0)
    lo, hi = world.bounds
    uniform = [tuple(p) for p in rng.uniform(lo, hi, size=(20_000, 3)).tolist()]
    s1, space = ompl_states([a for a, _ in segments])
    s2, _ = ompl_states([b for _, b in segments])
    sp, _ = ompl_states(uniform)
    seg_free, pt_free = checker.segment_free, checker.point_free
    out = {  # called as the OMPL adapter's validity callbacks call them (states as tuples)
        "segment_check_us": time_per_call(lambda a, b: seg_free((a[0], a[1], a[2]), (b[0], b[1], b[2])),
                                          list(zip(s1, s2, strict=True))),
        "point_check_us": time_per_call(lambda p: pt_free((p[0], p[1], p[2])), [(p,) for p in sp]),
        "rrtstar_motions_recorded": float(len(segments)),
    }
    calls = checker.fcl_calls
    pick = rng.permutation(len(segments))[: max_fcl // 2]
    pairs = [(s1[i], s2[i]) for i in pick]
    out["fast_segment_check_us_same_queries"] = time_per_call(
        lambda a, b: seg_free((a[0], a[1], a[2]), (b[0], b[1], b[2])), pairs, 1)
    fcl_seg = checker.segment_free_fcl
    out["fcl_only_segment_check_us"] = time_per_call(lambda a, b: fcl_seg(_xyz(a), _xyz(b)), pairs, 1)
    # agreement: recorded motions, uniform states, then tangent queries up to `max_fcl`
    queries = [(np.array(a), np.array(b)) for a, b in (segments[i] for i in pick)]
    queries += [(np.array(p), np.array(p)) for p in uniform[: max_fcl // 8]]
    n_tangent = max(0, max_fcl - len(queries))
    ta, tb = tangent_queries(world, rng, n_tangent)
    queries += list(zip(ta[: n_tangent // 2], tb[: n_tangent // 2], strict=True))
    queries += [(p, p) for p in ta[n_tangent // 2 :]]
    bad = sum(
        (checker.point_free(a) if np.array_equal(a, b) else checker.segment_free(a, b))
        != checker.segment_free_fcl(a, b)
        for a, b in queries
    )
    out["disagreements"] = float(bad)
    out["queries"] = float(len(queries))
    out["fcl_fraction_agreement_queries"] = (checker.fcl_calls - calls) / max(1, len(queries))
    del s1, s2, sp, space
    return out


# -- planners ---------------------------------------------------------------------------------------
def rrtstar_figures(registry, world: World, seconds: float, repeats: int, point_us: float,
                    segment_us: float) -> dict[str, float]:
    """RRT* rates with the real checker and with empty callbacks, alternating; the checker's
    share of RRT*'s CPU: its queries of each run at the per-query CPU measured on RRT*'s own
    queries in this run (`query_figures`), over the run's CPU."""
    real, empty, share = [], [], []
    for _ in range(repeats):  # alternate, so both see the same machine load
        rate, run = rrtstar_rate(registry, world, world.checker(RADIUS), seconds)
        real.append(rate)
        share.append((run["points"] * point_us + run["segments"] * segment_us) / 1e6 / run["cpu_s"])
        empty.append(rrtstar_rate(registry, world, _EmptyChecker(), seconds)[0])
    r, e = float(np.median(real)), float(np.median(empty))
    return {"rrtstar_iterations_per_cpu_s": r, "empty_callback_iterations_per_cpu_s": e,
            "rrtstar_share_of_ceiling": r / e, "rrtstar_checker_cpu_share": float(np.median(share))}


def astar_figures(registry) -> dict[str, float]:
    """A* solve CPU time at two lattice sizes, after an untimed run that compiles (or loads from
    the numba cache) every kernel: a fresh checkout must not time the compiler."""
    out = {}
    for key, spacing in (("warm_up", "250,250,250"), ("astar_2m_nodes", "125,125,25"),
                         ("astar_125m", "125,125,125")):
        world = registry.make_world_factory("paper", lattice_spacing=spacing).build()
        problem = Problem(world, world.start, world.goal)
        planner = registry.make_planner("astar")
        c0 = time.process_time()
        planner.prepare(problem)
        c1 = time.process_time()
        result = planner.solve(problem, problem.termination())
        c2 = time.process_time()
        if not result.status:
            raise RuntimeError(f"A* failed at {spacing}: {result.message}")
        if key == "warm_up":
            continue
        out[f"{key}_s"] = c2 - c1
        out[f"{key}_prepare_s"] = c1 - c0
        out[f"{key}_nodes"] = float(problem.lattice.n_nodes)
        out[f"{key}_expansions"] = float(result.stats["iterations"])
    return out


def large_world_figures(registry) -> dict[str, float]:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_planners import LARGE

    paper = registry.make_world_factory("paper").build()
    registry.make_planner("aco_pso").prepare(Problem(paper, paper.start, paper.goal))  # numba warm
    world = registry.make_world_factory("seamounts", **LARGE).build()
    problem = Problem(world, world.start, world.goal)
    c0, w0 = time.process_time(), time.perf_counter()
    registry.make_planner("aco_pso").prepare(problem)
    return {"large_world_prepare_s": time.process_time() - c0, "large_world_prepare_wall_s": time.perf_counter() - w0}


# -- a large grid, in a child process ---------------------------------------------------------------
def write_grid(path: Path, cells: int) -> None:
    """A (cells + 1)^2 bathymetry grid: ridges, seamounts and roughness, depths 300-3000 m."""
    rng = np.random.default_rng(7)
    n = cells + 1
    t = np.linspace(0.0, 1.0, n)
    gx, gy = np.meshgrid(t, t)
    z = -3000.0 + 1200.0 * np.sin(7.0 * gx + 2.0 * np.sin(5.0 * gy)) ** 2
    for _ in range(30):
        cx, cy, s, h = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0.01, 0.06), rng.uniform(500, 2400)
        z = np.maximum(z, -3000.0 + h * np.exp(-((gx - cx) ** 2 + (gy - cy) ** 2) / (2 * s * s)))
    z += 20.0 * rng.standard_normal(z.shape)
    np.save(path, np.minimum(z, -300.0))


def peak_rss_mb() -> float:
    """This process's own peak resident set (VmHWM). `ru_maxrss` is not: on Linux a child starts
    from its parent's peak at fork, which exec does not reset."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def grid_child(path: str, cells: int) -> dict[str, float]:
    """Runs in a fresh interpreter: build, prepare, report CPU and peak RSS."""
    from bench.lattice import window_half_widths
    from bench.vehicle import Vehicle

    registry = load_registry()
    base = peak_rss_mb()
    c0 = time.process_time()
    world = registry.make_world_factory("grid", path=path, cell_size=10.0, max_cells=cells).build()
    c1 = time.process_time()
    world.check_endpoints(RADIUS)  # builds the checker, as the harness does
    checker = world.checker(RADIUS)
    lattice = world.lattice(RADIUS)
    vehicle = Vehicle()
    wy, wz = window_half_widths(lattice.spacing, 1.0, vehicle.max_yaw_deg, vehicle.max_pitch_deg)
    lattice.forward_edge_free(min(wy, lattice.shape[1] - 1), min(wz, lattice.shape[2] - 1))
    ok, _ = checker.validate_path(np.array([world.start, world.goal]), 50.0)
    c2 = time.process_time()
    return {
        "cells": float(len(world.heightfield.x) - 1),
        "world_build_s": c1 - c0,
        "prepare_s": c2 - c1,
        "peak_rss_mb": peak_rss_mb(),
        "baseline_rss_mb": base,
        "tiles_built": float(checker.tiles.built),
        "tiles_total": float(checker.tiles.shape[0] * checker.tiles.shape[1]),
        "lattice_nodes": float(lattice.n_nodes),
        "straight_path_free": float(ok),
    }


def grid_figures(cells: int, key: str) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "grid.npy"
        write_grid(path, cells)
        proc = subprocess.run(
            [sys.executable, __file__, "--grid-child", str(path), str(cells)],
            capture_output=True, text=True, check=False,
        )
    if proc.returncode != 0:
        raise RuntimeError(f"grid child failed: {proc.stderr[-2000:]}")
    child = json.loads(proc.stdout.strip().splitlines()[-1])
    out = {f"{key}_{k}": v for k, v in child.items()}
    out[f"{key}_prepare_s"] = child["prepare_s"]
    out[f"{key}_peak_rss_mb"] = child["peak_rss_mb"]
    return out


# -- the campaign -------------------------------------------------------------------------------
def campaign(registry, trials: int, jobs: int) -> tuple[float, float]:
    """(wall s, parent CPU s) of an aco_pso campaign on `paper` through the public harness API."""
    from bench.experiment import Entry, Experiment
    from bench.harness import run_experiment

    exp = Experiment(
        name="bench-collision", planners=(Entry("aco_pso"),), worlds=(Entry("paper"),),
        trials=trials, time_limit=10.0, jobs=jobs,
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        w0, c0 = time.perf_counter(), time.process_time()
        _, rows = run_experiment(exp, registry, Path(tmp))
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    if not rows.success.all():
        raise RuntimeError(f"aco_pso trials failed: {rows.error.unique()}")
    return wall, cpu


def _spin(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def parallel_ceiling(seconds: float = 2.0) -> float:
    """What two processes can gain over one on this machine right now: the same pure-CPU work
    in one process, then split over two (shared vCPUs often give far less than 2x)."""
    import multiprocessing

    n = 200_000
    t0 = time.perf_counter()
    _spin(n)
    per = max(time.perf_counter() - t0, 1e-6)
    chunks = [n] * max(4, int(seconds / per) // 2 * 2)
    ctx = multiprocessing.get_context("fork")
    walls = {}
    for procs in (1, 2):
        with ctx.Pool(procs) as pool:
            pool.map(_spin, [1] * procs)  # workers up
            t0 = time.perf_counter()
            pool.map(_spin, chunks, chunksize=1)
            walls[procs] = time.perf_counter() - t0
    return walls[1] / walls[2]


def campaign_figures(registry, trials: int) -> dict[str, float]:
    small = max(10, trials // 5)
    campaign(registry, small, 1)  # warm-up: imports, caches, page faults
    _, cpu_small = campaign(registry, small, 1)
    wall_1, cpu_large = campaign(registry, trials, 1)
    wall_2, _ = campaign(registry, trials, 2)
    ceiling = parallel_ceiling()
    world = registry.make_world_factory("paper").build()
    problem = Problem(world, world.start, world.goal, rng=np.random.default_rng(1))
    planner = registry.make_planner("aco_pso")
    planner.prepare(problem)
    path = planner.solve(problem, problem.termination()).path
    checker = problem.checker
    inspect = time_per_call(lambda: checker.inspect_path(path, 50.0), [()] * 50) / 1000.0
    validate = time_per_call(lambda: checker.validate_path(path, 50.0), [()] * 50) / 1000.0
    return {
        "parent_overhead_ms": (cpu_large - cpu_small) / (trials - small) * 1000.0,
        "speedup_2_jobs_aco_pso": wall_1 / wall_2,
        # the same ratio for pure CPU work in 1 and 2 processes, measured right after
        "speedup_2_procs_ceiling": ceiling,
        "speedup_2_jobs_share_of_ceiling": (wall_1 / wall_2 - 1.0) / max(ceiling - 1.0, 1e-9),
        "campaign_trials": float(trials),
        "inspect_path_ms": inspect,
        "validate_path_ms": validate,
        "aco_pso_path_segments": float(len(path) - 1),
    }


# -- report -------------------------------------------------------------------------------------------
def run(args: argparse.Namespace) -> dict[str, float]:
    registry = load_registry()
    paper = registry.make_world_factory("paper").build()
    paper.check_endpoints(RADIUS)
    out: dict[str, float] = {"load_average": os.getloadavg()[0]}
    quick = args.quick
    out.update(query_figures(registry, paper, 1.0 if quick else 3.0, 20_000 if quick else 120_000))
    out.update(rrtstar_figures(registry, paper, 0.5 if quick else 2.0, 1 if quick else 3,
                               out["point_check_us"], out["segment_check_us"]))
    out.update(astar_figures(registry))
    out.update(grid_figures(args.grid_cells, "grid_2000"))
    out.update(large_world_figures(registry))
    out.update(campaign_figures(registry, 60 if quick else 300))
    out["load_average_end"] = os.getloadavg()[0]
    return out


def describe(out: dict[str, float]) -> str:
    lines = []
    for key, value in out.items():
        comparison, target, unit = TARGETS.get(key, ("", None, ""))
        shown = f"{value:14.3f}" if isinstance(value, float) and not float(value).is_integer() else f"{value:14.0f}"
        goal = f"   target {comparison} {target} {unit}".rstrip() if target is not None else ""
        if key == "rrtstar_iterations_per_cpu_s":
            goal += f" ({out['rrtstar_share_of_ceiling']:.0%} now)"
        lines.append(f"{key:42s} {shown} {unit:6s}{goal}")
    return "\n".join(lines)


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--grid-child":
        print(json.dumps(grid_child(sys.argv[2], int(sys.argv[3]))))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="fewer queries and repeats (a smoke run)")
    parser.add_argument("--grid-cells", type=int, default=2000, help="cells per side of the large grid")
    args = parser.parse_args()
    out = run(args)
    print(json.dumps(out) if args.json else describe(out))


if __name__ == "__main__":
    main()
