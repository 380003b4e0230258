"""Conformance checks any plugin can run against itself (after scikit-learn's).

`check_planner(planner, world)`, `check_world(factory)`, `check_currents(factory)`,
`check_cost(cost)` and `check_smoother(smoother)` run every check that applies (chosen by the
plugin's declared capabilities) and raise `PlannerCheckError`, `WorldCheckError`,
`CurrentsCheckError`, `CostCheckError` or `SmootherCheckError` naming the plugin, the check and
how to fix it. Trials run exactly as in a campaign: through the harness's
worker (`bench.worker.run_item`) in a forked process, with the same result contract, the same
independent FCL re-check and the same budgets; checks that must see the planner object itself
(parameter mutation) also run it in this process when it can share one.

Each check is a small function; `parametrize_with_checks([...])` turns them into pytest cases with
readable ids, and `expected_failed_checks={"check_name": "why"}` declares known failures.
"""

from __future__ import annotations

import copy
import json
import math
import pickle
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, NoReturn

import numpy as np

from bench.cost import CostModel
from bench.currents import CurrentFactory, CurrentField, build_field
from bench.effort import EffortCounter
from bench.errors import UsageError, in_context
from bench.executor import Limits, run_items
from bench.params import Interval, Parameterized
from bench.planner import Planner
from bench.problem import Budget, Problem
from bench.schema import RowSchema
from bench.smoothing import Smoother, smoothing_problem
from bench.status import PlanStatus
from bench.terrain import Heightfield
from bench.trial import Component, Trial
from bench.vehicle import Vehicle
from bench.worker import TrialContext, WorkItem
from bench.world import World, WorldFactory

DEFAULT_TIME_LIMIT_S = 1.0
DEFAULT_BUDGET = Budget(time_limit=DEFAULT_TIME_LIMIT_S)
ITERATION_BUDGET = 3


class PlannerCheckError(AssertionError):
    """A planner broke the contract; the message says which planner, which check, and why."""


class WorldCheckError(AssertionError):
    """A world plugin broke the contract; the message says which world, which check, and why."""


class CurrentsCheckError(AssertionError):
    """A current plugin broke the contract; the message says which factory, which check, and why."""


class CostCheckError(AssertionError):
    """A cost plugin broke the contract; the message says which cost, which check, and why."""


class SmootherCheckError(AssertionError):
    """A smoother broke the contract; the message says which smoother, which check, and why."""


def _fail(planner: Any, check: str, why: str) -> NoReturn:
    raise PlannerCheckError(f"{type(planner).__name__}: {check}: {why}")


def _fail_world(factory: Any, check: str, why: str) -> NoReturn:
    raise WorldCheckError(f"{type(factory).__name__}: {check}: {why}")


# -- running a planner as the harness does ---------------------------------------------------------
@dataclass
class CheckRun:
    """One trial of a planner, run through the harness's worker: its row, path and progress."""

    row: dict[str, Any]
    path: np.ndarray | None
    progress: np.ndarray | None

    @property
    def status(self) -> PlanStatus:
        return PlanStatus(self.row["status"])


def run_trial(
    planner: Planner,
    world: World,
    seed: int = 1,
    budget: Budget = DEFAULT_BUDGET,
    vehicle: Vehicle | None = None,
    hard_limit: float = 60.0,
    fresh: bool = True,
    repeats: int = 1,
) -> list[CheckRun]:
    """Run `repeats` identical trials of `planner` on `world` in one worker process (a fresh
    fork when `fresh` or when the planner needs one), exactly as a campaign runs a trial."""
    type(planner).preload()
    vehicle = vehicle or Vehicle()
    ctx = TrialContext(RowSchema.with_metrics([]), [], 50.0, {world.name: world}, {"check": planner})
    trial = Trial(Component(world.name), Component("check", json.loads(planner.params_json()), "check"),
                  1, seed, budget, vehicle)
    limits = Limits(hard_limit, hard_limit, hard_limit)
    fresh = fresh or planner.capabilities.needs_fresh_process
    items = [WorkItem(trial)] * repeats
    out = []
    for record in run_items(ctx, items, limits, fresh=fresh and repeats == 1):
        data = json.loads(record.line)
        path = None if data["path"] is None else np.asarray(data["path"], float)
        prog = data["progress"]
        progress = None if prog is None else np.column_stack(
            [np.asarray([math.nan if v is None else v for v in prog[c]], float) for c in prog]
        )
        out.append(CheckRun(record.row, path, progress))
    return out


def _run(planner: Planner, world: World, **kw: Any) -> CheckRun:
    return run_trial(planner, world, **kw)[0]


