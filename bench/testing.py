"""Conformance checks any planner or world plugin can run against itself (after scikit-learn's).

`check_planner(planner, world)` and `check_world(factory)` run every check that applies (chosen by
the plugin's declared capabilities) and raise `PlannerCheckError` / `WorldCheckError` naming the
plugin, the check and how to fix it. Trials run exactly as in a campaign: through the harness's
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
from typing import Any

import numpy as np

from bench.errors import UsageError, in_context
from bench.executor import Limits, run_items
from bench.params import Interval, Parameterized
from bench.planner import Planner
from bench.problem import Budget
from bench.schema import RowSchema
from bench.status import PlanStatus
from bench.trial import Component, Trial
from bench.vehicle import Vehicle
from bench.worker import TrialContext, WorkItem
from bench.world import World, WorldFactory

DEFAULT_BUDGET = Budget(time_limit=1.0)
ITERATION_BUDGET = 3


class PlannerCheckError(AssertionError):
    """A planner broke the contract; the message says which planner, which check, and why."""


class WorldCheckError(AssertionError):
    """A world plugin broke the contract; the message says which world, which check, and why."""


def _fail(planner: Any, check: str, why: str) -> None:
    raise PlannerCheckError(f"{type(planner).__name__}: {check}: {why}")


def _fail_world(factory: Any, check: str, why: str) -> None:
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
    limit = budget.time_limit if budget.time_limit is not None else DEFAULT_BUDGET.time_limit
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
    if (a.path is None) != (b.path is None):
        return False
    return a.path is None or (a.path.shape == b.path.shape and np.array_equal(a.path, b.path))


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


# -- pytest ----------------------------------------------------------------------------------------
def _label(obj: Any) -> str:
    params = obj.get_params()
    defaults = type(obj).param_defaults()
    changed = {k: v for k, v in params.items() if defaults.get(k) != v}
    args = ",".join(f"{k}={v!r}" for k, v in changed.items())
    return f"{type(obj).__name__}({args})"


def parametrize_with_checks(objects: list[Any], expected_failed_checks: dict[str, dict[str, str]] | None = None) -> Any:
    """A pytest parametrize over (object, check) with ids like `RRTstar()-check_solution`.

    Planners get the planner checks, world factories the world checks. `expected_failed_checks`
    maps an object's label to {check name: reason}; those cases are marked xfail (strict).
    """
    import pytest

    expected = expected_failed_checks or {}
    cases = []
    for obj in objects:
        checks = WORLD_CHECKS if isinstance(obj, WorldFactory) else PLANNER_CHECKS
        label = _label(obj)
        for check in checks:
            reason = expected.get(label, {}).get(check.__name__)
            marks = [pytest.mark.xfail(reason=reason, strict=True)] if reason else []
            cases.append(pytest.param(obj, check, id=f"{label}-{check.__name__}", marks=marks))
    return pytest.mark.parametrize(("obj", "check"), cases)
