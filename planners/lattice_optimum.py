"""The exact optimum on the paper's forward lattice, by dynamic programming over the planes.

Every path of the forward lattice moves one plane along x per step, so the graph is a layered DAG
and one forward pass over the planes (a min over the window offsets per plane) finds the optimum
that `aco` and `aco_pso` search for, on exactly their graph (same window, same edge checks, same
cost model). Under currents the edge costs are anisotropic (a->b differs from b->a); the pass is
exact for any steady cost. For a time-varying field the pass is time-dependent: each node keeps
its earliest arrival time, and its outgoing edges are evaluated departing then. That is exact
when arrival times are FIFO (leaving later never arrives earlier: d(travel time)/d(departure)
> -1); the pass checks this on every edge it evaluates and reports violations in the result's
message and stats (`fifo_violations`). The harness reports each lattice planner's gap to it.

The pass polls the termination condition before each plane and counts, as collision queries
answered from the shared edge table, the window of every node it has reached; a budget (time or
`--max-checks`) that runs out before the goal plane gives FAILED, since an exact pass has no
partial answer.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from bench.hookspecs import hookimpl
from bench.lattice import MAX_LX
from bench.lattice_problem import (
    WINDOWS,
    EndpointError,
    LatticeProblem,
    blocked_edges,
    get_lattice_problem,
    overlap,
    resolve_window,
)
from bench.params import Choice, Interval
from bench.planner import Planner, PlannerCapabilities
from bench.problem import Problem
from bench.registry import PlannerSpec
from bench.result import PlanResult, ProgressRecorder
from bench.status import PlanStatus
from bench.termination import TerminationCondition
from bench.warmup import warm_up_by_planning

if TYPE_CHECKING:
    from bench.effort import EffortCounter


class StoppedEarly(Exception):
    """The termination condition ended an exact pass before the goal plane: no answer."""

    def __init__(self, plane: int, n_steps: int):
        super().__init__(
            f"stopped by the termination condition after {plane} of {n_steps} planes: an exact "
            "pass has no partial answer"
        )


def _next_plane(
    lp: LatticeProblem,
    p: int,
    reached: np.ndarray,
    effort: EffortCounter | None,
    ptc: TerminationCondition | None,
    cost_reads: str,
) -> None:
    """Before plane p: stop if the condition says so, else charge the scan of the windows of the
    reached nodes (each candidate edge one query of the shared table)."""
    if ptc is not None and ptc():
        raise StoppedEarly(p, lp.n_steps)
    if effort is not None:
        j, k = np.nonzero(reached)
        lp.count_examined(effort, p, j, k, cost_reads)


def time_dependent_dp(
    lp: LatticeProblem,
    problem: Problem,
    check_fifo: bool = True,
    ptc: TerminationCondition | None = None,
) -> tuple[float, np.ndarray, dict[str, Any]]:
    """Earliest-arrival forward pass for a time-dependent cost; (lattice cost, (j, k) per plane,
    stats). The exact start segment sets the departure time from the start node.

    Labels are (cost so far, arrival time) per node; a node keeps its cheapest label and edges
    leave it at that label's arrival time. For the time cost, and the energy cost at a nominal
    speed (energy = power x time), the cheapest label is the earliest arrival, which makes the
    pass exact under FIFO. For other costs (energy at optimal speeds) it is a heuristic and the
    stats say so (`exact` False).
    """
    cost_model = problem.cost
    n_steps, ny, nz, n_slots = lp.allowed.shape
    lat = lp.lattice
    spacing = lat.spacing
    t0 = float(problem.start_time_s)
    start_pos = lat.positions(lp.start_node)
    t_start, c_start = t0, 0.0
    if len(lp.prefix):
        dt, dc = cost_model.edge_time_cost(lp.prefix, start_pos[None], t0)
        t_start, c_start = t0 + float(dt[0]), float(dc[0])
    arrive = np.full((ny, nz), np.inf)
    cost = np.full((ny, nz), np.inf)
    arrive[lp.start_jk] = t_start
    cost[lp.start_jk] = c_start
    back = np.full((n_steps, ny, nz), -1, dtype=np.int64)
    offsets = np.column_stack([np.ones_like(lp.dj), lp.dj, lp.dk]).astype(float) * spacing
    violations, min_slope, evaluated = 0, np.inf, 0
    delta = _fifo_delta(problem)
    for p in range(n_steps):
        _next_plane(lp, p, np.isfinite(cost), problem.effort, ptc, "none")  # costs: the model's
        reached = np.isfinite(cost)[:, :, None] & lp.allowed[p]
        j, k, w = np.nonzero(reached)
        edge_t = np.full((ny, nz, n_slots), np.inf)
        edge_c = np.full((ny, nz, n_slots), np.inf)
        if len(j):
            src = lat.positions(np.column_stack([np.full_like(j, lp.first_plane + p), j, k]))
            dst = src + offsets[w]
            depart = arrive[j, k]
            dt, dc = cost_model.edge_time_cost(src, dst, depart)
            evaluated += len(j)
            if check_fifo:
                later, _ = cost_model.edge_time_cost(src, dst, depart + delta)
                ok = np.isfinite(dt) & np.isfinite(later)
                slope = (later[ok] - dt[ok]) / delta
                violations += int((slope < -1.0 + 1e-9).sum())
                if slope.size:
                    min_slope = min(min_slope, float(slope.min()))
            edge_t[j, k, w] = arrive[j, k] + dt
            edge_c[j, k, w] = cost[j, k] + dc
        new_c = np.full((ny, nz), np.inf)
        new_t = np.full((ny, nz), np.inf)
        for s in range(n_slots):
            src_j, dst_j = overlap(ny, int(lp.dj[s]))
            src_k, dst_k = overlap(nz, int(lp.dk[s]))
            cand = edge_c[src_j, src_k, s]
            better = cand < new_c[dst_j, dst_k]
            new_c[dst_j, dst_k] = np.where(better, cand, new_c[dst_j, dst_k])
            new_t[dst_j, dst_k] = np.where(better, edge_t[src_j, src_k, s], new_t[dst_j, dst_k])
            back[p, dst_j, dst_k] = np.where(better, s, back[p, dst_j, dst_k])
        cost, arrive = new_c, new_t
    gj, gk = int(lp.goal_node[1]), int(lp.goal_node[2])
    best = float(cost[gj, gk])
    by_time = getattr(cost_model, "name", "") == "time" or (
        getattr(cost_model, "name", "") == "energy" and cost_model.speed_policy == "nominal"
    )
    stats: dict[str, Any] = {
        "time_dependent": True,
        "edges_evaluated": evaluated,
        "fifo_checked": bool(check_fifo),
        "fifo_violations": violations,
        "min_travel_time_slope": min_slope if np.isfinite(min_slope) else None,
        "exact": bool(by_time and (violations == 0 or not check_fifo)),
    }
    if not np.isfinite(best):
        return best, np.empty((0, 2), dtype=np.int64), stats
    # like `forward_dp`, the lattice cost leaves out the exact start and goal segments
    return best - c_start, _trace(back, lp, gj, gk), stats


def _fifo_delta(problem: Problem) -> float:
    """Departure shift of the FIFO check: 1 % of the field's time scale, at least a second."""
    scale = problem.currents.time_scale_s or 3600.0
    return max(1.0, 0.01 * float(scale))


