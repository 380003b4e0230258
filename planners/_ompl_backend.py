"""Everything that touches OMPL, imported only inside the trial processes that plan with it.

`planners.ompl_planners` (the planner classes, their parameters, `bench list`) does not import
OMPL; this module does, once per process, and silences OMPL's log before any OMPL object exists.
Planning happens in `RealVectorStateSpace(3)` or, for `state_space` "owen", "vana", "vanaowen",
in a 3D Dubins-airplane space built from the vehicle's limits (`_AUVSpace`).
OMPL facts it depends on (docs/ompl.md): the RNG can be seeded only once per process, before any
planner or sampler exists, so a trial runs in a fresh forked process; OMPL objects must die inside
`solve_geometric` or nanobind prints "leaked" lines at exit; PRM's solution-check thread evaluates
the termination condition, so it must not be a Python function there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

from bench.cost import PathCost, PathLength
from bench.problem import Problem
from bench.result import PlanResult, ProgressRecorder
from bench.status import PlanStatus
from bench.termination import TerminationCondition
from planners.ompl_planners import AUV_PITCH_MARGIN_DEG, AUV_RADIUS_MARGIN, auv_motion_geometry

ou.setLogLevel(ou.LogLevel.LOG_NONE)  # before any OMPL object exists: users never see its log

PROGRESS_INTERVAL_S = 0.1  # how often the best cost is sampled while an anytime planner runs

_process_seeded = False  # mirrors OMPL's process-wide RNG state (a forked child inherits it)


def seed_ompl(seed: int) -> bool:
    """Seed OMPL's process-wide RNG; False when it was seeded or used before in this process.

    OMPL then ignores the call, or its generators have already moved on: either way the run is not
    reproducible from `seed`. `getSeed` is asked only after `setSeed` (asking first fixes a seed).
    """
    global _process_seeded
    fresh = not _process_seeded
    _process_seeded = True
    ou.RNG.setSeed(seed)
    return fresh and int(ou.RNG.getSeed()) == seed


def _xyz(state: Any) -> np.ndarray:
    return np.array((state[0], state[1], state[2]))


class _MotionValidator(ob.MotionValidator):
    """Whole-motion check: the capsule swept by the safety sphere from s1 to s2, s2 included."""

    def __init__(self, si: ob.SpaceInformation, segment_free: Callable[[Any, Any], bool]):
        super().__init__(si)
        self._segment_free = segment_free

    def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802 (OMPL's name)
        return self._segment_free(s1, s2)


class _CostObjective(ob.OptimizationObjective):
    """Any `bench.cost` model as an OMPL objective (motion costs only, no state costs).

    Motion cost: the cost model's edge cost (travel time or energy in currents). OMPL's
    objectives add motion costs and never see arrival times, so a time-varying field is taken
    departing at the problem's start time (the stored path is scored by the time-dependent
    integrator). Currents make the cost asymmetric (a->b differs from b->a): `isSymmetric` tells
    RRT* not to reuse a cost in the reverse direction. The heuristics (motion and cost-to-go) are
    the cost's admissible lower bound per metre times the distance, which keeps informed
    samplers and BIT* correct.
    """

    def __init__(
        self,
        si: ob.SpaceInformation,
        cost: PathCost,
        goal: np.ndarray | None = None,
        tolerance: float = 0.0,
    ):
        super().__init__(si)
        self._cost = cost
        self._per_metre = float(getattr(cost, "lb_per_metre", 1.0))
        currents = getattr(cost, "currents", None)
        self._symmetric = not getattr(cost, "uses_currents", False) or (
            currents is None or currents.max_speed == 0.0
        )
        self._goal = None if goal is None else np.asarray(goal, dtype=float)
        self._tolerance = float(tolerance)
        self.calls = 0

    def stateCost(self, s: Any) -> ob.Cost:  # noqa: N802
        return ob.Cost(0.0)

    def motionCost(self, s1: Any, s2: Any) -> ob.Cost:  # noqa: N802
        self.calls += 1
        motion_cost = getattr(self._cost, "motion_cost", None)
        if motion_cost is not None:
            return ob.Cost(motion_cost((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2])))
        return ob.Cost(float(self._cost.edge_costs(_xyz(s1)[None], _xyz(s2)[None])[0]))

    def motionCostHeuristic(self, s1: Any, s2: Any) -> ob.Cost:  # noqa: N802
        return ob.Cost(self._per_metre * float(np.linalg.norm(_xyz(s2) - _xyz(s1))))

    def costToGo(self, s: Any, goal: Any) -> ob.Cost:  # noqa: N802
        if self._goal is None:
            return ob.Cost(0.0)
        gap = float(np.linalg.norm(self._goal - _xyz(s))) - self._tolerance
        return ob.Cost(self._per_metre * max(gap, 0.0))

    def hasCostToGoHeuristic(self) -> bool:  # noqa: N802
        return self._goal is not None

    def isSymmetric(self) -> bool:  # noqa: N802
        return self._symmetric


class _Monitor:
    """The termination function OMPL evaluates every iteration.

    Each call is one iteration of the termination contract (`ptc.iteration()`), then the
    harness's condition decides; it also samples the best cost every `PROGRESS_INTERVAL_S`
    (OMPL has no bindable intermediate-solution callback).
    """

    def __init__(self, ptc: TerminationCondition, recorder: ProgressRecorder):
        self.ptc = ptc
        self.recorder = recorder
        self.calls = 0
        self.stopped = False
        self.best_cost: Callable[[], Any] | None = None  # OMPL bestCost, where the planner has it
        self.next_sample = 0.0
        self.on_stop: Callable[[], None] | None = None  # PRM: terminate the C++ condition

    def __call__(self) -> bool:
        self.calls += 1
        now = time.perf_counter()
        if self.best_cost is not None and now >= self.next_sample:
            self.next_sample = now + PROGRESS_INTERVAL_S
            self.sample()
        if not self.stopped:
            self.stopped = bool(self.ptc())
            if not self.stopped:
                self.ptc.iteration()  # OMPL goes on for one more loop
            elif self.on_stop is not None:
                self.on_stop()
        return self.stopped

    def sample(self) -> None:
        """Record the best cost once one exists (rows before the first solution are omitted)."""
        if self.best_cost is not None:
            value = self.best_cost().value()
            if np.isfinite(value):
                self.recorder.record(value)

    def detach(self) -> None:
        """Drop references into OMPL so no reference cycle through C++ outlives `solve`."""
        self.best_cost = None
        self.on_stop = None


def solve_geometric(planner_config: Any, problem: Problem, ptc: TerminationCondition) -> PlanResult:
    """Everything OMPL lives in this frame; only numpy and Python values leave it."""
    recorder = ProgressRecorder(problem.effort)
    monitor = _Monitor(ptc, recorder)
    checker = problem.checker
    point_free, segment_free = checker.point_free, checker.segment_free  # points as tuples: no array per query
    if planner_config.poll_in_callbacks:
        # once the condition says stop, the planner only finishes its current step (PRM*: the
        # k motions of one new state): answered "invalid" without a query, so no check is made
        # past the budget and every edge of the solution was really checked

        def valid(s: Any) -> bool:
            return not monitor() and point_free((s[0], s[1], s[2]))

        def motion_free(s1: Any, s2: Any) -> bool:
            return not monitor() and segment_free((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2]))

    else:

        def valid(s: Any) -> bool:
            return point_free((s[0], s[1], s[2]))

        def motion_free(s1: Any, s2: Any) -> bool:
            return segment_free((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2]))

    kind = getattr(planner_config, "state_space", "real")
    auv = None if kind == "real" else _AUVSpace(kind, problem)
    if auv is None:
        space = ob.RealVectorStateSpace(3)
        bounds = _bounds(problem)
        space.setBounds(bounds)
    else:
        space, bounds = auv.space, auv.bounds
        valid, motion_free = auv.valid, auv.motion_free
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(valid)
    validator = _MotionValidator(si, motion_free)
    si.setMotionValidator(validator)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    if auv is None:
        start, goal = space.allocState(), space.allocState()
        for axis in range(3):
            start[axis] = float(problem.start[axis])
            goal[axis] = float(problem.goal[axis])
        pdef.setStartAndGoalStates(start, goal, float(problem.goal_tolerance))
    else:
        start, goal = auv.set_start_and_goal(pdef, si)
    if isinstance(problem.cost, PathLength):
        objective = ob.PathLengthOptimizationObjective(si)
    else:
        objective = _CostObjective(si, problem.cost, problem.goal, problem.goal_tolerance)
    threshold = float("inf") if planner_config.stop_at_first_solution else 0.0
    objective.setCostThreshold(ob.Cost(threshold))  # 0: never satisfied, use the whole budget
    pdef.setOptimizationObjective(objective)
    planner = getattr(og, planner_config.ompl_class)(si)
    planner_config.configure(planner)
    planner.setProblemDefinition(pdef)
    planner.setup()

    if planner_config.poll_in_callbacks:
        limit = problem.budget.time_limit
        wall = limit is not None and problem.budget.clock == "wall"
        condition = ob.timedPlannerTerminationCondition(float(limit) if wall else 1e9)
        monitor.on_stop = condition.terminate
    else:
        condition = ob.PlannerTerminationCondition(monitor)
        if hasattr(planner, "bestCost"):
            monitor.best_cost = planner.bestCost
    recorder.restart_clock()
    t0 = time.perf_counter()
    status = planner.solve(condition)
    solve_time = time.perf_counter() - t0
    monitor.sample()
    monitor.detach()
    extract = _waypoints if auv is None else auv.flown
    result = _result(planner_config, problem, status, pdef, si, objective, ptc, recorder, extract)
    result.stats.update(iterations=ptc.iterations, ompl_solve_time_s=solve_time)
    if auv is not None:
        result.stats.update(auv.stats())
        auv.release()
    # OMPL objects go in reverse order of creation; `solve` then collects the cycles
    del condition, planner, objective, pdef, start, goal, validator, si, space, bounds, auv
    return result


def _bounds(problem: Problem) -> Any:
    bounds = ob.RealVectorBounds(3)
    for axis in range(3):
        bounds.setLow(axis, float(problem.world.bounds[0, axis]))
        bounds.setHigh(axis, float(problem.world.bounds[1, axis]))
    return bounds


def _waypoints(states: Sequence[Any]) -> np.ndarray:
    return np.array([_xyz(s) for s in states])


class _AUVSpace:
    """A 3D Dubins-airplane state space from the vehicle's limits, with its own motion check.

    States are (x, y, z, yaw) (Vana, VanaOwen: and pitch). The turning radius is the vehicle's
    `min_turn_radius` x `RADIUS_MARGIN`, the pitch limits its climb and dive limits less
    `PITCH_MARGIN_DEG` (the spaces take one symmetric limit from Python: the smaller), so that the
    harness's flyability check, which re-flies the dense path's chords, finds them within the
    limits. A motion is the space's own curve between two states: `getPath` gives its length,
    `interpolate` samples it every `check_step` metres, and the sphere swept along each chord is
    checked with a checker whose radius is grown by the chords' largest sagitta, so the curve
    itself is free; every sample must also be inside the depth band and above the minimum
    altitude. A `getPath` of None (OMPL's root finder fails for some pairs steeper than the
    pitch limit) is an invalid motion. The start heading points at the goal; the goal is
    `GOAL_HEADINGS` goal states at the goal position, one per heading, so the arrival heading is
    free up to 360 / GOAL_HEADINGS degrees.
    """

    RADIUS_MARGIN = AUV_RADIUS_MARGIN
    PITCH_MARGIN_DEG = AUV_PITCH_MARGIN_DEG
    FLOWN_CHORD = 0.1  # of the radius: heading change per chord of the returned path, radians
    GOAL_HEADINGS = 16

    def __init__(self, kind: str, problem: Problem):
        v = problem.vehicle
        self.kind = kind
        self.problem = problem
        self.radius, self.check_step, self.sagitta = auv_motion_geometry(v)
        climb = math.radians(max(v.max_climb_deg - self.PITCH_MARGIN_DEG, 0.0))
        dive = math.radians(max(v.max_dive_deg - self.PITCH_MARGIN_DEG, 0.0))
        # one symmetric limit for all three: the (turningRadius, pitchRange) constructors of Vana
        # and VanaOwen are bound, but no Python value converts to their std::pair argument
        pitch = min(climb, dive)
        spaces = {"owen": ob.OwenStateSpace, "vana": ob.VanaStateSpace, "vanaowen": ob.VanaOwenStateSpace}
        if kind not in spaces:
            raise ValueError(f"unknown state space {kind!r}")
        self.space = spaces[kind](self.radius, pitch)
        self.pitch_deg = math.degrees(pitch)
        self.bounds = _bounds(problem)
        self.space.setBounds(self.bounds)
        self.point_free = problem.checker.point_free
        checker = problem.world.checker(v.safety_radius + self.sagitta)
        checker.effort = problem.effort
        self.segments_free = checker.segments_free
        self.top = float(problem.world.bounds[1, 2])
        self.scratch = self.space.allocState()
        self.getpath_failures = 0
        self.motions = 0
        self.states: list[Any] = []

    # -- validity ----------------------------------------------------------------------------------
    def within(self, p: np.ndarray) -> bool:
        v = self.problem.vehicle
        depth = self.top - p[:, 2]
        altitude = p[:, 2] - self.problem.world.heightfield.height_at(p[:, 0], p[:, 1])
        return bool(
            np.all(depth >= v.min_depth) and np.all(depth <= v.max_depth)
            and np.all(altitude >= v.min_altitude)
        )

    def valid(self, s: Any) -> bool:
        p = _xyz(s)
        return self.within(p[None]) and self.point_free(p)

    def samples(self, s1: Any, s2: Any, step: float) -> np.ndarray | None:
        """Points along the space's curve from s1 to s2, at most `step` metres apart; None when
        the space has no curve between them."""
        path = self.space.getPath(s1, s2)
        if path is None:
            return None
        n = max(1, math.ceil(float(path.length()) / step))
        out = np.empty((n + 1, 3))
        out[0], out[n] = _xyz(s1), _xyz(s2)
        for k in range(1, n):
            self.space.interpolate(s1, s2, k / n, self.scratch)
            out[k] = _xyz(self.scratch)
        return out

    def motion_free(self, s1: Any, s2: Any) -> bool:
        self.motions += 1
        pts = self.samples(s1, s2, self.check_step)
        if pts is None:
            self.getpath_failures += 1
            return False
        return self.within(pts) and bool(self.segments_free(pts[:-1], pts[1:]).all())

    # -- problem -----------------------------------------------------------------------------------
    def _state(self, point: np.ndarray, yaw: float) -> Any:
        s = self.space.allocState()
        for axis in range(3):
            s[axis] = float(point[axis])
        s.setYaw(float(yaw))
        if self.kind != "owen":
            s.setPitch(0.0)
        self.states.append(s)
        return s

    def set_start_and_goal(self, pdef: Any, si: Any) -> tuple[Any, Any]:
        start_p, goal_p = self.problem.start, self.problem.goal
        heading = math.atan2(goal_p[1] - start_p[1], goal_p[0] - start_p[0])
        start = self._state(start_p, heading)
        pdef.addStartState(start)
        goal = ob.GoalStates(si)
        for k in range(self.GOAL_HEADINGS):
            goal.addState(self._state(goal_p, -math.pi + 2.0 * math.pi * k / self.GOAL_HEADINGS))
        goal.setThreshold(float(self.problem.goal_tolerance))
        pdef.setGoal(goal)
        return start, goal

    # -- result ------------------------------------------------------------------------------------
    def flown(self, states: Sequence[Any]) -> np.ndarray:
        """The dense path the vehicle flies through the solution's states (the space's curves).

        Each curve is sampled finely, then the whole path is resampled at one horizontal chord
        length, at most FLOWN_CHORD x radius (FLOWN_CHORD radians of heading on the tightest
        turn), so that no shorter chord sits between two turning ones (the flyability check's
        fillets share every chord between its two corners); points on straight runs are then
        dropped.
        """
        chord = self.FLOWN_CHORD * self.radius
        pieces = [_xyz(states[0])[None]]
        for a, b in zip(states[:-1], states[1:], strict=True):
            pts = self.samples(a, b, chord / 8.0)
            if pts is None:  # cannot happen for a validated motion; keep the state itself
                pts = np.vstack([_xyz(a), _xyz(b)])
            pieces.append(pts[1:])
        return _drop_collinear(_even_chords(np.concatenate(pieces), chord))

    def stats(self) -> dict[str, Any]:
        return {
            "state_space": self.kind,
            "turning_radius_m": self.radius,
            "space_max_pitch_deg": self.pitch_deg,
            "getpath_failures": self.getpath_failures,
            "motions_checked": self.motions,
            "path_is_flown": True,
        }

    def release(self) -> None:
        """Drop every reference to OMPL objects (they die with `solve_geometric`'s frame)."""
        self.states.clear()
        del self.scratch, self.space, self.bounds


def _even_chords(p: np.ndarray, chord: float) -> np.ndarray:
    """Points equally spaced in horizontal arc length along the polyline `p`, at most `chord`
    apart, its end points included. Equal horizontal chords give every vertex of one turn the
    same heading change, whatever the pitch (which changes from one motion to the next)."""
    s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(p[:, :2], axis=0).T))]
    n = max(1, math.ceil(s[-1] / chord))
    at = np.linspace(0.0, s[-1], n + 1)
    out = np.column_stack([np.interp(at, s, p[:, axis]) for axis in range(3)])
    out[0], out[-1] = p[0], p[-1]
    return out


