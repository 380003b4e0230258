"""A plugin written against seabench's plugin API 2.3: effort, tuning and the object reference as
of 02c3496, 1787b56, 7fea13a and 18248c2 (2026-12-15). FROZEN: never update it to a later API;
it checks that plugins of that time still load and run (tests/test_plugin_api.py).

The 2.3 forms it uses: an anytime lattice planner that charges the lattice tables it reads with
`LatticeProblem.count_examined`, records progress with `ProgressRecorder(problem.effort)` (the
`checks` column), declares `tuning_space` and `presets`; a metric reading
`MetricContext.inspection`, the harness's audit of the path.
"""

from __future__ import annotations

import numpy as np

from bench import (
    Interval,
    MetricSpec,
    Planner,
    PlannerCapabilities,
    PlannerSpec,
    PlanResult,
    PlanStatus,
    ProgressRecorder,
    hookimpl,
)
from bench.lattice_problem import EndpointError, get_lattice_problem, resolve_window
from bench.params import Integer, Real
from bench.schema import Column


class NoisyDescent(Planner):
    """Repeated greedy descents along the lattice, each step choosing among the allowed nodes
    with a preference for the one closest to the goal; keeps the cheapest path."""

    capabilities = PlannerCapabilities(optimizing=True, anytime=True, lattice=True)
    iteration_unit = "one descent from the start plane to the goal plane"
    param_constraints = {"descents": Interval(1, 10_000, integer=True), "noise": Interval(0.0, 10.0)}
    tuning_space = {"descents": Integer(1, 200, log=True), "noise": Real(0.0, 2.0)}
    presets = {"greedy": {"descents": 1, "noise": 0.0}}

    def __init__(self, descents: int = 20, noise: float = 0.5):
        self.descents = descents
        self.noise = noise

    def solve(self, problem, ptc):
        wy, wz = resolve_window(problem, None, None, 1.0)
        try:
            lp = get_lattice_problem(problem, wy, wz)
        except EndpointError as exc:
            return exc.result()
        _, ys, zs = lp.plane_positions()
        goal = lp.lattice.positions(lp.goal_node)
        scale = float(np.hypot(*lp.lattice.spacing[1:]))
        recorder = ProgressRecorder(problem.effort)
        best_path, best_cost = None, np.inf
        for it in range(self.descents):
            if ptc():
                break
            j, k = lp.start_jk
            jk = [(j, k)]
            for p in range(lp.n_steps):
                slots = np.flatnonzero(lp.allowed[p, j, k])
                cj, ck = j + lp.dj[slots], k + lp.dk[slots]
                dist = np.hypot(ys[cj] - goal[1], zs[ck] - goal[2]) / scale
                score = dist + self.noise * problem.rng.random(len(dist))
                pick = int(np.argmin(score))
                j, k = int(cj[pick]), int(ck[pick])
                jk.append((j, k))
            nodes = np.array(jk)
            lp.count_examined(problem.effort, np.arange(lp.n_steps), nodes[:-1, 0], nodes[:-1, 1], "none")
            path = lp.metres(nodes)
            cost = problem.cost.path_cost(path)
            ptc.iteration()
            if cost < best_cost:
                best_path, best_cost = path, cost
                recorder.record(cost, it + 1)
        if best_path is None:
            return PlanResult(PlanStatus.TIMEOUT, message="stopped before the first descent")
        return PlanResult(PlanStatus.EXACT, best_path, best_cost, progress=recorder.frame())


def clearance_margin(context):
    inspection = context.inspection
    if inspection is None or not np.isfinite(inspection.min_clearance_m):
        return {"legacy23_clearance_margin_m": None}
    return {"legacy23_clearance_margin_m": float(inspection.min_clearance_m)}


@hookimpl
def bench_register_planners():
    return [PlannerSpec("legacy23_noisy", NoisyDescent, description="repeated noisy descents (plugin API 2.3)")]


@hookimpl
def bench_register_metrics():
    return [
        MetricSpec("legacy23_clearance", clearance_margin, "the harness's clearance of the path",
                   (Column("legacy23_clearance_margin_m", "float64", "smallest FCL distance to the seabed"),)),
    ]
