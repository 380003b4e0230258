"""Difficulty of one start/goal pair, measured on its world: the exact lattice optimum (run
in-process with `LatticeOptimum`), the same lattice's optimum without terrain, and how much of
the straight line is open water for the vehicle's sphere.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

from bench.cost import CostModel, PathCost
from bench.lattice_problem import (
    EndpointError,
    LatticeProblem,
    get_lattice_problem,
    overlap,
    resolve_window,
)
from bench.problem import Problem
from bench.status import PlanStatus
from bench.suites.model import Difficulty
from bench.termination import never
from bench.vehicle import Vehicle
from bench.world import World
from planners.lattice_optimum import LatticeOptimum

LINE_STEP_M = 50.0  # spacing of the straight-line samples for the free fraction
LX = 1.0  # forward visual distance of the reference optimum (Table 1), as `lattice_optimum`'s default


def straight_free_fraction(problem: Problem, step: float = LINE_STEP_M) -> float:
    """Share of points every `step` metres along start -> goal where the sphere is free."""
    length = float(np.linalg.norm(problem.goal - problem.start))
    n = max(2, math.ceil(length / step) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    samples = problem.start + t * (problem.goal - problem.start)
    return float(problem.checker.points_free(samples).mean())


_FREE_TABLES: weakref.WeakKeyDictionary[Any, dict[tuple, np.ndarray]] = weakref.WeakKeyDictionary()


def free_lattice_table(lp: LatticeProblem, cost: PathCost) -> np.ndarray:
    """F[m, a, b]: cheapest m forward steps that move a rows and b layers on a terrain-free
    lattice (offsets stored from the centre), built once per lattice, window and cost.

    Exact for a cost that depends only on an edge's displacement (the length): the optimum never
    leaves the rows and layers between its ends (clamping a path into them shortens no step's
    reach and lengthens none), so the lattice's borders never bind.
    """
    lat = lp.lattice
    per_lattice = _FREE_TABLES.setdefault(lat, {})
    key = (lp.wy, lp.wz, cost.cache_key)
    if key not in per_lattice:
        nx, ny, nz = lat.shape
        n_max = nx - 1
        a_max, b_max = min(n_max * lp.wy, ny - 1), min(n_max * lp.wz, nz - 1)
        moves = np.column_stack([np.ones_like(lp.dj), lp.dj, lp.dk]) * lat.spacing
        step = cost.edge_costs(np.zeros_like(moves), moves)
        table = np.full((n_max + 1, 2 * a_max + 1, 2 * b_max + 1), np.inf)
        table[0, a_max, b_max] = 0.0
        for m in range(1, n_max + 1):
            for w in range(len(lp.dj)):
                src_a, dst_a = overlap(2 * a_max + 1, int(lp.dj[w]))
                src_b, dst_b = overlap(2 * b_max + 1, int(lp.dk[w]))
                np.minimum(table[m, dst_a, dst_b], table[m - 1, src_a, src_b] + step[w],
                           out=table[m, dst_a, dst_b])
        per_lattice[key] = table
    return per_lattice[key]


def free_lattice_cost(problem: Problem, lp: LatticeProblem) -> float:
    """Optimum of the same forward lattice and window with every edge free (no terrain), plus
    the same attachment segments as the real optimum.

    Over the optimum's cost it gives the terrain's share of the detour: the lattice's own
    staircase (a goal two rows off the start's row costs a diagonal step) is in both.
    """
    table = free_lattice_table(lp, problem.cost)
    a_max, b_max = (table.shape[1] - 1) // 2, (table.shape[2] - 1) // 2
    d = lp.goal_node - lp.start_node
    if abs(d[1]) > a_max or abs(d[2]) > b_max:
        return math.inf
    best = float(table[lp.n_steps, a_max + d[1], b_max + d[2]])
    ends = [(lp.prefix, lp.start_node), (lp.suffix, lp.goal_node)]
    for exact, node in ends:
        if len(exact):
            best += float(problem.cost.edge_costs(exact[0], lp.lattice.positions(node)))
    return best


def measure(
    world: World,
    start: np.ndarray,
    goal: np.ndarray,
    vehicle: Vehicle,
    cost: CostModel,
    line_step: float = LINE_STEP_M,
) -> Difficulty | None:
    """The problem's difficulty, or None when it is infeasible (no lattice optimum)."""
    problem = Problem(world, start, goal, vehicle, cost=cost)
    result = LatticeOptimum(lx=LX).solve(problem, never())
    if result.status is not PlanStatus.EXACT or result.cost is None:
        return None
    wy, wz = resolve_window(problem, None, None, LX)
    try:
        lp = get_lattice_problem(problem, wy, wz)  # cached: the one the optimum just used
    except EndpointError:  # pragma: no cover - the optimum above succeeded on the same problem
        return None
    optimum = float(result.cost)
    straight = cost.path_cost(np.vstack([problem.start, problem.goal]))
    free_lattice = free_lattice_cost(problem, lp)
    return Difficulty(
        straight_line_m=round(float(np.linalg.norm(problem.goal - problem.start)), 3),
        optimum_cost=round(optimum, 3),
        free_lattice_cost=round(free_lattice, 3),
        optimum_ratio=round(optimum / straight, 6) if straight > 0 else math.nan,
        detour_ratio=round(optimum / free_lattice, 6) if free_lattice > 0 else math.nan,
        free_fraction=round(straight_free_fraction(problem, line_step), 6),
        current_speed_ratio=0.0,
    )
