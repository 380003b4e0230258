"""Grid-search baselines on the full 3D lattice: A* (26-connected) and Theta* (any-angle).

Unlike the paper's planners these are not limited to forward moves inside the window: every free
node is a vertex, every collision-free segment to one of its 26 neighbours an edge, so they show
what the forward-lattice restriction costs. Edges are checked lazily (only around expanded nodes)
by the exact swept-sphere test, and costs come from `problem.cost`.
"""

from __future__ import annotations

import itertools
import weakref
from typing import Any, ClassVar

import numpy as np

from bench._lattice_kernels import column_ceilings, prefilter_margin
from bench.cost import PathLength
from bench.hookspecs import hookimpl
from bench.lattice import Lattice
from bench.lattice_problem import exact_end, fmt_point, nearest_joinable
from bench.params import Interval
from bench.planner import Planner, PlannerCapabilities
from bench.problem import Problem
from bench.registry import PlannerSpec
from bench.result import PlanResult, ProgressRecorder
from bench.status import PlanStatus
from bench.termination import TerminationCondition
from bench.warmup import warm_up_by_planning
from planners import _grid_kernels as kernels

NEIGHBOURS = np.array(
    [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)], dtype=np.int64
)
_CHUNK = 2048  # expansions per compiled call between two polls of the termination condition
_CHECKS_PER_EXPANSION = 2 * 26  # at most: every neighbour's edge and (Theta*) its line of sight
_CLEAR: weakref.WeakKeyDictionary[Lattice, np.ndarray] = weakref.WeakKeyDictionary()


def node_clear_table(lattice: Lattice) -> np.ndarray:
    """Flat bool per node: every edge to a neighbour is free, because the box around the node's
    26 edges, grown by the safety radius, is above the seabed maximum under it (cached)."""
    cached = _CLEAR.get(lattice)
    if cached is not None:
        return cached
    checker = lattice.checker
    clear = np.zeros(lattice.shape, dtype=bool)
    if not checker.has_obstacles:
        sx, sy, sz = lattice.spacing
        xs, ys, zs = (lattice.origin[a] + np.arange(lattice.shape[a]) * lattice.spacing[a] for a in range(3))
        margin = prefilter_margin(checker.radius, float(np.linalg.norm(lattice.spacing)), float(np.abs(zs).max()))
        reach = checker.radius + margin
        x, y, _, cm, *_rest, fpar, _stack, _obs = checker.kernel_args
        ceiling = column_ceilings(xs, ys, sx + reach, sy + reach, x, y, cm, fpar)
        clear = zs[None, None, :] - sz - reach > ceiling[:, :, None]
    table = np.ascontiguousarray(clear.reshape(-1))
    table.flags.writeable = False
    _CLEAR[lattice] = table
    return table



