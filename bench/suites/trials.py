"""What a suite run is made of: one `Trial` per (problem, planner, seed), and the problems'
worlds built once per terrain (docs/suites.md, "Running a suite").

The harness owns running; these two functions are the suite's side of the contract, so every
executor describes a suite trial the same way.
"""

from __future__ import annotations

import copy
import warnings

import numpy as np

from bench.problem import Budget
from bench.registry import Registry
from bench.suites.model import Suite, SuiteError, SuiteProblem
from bench.trial import Component, Trial
from bench.world import ClearProblemWarning, World, build_world


def suite_trials(
    suite: Suite, planners: list[Component], seeds: list[int], budget: Budget
) -> list[Trial]:
    """Every planner on every problem for every seed: the world component carries the problem's
    endpoints (labelled with the problem id), the vehicle and cost are the problem's, and
    `Trial.problem` is its id (the `problem` column)."""
    unsupported = sorted({p.currents.id for p in suite.problems} - {"none"})
    if unsupported:
        raise SuiteError(f"suite {suite.full_name}: currents {unsupported[0]!r} are not supported yet")
    return [
        Trial(world=p.world_component(), planner=planner, index=index, seed=seed, budget=budget,
              vehicle=p.vehicle, cost=p.cost, problem=p.id)
        for p in suite.problems
        for planner in planners
        for index, seed in enumerate(seeds, start=1)
    ]


def problem_world(problem: SuiteProblem, registry: Registry, cache: dict[str, World]) -> World:
    """The problem's world: its terrain built once per `terrain_key` (kept in `cache`), then a
    shallow copy with the problem's start and goal, so problems on one terrain share its collision
    model and lattice tables. The same world as building `problem.world_component()` directly."""
    base = cache.get(problem.terrain_key)
    if base is None:
        factory = registry.make_world_factory(problem.world.id, **problem.world.params)
        with warnings.catch_warnings():  # the world's own default problem is not this one
            warnings.simplefilter("ignore", ClearProblemWarning)
            base = build_world(factory, problem.vehicle)
        cache[problem.terrain_key] = base
    world = copy.copy(base)  # shares the cache and its ledger: the expensive parts
    world.start = np.array(problem.start, dtype=float)
    world.goal = np.array(problem.goal, dtype=float)
    world.endpoint_problem = ""  # why the world's default endpoints failed: not this problem's
    world.params = {**base.params, "start": list(problem.start), "goal": list(problem.goal)}
    world.check_endpoints(problem.vehicle.safety_radius)
    return world
