"""Compile every kernel before the first trial: tiny worlds that exercise the compiled paths.

A kernel's machine code depends only on the types of its arguments, so planning once on a tiny
world (a 4 x 3 km seabed with a hill, with and without an obstacle) compiles, or loads from
numba's cache, exactly what planning on a real world calls. The harness does this in the
campaign's parent (`bench.harness`), outside every budget; forked workers inherit the result.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from bench.planner import Planner
    from bench.world import World

_WORLDS: dict[bool, World] = {}


def tiny_world(obstacle: bool = False) -> World:
    """A small world every compiled path can run on: a hill between start and goal, and with
    `obstacle` a box beside the straight line (closed meshes take the containment kernels)."""
    if obstacle in _WORLDS:
        return _WORLDS[obstacle]
    import trimesh

    from bench.terrain import Heightfield
    from bench.world import World

    x = np.arange(0.0, 4001.0, 250.0)
    y = np.arange(0.0, 3001.0, 250.0)
    gx, gy = np.meshgrid(x, y)
    z = 100.0 + 500.0 * np.exp(-((gx - 2000.0) ** 2 + (gy - 1500.0) ** 2) / (2 * 500.0**2))
    obstacles = []
    if obstacle:
        box = trimesh.creation.box(extents=(300.0, 300.0, 300.0))
        box.apply_translation((2000.0, 2500.0, 700.0))
        obstacles.append(box)
    world = World(
        "warm-up", Heightfield(x, y, z), np.array([[0.0, 0.0, 0.0], [4000.0, 3000.0, 1000.0]]),
        np.array([500.0, 1500.0, 700.0]), np.array([3500.0, 1500.0, 700.0]),
        np.array([500.0, 500.0, 100.0]), obstacles,
    )
    _WORLDS[obstacle] = world
    return world


def warm_up_collision() -> None:
    """The collision checker's kernels and the lattice tables' (every lattice planner's
    preparation, and the reference optimum's)."""
    from bench.vehicle import Vehicle

    radius = Vehicle().safety_radius / 4.0
    for obstacle in (False, True):
        world = tiny_world(obstacle)
        checker = world.checker(radius)
        checker.points_free(np.array([world.start, world.goal]))
        checker.segments_free(world.start[None], world.goal[None])


def warm_up_by_planning(planner: Planner, iterations: int = 2) -> None:
    """Plan with a copy of `planner` on the tiny worlds under a small iteration budget, so its
    kernels are compiled with the types real problems give them."""
    from bench.problem import Budget, Problem
    from bench.vehicle import Vehicle

    vehicle = Vehicle(safety_radius=Vehicle().safety_radius / 4.0)
    for obstacle in (False, True):
        world = tiny_world(obstacle)
        problem = Problem.for_trial(world, 0, vehicle, Budget(time_limit=None, max_iterations=iterations))
        copy = planner.clone()
        copy.prepare(problem)
        copy.solve(problem, problem.termination())