def _budget_for_repeatability(planner: Planner, budget: Budget) -> Budget:
    """An iteration budget when the planner counts iterations (results then do not depend on
    the machine), else the caller's budget."""
    if planner.capabilities.counts_iterations:
        return Budget(time_limit=max(budget.time_limit or 0.0, 30.0), max_iterations=ITERATION_BUDGET * 5)
    return budget


# -- parameters ------------------------------------------------------------------------------------
def _check_parameterized(obj: Parameterized, fail: Callable[[Any, str, str], None]) -> None:
    cls = type(obj)
    try:
        names = cls.param_names()
    except TypeError as exc:
        fail(obj, "parameters", f"{exc}: give __init__ explicit keyword parameters")
    params = obj.get_params()
    if set(params) != set(names):
        fail(obj, "get_params", "does not return exactly the constructor's parameters")
    try:
        default = cls()
    except Exception as exc:
        fail(obj, "default construction", f"{cls.__name__}() failed ({exc}): give every parameter a default")
    extra = sorted(k for k in vars(default) if k not in names and k != "spec")
    if extra:
        fail(obj, "__init__", f"sets {extra[0]!r}, which is not a parameter: __init__ must only store "
             "its keyword arguments (compute state in prepare/solve, named with a trailing underscore)")
    clone = obj.clone()
    if clone.get_params() != params:
        fail(obj, "clone", "the clone's parameters differ")
    obj.set_params(**copy.deepcopy(params))
    if obj.get_params() != params:
        fail(obj, "set_params", "setting the same parameters changed them")
    try:
        json.loads(obj.params_json())
        pickle.loads(pickle.dumps(obj))
    except Exception as exc:  # report whatever breaks
        fail(obj, "pickle", f"the object or its parameters do not serialise: {exc}")
    for name, constraint in getattr(cls, "param_constraints", {}).items():
        if isinstance(constraint, Interval):
            try:
                constraint.check(name, math.nan)
            except UsageError:
                continue
            fail(obj, "parameter constraints", f"{name} accepts NaN")


def check_parameters(planner: Planner, world: World, budget: Budget) -> None:
    """Constructor keywords are the configuration: get/set/clone/pickle round-trip."""
    _check_parameterized(planner, _fail)


def check_params_unchanged(planner: Planner, world: World, budget: Budget) -> None:
    """Neither `prepare` nor `solve` may change the planner's parameters (checked in this process
    where the planner can share one, and in the worker as the harness does)."""
    if not planner.capabilities.needs_fresh_process:
        obj = planner.clone()
        before = obj.params_json()
        trial = Trial(Component(world.name), Component("check"), 1, 5, budget, Vehicle())
        problem = trial.make_problem(world)
        obj.prepare(problem)
        if obj.params_json() != before:
            _fail(planner, "parameters", "prepare() changed the planner's parameters")
        obj.solve(trial.make_problem(world), problem.termination())
        if obj.params_json() != before:
            _fail(planner, "parameters", "solve() changed the planner's parameters: keep state in "
                  "attributes with a trailing underscore")
    run = _run(planner, world, seed=5, budget=budget)
    if "changed its own parameters" in run.row["error"]:
        _fail(planner, "parameters", "solve() changed the planner's parameters (in the worker)")


# -- solving ---------------------------------------------------------------------------------------
def check_solution(planner: Planner, world: World, budget: Budget) -> None:
    """On an easy world: an exact, collision-free path from the start to the goal, and a result
    that keeps the contract (status agrees with the path, fields typed)."""
    run = _run(planner, world, seed=1, budget=budget)
    if run.status is PlanStatus.INVALID_RESULT:
        _fail(planner, "result", f"the result breaks the contract: {run.row['error']}")
    if run.status in (PlanStatus.ERROR, PlanStatus.CRASH, PlanStatus.TIMEOUT):
        _fail(planner, "solve", in_context(run.status.value, str(run.row["error"])))
    if run.status is not PlanStatus.EXACT:
        _fail(planner, "solve", "no exact solution on an easy world: "
              + in_context(run.status.value, str(run.row["error"])))
    path = run.path
    if path is None:
        _fail(planner, "status", "status exact but no path")
    if not np.allclose(path[0], world.start, atol=1.0):
        _fail(planner, "path start", f"path starts at {path[0]}, not at the start {world.start}")
    if not np.allclose(path[-1], world.goal, atol=1.0):
        _fail(planner, "path end", f"path ends at {path[-1]}, not at the goal {world.goal}")
    ok, bad = world.checker(Vehicle().safety_radius).validate_path(path)
    if not ok or not run.row["success"]:
        _fail(planner, "collision", f"segment {bad} of the returned path collides (independent FCL check)")


