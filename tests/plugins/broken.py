"""Plugins each broken in exactly one way, so that every conformance check is seen to fail.

Every planner here is otherwise well behaved on `tests.conftest.hill_world`: it goes over the top
(collision-free there), polls the termination condition, and counts its iterations, except in
the one way it is meant to break.
"""

from __future__ import annotations

import time

import numpy as np

from bench import Interval, Planner, PlannerCapabilities, PlanResult, PlanStatus, WorldFactory
from bench.cost import CostModel
from bench.currents import CurrentFactory, CurrentField
from bench.smoothing import Smoother
from bench.terrain import Heightfield
from bench.world import World
from tests.conftest import hill_world


def _over(problem, mid_y: float | None = None) -> np.ndarray:
    top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
    a, b = problem.start, problem.goal
    points = [a, [*a[:2], top]]
    if mid_y is not None:
        points.append([(a[0] + b[0]) / 2, mid_y, top])
    return np.array([*points, [*b[:2], top], b], dtype=float)


class GoodPlanner(Planner):
    """Over the top, with a few counted iterations."""

    capabilities = PlannerCapabilities(optimizing=False)

    def __init__(self, iterations: int = 2):
        self.iterations = iterations

    def solve(self, problem, ptc):
        for _ in range(self.iterations):
            if ptc():
                break
            ptc.iteration()
        return PlanResult(PlanStatus.EXACT, _over(problem))


class ExtraStateInInit(GoodPlanner):
    def __init__(self, iterations: int = 2):
        self.iterations = iterations
        self.cache = {}  # not a parameter


class AcceptsNaN(GoodPlanner):
    param_constraints = {"iterations": Interval(0, None)}

    def validate_params(self) -> None:  # lets everything through
        pass


class _NaNAcceptingInterval(Interval):
    def check(self, name, value):  # a constraint that forgets NaN
        return None


AcceptsNaN.param_constraints = {"iterations": _NaNAcceptingInterval(0, None)}


class MutatesParams(GoodPlanner):
    def solve(self, problem, ptc):
        self.iterations += 1
        return super().solve(problem, ptc)


class Colliding(Planner):
    """The straight line: through the central hill."""

    capabilities = PlannerCapabilities(optimizing=False, counts_iterations=False)

    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.EXACT, np.array([problem.start, problem.goal]))


class WrongStatus(GoodPlanner):
    def solve(self, problem, ptc):
        ptc.iteration()
        return PlanResult(PlanStatus.EXACT, None)  # exact without a path


class NeverPolls(GoodPlanner):
    def solve(self, problem, ptc):
        time.sleep(1.6)
        ptc.iteration()
        return PlanResult(PlanStatus.EXACT, _over(problem))


class NeverCountsIterations(GoodPlanner):
    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.EXACT, _over(problem))


class IgnoresIterationBudget(GoodPlanner):
    def solve(self, problem, ptc):
        for _ in range(10):
            ptc.iteration()  # counts, but never asks whether to stop
        return PlanResult(PlanStatus.EXACT, _over(problem))


class Unseeded(GoodPlanner):
    def solve(self, problem, ptc):
        ptc.iteration()
        y = np.random.default_rng().uniform(problem.start[1] - 500, problem.start[1] + 500)
        return PlanResult(PlanStatus.EXACT, _over(problem, y))


class LeaksState(GoodPlanner):
    """Remembers how often it solved in this process (a class attribute, not a parameter)."""

    solved = 0

    def solve(self, problem, ptc):
        ptc.iteration()
        type(self).solved += 1
        return PlanResult(PlanStatus.EXACT, _over(problem, problem.start[1] + 100.0 * type(self).solved))


class OffLattice(GoodPlanner):
    capabilities = PlannerCapabilities(optimizing=False, lattice=True)

    def solve(self, problem, ptc):
        ptc.iteration()
        return PlanResult(PlanStatus.EXACT, _over(problem, problem.start[1] + 123.4))


class WorseningProgress(GoodPlanner):
    capabilities = PlannerCapabilities(optimizing=True, anytime=True)

    def solve(self, problem, ptc):
        from bench.result import ProgressRecorder

        progress = ProgressRecorder()
        for it, cost in enumerate((3.0, 2.0, 5.0)):
            ptc.iteration()
            progress.record(cost, it)
        return PlanResult(PlanStatus.EXACT, _over(problem), progress=progress.frame())


class _SmallWorld(WorldFactory):
    param_constraints = {"seed": Interval(0, None, integer=True)}

    def __init__(self, seed: int = 0):
        self.seed = seed

    def build(self):
        return hill_world(self.seed, n_hills=1, ridge=False)


