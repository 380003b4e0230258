"""The forward-lattice graph of one problem: the public API for lattice planners.

The paper's planners (`aco`, `aco_pso`, `lattice_optimum`) and any third-party lattice planner
search the same graph, built here once per (lattice, start, goal, window, cost) and cached:

- `resolve_window(problem, window_y, window_z, lx, window)`: the selection window's half-widths.
  `window="paper"`: from Eq. (4)-(6) rounded up unless given, clipped to the lattice (Eq. 6).
  `window="limits"`: only moves the vehicle can fly (`limits_half_widths`, `limit_slots`).
- `get_lattice_problem(problem, wy, wz, window) -> LatticeProblem`: start and goal attached to
  the lattice, the edges an ant may take (free for the swept safety sphere, inside the window,
  and on some start-to-goal path: one backward and one forward reachability pass) and their costs
  from `problem.cost`. Raises `EndpointError` (carrying the `PlanStatus` to report) when the
  start or goal cannot be attached or the goal is unreachable.
- `LatticeProblem`: `allowed[p, j, k, w]` and `edge_cost[p, j, k, w]` for plane p of the problem
  and window slot w (offsets `dj[w]`, `dk[w]`), `metres(jk)` for a path given as (j, k) per plane,
  `lattice_cost(jk)`, `slot_of(jk)`, and `count_examined(effort, planes, j, k)`, which a planner
  calls for the nodes whose window it scanned: each candidate edge read from the precomputed table
  is a collision query answered from a cache and counts as one (docs/results-format.md, "Effort").
- `window_offsets`, `backward_reach`, `forward_reach`, `overlap`, `nearest_joinable`: the pieces,
  for planners that build their own graph on the lattice.
"""

from __future__ import annotations

import contextlib
import math
import time
import weakref
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.flyability import fillet_gradient_factor, impossible_under_limits
from bench.lattice import window_half_widths
from bench.result import PlanResult
from bench.status import PlanStatus

if TYPE_CHECKING:
    from bench.effort import EffortCounter
    from bench.lattice import Lattice
    from bench.problem import Problem
    from bench.vehicle import Vehicle

_CACHE: weakref.WeakKeyDictionary[Any, dict[tuple, LatticeProblem]] = weakref.WeakKeyDictionary()
_CACHE_SIZE = 8  # problems kept per lattice (start/goal/window combinations)
WINDOWS = ("paper", "limits")  # how the selection window is derived (docs/paper-notes.md, 1b)