def check_time_limit(planner: Planner, world: World, budget: Budget) -> None:
    """At the time limit the caller asked for, solve returns within a small slack: a planner that
    does not poll `ptc()` in its loops fails here."""
    limit = budget.time_limit if budget.time_limit is not None else DEFAULT_TIME_LIMIT_S
    slack = max(0.25 * limit, 0.25)
    run = _run(planner, world, seed=3, budget=Budget(time_limit=limit), hard_limit=limit + 30)
    took = run.row["planning_time_s"]
    if run.status is PlanStatus.TIMEOUT or not took <= limit + slack:
        _fail(planner, "time limit", f"took {took:.2f} s under a {limit:g} s limit (allowed "
              f"{limit + slack:.2f} s): poll ptc() inside every loop")


def check_iteration_budget(planner: Planner, world: World, budget: Budget) -> None:
    """A planner that declares `counts_iterations` stops after the iteration budget, and counts
    its iterations with `ptc.iteration()`."""
    if not planner.capabilities.counts_iterations:
        return
    n = ITERATION_BUDGET
    run = _run(planner, world, seed=4, budget=Budget(time_limit=60.0, max_iterations=n), hard_limit=90)
    done = run.row["iterations"]
    if not done >= 1:
        _fail(planner, "iteration budget", "recorded no iterations: call ptc.iteration() once per "
              "iteration, or declare counts_iterations=False")
    if done > n or run.row["planning_time_s"] > 30.0:
        _fail(planner, "iteration budget", f"ran {done:g} iterations (and {run.row['planning_time_s']:.1f} s) "
              f"under a budget of {n}: stop when ptc() says so")


def check_reproducible(planner: Planner, world: World, budget: Budget) -> None:
    """Same seed, same budget, same path (for planners declared deterministic given a seed)."""
    if not planner.capabilities.deterministic_given_seed:
        return
    b = _budget_for_repeatability(planner, budget)
    first, second = _run(planner, world, seed=7, budget=b), _run(planner, world, seed=7, budget=b)
    if not _same_path(first, second):
        _fail(planner, "reproducibility", "the same seed gave different paths: draw every random "
              "number from problem.rng, or declare deterministic_given_seed=False")


def check_repeatable_in_one_process(planner: Planner, world: World, budget: Budget) -> None:
    """Two identical trials in one worker process give the same path: nothing leaks from one
    solve into the next (planners that can share a worker)."""
    if planner.capabilities.needs_fresh_process or not planner.capabilities.deterministic_given_seed:
        return
    b = _budget_for_repeatability(planner, budget)
    first, second = run_trial(planner, world, seed=8, budget=b, fresh=False, repeats=2)
    if not _same_path(first, second):
        _fail(planner, "state between trials", "a second identical trial in the same process gave "
              "another path: reset per-solve state in solve(), not in __init__")


def check_lattice_nodes(planner: Planner, world: World, budget: Budget) -> None:
    """A lattice planner's path runs through lattice nodes (its exact start and goal aside)."""
    if not planner.capabilities.lattice:
        return
    run = _run(planner, world, seed=2, budget=budget)
    if run.path is None:
        return
    lattice = world.lattice(Vehicle().safety_radius)
    inner = run.path[1:-1]
    off = [p for p in inner if not lattice.is_node(p, tol=1e-6)]
    if off:
        _fail(planner, "lattice", f"declares lattice=True but waypoint {np.round(off[0], 1).tolist()} is "
              "not a lattice node")


def check_anytime_progress(planner: Planner, world: World, budget: Budget) -> None:
    """An anytime planner's recorded best cost never gets worse."""
    if not planner.capabilities.anytime:
        return
    run = _run(planner, world, seed=6, budget=budget)
    if run.progress is None or len(run.progress) < 2:
        return
    best = run.progress[:, 2]
    best = best[np.isfinite(best)]
    if np.any(np.diff(best) > 1e-9 * np.maximum(1.0, np.abs(best[:-1]))):
        _fail(planner, "anytime progress", "the recorded best cost increases: record the best so far")


def _same_path(a: CheckRun, b: CheckRun) -> bool:
    if a.path is None or b.path is None:
        return a.path is None and b.path is None
    return a.path.shape == b.path.shape and np.array_equal(a.path, b.path)


