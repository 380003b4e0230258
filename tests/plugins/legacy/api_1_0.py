"""A plugin written against seabench's plugin API 1.0: docs/plugin_hooks.md and the README's
"Writing a plugin" as of 22612b0 (2026-12-13). FROZEN: never update it to a later API; it checks
that plugins of that time still load and run (tests/test_plugin_api.py).

The 1.0 forms it uses: MetricSpec columns given as plain names, values of any number type, the
iteration count reported in `PlanResult.stats["iterations"]` (no `ptc.iteration()` yet), a
world built from a `Heightfield` and `World(...)` positionally, all names from `bench`.
"""

import numpy as np

from bench import (
    Heightfield,
    MetricSpec,
    Planner,
    PlannerSpec,
    PlanResult,
    PlanStatus,
    World,
    WorldFactory,
    WorldSpec,
    hookimpl,
)


class OverTheTop(Planner):
    """Climbs to just below the surface, crosses, and dives to the goal. Parameters are
    constructor keywords; __init__ only stores them."""

    def __init__(self, waypoints: int = 6):
        self.waypoints = waypoints

    def solve(self, problem, ptc):  # poll ptc() in loops
        top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
        a, b = problem.start, problem.goal
        points = [a]
        steps = 0
        for t in np.linspace(0.0, 1.0, self.waypoints):
            if ptc():
                return PlanResult(PlanStatus.TIMEOUT, message="stopped by the termination condition")
            points.append([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), top])
            steps += 1
        points.append(b)
        path = np.array(points, dtype=float)
        return PlanResult(PlanStatus.EXACT, path, stats={"iterations": steps})


class Basin(WorldFactory):
    """A bowl-shaped seabed, 6 km x 4 km, 400 m of water at its deepest."""

    def __init__(self, depth: float = 400.0):
        self.depth = depth

    def build(self):
        x = np.linspace(0.0, 6000.0, 61)
        y = np.linspace(0.0, 4000.0, 41)
        xx, yy = np.meshgrid(x, y)
        bowl = ((xx - 3000.0) / 3000.0) ** 2 + ((yy - 2000.0) / 2000.0) ** 2
        z = -self.depth + 150.0 * bowl
        bounds = np.array([[0.0, 0.0, -self.depth], [6000.0, 4000.0, 0.0]])
        start = np.array([500.0, 2000.0, -self.depth + 250.0])
        goal = np.array([5500.0, 2000.0, -self.depth + 250.0])
        spacing = np.array([500.0, 250.0, 50.0])
        return World("legacy10_basin", Heightfield(x, y, z), bounds, start, goal, spacing)


def depth_metric(context):
    path = context.result.path
    if path is None:
        return {"legacy10_min_z_m": float("nan"), "legacy10_points": 0}
    return {"legacy10_min_z_m": float(path[:, 2].min()), "legacy10_points": len(path)}


@hookimpl
def bench_register_planners():
    return [PlannerSpec("legacy10_over", OverTheTop, description="over the top (plugin API 1.0)")]


@hookimpl
def bench_register_worlds():
    return [WorldSpec("legacy10_basin", Basin, description="a bowl (plugin API 1.0)")]


@hookimpl
def bench_register_metrics():
    return [
        MetricSpec("legacy10_depth", depth_metric, "lowest point and waypoints of the path",
                   ("legacy10_min_z_m", "legacy10_points")),
    ]
