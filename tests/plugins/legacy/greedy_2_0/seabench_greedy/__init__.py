"""A third-party planner plugin: greedy descent along the paper's lattice.

From each plane it steps to the allowed node of the next plane that is closest to the goal. It
shows the whole plugin contract: a `Planner` subclass whose constructor keywords are its
parameters, a `solve(problem, ptc)` that polls `ptc()`, counts its iterations with
`ptc.iteration()` and returns a `PlanResult`, and one registration hook. The lattice graph comes
from seabench's public lattice API (`bench.lattice_problem`), so the window is derived and
clipped exactly as for the built-in lattice planners and only edges on some start-to-goal path
are offered.
"""

from __future__ import annotations

import numpy as np

from bench import Planner, PlannerCapabilities, PlannerSpec, PlanResult, PlanStatus, hookimpl
from bench.lattice_problem import EndpointError, get_lattice_problem, resolve_window


class GreedyLattice(Planner):
    capabilities = PlannerCapabilities(optimizing=False, lattice=True)
    iteration_unit = "one step from a plane to the next"

    def __init__(self, lx: float = 1.0):
        self.lx = lx

    def solve(self, problem, ptc):
        wy, wz = resolve_window(problem, None, None, self.lx)
        try:
            lp = get_lattice_problem(problem, wy, wz)
        except EndpointError as exc:
            return exc.result()
        _, ys, zs = lp.plane_positions()
        goal = lp.lattice.positions(lp.goal_node)
        j, k = lp.start_jk
        jk = [(j, k)]
        for p in range(lp.n_steps):
            if ptc():
                return PlanResult(PlanStatus.FAILED, message="stopped by the termination condition")
            slots = np.flatnonzero(lp.allowed[p, j, k])  # never empty: every allowed node goes on
            cj, ck = j + lp.dj[slots], k + lp.dk[slots]
            dist = np.hypot(ys[cj] - goal[1], zs[ck] - goal[2])
            best = int(np.argmin(dist))
            j, k = int(cj[best]), int(ck[best])
            jk.append((j, k))
            ptc.iteration()
        path = lp.metres(np.array(jk))
        return PlanResult(PlanStatus.EXACT, path, problem.cost.path_cost(path))


@hookimpl
def bench_register_planners():
    return [PlannerSpec("greedy", "seabench_greedy:GreedyLattice", description="greedy lattice descent (example plugin)")]