def _trace(back: np.ndarray, lp: LatticeProblem, gj: int, gk: int) -> np.ndarray:
    n_steps = back.shape[0]
    jk = np.empty((n_steps + 1, 2), dtype=np.int64)
    jk[n_steps] = (gj, gk)
    for p in range(n_steps - 1, -1, -1):
        w = back[p, jk[p + 1, 0], jk[p + 1, 1]]
        jk[p] = (jk[p + 1, 0] - lp.dj[w], jk[p + 1, 1] - lp.dk[w])
    return jk


def forward_dp(
    lp: LatticeProblem,
    effort: EffortCounter | None = None,
    ptc: TerminationCondition | None = None,
) -> tuple[float, np.ndarray]:
    """Minimum lattice cost and its (j, k) per plane; (inf, empty) when the goal is unreachable.

    Ties go to the lowest window slot, so the answer is deterministic. With `effort`, the scan of
    every reached node's window is counted; with `ptc`, the condition is polled before each
    plane and `StoppedEarly` raised when it says stop.
    """
    n_steps, ny, nz, n_slots = lp.allowed.shape
    cost = np.full((ny, nz), np.inf)
    cost[lp.start_jk] = 0.0
    back = np.full((n_steps, ny, nz), -1, dtype=np.int64)
    for p in range(n_steps):
        _next_plane(lp, p, np.isfinite(cost), effort, ptc, "allowed")
        through = cost[:, :, None] + lp.edge_cost[p]  # inf where not allowed
        new = np.full((ny, nz), np.inf)
        for w in range(n_slots):
            src_j, dst_j = overlap(ny, int(lp.dj[w]))
            src_k, dst_k = overlap(nz, int(lp.dk[w]))
            cand = through[src_j, src_k, w]
            better = cand < new[dst_j, dst_k]
            new[dst_j, dst_k] = np.where(better, cand, new[dst_j, dst_k])
            back[p, dst_j, dst_k] = np.where(better, w, back[p, dst_j, dst_k])
        cost = new
    gj, gk = int(lp.goal_node[1]), int(lp.goal_node[2])
    best = float(cost[gj, gk])
    if not np.isfinite(best):
        return best, np.empty((0, 2), dtype=np.int64)
    return best, _trace(back, lp, gj, gk)


