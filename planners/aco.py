"""The paper's planners on the forward lattice: ACO-PSO (Che, Liu and Yu 2020) and a classic ACO.

Both share the lattice, the window, the edge checks and the "must still reach the goal" pruning of
`bench.lattice_problem`, and the same ant and iteration budget, so they differ only in the
rules the paper compares. Ant construction runs in numba kernels (one call per iteration, so the
termination condition is polled between iterations); all random numbers are drawn from
`problem.rng` in Python, which makes a run a pure function of its seed. Interpretations of the
paper are listed, with reasons, in docs/paper-notes.md.

Under the `time` or `energy` cost the ants use the cost's edge table (anisotropic in currents),
and every distance-based term is turned into cost units with the cost's admissible lower bound
per metre (the remaining-distance term of `pso_goal`, the reference length of the pheromone
amounts, the turn penalty), so the rules stay comparable with the length case (where the factor
is 1). In a time-varying field the ants' heuristic sees the edge costs departing at the start
time (a frozen forecast); their fitness, which drives the pheromone, the personal and global
bests and the returned path, is the exact time-dependent cost of each ant's whole path.
"""

from __future__ import annotations

import contextlib
from typing import Any, ClassVar

import numpy as np

from bench.hookspecs import hookimpl
from bench.lattice import MAX_LX
from bench.lattice_problem import (
    WINDOWS,
    EndpointError,
    LatticeProblem,
    get_lattice_problem,
    resolve_window,
)
from bench.params import Categorical, Choice, Interval, Real
from bench.planner import Planner, PlannerCapabilities
from bench.problem import Problem
from bench.registry import PlannerSpec
from bench.result import PlanResult, ProgressRecorder
from bench.status import PlanStatus
from bench.termination import TerminationCondition
from bench.warmup import warm_up_by_planning

try:
    from numba import njit
except ImportError:  # pragma: no cover - same code, interpreted (slow but correct)

    def njit(*args: Any, **kwargs: Any) -> Any:
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


# -------------------------------------------------------------------------------------------------
# Kernels
# -------------------------------------------------------------------------------------------------


@njit(cache=True)
def _dist(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> float:
    return np.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2)


@njit(cache=True)
def _choose(values: np.ndarray, n: int, u_greedy: float, u_pick: float, q0: float) -> int:
    """Pseudo-random proportional rule over values[:n]: argmax with probability q0, else a draw."""
    total = 0.0
    best = 0
    for c in range(n):
        total += values[c]
        if values[c] > values[best]:
            best = c
    if u_greedy < q0:
        return best
    if not total > 0.0:  # every weight underflowed: uniform choice
        return min(int(u_pick * n), n - 1)
    target = u_pick * total
    acc = 0.0
    for c in range(n):
        acc += values[c]
        if acc >= target:
            return c
    return n - 1