class WorldAcceptsNaN(_SmallWorld):
    param_constraints = {"seed": _NaNAcceptingInterval(0, None)}


class StartInSeabedWorld(_SmallWorld):
    def build(self):
        w = hill_world(self.seed, n_hills=1, ridge=False)
        start = np.array([w.start[0], w.start[1], 50.0])  # under the 100 m+ seabed
        return World("bad", w.heightfield, w.bounds, start, w.goal, w.lattice_spacing)


class UnseededWorld(_SmallWorld):
    def build(self):
        w = hill_world(self.seed, n_hills=1, ridge=False)
        hf = w.heightfield
        z = hf.z + np.random.default_rng().uniform(0, 1, hf.z.shape)
        return World("noisy", Heightfield(hf.x, hf.y, z), w.bounds, w.start, w.goal, w.lattice_spacing)


# -- currents, costs and smoothers, each broken in one way ---------------------------------------------
class _Drift(CurrentField):
    """x-current `u` m/s everywhere; well behaved unless a subclass says otherwise."""

    steady = True

    def __init__(self, u: float):
        self.u = u
        self.max_speed = abs(u)

    def velocity(self, points, t=0.0):
        shape = np.broadcast_shapes(np.shape(points)[:-1], np.shape(t))
        out = np.zeros((*shape, 3))
        out[..., 0] = self.u
        return out


class GoodCurrents(CurrentFactory):
    field_type = _Drift

    def __init__(self, u: float = 0.3):
        self.u = u

    def build(self, world):
        return self.field_type(self.u)


class _TwoComponents(_Drift):
    def velocity(self, points, t=0.0):
        return super().velocity(points, t)[..., :2]


class _HalfNaN(_Drift):
    def velocity(self, points, t=0.0):
        out = super().velocity(points, t)
        out[..., 2] = np.where(np.asarray(points)[..., 0] > 2000.0, np.nan, 0.0)  # w only
        return out


class _Faster(_Drift):
    def velocity(self, points, t=0.0):
        return 2.0 * super().velocity(points, t)  # twice its declared max_speed


class _Tidal(_Drift):  # still declares steady = True
    def velocity(self, points, t=0.0):
        return super().velocity(points, t) * np.cos(np.asarray(t, float) / 3600.0)[..., None]


class _Noisy(_Drift):
    def velocity(self, points, t=0.0):
        return super().velocity(points, t) + np.random.default_rng().uniform(0, 1e-3)


class WrongShapeCurrents(GoodCurrents):
    field_type = _TwoComponents


class PartlyNaNCurrents(GoodCurrents):
    field_type = _HalfNaN


class FasterThanDeclaredCurrents(GoodCurrents):
    field_type = _Faster


class UnsteadySteadyCurrents(GoodCurrents):
    field_type = _Tidal


class UnseededCurrents(GoodCurrents):
    field_type = _Noisy


class GoodCost(CostModel):
    """Length, with the time at the vehicle's speed."""

    uses_currents = False

    def __init__(self, weight: float = 1.0):
        self.weight = weight

    @property
    def lb_per_metre(self) -> float:
        return self.weight

    def _time_cost(self, a, b, depart):
        length = np.linalg.norm(b - a, axis=-1)
        return length / self.vehicle.speed, self.weight * length


class NegativeCost(GoodCost):
    def _time_cost(self, a, b, depart):
        seconds, cost = super()._time_cost(a, b, depart)
        return seconds, cost - 500.0  # short segments cost less than nothing


class PathCostIsNotTheSum(GoodCost):
    def path_cost(self, path):
        return 0.9 * super().path_cost(path)


class InadmissibleCost(GoodCost):
    @property
    def lb_per_metre(self) -> float:
        return 1.5 * self.weight  # above the true cost of a metre


class GoodSmoother(Smoother):
    """Drops the middle waypoint of every three when the shortcut is free."""

    def __init__(self, keep_every: int = 2):
        self.keep_every = keep_every

    def smooth(self, path, problem):
        out = np.vstack([path[:-1:self.keep_every], path[-1:]])
        if not problem.checker.validate_path(out)[0]:
            self.fallback_ = "the shortcut collides"
            return path
        return out


class MovesTheEnd(GoodSmoother):
    def smooth(self, path, problem):
        return np.vstack([path[:-1], path[-1] + [0.0, 0.0, 50.0]])


class StraightThroughTheRidge(GoodSmoother):
    def smooth(self, path, problem):
        return np.vstack([path[0], path[-1]])  # no check, no fallback


class UnseededSmoother(GoodSmoother):
    def smooth(self, path, problem):
        out = path.copy()
        out[1:-1, 2] += np.random.default_rng().uniform(0.0, 5.0)
        return out