class LatticeOptimum(Planner):
    """Exact optimum of the forward lattice under the problem's cost (layered-DAG dynamic
    programming; time-dependent for a time-varying field, exact under FIFO).

    Parameters
    ----------
    lx : forward visual distance L_x in plane spacings (Table 1: 1), sets the window by Eq. (4)-(6).
    window_y, window_z : window half-widths in lattice cells; None derives them from `lx` and the
        vehicle's yaw and pitch limits (Table 1 gives 1 and 2).
    check_fifo : in a time-varying field, evaluate every edge a second time, departing a little
        later, to detect non-FIFO arrival times (where the pass may miss the optimum).
    window : "paper" (Eq. 4-6 rounded up, the default) or "limits" (only moves the vehicle can
        fly); the optimum is exact for the graph of the window in use.

    Reference: the lattice and window of Che, Liu and Yu (2020), Sect. 2 and 3.1.
    """

    capabilities: ClassVar[PlannerCapabilities] = PlannerCapabilities(
        optimizing=True, anytime=False, lattice=True, deterministic_given_seed=True,
        counts_iterations=False,  # one exact pass: an iteration budget would only truncate it
    )
    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "lx": Interval(0.0, MAX_LX, closed="right"),
        "window_y": Interval(0, 50, integer=True),
        "window_z": Interval(0, 50, integer=True),
        "check_fifo": Choice((True, False)),
        "window": Choice(WINDOWS),
    }

    def __init__(
        self,
        lx: float = 1.0,
        window_y: int | None = None,
        window_z: int | None = None,
        check_fifo: bool = True,
        window: str = "paper",
    ):
        self.lx = lx
        self.window_y = window_y
        self.window_z = window_z
        self.check_fifo = check_fifo
        self.window = window

    def _lattice_problem(self, problem: Problem) -> LatticeProblem:
        wy, wz = resolve_window(problem, self.window_y, self.window_z, self.lx, self.window)
        return get_lattice_problem(problem, wy, wz, self.window)

    def warm_up(self) -> None:
        warm_up_by_planning(self)

    def prepare(self, problem: Problem) -> None:
        with contextlib.suppress(EndpointError):  # an unusable start or goal is reported by solve()
            self._lattice_problem(problem)

    def solve(self, problem: Problem, ptc: TerminationCondition) -> PlanResult:
        try:
            lp = self._lattice_problem(problem)
        except EndpointError as exc:
            return exc.result()
        progress = ProgressRecorder(problem.effort)
        stats: dict[str, Any] = {"iterations": 1, "best_iteration": 0, "window": [lp.wy, lp.wz]}
        message = ""
        if lp.time_dependent:
            try:
                best, jk, td_stats = time_dependent_dp(lp, problem, bool(self.check_fifo), ptc)
            except StoppedEarly as exc:
                return PlanResult.failure(PlanStatus.FAILED, str(exc), **stats)
            stats.update(td_stats)
            if td_stats["fifo_violations"]:
                message = (
                    f"arrival times are not FIFO on {td_stats['fifo_violations']} edges: the "
                    "time-dependent pass may miss the optimum there"
                )
            elif not td_stats["exact"]:
                message = "time-dependent pass on a cost that is not the arrival time: heuristic"
            if not np.isfinite(best):
                why = blocked_edges(problem, lp)
                return PlanResult.failure(
                    PlanStatus.INFEASIBLE,
                    "no lattice path can be flown in these time-varying currents"
                    + (f" ({why})" if why else ""),
                    **stats,
                )
        else:
            try:
                best, jk = forward_dp(lp, problem.effort, ptc)
            except StoppedEarly as exc:
                return PlanResult.failure(PlanStatus.FAILED, str(exc), **stats)
            if not np.isfinite(best):
                return PlanResult.failure(
                    PlanStatus.FAILED, "the goal is unreachable on the lattice", **stats
                )
        path = lp.metres(jk)
        cost = problem.cost.path_cost(path)
        progress.record(cost, 0)
        return PlanResult(
            PlanStatus.EXACT,
            path,
            cost,
            progress.frame(),
            {**stats, "lattice_cost": best},
            message,
        )


@hookimpl
def bench_register_planners() -> list[PlannerSpec]:
    return [
        PlannerSpec(
            "lattice_optimum",
            "planners.lattice_optimum:LatticeOptimum",
            description="exact optimum of the paper's forward lattice under the chosen cost (DP)",
        )
    ]