@njit(cache=True)
def _pso_iteration(
    allowed: np.ndarray,  # (P, ny, nz, W) bool
    edge_cost: np.ndarray,  # (P, ny, nz, W)
    dj: np.ndarray,
    dk: np.ndarray,
    tau: np.ndarray,  # (P + 1, ny, nz) node pheromone, updated in place (Eq. 11)
    start_jk: np.ndarray,  # (2,)
    geometry: np.ndarray,  # x0, dx, start xyz, goal xyz
    ys: np.ndarray,
    zs: np.ndarray,
    pbest: np.ndarray,  # (n_ants, P + 1, 3) personal-best points per plane (metres)
    gbest: np.ndarray,  # (P + 1, 3) last iteration's best points per plane
    rand: np.ndarray,  # (n_ants, P, 4): eta1, eta2, greedy test, roulette
    eta_c: np.ndarray,  # (n_ants, P, W, 2) eta1, eta2 per candidate, or (1, 1, 1, 2) unused
    per_candidate: bool,  # eta1, eta2 from eta_c (one pair per candidate) instead of rand
    coef: np.ndarray,  # r1, r2, W, q0, rho, delta_tau, turn_weight, cost per metre (lower bound)
    mode: int,  # heuristic: 0 pso, 1 pso_via, 2 literal, 3 pso_goal
    paths: np.ndarray,  # out (n_ants, P + 1, 2)
    lengths: np.ndarray,  # out (n_ants,)
    fitness: np.ndarray,  # out (n_ants,)
) -> None:
    n_ants, n_steps = rand.shape[0], rand.shape[1]
    n_slots = dj.shape[0]
    x0, dx = geometry[0], geometry[1]
    sx, sy, sz, gx, gy, gz = (
        geometry[2],
        geometry[3],
        geometry[4],
        geometry[5],
        geometry[6],
        geometry[7],
    )
    r1, r2, weight, q0, rho, delta_tau, turn_weight, per_metre = (
        coef[0],
        coef[1],
        coef[2],
        coef[3],
        coef[4],
        coef[5],
        coef[6],
        coef[7],
    )
    values = np.empty(n_slots)
    slots = np.empty(n_slots, dtype=np.int64)
    for a in range(n_ants):
        j, k = start_jk[0], start_jk[1]
        paths[a, 0, 0] = j
        paths[a, 0, 1] = k
        length = 0.0
        turns = 0
        prev = -1
        for p in range(n_steps):
            xn = x0 + (p + 1) * dx
            px, py, pz = pbest[a, p + 1, 0], pbest[a, p + 1, 1], pbest[a, p + 1, 2]
            qx, qy, qz = gbest[p + 1, 0], gbest[p + 1, 1], gbest[p + 1, 2]
            e1 = r1 * rand[a, p, 0]
            e2 = r2 * rand[a, p, 1]
            # the attractors' own quality, D(start, N) + D(N, end) of Eq. (9)
            kp = _dist(sx, sy, sz, px, py, pz) + _dist(px, py, pz, gx, gy, gz)
            kq = _dist(sx, sy, sz, qx, qy, qz) + _dist(qx, qy, qz, gx, gy, gz)
            h_const, dp, dg = 0.0, 1.0, 1.0
            if mode == 2:  # Eq. (9) as printed: independent of the candidate
                nx_, ny_, nz_ = x0 + p * dx, ys[j], zs[k]
                dp = _dist(nx_, ny_, nz_, px, py, pz) + kp
                dg = _dist(nx_, ny_, nz_, qx, qy, qz) + kq
                h_const = e1 * weight / dp + e2 * weight / dg
            n = 0
            for w in range(n_slots):
                if not allowed[p, j, k, w]:
                    continue
                cj, ck = j + dj[w], k + dk[w]
                cy, cz = ys[cj], zs[ck]
                if per_candidate:
                    e1 = r1 * eta_c[a, p, w, 0]
                    e2 = r2 * eta_c[a, p, w, 1]
                    if mode == 2:
                        h_const = e1 * weight / dp + e2 * weight / dg
                if mode == 0:  # PSO reading: the candidate's pull towards the two attractors
                    dp = _dist(xn, cy, cz, px, py, pz) + kp
                    dg = _dist(xn, cy, cz, qx, qy, qz) + kq
                    h = e1 * weight / dp + e2 * weight / dg
                elif mode == 1:  # ... plus the length of the straight path through the candidate
                    via = _dist(sx, sy, sz, xn, cy, cz) + _dist(xn, cy, cz, gx, gy, gz)
                    dp = _dist(xn, cy, cz, px, py, pz) + via
                    dg = _dist(xn, cy, cz, qx, qy, qz) + via
                    h = e1 * weight / dp + e2 * weight / dg
                elif mode == 3:  # ... the step and the candidate's remaining distance to the goal
                    # distances in cost units: the cost's lower bound per metre (1 for length)
                    ahead = edge_cost[p, j, k, w] + per_metre * _dist(xn, cy, cz, gx, gy, gz)
                    dp = per_metre * _dist(xn, cy, cz, px, py, pz) + ahead
                    dg = per_metre * _dist(xn, cy, cz, qx, qy, qz) + ahead
                    h = e1 * weight / dp + e2 * weight / dg
                else:
                    h = h_const
                values[n] = tau[p + 1, cj, ck] * h
                slots[n] = w
                n += 1
            w = slots[_choose(values, n, rand[a, p, 2], rand[a, p, 3], q0)]
            length += edge_cost[p, j, k, w]
            if prev >= 0 and w != prev:
                turns += 1
            prev = w
            j, k = j + dj[w], k + dk[w]
            tau[p + 1, j, k] = (1.0 - rho) * tau[p + 1, j, k] + delta_tau  # Eq. (11)
            paths[a, p + 1, 0] = j
            paths[a, p + 1, 1] = k
        lengths[a] = length
        fitness[a] = length + turn_weight * turns  # Eq. (12)