@dataclass
class LatticeProblem:
    """The forward graph between the start plane and the goal plane.

    Plane p of this problem is lattice plane `first_plane + p`; p = 0 holds the start node and
    p = n_steps the goal node. Edge slot w of a node leads to (j + dj[w], k + dk[w]) one plane on.
    """

    lattice: Lattice
    wy: int
    wz: int
    first_plane: int
    start_node: np.ndarray  # (3,) lattice index
    goal_node: np.ndarray  # (3,) lattice index
    dj: np.ndarray  # (W,) int64
    dk: np.ndarray  # (W,) int64
    allowed: np.ndarray  # (n_steps, ny, nz, W) bool: free, feasible edge on a start-to-goal path
    edge_cost: np.ndarray  # (n_steps, ny, nz, W) float64, inf where not allowed (or infeasible)
    prefix: np.ndarray  # (0 or 1, 3): the exact start if it is not the start node
    suffix: np.ndarray  # (0 or 1, 3): the exact goal if it is not the goal node
    unit_cost: float = 1.0  # cheapest allowed edge: the unit of heuristics like 1 / cost
    time_dependent: bool = False  # edge costs depend on the departure time (see module doc)
    slots: np.ndarray | None = None  # (W,) bool: the slots a planner may take (window="limits")
    prepare_s: float = 0.0
    stats: dict[str, float] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        return int(self.allowed.shape[0])

    @property
    def start_jk(self) -> tuple[int, int]:
        return int(self.start_node[1]), int(self.start_node[2])

    def plane_positions(self) -> tuple[float, np.ndarray, np.ndarray]:
        """x of plane 0, the plane step, and the y / z coordinates of the lattice rows."""
        lat = self.lattice
        ny, nz = lat.shape[1], lat.shape[2]
        x0 = float(lat.origin[0] + self.first_plane * lat.spacing[0])
        ys = lat.origin[1] + np.arange(ny) * lat.spacing[1]
        zs = lat.origin[2] + np.arange(nz) * lat.spacing[2]
        return x0, ys, zs

    def node_path(self, jk: np.ndarray) -> np.ndarray:
        """(n_steps + 1, 3) lattice indices of a path given its (j, k) per plane."""
        planes = self.first_plane + np.arange(len(jk))
        return np.column_stack([planes, np.asarray(jk, dtype=np.int64)])

    def metres(self, jk: np.ndarray) -> np.ndarray:
        """The path in metres, exact start and goal included."""
        nodes = self.lattice.positions(self.node_path(jk))
        return np.vstack([self.prefix, nodes, self.suffix])

    def lattice_cost(self, jk: np.ndarray) -> float:
        jk = np.asarray(jk, dtype=np.int64)
        w = self.slot_of(jk)
        p = np.arange(self.n_steps)
        return float(self.edge_cost[p, jk[:-1, 0], jk[:-1, 1], w].sum())

    COST_READS = ("allowed", "chosen", "none")

    def count_examined(
        self,
        effort: EffortCounter,
        planes: np.ndarray | int,
        j: np.ndarray,
        k: np.ndarray,
        cost_reads: str = "allowed",
    ) -> None:
        """Charge `effort` for scanning the window of the nodes (planes[i], j[i], k[i]); one plane
        number stands for all the nodes.

        Each candidate edge (a window edge that stays on the lattice) is one segment check of
        that edge's length, answered from the precomputed edge table; `cost_reads` says which
        edge costs the planner read from the cost table: those of the "allowed" candidates,
        only the "chosen" edge (one per node), or "none" (it asks the cost model, which counts).
        """
        j = np.asarray(j, dtype=np.int64)
        k = np.asarray(k, dtype=np.int64)
        n_cand, length = self._candidates
        if cost_reads == "allowed":
            planes = np.broadcast_to(np.asarray(planes, dtype=np.int64), j.shape)
            costs = int(self._allowed_per_node[planes, j, k].sum())
        elif cost_reads == "chosen":
            costs = int(j.size)
        elif cost_reads == "none":
            costs = 0
        else:
            raise ValueError(f"cost_reads must be one of {self.COST_READS}, got {cost_reads!r}")
        effort.count_cached(
            segments=int(n_cand[j, k].sum()),
            swept_length_m=float(length[j, k].sum()),
            cost_evals=costs,
        )

    @cached_property
    def _candidates(self) -> tuple[np.ndarray, np.ndarray]:
        """Per node (j, k): the window edges that stay on the lattice (under window="limits",
        only the slots within the vehicle's limits), and their total length."""
        ny, nz = self.allowed.shape[1:3]
        spacing = self.lattice.spacing
        count = np.zeros((ny, nz), dtype=np.int64)
        length = np.zeros((ny, nz))
        usable = np.ones(len(self.dj), dtype=bool) if self.slots is None else self.slots
        for a, b, ok in zip(self.dj, self.dk, usable, strict=True):
            if not ok:
                continue
            (src_j, _), (src_k, _) = overlap(ny, int(a)), overlap(nz, int(b))
            count[src_j, src_k] += 1
            length[src_j, src_k] += float(np.linalg.norm(spacing * np.array([1.0, a, b])))
        return count, length

    @cached_property
    def _allowed_per_node(self) -> np.ndarray:
        return self.allowed.sum(axis=-1, dtype=np.int64)

    def slot_of(self, jk: np.ndarray) -> np.ndarray:
        """Edge slot taken at each step of a (j, k) path; -1 if the move is outside the window."""
        d = np.diff(np.asarray(jk, dtype=np.int64), axis=0)
        wz_n = 2 * self.wz + 1
        inside = (np.abs(d[:, 0]) <= self.wy) & (np.abs(d[:, 1]) <= self.wz)
        return np.where(inside, (d[:, 0] + self.wy) * wz_n + (d[:, 1] + self.wz), -1)


class EndpointError(Exception):
    """A start or goal that cannot be attached to the lattice: carries the status to report."""

    def __init__(self, status: PlanStatus, message: str):
        super().__init__(message)
        self.status = status

    def result(self) -> PlanResult:
        return PlanResult.failure(self.status, str(self))