PLANNER_CHECKS: tuple[Callable[[Planner, World, Budget], None], ...] = (
    check_parameters,
    check_params_unchanged,
    check_solution,
    check_time_limit,
    check_iteration_budget,
    check_reproducible,
    check_repeatable_in_one_process,
    check_lattice_nodes,
    check_anytime_progress,
)
CHECKS = PLANNER_CHECKS  # the name before world checks existed


def iter_checks() -> Iterator[Callable[..., None]]:
    yield from PLANNER_CHECKS


def check_planner(
    planner: Planner,
    world: World,
    budget: Budget | None = None,
    *,
    expected_failed_checks: dict[str, str] | None = None,
) -> None:
    """Run every planner check; `world` should be easy (a path exists) and quick to plan on."""
    budget = budget or DEFAULT_BUDGET
    skip = expected_failed_checks or {}
    for check in PLANNER_CHECKS:
        if check.__name__ not in skip:
            check(planner, world, budget)


# -- worlds ----------------------------------------------------------------------------------------
def check_world_parameters(factory: WorldFactory, radius: float) -> None:
    """Constructor keywords are the configuration; numeric constraints reject NaN."""
    _check_parameterized(factory, _fail_world)


def _build(factory: WorldFactory) -> World:
    try:
        world = factory.clone().build()
    except UsageError as exc:
        _fail_world(factory, "build", f"the default parameters do not build: {exc}")
    if not isinstance(world, World):
        _fail_world(factory, "build", f"build() returned {type(world).__name__}, not a bench.World")
    return world


def check_world_builds(factory: WorldFactory, radius: float) -> None:
    """build() gives a consistent World: bounds, a finite seabed inside them, free endpoints."""
    world = _build(factory)
    hf = world.heightfield
    lo, hi = world.bounds
    if not (np.all(np.isfinite(world.bounds)) and np.all(hi > lo)):
        _fail_world(factory, "bounds", f"bounds {world.bounds.tolist()} are not a finite box")
    x0, x1, y0, y1 = hf.extent
    if x0 > lo[0] + 1e-6 or x1 < hi[0] - 1e-6 or y0 > lo[1] + 1e-6 or y1 < hi[1] - 1e-6:
        _fail_world(factory, "seabed", "the height grid does not cover the bounds in x and y")
    try:
        world.check_endpoints(radius)
    except UsageError as exc:
        _fail_world(factory, "endpoints", f"the default start/goal are not usable: {exc}")
    summary = world.summary(radius)
    try:
        json.dumps(summary)
    except (TypeError, ValueError) as exc:
        _fail_world(factory, "summary", f"summary() is not JSON: {exc}")


def check_world_deterministic(factory: WorldFactory, radius: float) -> None:
    """The same parameters build the same world (seeded terrain, same endpoints)."""
    a, b = _build(factory), _build(factory)
    same = (
        np.array_equal(a.heightfield.z, b.heightfield.z)
        and np.array_equal(a.heightfield.x, b.heightfield.x)
        and np.array_equal(a.start, b.start)
        and np.array_equal(a.goal, b.goal)
        and np.array_equal(a.bounds, b.bounds)
        and len(a.obstacles) == len(b.obstacles)
    )
    if not same:
        _fail_world(factory, "determinism", "two builds with the same parameters differ: seed every "
                    "random choice from a parameter")


WORLD_CHECKS: tuple[Callable[[WorldFactory, float], None], ...] = (
    check_world_parameters,
    check_world_builds,
    check_world_deterministic,
)


def check_world(factory: WorldFactory, radius: float = 100.0, *,
                expected_failed_checks: dict[str, str] | None = None) -> None:
    """Run every world check on a factory (with its default or given parameters)."""
    skip = expected_failed_checks or {}
    for check in WORLD_CHECKS:
        if check.__name__ not in skip:
            check(factory, radius)


# -- a small world for the checks of currents, costs and smoothers ----------------------------------
def ridge_world() -> World:
    """4 km x 3 km x 1 km of water over a flat seabed with a ridge across x = 2 km whose crest
    is 500 m above the bottom: the straight line from the start to the goal (both 300 m up)
    hits it, the path of `over_the_ridge` clears it by 200 m (a 100 m sphere: 100 m spare)."""
    x = np.linspace(0.0, 4000.0, 81)
    y = np.linspace(0.0, 3000.0, 61)
    z = 100.0 + 400.0 * np.exp(-0.5 * ((x - 2000.0) / 300.0) ** 2)[None, :] * np.ones((len(y), 1))
    bounds = np.array([[0.0, 0.0, 0.0], [4000.0, 3000.0, 1000.0]])
    return World("check_ridge", Heightfield(x, y, z), bounds, np.array([300.0, 1500.0, 300.0]),
                 np.array([3700.0, 1500.0, 300.0]), np.array([500.0, 250.0, 50.0]),
                 description="the ridge of bench.testing's checks")


