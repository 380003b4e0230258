"""Planners for execution tests and harness benchmarks: sleepy, CPU-bound, fresh-process, hungry.

Load together with `faulty.py` (which provides the `test_hills` world). All are deterministic:
their path depends only on the world and the trial seed.
"""

from __future__ import annotations

import time

import numpy as np

from bench import Planner, PlannerCapabilities, PlannerSpec, PlanResult, PlanStatus, hookimpl


def _over(problem, ptc=None) -> PlanResult:
    """Up, across through a seeded mid-point, down: collision-free in `test_hills`."""
    top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
    a, b = problem.start, problem.goal
    mid = [problem.rng.uniform(a[0], b[0]), problem.rng.uniform(a[1] - 500, a[1] + 500), top]
    return PlanResult(PlanStatus.EXACT, np.array([a, [*a[:2], top], mid, [*b[:2], top], b]))


class Sleep(Planner):
    """Sleeps `seconds` (polling ptc), then returns the seeded detour."""

    capabilities = PlannerCapabilities(optimizing=False)

    def __init__(self, seconds: float = 0.1):
        self.seconds = seconds

    def solve(self, problem, ptc):
        end = time.perf_counter() + self.seconds
        while time.perf_counter() < end and not ptc():
            time.sleep(min(0.01, self.seconds))
        return _over(problem)


class Spin(Planner):
    """Burns `seconds` of CPU: a stand-in for a short real planning trial."""

    capabilities = PlannerCapabilities(optimizing=False)

    def __init__(self, seconds: float = 0.05):
        self.seconds = seconds

    def solve(self, problem, ptc):
        end = time.process_time() + self.seconds
        x = 0
        while time.process_time() < end:
            x += sum(range(200))
        return _over(problem)


class Instant(Planner):
    """Returns at once: what remains of a trial's wall time is the harness's overhead."""

    capabilities = PlannerCapabilities(optimizing=False)

    def __init__(self):
        pass

    def solve(self, problem, ptc):
        return _over(problem)


class InstantFresh(Instant):
    """Returns at once but, like OMPL planners, asks for a fresh process per trial."""

    capabilities = PlannerCapabilities(optimizing=False, needs_fresh_process=True)


class Hog(Planner):
    """Allocates `chunk_mb` blocks until memory runs out (or `max_mb` is reached)."""

    capabilities = PlannerCapabilities(optimizing=False)

    def __init__(self, chunk_mb: int = 64, max_mb: int = 1_000_000):
        self.chunk_mb = chunk_mb
        self.max_mb = max_mb

    def solve(self, problem, ptc):
        blocks = []
        while len(blocks) * self.chunk_mb < self.max_mb:
            blocks.append(np.ones(self.chunk_mb * 2**20 // 8))  # touched, so really resident
        return _over(problem)


@hookimpl
def bench_register_planners():
    return [
        PlannerSpec("t_sleep", Sleep),
        PlannerSpec("t_spin", Spin),
        PlannerSpec("t_instant", Instant),
        PlannerSpec("t_instant_fresh", InstantFresh),
        PlannerSpec("t_hog", Hog),
    ]
