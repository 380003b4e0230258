"""A third-party planner whose numba kernel compiles inside `solve` (no warm_up, no cache): the
harness must measure the compilation, keep it out of the budget and the hard limit, and never
let a worker be killed mid-compile."""

import numpy as np
from numba import njit

from bench import Planner, PlannerSpec, PlanResult, PlanStatus, hookimpl


def _make_kernel():
    """A fresh dispatcher per process: every trial's first solve compiles it."""

    @njit(cache=False)
    def line(start, goal, n, out):
        for i in range(n):
            t = i / (n - 1)
            for a in range(3):
                out[i, a] = start[a] + t * (goal[a] - start[a])
        # enough typed code that compiling it takes a noticeable time
        total = 0.0
        for i in range(n):
            total += np.sqrt(out[i, 0] ** 2 + out[i, 1] ** 2) * np.cos(out[i, 2]) + np.sin(total)
        return total

    return line


_KERNEL = []


class CompilesInSolve(Planner):
    def __init__(self, waypoints: int = 4):
        self.waypoints = waypoints

    def solve(self, problem, ptc):
        if not _KERNEL:
            _KERNEL.append(_make_kernel())
        out = np.empty((self.waypoints, 3))
        _KERNEL[0](problem.start, problem.goal, self.waypoints, out)
        if ptc():  # the budget's clock must not count the compilation
            return PlanResult.failure(PlanStatus.TIMEOUT, "the budget ran out while compiling")
        return PlanResult(PlanStatus.EXACT, out)


@hookimpl
def bench_register_planners():
    return [PlannerSpec("compiles_in_solve", CompilesInSolve, description="compiles inside solve")]
