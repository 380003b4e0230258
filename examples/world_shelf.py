"""Example world plugin: a continental shelf break cut by a submarine canyon.

An 8 km x 4 km box 1000 m deep. The seabed is a deep plain (900 m down) in the west, a slope
from x = 3 km to 5 km, and a shelf `shelf_depth_m` below the surface in the east; a canyon
`canyon_depth_m` deep runs up the slope and into the shelf along y = 2 km. The default mission
climbs from the plain onto the shelf beside the canyon: the straight line runs into the shelf
edge, so a planner climbs early or follows the canyon up.

    bench --plugin examples/world_shelf.py world show shelf
    bench --plugin examples/world_shelf.py run --world shelf --planners aco,rrtconnect

What it shows: a `WorldFactory` whose constructor keywords are its parameters (checked by
`param_constraints` before `build`), a deterministic `build()` returning a `World` (height grid,
bounds whose top is the sea surface, default start and goal on lattice nodes, lattice spacing),
and a one-line `WorldError` for parameters that leave no room for the goal.
"""

from __future__ import annotations

import numpy as np

from bench import Heightfield, World, WorldFactory, WorldSpec, hookimpl
from bench.errors import WorldError
from bench.params import Interval

SEABENCH_PLUGIN_API = "2.4"  # the plugin API this example is written for (bench.PLUGIN_API)

SIZE = (8000.0, 4000.0, 1000.0)  # x, y, z extent in metres; z = 1000 is the sea surface
SPACING = np.array([500.0, 250.0, 50.0])  # lattice node spacing (x, y, z)
START = np.array([500.0, 2000.0, 250.0])  # over the deep plain, at the canyon's mouth
GOAL = np.array([7500.0, 1000.0, 900.0])  # over the shelf beside the canyon, 100 m down
PLAIN_DEPTH_M = 900.0


class Shelf(WorldFactory):
    """A shelf break with a canyon; parameters in metres."""

    param_constraints = {
        "shelf_depth_m": Interval(100.0, 800.0),
        "canyon_depth_m": Interval(0.0, 500.0),
        "canyon_width_m": Interval(100.0, 2000.0),
    }

    def __init__(self, shelf_depth_m: float = 300.0, canyon_depth_m: float = 200.0,
                 canyon_width_m: float = 600.0):
        self.shelf_depth_m = shelf_depth_m
        self.canyon_depth_m = canyon_depth_m
        self.canyon_width_m = canyon_width_m

    def build(self) -> World:
        top = SIZE[2]
        shelf_z = top - self.shelf_depth_m
        room = GOAL[2] - shelf_z
        if room < 150.0:  # the default vehicle: a 100 m safety sphere and 10 m of altitude
            raise WorldError(f"shelf_depth_m={self.shelf_depth_m:g}: the goal at depth "
                             f"{top - GOAL[2]:g} m would be {room:g} m above the shelf; give 250 m or more")
        x = np.arange(0.0, SIZE[0] + 1.0, 100.0)
        y = np.arange(0.0, SIZE[1] + 1.0, 100.0)
        gx, gy = np.meshgrid(x, y)
        slope = np.clip((gx - 3000.0) / 2000.0, 0.0, 1.0)  # 0 on the plain, 1 on the shelf
        z = (top - PLAIN_DEPTH_M) + slope * (shelf_z - (top - PLAIN_DEPTH_M))
        canyon = np.exp(-0.5 * ((gy - 2000.0) / (0.5 * self.canyon_width_m)) ** 2)
        z -= self.canyon_depth_m * canyon * slope  # the canyon deepens where the slope rises
        bounds = np.array([[0.0, 0.0, 0.0], SIZE])
        return World("shelf", Heightfield(x, y, z), bounds, START.copy(), GOAL.copy(), SPACING.copy(),
                     description="shelf break with a canyon (example plugin)")


@hookimpl
def bench_register_worlds() -> list[WorldSpec]:
    return [WorldSpec("shelf", Shelf, description="a shelf break cut by a canyon (examples/world_shelf.py)")]