def resolve_window(
    problem: Problem,
    window_y: int | None,
    window_z: int | None,
    lx: float,
    window: str = "paper",
) -> tuple[int, int]:
    """The window's half-widths (wy, wz), clipped to the lattice.

    `window="paper"`: Eq. (4)-(6) rounded up, unless the planner fixes them. `window="limits"`:
    the widest window whose moves the vehicle can fly (`limits_half_widths`; `lx` does not apply,
    a move always advances one plane); a `window_y` / `window_z` given can only narrow it.

    Eq. (6) clips the window's rows to the lattice (max(j - w, 0) .. min(j + w, m)), so a half-width
    beyond ny - 1 (nz - 1) offers no extra node: clipping it gives the same candidates and keeps the
    edge table and the slot arithmetic within the lattice (a coarse vertical grid, e.g. 11 layers
    under a 22 degree pitch limit with a 1 km L_x, asks for wz = 21).
    """
    if window not in WINDOWS:
        raise ValueError(f"window must be one of {WINDOWS}, got {window!r}")
    if window == "limits":
        wy, wz = limits_half_widths(problem.lattice.spacing, problem.vehicle)
        wy = wy if window_y is None else min(wy, int(window_y))
        wz = wz if window_z is None else min(wz, int(window_z))
    else:
        wy, wz = window_half_widths(
            problem.lattice.spacing, lx, problem.vehicle.max_yaw_deg, problem.vehicle.max_pitch_deg
        )
        wy = wy if window_y is None else int(window_y)
        wz = wz if window_z is None else int(window_z)
    ny, nz = problem.lattice.shape[1], problem.lattice.shape[2]
    return min(wy, ny - 1), min(wz, nz - 1)


def limits_half_widths(spacing: np.ndarray, vehicle: Vehicle) -> tuple[int, int]:
    """Largest half-widths whose moves stay within the vehicle's limits when flown.

    A move (1, dj, dk) advances lambda1 along x. Its heading from x must stay within `max_yaw_deg`
    (Table 1's bound, our reading): |dj| <= lambda1 tan(psi) / lambda2. The two corners of a leg
    must both fit a fillet of `min_turn_radius` R on it: the largest heading change between two
    moves is 2 atan(wy lambda2 / lambda1), whose tangent length is R wy lambda2 / lambda1, and
    each leg is at least lambda1 long, so wy <= lambda1^2 / (2 R lambda2). The gradient dk
    lambda3 / lambda1, grown by the steepest fillet (`fillet_gradient_factor`), must stay within
    the climb (dk > 0) and dive (dk < 0) limits; `limit_slots` applies them slot by slot.
    """
    l1, l2, l3 = (float(v) for v in spacing)
    wy = math.floor(l1 * math.tan(math.radians(vehicle.max_yaw_deg)) / l2 + 1e-9)
    if vehicle.min_turn_radius > 0:
        wy = min(wy, math.floor(l1 * l1 / (2.0 * vehicle.min_turn_radius * l2) + 1e-9))
    wy = max(wy, 0)
    growth = _worst_fillet_factor(wy, l1, l2)
    steepest = max(vehicle.max_climb_deg, vehicle.max_dive_deg)
    wz = math.floor(math.tan(math.radians(steepest)) / growth * l1 / l3 + 1e-9)
    return wy, max(wz, 0)


def limit_slots(spacing: np.ndarray, vehicle: Vehicle, wy: int, wz: int) -> np.ndarray:
    """(W,) bool: the slots of window (wy, wz) whose moves are within the limits when flown."""
    l1, l2, l3 = (float(v) for v in spacing)
    dj, dk = window_offsets(wy, wz)
    heading = np.degrees(np.arctan2(np.abs(dj) * l2, l1))
    ok = heading <= vehicle.max_yaw_deg + 1e-9
    widest = int(np.abs(dj[ok]).max(initial=0))
    growth = _worst_fillet_factor(widest, l1, l2)
    gradient = dk * l3 / np.hypot(l1, dj * l2) * growth
    climb = math.tan(math.radians(vehicle.max_climb_deg))
    dive = math.tan(math.radians(vehicle.max_dive_deg))
    ok &= (gradient <= climb * (1 + 1e-12)) & (-gradient <= dive * (1 + 1e-12))
    if vehicle.min_turn_radius > 0:
        ok &= vehicle.min_turn_radius * np.abs(dj) * l2 / l1 <= l1 / 2.0 * (1 + 1e-12)
    return ok


