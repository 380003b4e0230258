"""A third-party planner plugin: greedy descent along the paper's lattice.

From each plane it steps to the free, reachable node of the next plane that is closest to the goal.
It shows the whole plugin contract: a `Planner` subclass whose constructor keywords are its
parameters, a `solve(problem, ptc)` that returns a `PlanResult`, and one registration hook.
"""

from __future__ import annotations

import numpy as np

from bench import Planner, PlannerCapabilities, PlannerSpec, PlanResult, PlanStatus, hookimpl
from bench.lattice import window_half_widths


class GreedyLattice(Planner):
    capabilities = PlannerCapabilities(optimizing=False, lattice=True)

    def __init__(self, lx: float = 1.0):
        self.lx = lx

    def solve(self, problem, ptc):
        lattice = problem.lattice
        wy, wz = window_half_widths(
            lattice.spacing, self.lx, problem.vehicle.max_yaw_deg, problem.vehicle.max_pitch_deg
        )
        edges = lattice.forward_edge_free(wy, wz)
        node = lattice.nearest_index(problem.start)
        goal = lattice.nearest_index(problem.goal)
        nodes = [node]
        offsets = np.array([(dj, dk) for dj in range(-wy, wy + 1) for dk in range(-wz, wz + 1)])
        while node[0] < goal[0]:
            if ptc():
                return PlanResult(PlanStatus.FAILED, message="stopped by the termination condition")
            ok = edges[node[0], node[1], node[2]].reshape(-1)
            if not ok.any():
                return PlanResult(PlanStatus.FAILED, message=f"dead end at node {node.tolist()}")
            candidates = node[1:] + offsets[ok]
            dist = np.linalg.norm(candidates - goal[1:], axis=1)
            best = candidates[np.argmin(dist)]
            node = np.array([node[0] + 1, *best])
            nodes.append(node)
        path = lattice.positions(np.array(nodes))
        status = PlanStatus.EXACT if np.array_equal(node, goal) else PlanStatus.APPROXIMATE
        path[0] = problem.start
        if status is PlanStatus.EXACT:
            path[-1] = problem.goal
        return PlanResult(status, path, problem.cost.path_cost(path))


@hookimpl
def bench_register_planners():
    return [PlannerSpec("greedy", "seabench_greedy:GreedyLattice", description="greedy lattice descent (example plugin)")]