def over_the_ridge(world: World) -> np.ndarray:
    """A collision-free path of `ridge_world` with corners to smooth: up, across the ridge with a
    dogleg in y, down."""
    return np.array([world.start, [1000.0, 1500.0, 520.0], [1600.0, 1500.0, 700.0], [2000.0, 1800.0, 700.0],
                     [2400.0, 1500.0, 700.0], [3000.0, 1500.0, 520.0], world.goal], dtype=float)


def _world(world: World | None) -> World:
    return world if world is not None else ridge_world()


def _points(world: World, n: int = 240, seed: int = 0) -> np.ndarray:
    """`n` points drawn uniformly in the world's bounds."""
    lo, hi = world.bounds
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, 3))


# -- currents --------------------------------------------------------------------------------------
def _fail_currents(factory: Any, check: str, why: str) -> NoReturn:
    raise CurrentsCheckError(f"{type(factory).__name__}: {check}: {why}")


def _field(factory: CurrentFactory, world: World) -> CurrentField:
    try:
        field = build_field(factory.clone(), world)
    except UsageError as exc:
        _fail_currents(factory, "build", f"the default parameters do not build a field: {exc}")
    if not isinstance(field, CurrentField):
        _fail_currents(factory, "build", f"build() returned {type(field).__name__}, not a bench.currents.CurrentField")
    return field


def _times(field: CurrentField) -> np.ndarray:
    """Times over two of the field's periods (or a day), from the start."""
    span = 2.0 * field.time_scale_s if field.time_scale_s else 86_400.0
    return np.linspace(0.0, span, 7)


def check_currents_parameters(factory: CurrentFactory, world: World | None = None) -> None:
    """Constructor keywords are the configuration; numeric constraints reject NaN."""
    _check_parameterized(factory, _fail_currents)