def _worst_fillet_factor(wy: int, l1: float, l2: float) -> float:
    """The steepest fillet growth between two moves with |dj| <= wy (every heading change)."""
    headings = np.arctan2(np.arange(-wy, wy + 1) * l2, l1)
    changes = np.abs(headings[:, None] - headings[None, :]).ravel()
    return max(fillet_gradient_factor(c) for c in np.unique(np.round(changes, 12)))


def get_lattice_problem(
    problem: Problem, wy: int, wz: int, window: str = "paper"
) -> LatticeProblem:
    """Build (or fetch from the cache) the forward graph of `problem` for window (wy, wz).

    `window="limits"` keeps only the slots within the vehicle's limits (`limit_slots`) and the
    nodes within its depth band and above its minimum altitude (exact at the nodes; along an edge
    the safety sphere keeps the centre at least `safety_radius` above the seabed). Raises
    `EndpointError` when the start or goal cannot be attached or the goal is unreachable; with
    `window="limits"` an unreachable goal is `PlanStatus.INFEASIBLE_LIMITS`.
    """
    if window not in WINDOWS:
        raise ValueError(f"window must be one of {WINDOWS}, got {window!r}")
    lattice = problem.lattice
    key = (
        int(wy),
        int(wz),
        tuple(np.round(problem.start, 9)),
        tuple(np.round(problem.goal, 9)),
        problem.cost.cache_key,
        window,
        tuple(sorted(problem.vehicle.to_dict().items())) if window == "limits" else (),
    )
    try:
        per_lattice = _CACHE.setdefault(lattice, {})
    except TypeError:  # not weak-referenceable: build every time
        per_lattice = {}
    label = f"lattice_problem(r={problem.vehicle.safety_radius:g}, window={wy},{wz}, {hash(key):x})"
    ledger = problem.world.ledger
    if key in per_lattice:
        ledger.used(label)
        cached = per_lattice[key]
        if isinstance(cached, EndpointError):
            raise cached
        return cached
    try:
        with ledger.building(label) as counter, _counting_into(problem, counter):
            built = _build(problem, lattice, int(wy), int(wz), window)
    except EndpointError as exc:
        per_lattice[key] = exc  # type: ignore[assignment]
        raise
    if len(per_lattice) >= _CACHE_SIZE:
        per_lattice.pop(next(iter(per_lattice)))
    for value in vars(built).values():  # shared by every trial in this process: read-only
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    per_lattice[key] = built
    return built


@contextlib.contextmanager
def _counting_into(problem: Problem, counter: EffortCounter) -> Iterator[None]:
    """Route the problem's collision queries and cost evaluations into `counter` (the shared
    build's own, charged through the ledger to every planner that uses it), then back."""
    outer = problem.effort
    problem.effort = counter  # rebinds the cost model; `problem.checker` binds the checker
    try:
        yield
    finally:
        problem.effort = outer
        problem.checker  # noqa: B018 - binds the checker back to the trial's counter


