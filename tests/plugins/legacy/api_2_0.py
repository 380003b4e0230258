"""A plugin written against seabench's plugin API 2.0: the code and docs as of fa802ad and
b20786c (2026-12-15). FROZEN: never update it to a later API; it checks that plugins of that
time still load and run (tests/test_plugin_api.py).

The 2.0 forms it uses: metric columns declared as typed `bench.schema.Column`s, a planner
without `__init__` (no parameters) that counts its iterations with `ptc.iteration()` and says
what one is (`iteration_unit`), the public lattice API `bench.lattice_problem`.
"""

from __future__ import annotations

import numpy as np

from bench import (
    MetricSpec,
    Planner,
    PlannerCapabilities,
    PlannerSpec,
    PlanResult,
    PlanStatus,
    hookimpl,
)
from bench.lattice_problem import EndpointError, get_lattice_problem, resolve_window
from bench.schema import Column


class Descent(Planner):
    """From each plane, the allowed node of the next plane closest to the goal."""

    capabilities = PlannerCapabilities(optimizing=False, lattice=True)
    iteration_unit = "one step from a plane to the next"

    def solve(self, problem, ptc):
        wy, wz = resolve_window(problem, None, None, 1.0)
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
            slots = np.flatnonzero(lp.allowed[p, j, k])
            cj, ck = j + lp.dj[slots], k + lp.dk[slots]
            best = int(np.argmin(np.hypot(ys[cj] - goal[1], zs[ck] - goal[2])))
            j, k = int(cj[best]), int(ck[best])
            jk.append((j, k))
            ptc.iteration()
        path = lp.metres(np.array(jk))
        return PlanResult(PlanStatus.EXACT, path, problem.cost.path_cost(path))


def climb_metric(context):
    path = context.path
    if path is None or len(path) < 2:
        return {"legacy20_climb_m": None, "legacy20_segments": 0, "legacy20_ever_shallower": False}
    rises = np.clip(np.diff(path[:, 2]), 0.0, None)
    return {
        "legacy20_climb_m": float(rises.sum()),
        "legacy20_segments": len(path) - 1,
        "legacy20_ever_shallower": bool(path[:, 2].max() > path[0, 2]),
    }


@hookimpl
def bench_register_planners():
    return [PlannerSpec("legacy20_descent", Descent, description="greedy lattice descent (plugin API 2.0)")]


@hookimpl
def bench_register_metrics():
    return [
        MetricSpec(
            "legacy20_climb",
            climb_metric,
            "total climb and segments of the path",
            (
                Column("legacy20_climb_m", "float64", "sum of the rises between waypoints"),
                Column("legacy20_segments", "int64", "segments of the path"),
                Column("legacy20_ever_shallower", "bool", "the path rises above its start depth"),
            ),
        )
    ]