class _GridSearch(Planner):
    iteration_unit = "one node expansion"
    capabilities: ClassVar[PlannerCapabilities] = PlannerCapabilities(
        optimizing=True, anytime=False, lattice=False, deterministic_given_seed=True
    )
    param_constraints: ClassVar[dict[str, Interval]] = {
        "heuristic_weight": Interval(0.0, 100.0)  # 0: uniform-cost search (Dijkstra)
    }
    any_angle: ClassVar[bool] = False

    def __init__(self, heuristic_weight: float = 1.0):
        self.heuristic_weight = heuristic_weight

    def warm_up(self) -> None:
        warm_up_by_planning(self)

    def prepare(self, problem: Problem) -> None:
        problem.lattice.node_free  # noqa: B018 - builds the cached node feasibility (timed apart)
        node_clear_table(problem.lattice)

    def solve(self, problem: Problem, ptc: TerminationCondition) -> PlanResult:
        self.validate_params()
        lattice = problem.lattice
        free_nodes = np.argwhere(lattice.node_free)
        ends = []
        for label, point, status in (
            ("start", problem.start, PlanStatus.INVALID_START),
            ("goal", problem.goal, PlanStatus.INVALID_GOAL),
        ):
            if not problem.checker.point_free(point):
                return PlanResult.failure(status, f"the {label} {fmt_point(point)} is in collision")
            found, _ = nearest_joinable(problem, free_nodes, point) if len(free_nodes) else (-1, 0)
            if found < 0:
                return PlanResult.failure(
                    status, f"no free lattice node can be joined to the {label} {fmt_point(point)}"
                )
            ends.append(free_nodes[found])
        progress = ProgressRecorder()
        nodes, expanded, timed_out = self._search(problem, ends[0], ends[1], ptc)
        stats: dict[str, Any] = {"iterations": expanded, "best_iteration": expanded}
        if nodes is None:
            status = PlanStatus.FAILED
            why = "stopped by the termination condition" if timed_out else "the goal is unreachable"
            return PlanResult.failure(status, f"{why} after {expanded} expansions", **stats)
        path = np.vstack(
            [
                exact_end(lattice, ends[0], problem.start),
                lattice.positions(nodes),
                exact_end(lattice, ends[1], problem.goal),
            ]
        )
        cost = problem.cost.path_cost(path)
        progress.record(cost, expanded)
        return PlanResult(PlanStatus.EXACT, path, cost, progress.frame(), stats)

    def _search(
        self, problem: Problem, start: np.ndarray, goal: np.ndarray, ptc: TerminationCondition
    ) -> tuple[np.ndarray | None, int, bool]:
        """Best-first search over flat node ids; returns (node path, expansions, timed out).

        The expansions run compiled (`planners._grid_kernels.search`) in chunks of at most
        `_CHUNK` (and never past the iteration budget), with `ptc` polled between chunks.
        """
        lattice = problem.lattice
        checker = problem.checker
        effort = problem.effort
        shape = np.array(lattice.shape, dtype=np.int64)
        strides = np.array([shape[1] * shape[2], shape[2], 1])
        start_id, goal_id = int(start @ strides), int(goal @ strides)
        # Euclidean distance is a lower bound of path length only; other cost models get Dijkstra
        length_cost = isinstance(problem.cost, PathLength)
        h_w = float(self.heuristic_weight) if length_cost else 0.0
        n = lattice.n_nodes
        g = np.full(n, np.inf)
        parent = np.full(n, -1, dtype=np.int64)
        closed = np.zeros(n, dtype=np.uint8)
        g[start_id] = 0.0
        parent[start_id] = start_id
        heap_f, heap_c, heap_n = np.empty(1024), np.zeros(1024, np.int64), np.zeros(1024, np.int64)
        heap_f[0] = h_w * float(np.linalg.norm(lattice.positions(start) - lattice.positions(goal)))
        heap_n[0] = start_id
        st = np.array([1, 1, -1, 0, 0], dtype=np.int64)  # heap size, counter, current, phase, checks
        swept = np.zeros(1)
        edge_v, sight_v = np.zeros(27, np.int8), np.zeros(27, np.int8)
        edge_c, sight_c = np.zeros(27), np.zeros(27)
        node_free = np.ascontiguousarray(lattice.node_free.reshape(-1))
        node_clear = node_clear_table(lattice)
        budget = problem.budget.max_iterations
        expanded = 0
        while True:
            if ptc():
                return None, expanded, True
            chunk = _CHUNK if budget is None else max(1, min(_CHUNK, budget - ptc.iterations))
            if problem.budget.max_checks is not None:  # never more than one expansion past it
                left = problem.budget.max_checks - effort.checks
                chunk = max(1, min(chunk, left // _CHECKS_PER_EXPANSION))
            code, done, heap_f, heap_c, heap_n = kernels.search(
                shape, lattice.origin, lattice.spacing, node_free, node_clear, goal_id, h_w,
                self.any_angle, not length_cost, g, parent, closed, heap_f, heap_c, heap_n, st,
                swept, edge_v, sight_v, edge_c, sight_c, chunk, *checker.kernel_args,
            )
            expanded += done
            if done:
                ptc.iteration(done)
            effort.segment_checks += int(st[kernels.S_CHECKS])
            effort.swept_length_m += float(swept[0])
            st[kernels.S_CHECKS], swept[0] = 0, 0.0
            if code == kernels.FOUND:
                return self._trace(parent, goal_id, lattice.shape), expanded, False
            if code == kernels.EXHAUSTED:
                return None, expanded, False
            if code in (kernels.NEED_EDGES, kernels.NEED_COSTS):
                u = int(st[kernels.S_CURRENT])
                self._serve(problem, code, u, int(parent[u]), edge_v, sight_v, edge_c, sight_c)

    @staticmethod
    def _serve(
        problem: Problem,
        code: int,
        u: int,
        pid: int,
        edge_v: np.ndarray,
        sight_v: np.ndarray,
        edge_c: np.ndarray,
        sight_c: np.ndarray,
    ) -> None:
        """What the compiled loop asked for the node it is expanding: FCL verdicts on the edges
        and lines of sight its tests left open, or the cost model's edge costs."""
        lattice = problem.lattice
        node = np.array(np.unravel_index(u, lattice.shape))
        here = lattice.positions(node)
        there = lattice.positions(node + kernels.NEIGHBOURS_27)
        came = lattice.positions(np.array(np.unravel_index(pid, lattice.shape)))
        if code == kernels.NEED_EDGES:
            checker = problem.checker  # the compiled code again (it says which tests remain)
            for d in np.flatnonzero(edge_v == kernels.PENDING):
                edge_v[d] = checker.decide(here, there[d], checker.classify(here, there[d]))
            for d in np.flatnonzero(sight_v == kernels.PENDING):
                sight_v[d] = checker.decide(came, there[d], checker.classify(came, there[d]))
            return
        for verdicts, costs, src in ((edge_v, edge_c, here), (sight_v, sight_c, came)):
            open_ = np.flatnonzero(verdicts == kernels.OPEN)
            if len(open_):
                costs[open_] = problem.cost.edge_costs(np.repeat(src[None], len(open_), 0), there[open_])

    @staticmethod
    def _trace(parent: np.ndarray, node_id: int, shape: tuple[int, int, int]) -> np.ndarray:
        ids = [node_id]
        while parent[ids[-1]] != ids[-1]:
            ids.append(int(parent[ids[-1]]))
        flat = np.array(ids[::-1], dtype=np.int64)
        return np.column_stack(np.unravel_index(flat, shape))


class AStar(_GridSearch):
    """A* on the 26-connected grid of free lattice nodes (Hart, Nilsson and Raphael 1968).

    Parameters
    ----------
    heuristic_weight : factor on the Euclidean heuristic (1 = optimal on the grid; more is faster
        and bounded-suboptimal). With a cost model other than path length the heuristic is off.
    """


class ThetaStar(_GridSearch):
    """Theta*: A* whose nodes may take their grandparent as parent when the straight segment is
    collision-free, giving any-angle paths (Nash, Daniel, Koenig and Felner 2007).

    Parameters
    ----------
    heuristic_weight : factor on the Euclidean heuristic, as for A*.
    """

    any_angle = True


@hookimpl
def bench_register_planners() -> list[PlannerSpec]:
    return [
        PlannerSpec(
            "astar",
            "planners.grid_search:AStar",
            description="A* on the 26-connected 3D grid of free lattice nodes",
        ),
        PlannerSpec(
            "theta_star",
            "planners.grid_search:ThetaStar",
            description="Theta* (any-angle A*) with exact swept-sphere line of sight",
        ),
    ]