def _build(problem: Problem, lattice: Lattice, wy: int, wz: int, window: str) -> LatticeProblem:
    t0 = time.perf_counter()
    checker = problem.checker
    for label, point, status in (
        ("start", problem.start, PlanStatus.INVALID_START),
        ("goal", problem.goal, PlanStatus.INVALID_GOAL),
    ):
        if not checker.point_free(point):
            raise EndpointError(
                status, f"the {label} {fmt_point(point)} is outside the bounds or in collision"
            )
    limits = window == "limits"
    if limits:
        why = impossible_under_limits(problem.vehicle, problem.world, problem.start, problem.goal)
        if why:
            raise EndpointError(PlanStatus.INFEASIBLE_LIMITS, why)
    start_plane = _plane_of(lattice, problem.start)
    goal_plane = _plane_of(lattice, problem.goal)
    if goal_plane <= start_plane:
        raise EndpointError(
            PlanStatus.FAILED,
            f"the goal plane ({goal_plane}) must lie ahead of the start plane ({start_plane}) "
            "along x",
        )
    edges = lattice.forward_edge_free(wy, wz)[start_plane:goal_plane]
    n_steps, ny, nz = edges.shape[:3]
    edges = edges.reshape(n_steps, ny, nz, -1)
    dj, dk = window_offsets(wy, wz)
    usable = None
    if limits:
        usable = _nodes_within_limits(problem, lattice)
        slots = limit_slots(lattice.spacing, problem.vehicle, wy, wz)
        span = usable[start_plane : goal_plane + 1]
        edges = edges & slots & span[:-1, :, :, None] & _shifted_targets(span[1:], dj, dk)

    start_node = _attach(problem, lattice, start_plane, problem.start, "start", usable)
    goal_node = _attach(problem, lattice, goal_plane, problem.goal, "goal", usable)
    reach = backward_reach(edges, dj, dk, (int(goal_node[1]), int(goal_node[2])))
    if not reach[0, start_node[1], start_node[2]]:
        if limits:
            raise EndpointError(PlanStatus.INFEASIBLE_LIMITS, _no_limits_path(problem, lattice, wy, wz))
        raise EndpointError(
            PlanStatus.FAILED,
            "the goal cannot be reached from the start moving one plane forward per step "
            f"inside the window (half-widths {wy}, {wz}); widen window_y / window_z",
        )

    start_jk, goal_jk = (int(start_node[1]), int(start_node[2])), (int(goal_node[1]), int(goal_node[2]))
    allowed = edges & _shifted_targets(reach[1:], dj, dk)
    allowed &= forward_reach(allowed, dj, dk, start_jk)[..., None]
    edge_cost = _edge_costs(problem, lattice, start_plane, allowed, dj, dk)
    time_dependent = bool(getattr(problem.cost, "time_dependent", False))
    infeasible = allowed & ~np.isfinite(edge_cost)
    if infeasible.any() and not time_dependent:
        allowed = _without(allowed, infeasible, dj, dk, start_jk, goal_jk,
                           lambda: _why_infeasible(problem, lattice, start_plane, infeasible, dj, dk))
        edge_cost = np.where(allowed, edge_cost, np.inf)
    prefix = exact_end(lattice, start_node, problem.start)
    suffix = exact_end(lattice, goal_node, problem.goal)
    lp = LatticeProblem(
        lattice=lattice,
        wy=wy,
        wz=wz,
        first_plane=start_plane,
        start_node=start_node,
        goal_node=goal_node,
        dj=dj,
        dk=dk,
        allowed=allowed,
        edge_cost=edge_cost,
        prefix=prefix,
        suffix=suffix,
        unit_cost=_unit_cost(edge_cost, allowed),
        time_dependent=time_dependent,
        slots=slots if limits else None,
    )
    lp.prepare_s = time.perf_counter() - t0
    lp.stats = {"lattice_prepare_s": lp.prepare_s, **lattice.prepare_stats}
    return lp


def _without(
    allowed: np.ndarray,
    removed: np.ndarray,
    dj: np.ndarray,
    dk: np.ndarray,
    start_jk: tuple[int, int],
    goal_jk: tuple[int, int],
    why: Callable[[], str],
) -> np.ndarray:
    """`allowed` minus the `removed` edges, pruned again to edges on a start-to-goal path;
    `why` says why the removed edges cannot be flown (asked only when nothing is left)."""
    kept = allowed & ~removed
    reach = backward_reach(kept, dj, dk, goal_jk)
    if not reach[0, start_jk[0], start_jk[1]]:
        raise EndpointError(
            PlanStatus.INFEASIBLE,
            f"the currents block every lattice path: {int(removed.sum())} of "
            f"{int(allowed.sum())} edges cannot be flown ({why()})",
        )
    kept &= _shifted_targets(reach[1:], dj, dk)
    return kept & forward_reach(kept, dj, dk, start_jk)[..., None]


def blocked_edges(problem: Problem, lp: LatticeProblem) -> str:
    """The edges that cannot be flown departing at the start time, and why (for the message of
    a time-varying field whose every path is blocked): "" when there are none."""
    blocked = lp.allowed & ~np.isfinite(lp.edge_cost)
    if not blocked.any():
        return ""
    why = _why_infeasible(problem, lp.lattice, lp.first_plane, blocked, lp.dj, lp.dk)
    return f"{int(blocked.sum())} of {int(lp.allowed.sum())} edges cannot be flown departing at the start time: {why}"