def _drop_collinear(p: np.ndarray) -> np.ndarray:
    """Remove points strictly inside straight runs (same direction before and after)."""
    if len(p) < 3:
        return p
    d = np.diff(p, axis=0)
    keep = np.r_[True, np.linalg.norm(d, axis=1) > 1e-9]
    p = p[keep]
    if len(p) < 3:
        return p
    a, b = p[1:-1] - p[:-2], p[2:] - p[1:-1]
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    straight = (cross <= 1e-9 * scale) & (np.sum(a * b, axis=1) > 0)
    return p[np.r_[True, ~straight, True]]

def _result(
    planner_config: Any,
    problem: Problem,
    status: Any,
    pdef: Any,
    si: Any,
    objective: Any,
    ptc: TerminationCondition,
    recorder: ProgressRecorder,
    extract: Callable[[Sequence[Any]], np.ndarray] = _waypoints,
) -> PlanResult:
    stats: dict[str, Any] = {"ompl_status": status.asString()}
    code = status.getStatus()
    if code == ob.PlannerStatus.INVALID_START:
        return PlanResult.failure(PlanStatus.INVALID_START, "OMPL rejected the start", **stats)
    if code == ob.PlannerStatus.INVALID_GOAL:
        return PlanResult.failure(PlanStatus.INVALID_GOAL, "OMPL rejected the goal", **stats)
    if not pdef.hasSolution():
        return PlanResult.failure(
            PlanStatus.FAILED, "no path within the budget", progress=recorder.frame(), **stats
        )
    exact = pdef.hasExactSolution()
    path = pdef.getSolutionPath()
    stats["ompl_cost"] = float(path.cost(objective).value())
    stats["n_states_raw"] = int(path.getStateCount())
    if not exact:
        stats["goal_distance_m"] = float(pdef.getSolutionDifference())
    if planner_config.simplify:
        t0 = time.perf_counter()
        simplifier = og.PathSimplifier(si)
        harness = ob.PlannerTerminationCondition(lambda: bool(ptc()))
        simplifier.simplify(path, harness, True)  # one round at least, more while time is left
        stats["simplify_time_s"] = time.perf_counter() - t0
        del simplifier, harness
    waypoints = extract(path.getStates())
    del path
    cost = float(problem.cost.path_cost(waypoints))
    if not np.isfinite(cost):  # every path OMPL found crosses water the vehicle cannot fly
        return PlanResult.failure(
            PlanStatus.INFEASIBLE,
            "the path found cannot be flown in these currents (infinite cost)",
            progress=recorder.frame(),
            **stats,
        )
    recorder.record(cost)
    return PlanResult(
        status=PlanStatus.EXACT if exact else PlanStatus.APPROXIMATE,
        path=waypoints,
        cost=cost,
        progress=recorder.frame(),
        stats=stats,
        message="" if exact else "approximate: the path ends short of the goal region",
    )


