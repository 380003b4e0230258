"""A plugin written from docs/plugin_hooks.md and the README's "Writing a plugin" alone, one
component for each of the six hooks: if it stops working, the documentation no longer describes
the API (tests/test_plugin_api.py runs it). Keep it to what those two texts say.
"""

from __future__ import annotations

import numpy as np

from bench import (
    CostSpec,
    CurrentSpec,
    Heightfield,
    MetricSpec,
    Planner,
    PlannerCapabilities,
    PlannerSpec,
    PlanResult,
    PlanStatus,
    SmootherSpec,
    World,
    WorldFactory,
    WorldSpec,
    hookimpl,
)
from bench.cost import CostModel
from bench.currents import CurrentFactory, CurrentField
from bench.errors import CurrentsError, WorldError
from bench.schema import Column
from bench.smoothing import Smoother

SEABENCH_PLUGIN_API = "2.4"


class OverTheRidge(Planner):
    """Climbs to `clearance` metres below the surface, crosses, dives to the goal."""

    capabilities = PlannerCapabilities(optimizing=False)
    iteration_unit = "one waypoint of the crossing"

    def __init__(self, waypoints: int = 5, clearance: float = 10.0):
        self.waypoints = waypoints
        self.clearance = clearance

    def solve(self, problem, ptc):
        top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - self.clearance
        a, b = problem.start, problem.goal
        points = [a]
        for t in np.linspace(0.0, 1.0, self.waypoints):
            if ptc():
                return PlanResult(PlanStatus.FAILED, message="stopped by the termination condition")
            points.append(a + t * (b - a))
            points[-1][2] = top
            ptc.iteration()
        points.append(b)
        path = np.array(points)
        return PlanResult(PlanStatus.EXACT, path, problem.cost.path_cost(path))


class Ridge(WorldFactory):
    """8 km x 4 km of flat seabed with a ridge across the middle, `height` metres high."""

    def __init__(self, height: float = 350.0, water: float = 800.0):
        self.height = height
        self.water = water

    def build(self):
        if not 0.0 < self.height < self.water - 300.0:
            raise WorldError(f"ridge height {self.height} m: must be above 0 and leave 300 m of water")
        x = np.linspace(0.0, 8000.0, 81)
        y = np.linspace(0.0, 4000.0, 41)
        z = 50.0 + self.height * np.exp(-(((x - 4000.0) / 600.0) ** 2))[None, :] * np.ones((len(y), 1))
        bounds = np.array([[0.0, 0.0, 0.0], [8000.0, 4000.0, self.water]])
        return World("docs_ridge", Heightfield(x, y, z), bounds,
                     np.array([500.0, 2000.0, 300.0]), np.array([7500.0, 2000.0, 300.0]),
                     np.array([500.0, 250.0, 100.0]), description="a ridge to climb over")


def profile(context):
    path = context.result.path
    if path is None or len(path) < 2:
        return {"docs_top_z_m": None, "docs_climbs": 0, "docs_crossed_ridge": False}
    return {
        "docs_top_z_m": float(path[:, 2].max()),
        "docs_climbs": int((np.diff(path[:, 2]) > 0).sum()),
        "docs_crossed_ridge": bool(path[:, 0].min() < 4000.0 < path[:, 0].max()),
    }


class Steady(CurrentField):
    def __init__(self, u: float, v: float):
        self.u, self.v = u, v
        self.steady = True
        self.max_speed = float(np.hypot(u, v))
        self.length_scale_m = None
        self.time_scale_s = None
        self.key = f"docs_steady({u!r},{v!r})"

    def velocity(self, points, t=0.0):
        points = np.asarray(points, dtype=float)
        shape = np.broadcast_shapes(points.shape[:-1], np.shape(t))
        return np.broadcast_to(np.array([self.u, self.v, 0.0]), (*shape, 3)).copy()


class SteadyCurrent(CurrentFactory):
    def __init__(self, u: float = 0.2, v: float = 0.1):
        self.u = u
        self.v = v

    def build(self, world):
        if not np.hypot(self.u, self.v) < 1.0:
            raise CurrentsError(f"steady current ({self.u}, {self.v}) m/s: keep it below 1 m/s")
        return Steady(float(self.u), float(self.v))


class LengthAndClimb(CostModel):
    """Metres flown plus `climb_weight` times the metres climbed."""

    uses_currents = False

    def __init__(self, climb_weight: float = 2.0):
        self.climb_weight = climb_weight

    @property
    def lb_per_metre(self) -> float:
        return 1.0

    def _time_cost(self, a, b, depart):
        length = np.linalg.norm(b - a, axis=-1)
        climb = np.clip(b[:, 2] - a[:, 2], 0.0, None)
        return length / self.vehicle.speed, length + self.climb_weight * climb


class DropCollinear(Smoother):
    """Removes waypoints that lie on the straight line between their neighbours."""

    def __init__(self, tolerance: float = 1e-6):
        self.tolerance = tolerance

    def smooth(self, path, problem):
        path = np.asarray(path, dtype=float)
        if len(path) < 3:
            self.fallback_ = "fewer than three waypoints"
            return path
        keep = [0]
        for i in range(1, len(path) - 1):
            a, b, c = path[keep[-1]], path[i], path[i + 1]
            off = np.linalg.norm(np.cross(c - a, b - a)) / max(np.linalg.norm(c - a), 1e-12)
            if off > self.tolerance:
                keep.append(i)
        keep.append(len(path) - 1)
        return path[keep]


@hookimpl
def bench_register_planners():
    return [PlannerSpec("docs_over", OverTheRidge, description="over the ridge (written from the docs)")]


@hookimpl
def bench_register_worlds():
    return [WorldSpec("docs_ridge", Ridge, description="a ridge across flat seabed (from the docs)")]


@hookimpl
def bench_register_metrics():
    return [
        MetricSpec(
            "docs_profile",
            profile,
            "highest point, climbs, ridge crossed",
            (
                Column("docs_top_z_m", "float64", "highest waypoint z"),
                Column("docs_climbs", "int64", "segments that climb"),
                Column("docs_crossed_ridge", "bool", "the path crosses x = 4000 m"),
            ),
        )
    ]


@hookimpl
def bench_register_currents():
    return [CurrentSpec("docs_steady", SteadyCurrent, description="a steady uniform current (from the docs)")]


@hookimpl
def bench_register_costs():
    return [CostSpec("docs_climb", LengthAndClimb, {"climb_weight": 3.0}, "length plus weighted climb (from the docs)")]


@hookimpl
def bench_register_smoothers():
    return [SmootherSpec("docs_collinear", DropCollinear, description="drops collinear waypoints (from the docs)")]