def _why_infeasible(problem: Problem, lattice: Lattice, first_plane: int, removed: np.ndarray,
                    dj: np.ndarray, dk: np.ndarray) -> str:
    """Land or no data of the current field, or currents stronger than the vehicle."""
    from bench.currents import why_infeasible

    p, j, k, w = np.nonzero(removed)
    pick = np.unique(np.linspace(0, len(p) - 1, min(len(p), 50_000)).astype(np.int64))
    p, j, k, w = p[pick], j[pick], k[pick], w[pick]  # evenly spaced: the shares are of these
    src = np.column_stack([first_plane + p, j, k])
    offsets = np.column_stack([np.ones_like(dj), dj, dk])
    a, b = lattice.positions(src), lattice.positions(src + offsets[w])
    return why_infeasible(problem.currents, a, b, problem.start_time_s)


def _unit_cost(edge_cost: np.ndarray, allowed: np.ndarray) -> float:
    finite = edge_cost[allowed & np.isfinite(edge_cost)]
    return float(finite.min()) if finite.size and finite.min() > 0 else 1.0


def window_offsets(wy: int, wz: int) -> tuple[np.ndarray, np.ndarray]:
    """(dj, dk) of each window slot, in the order of `forward_edge_free`'s last two axes."""
    dj, dk = np.meshgrid(np.arange(-wy, wy + 1), np.arange(-wz, wz + 1), indexing="ij")
    return dj.ravel().astype(np.int64), dk.ravel().astype(np.int64)


def _shifted_targets(reach_next: np.ndarray, dj: np.ndarray, dk: np.ndarray) -> np.ndarray:
    """out[p, j, k, w] = reach_next[p, j + dj[w], k + dk[w]] (False off the lattice)."""
    n, ny, nz = reach_next.shape
    out = np.zeros((n, ny, nz, len(dj)), dtype=bool)
    for w, (a, b) in enumerate(zip(dj, dk, strict=True)):
        src_j, dst_j = overlap(ny, int(a))
        src_k, dst_k = overlap(nz, int(b))
        out[:, src_j, src_k, w] = reach_next[:, dst_j, dst_k]
    return out


def overlap(n: int, d: int) -> tuple[slice, slice]:
    """Slices s, t with t = s + d, both inside range(n) (empty when |d| >= n)."""
    if abs(d) >= n:
        return slice(0, 0), slice(0, 0)
    return slice(max(0, -d), min(n, n - d)), slice(max(0, d), min(n, n + d))


def backward_reach(
    edges: np.ndarray, dj: np.ndarray, dk: np.ndarray, goal_jk: tuple[int, int]
) -> np.ndarray:
    """reach[p, j, k]: the goal node can be reached from (p, j, k) through free window edges."""
    n_steps, ny, nz, _ = edges.shape
    reach = np.zeros((n_steps + 1, ny, nz), dtype=bool)
    reach[n_steps, goal_jk[0], goal_jk[1]] = True
    for p in range(n_steps - 1, -1, -1):
        ok = edges[p] & _shifted_targets(reach[p + 1][None], dj, dk)[0]
        reach[p] = ok.any(axis=-1)
    return reach


def forward_reach(
    allowed: np.ndarray, dj: np.ndarray, dk: np.ndarray, start_jk: tuple[int, int]
) -> np.ndarray:
    """reach[p, j, k] for p < n_steps: (p, j, k) can be reached from the start node."""
    n_steps, ny, nz, _ = allowed.shape
    reach = np.zeros((n_steps, ny, nz), dtype=bool)
    reach[0, start_jk[0], start_jk[1]] = True
    for p in range(n_steps - 1):
        leaving = allowed[p] & reach[p][:, :, None]
        for w, (a, b) in enumerate(zip(dj, dk, strict=True)):
            src_j, dst_j = overlap(ny, int(a))
            src_k, dst_k = overlap(nz, int(b))
            reach[p + 1, dst_j, dst_k] |= leaving[src_j, src_k, w]
    return reach


def _edge_costs(
    problem: Problem,
    lattice: Lattice,
    first_plane: int,
    allowed: np.ndarray,
    dj: np.ndarray,
    dk: np.ndarray,
) -> np.ndarray:
    """The cost model's cost of every allowed edge, plane by plane (bounded memory).

    For path length an edge's cost depends only on its slot (the lattice is regular), so the
    table is one broadcast of the slot lengths instead of a cost-model call per plane.
    """
    offsets = np.column_stack([np.ones_like(dj), dj, dk])
    from bench.cost import PathLength

    if type(problem.cost) is PathLength:
        slot_length = np.linalg.norm(offsets * lattice.spacing, axis=1)
        return np.where(allowed, slot_length, np.inf)
    cost = np.full(allowed.shape, np.inf)
    for p in range(allowed.shape[0]):
        j, k, w = np.nonzero(allowed[p])
        if len(j) == 0:
            continue
        src = np.column_stack([np.full_like(j, first_plane + p), j, k])
        a = lattice.positions(src)
        b = lattice.positions(src + offsets[w])
        cost[p, j, k, w] = problem.cost.edge_costs(a, b)
    return cost