def check_currents_velocity(factory: CurrentFactory, world: World | None = None) -> None:
    """`velocity(points, t)` is vectorised: (..., 3) floats for (..., 3) points, the same values
    whatever the batch shape; a point's velocity is all finite or all NaN (no water), never
    infinite, and the field says why it is NaN there (`no_data_reasons`)."""
    world = _world(world)
    field = _field(factory, world)
    points = _points(world)
    v = field.velocity(points, 0.0)
    if not isinstance(v, np.ndarray) or v.shape != points.shape or not np.issubdtype(v.dtype, np.floating):
        _fail_currents(factory, "velocity", f"velocity of {points.shape} points gave {type(v).__name__} "
                       f"{getattr(v, 'shape', '')} {getattr(v, 'dtype', '')}: return a float array of shape (..., 3)")
    grid = field.velocity(points.reshape(4, -1, 3), np.zeros((4, 1)))
    if np.shape(grid) != (4, len(points) // 4, 3) or not np.array_equal(np.reshape(grid, v.shape), v, equal_nan=True):
        _fail_currents(factory, "velocity", "points of shape (4, n, 3) with times of shape (4, 1) did not give "
                       "the same (4, n, 3) velocities: broadcast points against times")
    finite, nan = np.isfinite(v), np.isnan(v)
    if np.any(~finite & ~nan):
        _fail_currents(factory, "velocity", "an infinite velocity: NaN means no water, every other value is finite")
    if np.any(nan.any(axis=-1) & ~nan.all(axis=-1)):
        _fail_currents(factory, "velocity", "a velocity that is NaN in some components only: NaN marks a point "
                       "without water, all three components")
    dry = nan.all(axis=-1)
    if dry.any() and not all(field.no_data_reasons(points[dry], 0.0)):
        _fail_currents(factory, "no data", "no_data_reasons gives no reason at a point where the field is NaN")


def check_currents_bounds(factory: CurrentFactory, world: World | None = None) -> None:
    """`max_speed` bounds every sampled speed at every sampled time; the scales are None or
    positive, and a time-varying field says over what time it changes (`time_scale_s`)."""
    world = _world(world)
    field = _field(factory, world)
    if not (isinstance(field.max_speed, (int, float)) and math.isfinite(field.max_speed) and field.max_speed >= 0):
        _fail_currents(factory, "max_speed", f"max_speed is {field.max_speed!r}: give a finite bound >= 0 in m/s")
    for name in ("length_scale_m", "time_scale_s"):
        value = getattr(field, name)
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            _fail_currents(factory, name, f"{name} is {value!r}: give a positive number, or None")
    if not field.steady and field.time_scale_s is None:
        _fail_currents(factory, "time_scale_s", "the field is not steady but gives no time_scale_s: say over "
                       "how many seconds it changes (costs choose their time step from it)")
    times = _times(field)
    points = np.broadcast_to(_points(world), (len(times), 240, 3))  # times broadcast to the points
    speeds = np.linalg.norm(field.velocity(points, times[:, None]), axis=-1)
    top = float(np.nanmax(speeds, initial=0.0))
    if top > field.max_speed * (1.0 + 1e-9) + 1e-12:
        _fail_currents(factory, "max_speed", f"a sampled speed of {top:.6g} m/s exceeds max_speed = "
                       f"{field.max_speed:.6g}: admissible heuristics rely on the bound")


def check_currents_steady(factory: CurrentFactory, world: World | None = None) -> None:
    """A field declared `steady` gives the same velocities at every time."""
    world = _world(world)
    field = _field(factory, world)
    if not field.steady:
        return
    points = _points(world)
    first = field.velocity(points, 0.0)
    for t in (3_600.0, 86_400.0 * 3.3, -7_200.0):
        if not np.array_equal(field.velocity(points, t), first, equal_nan=True):
            _fail_currents(factory, "steady", f"declares steady = True but changes by t = {t:g} s: declare "
                           "steady = False and a time_scale_s")


def check_currents_deterministic(factory: CurrentFactory, world: World | None = None) -> None:
    """Two fields built from the same parameters give the same velocities and the same key."""
    world = _world(world)
    a, b = _field(factory, world), _field(factory, world)
    points = _points(world)
    for t in _times(a)[:3]:
        if not np.array_equal(a.velocity(points, t), b.velocity(points, t), equal_nan=True):
            _fail_currents(factory, "determinism", "two builds with the same parameters differ: seed every "
                           "random choice from a parameter")
    if a.identity != b.identity:
        _fail_currents(factory, "key", "two builds with the same parameters got different keys")


CURRENTS_CHECKS: tuple[Callable[..., None], ...] = (
    check_currents_parameters,
    check_currents_velocity,
    check_currents_bounds,
    check_currents_steady,
    check_currents_deterministic,
)


def check_currents(factory: CurrentFactory, world: World | None = None, *,
                   expected_failed_checks: dict[str, str] | None = None) -> None:
    """Run every current check on a factory, on `world` (default `ridge_world()`)."""
    _run_checks(CURRENTS_CHECKS, factory, world, expected_failed_checks)


# -- costs -----------------------------------------------------------------------------------------
class _Drift(CurrentField):
    """A steady uniform current of 0.4 m/s across x, for costs that use currents."""

    steady = True
    max_speed = 0.4
    name = "check_drift"

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        shape = np.broadcast_shapes(np.shape(points)[:-1], np.shape(t))
        out = np.zeros((*shape, 3))
        out[..., 1] = 0.4
        return out


def _fail_cost(cost: Any, check: str, why: str) -> NoReturn:
    raise CostCheckError(f"{type(cost).__name__}: {check}: {why}")


def _bound_costs(cost: CostModel) -> list[tuple[str, Any]]:
    """The cost bound to the default vehicle in still water and in a steady drift."""
    from bench.currents import still_water

    out = []
    for label, field in (("still water", still_water()), ("a steady 0.4 m/s current", _Drift())):
        try:
            out.append((label, cost.clone().bind(Vehicle(), field, 0.0, EffortCounter())))
        except Exception as exc:  # report whatever breaks
            _fail_cost(cost, "bind", f"bind(vehicle, currents, 0, effort) failed: {type(exc).__name__}: {exc}")
    return out


def _segments(world: World, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    a = _points(world, n, seed=1)
    b = a + np.random.default_rng(2).normal(0.0, 400.0, size=a.shape)
    return a, np.clip(b, *world.bounds)


def check_cost_parameters(cost: CostModel, world: World | None = None) -> None:
    """Constructor keywords are the configuration; numeric constraints reject NaN."""
    _check_parameterized(cost, _fail_cost)


def check_cost_edges(cost: CostModel, world: World | None = None) -> None:
    """Edge costs and travel times are one non-negative number per segment (inf where it cannot
    be flown, never NaN), the same for the same segments."""
    a, b = _segments(_world(world))
    for label, bound in _bound_costs(cost):
        seconds, costs = bound.edge_time_cost(a, b)
        for name, values in (("edge cost", costs), ("travel time", seconds)):
            values = np.asarray(values)
            if values.shape != (len(a),):
                _fail_cost(cost, "edge costs", f"{len(a)} segments gave {name}s of shape {values.shape} in {label}")
            if np.any(np.isnan(values)) or np.any(values < 0):
                _fail_cost(cost, "edge costs", f"a {name} that is negative or NaN in {label}: costs are >= 0 "
                           "(inf where a segment cannot be flown)")
        if not np.array_equal(bound.edge_costs(a, b), costs):
            _fail_cost(cost, "edge costs", f"the same segments cost differently on a second call in {label}")


def check_cost_path_sum(cost: CostModel, world: World | None = None) -> None:
    """In a steady field a path costs the sum of its edges' costs (`path_cost`, `paths_cost`)."""
    world = _world(world)
    path = over_the_ridge(world)
    for label, bound in _bound_costs(cost):
        if bound.time_dependent:
            _fail_cost(cost, "time_dependent", f"time_dependent is True in {label}, a steady field")
        edges = float(np.sum(bound.edge_costs(path[:-1], path[1:])))
        total = bound.path_cost(path)
        if not math.isclose(total, edges, rel_tol=1e-9, abs_tol=1e-9):
            _fail_cost(cost, "path cost", f"path_cost is {total!r} but its edges sum to {edges!r} in {label}")
        many = bound.paths_cost(np.stack([path, path[::-1]]))
        back = float(np.sum(bound.edge_costs(path[::-1][:-1], path[::-1][1:])))
        if not np.allclose(many, [edges, back], rtol=1e-9, atol=1e-9):
            _fail_cost(cost, "paths cost", f"paths_cost gives {many.tolist()}, the edges {[edges, back]} in {label}")


def check_cost_lower_bound(cost: CostModel, world: World | None = None) -> None:
    """`lower_bound(a, b)` is admissible: never above the cost of the straight segment a -> b
    (so heuristics built on it keep A* and the lattice optimum exact)."""
    a, b = _segments(_world(world))
    for label, bound in _bound_costs(cost):
        lower = np.asarray(bound.lower_bound(a, b))
        costs = bound.edge_costs(a, b)
        if lower.shape != (len(a),) or np.any(np.isnan(lower)) or np.any(lower < 0):
            _fail_cost(cost, "lower bound", f"lower_bound gives {lower.shape} values, some negative or NaN, in {label}")
        over = lower > costs * (1.0 + 1e-9) + 1e-9
        if np.any(over):
            i = int(np.argmax(over))
            _fail_cost(cost, "lower bound", f"lower_bound {lower[i]:.6g} exceeds the segment's cost {costs[i]:.6g} "
                       f"in {label}: lb_per_metre must bound the cost of a metre from below")


COST_CHECKS: tuple[Callable[..., None], ...] = (
    check_cost_parameters,
    check_cost_edges,
    check_cost_path_sum,
    check_cost_lower_bound,
)


def check_cost(cost: CostModel, world: World | None = None, *,
               expected_failed_checks: dict[str, str] | None = None) -> None:
    """Run every cost check on an (unbound) cost model, with segments of `world` (default
    `ridge_world()`)."""
    _run_checks(COST_CHECKS, cost, world, expected_failed_checks)


# -- smoothers -------------------------------------------------------------------------------------
def _fail_smoother(smoother: Any, check: str, why: str) -> NoReturn:
    raise SmootherCheckError(f"{type(smoother).__name__}: {check}: {why}")


def _smoothed(smoother: Smoother, world: World, path: np.ndarray, seed: int = 3) -> tuple[np.ndarray, str]:
    """What `smooth` returns for `path` on a trial of `seed`, and its fallback reason."""
    obj = smoother.clone()
    obj.validate_params()
    obj.fallback_ = ""
    problem = smoothing_problem(Problem.for_trial(world, seed, Vehicle(), Budget()))
    try:
        out = obj.smooth(path.copy(), problem)
    except Exception as exc:  # report whatever breaks
        _fail_smoother(smoother, "smooth", f"raised {type(exc).__name__}: {exc}: return the input and set "
                       "fallback_ when it cannot smooth")
    return np.asarray(out, dtype=float), obj.fallback_


def check_smoother_parameters(smoother: Smoother, world: World | None = None) -> None:
    """Constructor keywords are the configuration; numeric constraints reject NaN."""
    _check_parameterized(smoother, _fail_smoother)


def check_smoother_keeps_ends(smoother: Smoother, world: World | None = None) -> None:
    """The result is a finite (N, 3) path from the same start to the same end."""
    world = _world(world)
    path = over_the_ridge(world)
    out, _ = _smoothed(smoother, world, path)
    if out.ndim != 2 or out.shape[1] != 3 or len(out) < 2 or not np.all(np.isfinite(out)):
        _fail_smoother(smoother, "path", f"smooth returned an array of shape {out.shape}: return a finite (N, 3) path")
    if not (np.allclose(out[0], path[0], atol=1e-6) and np.allclose(out[-1], path[-1], atol=1e-6)):
        _fail_smoother(smoother, "ends", f"the path runs from {out[0].tolist()} to {out[-1].tolist()}, not from "
                       f"the input's start {path[0].tolist()} to its end {path[-1].tolist()}")


def check_smoother_collision_free(smoother: Smoother, world: World | None = None) -> None:
    """From a collision-free path it returns a collision-free one (the trial's checker decides),
    or the input with `fallback_` saying why."""
    world = _world(world)
    path = over_the_ridge(world)
    checker = world.checker(Vehicle().safety_radius)
    if not checker.validate_path(path)[0]:
        _fail_smoother(smoother, "collision", "the check's input path collides in the given world: pass a world "
                       "in which `over_the_ridge` is free")
    out, why = _smoothed(smoother, world, path)
    ok, bad = checker.validate_path(out)
    if not ok and not why:
        _fail_smoother(smoother, "collision", f"segment {bad} of the smoothed path collides although the input "
                       "was free: check the result with problem.checker and return the input with fallback_ set")
    if why and not np.array_equal(out, path):
        _fail_smoother(smoother, "fallback", f"fallback_ is set ({why!r}) but the input was not returned")


def check_smoother_deterministic(smoother: Smoother, world: World | None = None) -> None:
    """The same path and trial seed give the same smoothed path: random numbers come from
    `problem.rng`."""
    world = _world(world)
    path = over_the_ridge(world)
    first, second = _smoothed(smoother, world, path, seed=5)[0], _smoothed(smoother, world, path, seed=5)[0]
    if first.shape != second.shape or not np.array_equal(first, second):
        _fail_smoother(smoother, "determinism", "the same seed gave different paths: draw every random number "
                       "from problem.rng")


SMOOTHER_CHECKS: tuple[Callable[..., None], ...] = (
    check_smoother_parameters,
    check_smoother_keeps_ends,
    check_smoother_collision_free,
    check_smoother_deterministic,
)


def check_smoother(smoother: Smoother, world: World | None = None, *,
                   expected_failed_checks: dict[str, str] | None = None) -> None:
    """Run every smoother check, on `world` (default `ridge_world()`, whose `over_the_ridge`
    path is collision-free)."""
    _run_checks(SMOOTHER_CHECKS, smoother, world, expected_failed_checks)


def _run_checks(checks: tuple[Callable[..., None], ...], obj: Any, world: World | None,
                expected_failed_checks: dict[str, str] | None) -> None:
    skip = expected_failed_checks or {}
    world = _world(world)
    for check in checks:
        if check.__name__ not in skip:
            check(obj, world)


# -- pytest ----------------------------------------------------------------------------------------
def _label(obj: Any) -> str:
    params = obj.get_params()
    defaults = type(obj).param_defaults()
    changed = {k: v for k, v in params.items() if defaults.get(k) != v}
    args = ",".join(f"{k}={v!r}" for k, v in changed.items())
    return f"{type(obj).__name__}({args})"


_CHECKS_BY_KIND: tuple[tuple[type, tuple[Callable[..., None], ...]], ...] = (
    (WorldFactory, WORLD_CHECKS),
    (CurrentFactory, CURRENTS_CHECKS),
    (CostModel, COST_CHECKS),
    (Smoother, SMOOTHER_CHECKS),
)


def parametrize_with_checks(objects: list[Any], expected_failed_checks: dict[str, dict[str, str]] | None = None) -> Any:
    """A pytest parametrize over (object, check) with ids like `RRTstar()-check_solution`.

    Planners get the planner checks, world factories the world checks, current factories,
    costs and smoothers theirs (call those as `check(obj)`: they default to `ridge_world()`).
    `expected_failed_checks` maps an object's label to {check name: reason}; those cases are
    marked xfail (strict).
    """
    import pytest

    expected = expected_failed_checks or {}
    cases = []
    for obj in objects:
        checks = next((c for kind, c in _CHECKS_BY_KIND if isinstance(obj, kind)), PLANNER_CHECKS)
        label = _label(obj)
        for check in checks:
            reason = expected.get(label, {}).get(check.__name__)
            marks = [pytest.mark.xfail(reason=reason, strict=True)] if reason else []
            cases.append(pytest.param(obj, check, id=f"{label}-{check.__name__}", marks=marks))
    return pytest.mark.parametrize(("obj", "check"), cases)
