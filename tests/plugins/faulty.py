"""Planners that misbehave on purpose, and a small fast world, loaded with --plugin in tests."""

from __future__ import annotations

import os
import signal
import time

import numpy as np

from bench import (
    Interval,
    Planner,
    PlannerCapabilities,
    PlannerSpec,
    PlanResult,
    PlanStatus,
    WorldFactory,
    WorldSpec,
    hookimpl,
)
from tests.conftest import hill_world


class Straight(Planner):
    """The straight line start -> goal: collides whenever terrain is in the way."""

    capabilities = PlannerCapabilities(optimizing=False)

    def __init__(self, waypoints: int = 2):
        self.waypoints = waypoints

    def solve(self, problem, ptc):
        t = np.linspace(0.0, 1.0, self.waypoints)[:, None]
        return PlanResult(PlanStatus.EXACT, problem.start + t * (problem.goal - problem.start))


class Over(Planner):
    """Up to the ceiling, across, down: collision-free in `test_hills`, deterministic."""

    def __init__(self):
        pass

    def solve(self, problem, ptc):
        top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
        a, b = problem.start, problem.goal
        return PlanResult(PlanStatus.EXACT, np.array([a, [*a[:2], top], [*b[:2], top], b]))


class RandomDetour(Planner):
    """Goes over the top through a random mid-point: the path depends only on problem.rng."""

    def __init__(self):
        pass

    def solve(self, problem, ptc):
        top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
        a, b = problem.start, problem.goal
        mid = [problem.rng.uniform(a[0], b[0]), problem.rng.uniform(a[1] - 500, a[1] + 500), top]
        return PlanResult(PlanStatus.EXACT, np.array([a, [*a[:2], top], mid, [*b[:2], top], b]))


class Hang(Planner):
    def __init__(self):
        pass

    def solve(self, problem, ptc):
        while True:  # ignores ptc on purpose
            time.sleep(0.05)


class Segfault(Planner):
    def __init__(self):
        pass

    def solve(self, problem, ptc):
        os.kill(os.getpid(), signal.SIGSEGV)


class Raises(Planner):
    def __init__(self):
        pass

    def solve(self, problem, ptc):
        raise RuntimeError("planner exploded")


class NaNPath(Planner):
    def __init__(self):
        pass

    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.EXACT, np.full((3, 3), np.nan))


class WrongStart(Planner):
    def __init__(self):
        pass

    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.EXACT, np.array([problem.start + 5000.0, problem.goal]))


class NotAResult(Planner):
    def __init__(self):
        pass

    def solve(self, problem, ptc):
        return "a path, honestly"


class Chatty(Planner):
    def __init__(self):
        pass

    def solve(self, problem, ptc):
        print("debug noise that users must not see")
        return Over().solve(problem, ptc)


class TestHills(WorldFactory):
    """Seeded hills, 10 km x 8 km x 1.6 km: builds in milliseconds."""

    param_constraints = {"seed": Interval(0, None, integer=True)}

    def __init__(self, seed: int = 0, start: str | None = None, goal: str | None = None):
        self.seed = seed
        self.start = start
        self.goal = goal

    def build(self):
        from bench.world import parse_point

        world = hill_world(self.seed)
        world.name = "test_hills"
        for attr in ("start", "goal"):
            point = parse_point(getattr(self, attr), attr)
            if point is not None:
                setattr(world, attr, point)
        return world


@hookimpl
def bench_register_planners():
    return [
        PlannerSpec("t_straight", Straight),
        PlannerSpec("t_over", Over),
        PlannerSpec("t_random", RandomDetour),
        PlannerSpec("t_hang", Hang),
        PlannerSpec("t_segfault", Segfault),
        PlannerSpec("t_raises", Raises),
        PlannerSpec("t_nan", NaNPath),
        PlannerSpec("t_wrong_start", WrongStart),
        PlannerSpec("t_not_result", NotAResult),
        PlannerSpec("t_chatty", Chatty),
    ]


@hookimpl
def bench_register_worlds():
    return [WorldSpec("test_hills", TestHills, description="small seeded hills for tests")]