@njit(cache=True)
def _as_iteration(
    allowed: np.ndarray,
    edge_cost: np.ndarray,
    dj: np.ndarray,
    dk: np.ndarray,
    tau_edge: np.ndarray,  # (P, ny, nz, W), or a dummy when pheromone is on nodes
    tau_node: np.ndarray,  # (P + 1, ny, nz), or a dummy when pheromone is on edges
    on_edges: bool,
    start_jk: np.ndarray,
    rand: np.ndarray,  # (n_ants, P, 1)
    alpha: float,
    beta: float,
    unit_cost: float,  # eta = unit_cost / edge cost <= 1: no underflow even at large beta
    paths: np.ndarray,
    lengths: np.ndarray,
) -> None:
    n_ants, n_steps = rand.shape[0], rand.shape[1]
    n_slots = dj.shape[0]
    values = np.empty(n_slots)
    slots = np.empty(n_slots, dtype=np.int64)
    for a in range(n_ants):
        j, k = start_jk[0], start_jk[1]
        paths[a, 0, 0] = j
        paths[a, 0, 1] = k
        length = 0.0
        for p in range(n_steps):
            n = 0
            for w in range(n_slots):
                if not allowed[p, j, k, w]:
                    continue
                t = tau_edge[p, j, k, w] if on_edges else tau_node[p + 1, j + dj[w], k + dk[w]]
                values[n] = t**alpha * (unit_cost / edge_cost[p, j, k, w]) ** beta
                slots[n] = w
                n += 1
            w = slots[_choose(values, n, 1.0, rand[a, p, 0], 0.0)]
            length += edge_cost[p, j, k, w]
            j, k = j + dj[w], k + dk[w]
            paths[a, p + 1, 0] = j
            paths[a, p + 1, 1] = k
        lengths[a] = length


@njit(cache=True)
def _as_deposit(
    tau_edge: np.ndarray,
    tau_node: np.ndarray,
    on_edges: bool,
    paths: np.ndarray,
    dj: np.ndarray,
    dk: np.ndarray,
    wy: int,
    wz: int,
    amounts: np.ndarray,  # (n_ants,) deposit of each ant, already divided by the evaporation scale
) -> None:
    n_ants, n_planes = paths.shape[0], paths.shape[1]
    wz_n = 2 * wz + 1
    for a in range(n_ants):
        for p in range(n_planes - 1):
            j, k = paths[a, p, 0], paths[a, p, 1]
            if on_edges:
                w = (paths[a, p + 1, 0] - j + wy) * wz_n + (paths[a, p + 1, 1] - k + wz)
                tau_edge[p, j, k, w] += amounts[a]
            else:
                tau_node[p + 1, paths[a, p + 1, 0], paths[a, p + 1, 1]] += amounts[a]


# -------------------------------------------------------------------------------------------------
# Shared driver
# -------------------------------------------------------------------------------------------------