def _nodes_within_limits(problem: Problem, lattice: Lattice) -> np.ndarray:
    """(nx, ny, nz) bool: nodes inside the vehicle's depth band and above its minimum altitude."""
    v = problem.vehicle
    pos = lattice.all_positions()
    depth = float(problem.world.bounds[1, 2]) - pos[..., 2]
    altitude = pos[..., 2] - problem.world.heightfield.height_at(pos[..., 0], pos[..., 1])
    return (depth >= v.min_depth - 1e-9) & (depth <= v.max_depth + 1e-9) & (altitude >= v.min_altitude - 1e-9)


def _no_limits_path(problem: Problem, lattice: Lattice, wy: int, wz: int) -> str:
    l1, l2, l3 = (float(v) for v in lattice.spacing)
    v = problem.vehicle
    need_y = l1 * math.tan(math.radians(v.max_yaw_deg))
    return (
        f"no lattice path within the vehicle's limits: window='limits' allows |dj| <= {wy} and "
        f"|dk| <= {wz} on this lattice (lambda = {l1:g}, {l2:g}, {l3:g} m; heading <= "
        f"{v.max_yaw_deg:g} deg needs lambda2 <= {need_y:.0f} m per lateral step, climb "
        f"{v.max_climb_deg:g} / dive {v.max_dive_deg:g} deg, turn radius {v.min_turn_radius:g} m, "
        f"depth {v.min_depth:g}-{v.max_depth:g} m); use a finer lattice_spacing or window='paper'"
    )


def _plane_of(lattice: Lattice, point: np.ndarray) -> int:
    return int(lattice.nearest_index(point)[0])


def _attach(
    problem: Problem,
    lattice: Lattice,
    plane: int,
    point: np.ndarray,
    label: str,
    usable: np.ndarray | None = None,
) -> np.ndarray:
    """The free (and `usable`) node of `plane` nearest to `point` that a free segment joins to it."""
    status = PlanStatus.INVALID_START if label == "start" else PlanStatus.INVALID_GOAL
    free = lattice.node_free[plane] if usable is None else lattice.node_free[plane] & usable[plane]
    if usable is not None and not free.any():
        status = PlanStatus.INFEASIBLE_LIMITS
    jk = np.argwhere(free)
    nodes = np.column_stack([np.full(len(jk), plane), jk]).astype(np.int64)
    found = nearest_joinable(problem, nodes, point)[0] if len(nodes) else -1
    if found < 0:
        raise EndpointError(
            status,
            f"no free lattice node of the {label} plane (plane {plane}) can be joined to the "
            f"{label} {fmt_point(point)} by a collision-free segment",
        )
    return nodes[found]


def nearest_joinable(
    problem: Problem, nodes: np.ndarray, point: np.ndarray, ok: np.ndarray | None = None
) -> tuple[int, bool]:
    """Index of the node nearest to `point` with a free segment to it (and `ok`), or -1.

    Candidates are tried nearest first in batches, so the usual case (the point is a node, or its
    nearest node is fine) costs one vectorised check. The flag says whether any node was joinable.
    """
    pos = problem.lattice.positions(nodes)
    order = np.argsort(np.linalg.norm(pos - point, axis=1), kind="stable")
    joinable = False
    for s in range(0, len(order), 64):
        batch = order[s : s + 64]
        free = problem.checker.segments_free(np.repeat(point[None], len(batch), 0), pos[batch])
        joinable |= bool(free.any())
        if ok is not None:
            free &= ok[batch]
        if free.any():
            return int(batch[np.argmax(free)]), True
    return -1, joinable


def exact_end(lattice: Lattice, node: np.ndarray, point: np.ndarray) -> np.ndarray:
    if np.allclose(lattice.positions(node), point, atol=1e-6):
        return np.empty((0, 3))
    return np.asarray(point, dtype=float)[None]


def fmt_point(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.0f}" for v in p) + ")"