# kernel modes 0, 1, 2, 3 (see docs/paper-notes.md)
HEURISTICS = ("pso", "pso_via", "literal", "pso_goal")
_NO_ETA = np.full((1, 1, 1, 2), 0.5)  # placeholder when eta1, eta2 are drawn per step
class _LatticeACO(Planner):
    """Common parameters, preparation and iteration loop of the two ant colonies."""

    iteration_unit = "one colony iteration: every ant builds a path, then the global update"

    capabilities: ClassVar[PlannerCapabilities] = PlannerCapabilities(
        optimizing=True, anytime=True, lattice=True, deterministic_given_seed=True
    )
    _common_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "n_ants": Interval(1, 10_000, integer=True),
        "n_iterations": Interval(1, 1_000_000_000, integer=True),
        "initial_pheromone": Interval(0.0, 1e6, closed="right"),
        "lx": Interval(0.0, MAX_LX, closed="right"),
        "window_y": Interval(0, 50, integer=True),
        "window_z": Interval(0, 50, integer=True),
        "window": Choice(WINDOWS),
    }
    n_ants: int
    n_iterations: int
    lx: float
    window_y: int | None
    window_z: int | None
    window: str

    def _lattice_problem(self, problem: Problem) -> LatticeProblem:
        wy, wz = resolve_window(problem, self.window_y, self.window_z, self.lx, self.window)
        return get_lattice_problem(problem, wy, wz, self.window)

    @property
    def _cost_reads(self) -> str:
        """Which edge costs an ant reads at each step (LatticeProblem.count_examined)."""
        return "allowed"

    def warm_up(self) -> None:
        warm_up_by_planning(self)  # the colony's kernels with the types real problems give them

    def prepare(self, problem: Problem) -> None:
        with contextlib.suppress(EndpointError):  # an unusable start or goal is reported by solve()
            self._lattice_problem(problem)

    def solve(self, problem: Problem, ptc: TerminationCondition) -> PlanResult:
        self.validate_params()
        try:
            lp = self._lattice_problem(problem)
        except EndpointError as exc:
            return exc.result()
        progress = ProgressRecorder(problem.effort)
        state = self._init_state(lp, problem)
        best_fit, best_jk, best_it, done = np.inf, None, -1, 0
        planes = np.arange(lp.n_steps)
        for it in range(int(self.n_iterations)):
            if ptc():
                break
            jk, fit = self._iteration(lp, state, problem.rng)
            # every ant scanned the window at each node it stood on: queries of the shared table
            lp.count_examined(problem.effort, planes, jk[:, :-1, 0], jk[:, :-1, 1], self._cost_reads)
            ptc.iteration()
            done += 1
            i = int(np.argmin(fit))
            if fit[i] < best_fit:
                best_fit, best_jk, best_it = float(fit[i]), jk[i].copy(), it
            progress.record(best_fit, it)
        stats: dict[str, Any] = {
            "iterations": done,
            "best_iteration": best_it,
            "window": [lp.wy, lp.wz],
            "n_planes": lp.n_steps + 1,
        }
        if best_jk is None and done:
            return PlanResult.failure(
                PlanStatus.INFEASIBLE,
                f"no ant found a path the vehicle can fly in these currents in {done} iterations",
                **stats,
            )
        if best_jk is None:
            return PlanResult.failure(
                PlanStatus.FAILED, "stopped before the first iteration", **stats
            )
        path = lp.metres(best_jk)
        stats["best_fitness"] = best_fit
        return PlanResult(
            PlanStatus.EXACT, path, problem.cost.path_cost(path), progress.frame(), stats
        )

    def _init_state(self, lp: LatticeProblem, problem: Problem) -> dict[str, Any]:
        raise NotImplementedError

    def _iteration(
        self, lp: LatticeProblem, state: dict[str, Any], rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """One colony iteration: (n_ants, P + 1, 2) paths and their fitness (lower is better)."""
        raise NotImplementedError


def _reference_length(lp: LatticeProblem, problem: Problem) -> float:
    """The cost's lower bound on the straight line between the start and goal nodes (its length
    for the length cost): the unit pheromone amounts are scaled by."""
    a, b = lp.lattice.positions(np.stack([lp.start_node, lp.goal_node]))
    return float(_per_metre(problem) * np.linalg.norm(b - a))


def _per_metre(problem: Problem) -> float:
    """The cost's admissible lower bound per metre (1 for path length)."""
    return float(getattr(problem.cost, "lb_per_metre", 1.0))


def _time_dependent_costs(
    lp: LatticeProblem, problem: Problem, paths: np.ndarray
) -> np.ndarray:
    """Exact cost of each ant's whole path (exact start and goal included), flown from the
    start time through the time-varying field."""
    points = _plane_points(lp, paths)
    n_ants = len(points)
    parts = [np.broadcast_to(lp.prefix, (n_ants, *lp.prefix.shape)), points,
             np.broadcast_to(lp.suffix, (n_ants, *lp.suffix.shape))]
    return problem.cost.paths_cost(np.concatenate(parts, axis=1))


def _plane_points(lp: LatticeProblem, jk: np.ndarray) -> np.ndarray:
    """(..., P + 1, 3) metres of (..., P + 1, 2) paths."""
    x0, ys, zs = lp.plane_positions()
    dx = float(lp.lattice.spacing[0])
    x = np.broadcast_to(x0 + dx * np.arange(jk.shape[-2]), jk.shape[:-1])
    return np.stack([x, ys[jk[..., 0]], zs[jk[..., 1]]], axis=-1)


# -------------------------------------------------------------------------------------------------
# ACO-PSO
# -------------------------------------------------------------------------------------------------


class ACOPSO(_LatticeACO):
    """Improved ACO with a PSO-style heuristic (Che, Liu and Yu 2020, Sect. 3, Table 1).

    Parameters
    ----------
    n_ants, n_iterations : colony size and iterations (Table 1: 10, 100).
    r1, r2 : learning rates of Eq. (7) (Table 1: 2, 2).
    weight : W of Eq. (9) (Table 1: 150); it scales H uniformly, so it cancels in Eq. (10).
    rho : local evaporation of Eq. (11) (Table 1: 0.5).
    rho_global : rho' of Eq. (14) (Table 1: 0.2).
    q0 : probability of the greedy choice in the pseudo-random proportional rule.
    initial_pheromone : tau_0 on every node, in units of 1 / straight-line length (open).
    delta_tau : Delta-tau of Eq. (11), same units; None means rho * initial_pheromone (ACS; open).
    turn_penalty : Delta-delta of Eq. (12), metres added per change of movement between
        consecutive steps (open; 0 makes the fitness the path length).
    heuristic : "pso": N_now replaced by the candidate in Eq. (9), so D_present / D_global measure
        the candidate's pull towards the personal / global best point of the next plane;
        "pso_via": the same, with D(start, c) + D(c, end) instead of the attractor's own terms;
        "literal": Eq. (9) as printed (the same H for every candidate);
        "pso_goal": the candidate's distance to the attractor plus the step's cost and the
        candidate's straight-line distance to the goal (goal-directed attraction).
    global_update : which path Eq. (14) reinforces: "iteration" best (as printed) or "best" so far.
    eta_draw : eta1, eta2 of Eq. (7) drawn once per ant and "step", or once per "candidate".
    global_attractor : N_nextg of Eq. (9): best point of the last "iteration" (as printed) or the
        "best" so far (PSO's gbest).
    lx, window_y, window_z : window of Eq. (4)-(6); None derives the half-widths (Table 1: 1, 2).
    window : "paper" (Eq. 4-6 rounded up, the default) or "limits" (only moves the vehicle can
        fly: heading, climb, dive, turn radius, depth band; `bench.lattice_problem`).

    Values the paper leaves open (q0, initial_pheromone, delta_tau, turn_penalty, global_update,
    heuristic, eta_draw, global_attractor) were chosen by a grid sweep and racing on worlds other than
    `paper` (docs/paper-notes.md, section 4); `bench tune aco_pso` searches `tuning_space` afresh.
    """

    # `bench tune`'s space (docs/tuning.md): the open values and Table 1's rates alike; the budget
    # (n_ants, n_iterations) and the window stay fixed, W cancels in Eq. (10) and only r1 / r2
    # matters, so r2 stays at Table 1's 2
    tuning_space: ClassVar[dict[str, Real | Categorical]] = {
        "q0": Real(0.0, 0.99),
        "initial_pheromone": Real(0.01, 100.0, log=True),
        "rho": Real(0.01, 0.9, log=True),
        "rho_global": Real(0.01, 0.9, log=True),
        "r1": Real(0.1, 10.0, log=True),
        "delta_tau": Categorical((None, 0.0)),
        "turn_penalty": Real(0.0, 500.0),
        "heuristic": Categorical(("pso", "pso_goal")),
        "global_update": Categorical(("iteration", "best")),
        "eta_draw": Categorical(("step", "candidate")),
        "global_attractor": Categorical(("iteration", "best")),
    }
    # Table 1 (r1 = r2 = 2, W = 150, rho = 0.5, rho' = 0.2, 10 ants, 100 iterations), every rule as
    # printed where it runs (iteration-best update and attractor, eta per step, ACS's local update),
    # our minimal reading of Eq. (9) ("pso"), and ACS's textbook values for what the paper leaves
    # open: q0 = 0.9, tau0 = 1 / (n L_nn) ~ 0.1 (docs/paper-notes.md, section 4)
    presets: ClassVar[dict[str, dict[str, Any]]] = {
        "paper": {
            "n_ants": 10, "n_iterations": 100, "r1": 2.0, "r2": 2.0, "weight": 150.0,
            "rho": 0.5, "rho_global": 0.2, "q0": 0.9, "initial_pheromone": 0.1,
            "delta_tau": None, "turn_penalty": 0.0, "heuristic": "pso",
            "global_update": "iteration", "eta_draw": "step", "global_attractor": "iteration",
        },
    }
    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        **_LatticeACO._common_constraints,
        "r1": Interval(0.0, 100.0),  # 0: no pull towards the personal best
        "r2": Interval(0.0, 100.0),  # 0: no pull towards the global best
        "weight": Interval(0.0, 1e6, closed="right"),
        "rho": Interval(0.0, 1.0),
        "rho_global": Interval(0.0, 1.0),
        "q0": Interval(0.0, 1.0),
        "delta_tau": Interval(0.0, 1e6),
        "turn_penalty": Interval(0.0, 1e6),
        "heuristic": Choice(HEURISTICS),
        "global_update": Choice(("iteration", "best")),
        "eta_draw": Choice(("step", "candidate")),
        "global_attractor": Choice(("iteration", "best")),
    }

    def __init__(
        self,
        n_ants: int = 10,
        n_iterations: int = 100,
        r1: float = 2.0,
        r2: float = 2.0,
        weight: float = 150.0,
        rho: float = 0.5,
        rho_global: float = 0.2,
        q0: float = 0.9,
        initial_pheromone: float = 1.0,
        delta_tau: float | None = None,
        turn_penalty: float = 0.0,
        heuristic: str = "pso_goal",
        global_update: str = "iteration",
        eta_draw: str = "step",
        global_attractor: str = "best",
        lx: float = 1.0,
        window_y: int | None = None,
        window_z: int | None = None,
        window: str = "paper",
    ):
        self.n_ants = n_ants
        self.n_iterations = n_iterations
        self.r1 = r1
        self.r2 = r2
        self.weight = weight
        self.rho = rho
        self.rho_global = rho_global
        self.q0 = q0
        self.initial_pheromone = initial_pheromone
        self.delta_tau = delta_tau
        self.turn_penalty = turn_penalty
        self.heuristic = heuristic
        self.global_update = global_update
        self.eta_draw = eta_draw
        self.global_attractor = global_attractor
        self.lx = lx
        self.window_y = window_y
        self.window_z = window_z
        self.window = window

    @property
    def _cost_reads(self) -> str:
        return "allowed" if self.heuristic == "pso_goal" else "chosen"

    def _init_state(self, lp: LatticeProblem, problem: Problem) -> dict[str, Any]:
        n_planes = lp.n_steps + 1
        _, ny, nz = lp.allowed.shape[:3]
        x0, ys, zs = lp.plane_positions()
        start, goal = lp.lattice.positions(np.stack([lp.start_node, lp.goal_node]))
        # before any ant has a best, both attractors are the straight start-goal line (Eq. 9)
        t = np.linspace(0.0, 1.0, n_planes)[:, None]
        line = start + t * (goal - start)
        delta_tau = self.rho * self.initial_pheromone if self.delta_tau is None else self.delta_tau
        return {
            "tau": np.full((n_planes, ny, nz), float(self.initial_pheromone)),
            "geometry": np.array([x0, lp.lattice.spacing[0], *start, *goal], dtype=float),
            "ys": np.ascontiguousarray(ys),
            "zs": np.ascontiguousarray(zs),
            "pbest": np.repeat(line[None], self.n_ants, axis=0),
            "pbest_fit": np.full(self.n_ants, np.inf),
            "gbest": line.copy(),
            "best_jk": None,
            "best_fit": np.inf,
            "coef": np.array(
                [
                    self.r1,
                    self.r2,
                    self.weight,
                    self.q0,
                    self.rho,
                    delta_tau,
                    self.turn_penalty * _per_metre(problem),
                    _per_metre(problem),
                ],
                dtype=float,
            ),
            "start_jk": np.array(lp.start_jk, dtype=np.int64),
            "l_ref": _reference_length(lp, problem),
            "paths": np.zeros((self.n_ants, n_planes, 2), dtype=np.int64),
            "problem": problem,
        }

    def _iteration(
        self, lp: LatticeProblem, state: dict[str, Any], rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        paths = state["paths"]
        lengths = np.empty(self.n_ants)
        fitness = np.empty(self.n_ants)
        rand = rng.random((self.n_ants, lp.n_steps, 4))
        per_candidate = self.eta_draw == "candidate"
        # drawn only when used, so the "step" stream is unchanged by the option's existence
        eta_c = rng.random((self.n_ants, lp.n_steps, len(lp.dj), 2)) if per_candidate else _NO_ETA
        _pso_iteration(
            lp.allowed,
            lp.edge_cost,
            lp.dj,
            lp.dk,
            state["tau"],
            state["start_jk"],
            state["geometry"],
            state["ys"],
            state["zs"],
            state["pbest"],
            state["gbest"],
            rand,
            eta_c,
            per_candidate,
            state["coef"],
            HEURISTICS.index(self.heuristic),
            paths,
            lengths,
            fitness,
        )
        if lp.time_dependent:  # the exact cost of each path, with the kernel's turn penalties
            turns = np.where(np.isfinite(lengths), fitness - lengths, 0.0)
            fitness = _time_dependent_costs(lp, state["problem"], paths) + turns
        points = _plane_points(lp, paths)
        improved = fitness < state["pbest_fit"]
        state["pbest"][improved] = points[improved]
        state["pbest_fit"][improved] = fitness[improved]
        i = int(np.argmin(fitness))
        if fitness[i] < state["best_fit"]:
            state["best_fit"], state["best_jk"] = float(fitness[i]), paths[i].copy()
        # N_nextg: best of all ants in the last iteration (as printed) or so far (PSO's gbest)
        gbest_jk = paths[i] if self.global_attractor == "iteration" else state["best_jk"]
        state["gbest"] = _plane_points(lp, gbest_jk)
        if self.global_update == "best":
            jk, f_best = state["best_jk"], state["best_fit"]
        else:
            jk, f_best = paths[i], float(fitness[i])
        planes = np.arange(1, lp.n_steps + 1)
        tau = state["tau"]
        node = (planes, jk[1:, 0], jk[1:, 1])
        tau[node] = (1 - self.rho_global) * tau[node] + self.rho_global * state["l_ref"] / f_best
        return paths.copy(), fitness


# -------------------------------------------------------------------------------------------------
# Classic ant system
# -------------------------------------------------------------------------------------------------


class ACO(_LatticeACO):
    """The traditional ant colony baseline (ant system, Dorigo et al. 1996) on the same lattice.

    Parameters
    ----------
    n_ants, n_iterations : the same budget as ACO-PSO (10, 100).
    alpha, beta : exponents of pheromone and of the heuristic 1 / edge cost.
    rho : evaporation of all pheromone after each iteration.
    q : deposit; each ant adds q * L_ref / L_k along its path (L_ref the straight line).
    initial_pheromone : tau_0, in the same units.
    pheromone_on : "edge" (classic AS) or "node" (like ACO-PSO).
    lx, window_y, window_z, window : the window, as for ACO-PSO.

    The paper gives none of these values; the defaults come from the same sweep as ACO-PSO's
    (docs/paper-notes.md, section 4, worlds other than `paper`); `bench tune aco` searches afresh.
    """

    # `bench tune`'s space: everything but the budget, the window and q (only q / tau0 matters)
    tuning_space: ClassVar[dict[str, Real | Categorical]] = {
        "alpha": Real(0.5, 3.0),
        "beta": Real(0.5, 100.0, log=True),
        "rho": Real(0.005, 0.9, log=True),
        "initial_pheromone": Real(0.01, 1000.0, log=True),
        "pheromone_on": Categorical(("edge", "node")),
    }
    # the textbook ant system (Dorigo and Stuetzle 2004, Table 3.1): alpha 1, beta 2, rho 0.5,
    # m = n ants (here 10), tau0 = m / C^nn (here 10, with C^nn ~ the straight line L_ref)
    presets: ClassVar[dict[str, dict[str, Any]]] = {
        "paper": {
            "n_ants": 10, "n_iterations": 100, "alpha": 1.0, "beta": 2.0, "rho": 0.5, "q": 1.0,
            "initial_pheromone": 10.0, "pheromone_on": "edge",
        },
    }
    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        **_LatticeACO._common_constraints,
        "alpha": Interval(0.0, 20.0),  # 0: pheromone ignored
        "beta": Interval(0.0, 200.0),  # 0: edge length ignored
        "rho": Interval(0.0, 1.0),
        "q": Interval(0.0, 1e6, closed="right"),
        "pheromone_on": Choice(("edge", "node")),
    }

    def __init__(
        self,
        n_ants: int = 10,
        n_iterations: int = 100,
        alpha: float = 1.0,
        beta: float = 50.0,
        rho: float = 0.02,
        q: float = 1.0,
        initial_pheromone: float = 100.0,
        pheromone_on: str = "edge",
        lx: float = 1.0,
        window_y: int | None = None,
        window_z: int | None = None,
        window: str = "paper",
    ):
        self.n_ants = n_ants
        self.n_iterations = n_iterations
        self.alpha = alpha
        self.beta = beta
        self.rho = rho
        self.q = q
        self.initial_pheromone = initial_pheromone
        self.pheromone_on = pheromone_on
        self.lx = lx
        self.window_y = window_y
        self.window_z = window_z
        self.window = window

    def _init_state(self, lp: LatticeProblem, problem: Problem) -> dict[str, Any]:
        on_edges = self.pheromone_on == "edge"
        shape_edge = lp.allowed.shape if on_edges else (1, 1, 1, 1)
        shape_node = (1, 1, 1) if on_edges else (lp.n_steps + 1, *lp.allowed.shape[1:3])
        return {
            # stored divided by `scale` (the product of all evaporations so far): evaporating every
            # entry is then one multiplication of `scale`, and choices only see ratios anyway
            "tau_edge": np.full(shape_edge, float(self.initial_pheromone)),
            "tau_node": np.full(shape_node, float(self.initial_pheromone)),
            "scale": 1.0,
            "on_edges": on_edges,
            "start_jk": np.array(lp.start_jk, dtype=np.int64),
            "l_ref": _reference_length(lp, problem),
            "paths": np.zeros((self.n_ants, lp.n_steps + 1, 2), dtype=np.int64),
            "problem": problem,
        }

    def _iteration(
        self, lp: LatticeProblem, state: dict[str, Any], rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        paths = state["paths"]
        lengths = np.empty(self.n_ants)
        rand = rng.random((self.n_ants, lp.n_steps, 1))
        _as_iteration(
            lp.allowed,
            lp.edge_cost,
            lp.dj,
            lp.dk,
            state["tau_edge"],
            state["tau_node"],
            state["on_edges"],
            state["start_jk"],
            rand,
            float(self.alpha),
            float(self.beta),
            lp.unit_cost,
            paths,
            lengths,
        )
        if lp.time_dependent:
            lengths = _time_dependent_costs(lp, state["problem"], paths)
        state["scale"] *= 1.0 - self.rho
        if state["scale"] < 1e-30:  # renormalise before the stored values overflow
            state["tau_edge"] *= state["scale"]
            state["tau_node"] *= state["scale"]
            state["scale"] = 1.0
        amounts = self.q * state["l_ref"] / lengths / max(state["scale"], 1e-300)
        _as_deposit(
            state["tau_edge"],
            state["tau_node"],
            state["on_edges"],
            paths,
            lp.dj,
            lp.dk,
            lp.wy,
            lp.wz,
            amounts,
        )
        return paths.copy(), lengths


@hookimpl
def bench_register_planners() -> list[PlannerSpec]:
    return [
        PlannerSpec(
            "aco_pso",
            "planners.aco:ACOPSO",
            description="ACO with a PSO-based heuristic and pheromone update (Che, Liu, Yu 2020)",
        ),
        PlannerSpec(
            "aco",
            "planners.aco:ACO",
            description="traditional ant system on the same lattice and window (paper's baseline)",
        ),
    ]
