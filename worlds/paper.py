"""The Table 1 scenario of Che, Liu and Yu (2020), on a seabed of our own design.

The paper publishes its lattice, start and goal but not its terrain. Ours is built so that the
benchmark is not trivial: two ridges cross the straight line from start to goal, one from the south
edge and one from the north edge, with crests above the reach of a 100 m sphere under the 2000 m
sea surface, so every planner must slalom around their tips; lower seamounts, which can be
climbed over at a cost, sit in between. The seabed is kept low around the start and goal.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from bench.hookspecs import hookimpl
from bench.params import Interval
from bench.registry import WorldSpec
from bench.terrain import Heightfield
from bench.world import World, WorldFactory
from worlds._terrain_gen import (
    ENDPOINTS,
    SEED,
    assemble,
    fbm,
    gaussian_hills,
    grid_axes,
    parse_spacing,
    place_away,
)

EXTENT = (22000.0, 20000.0, 2000.0)  # bounds x 0..22 km, y 0..20 km, z 0..2 km
SPACING = (1000.0, 1000.0, 200.0)  # lambda, Table 1
START = np.array([1000.0, 10000.0, 800.0])  # n_start = lambda * N(1, 10, 4)
GOAL = np.array([21000.0, 8000.0, 1000.0])  # n_end = lambda * N(21, 8, 5)
BASE_RANGE = (100.0, 350.0)  # seabed level away from the features
CALM_RADIUS = (1500.0, 3500.0)  # features fade out between these distances from start and goal


def _line_y(x: float) -> float:
    """y of the straight start-goal line at x (the ridges are placed relative to it)."""
    t = (x - START[0]) / (GOAL[0] - START[0])
    return float(START[1] + t * (GOAL[1] - START[1]))


def _ridge(
    gx: np.ndarray,
    gy: np.ndarray,
    rng: np.random.Generator,
    x_mid: float,
    y_tip: float,
    north_open: bool,
    crest: float,
) -> np.ndarray:
    """A meandering ridge running along y from one edge to a rounded tip at `y_tip`."""
    amp = rng.uniform(0.0, 600.0)
    wavelength = rng.uniform(8000.0, 14000.0)
    phase = rng.uniform(0.0, 2.0 * np.pi)
    sigma0 = rng.uniform(550.0, 750.0)
    width_phase = rng.uniform(0.0, 2.0 * np.pi)
    spine = x_mid + amp * np.sin(2.0 * np.pi * gy / wavelength + phase)
    sigma = sigma0 * (1.0 + 0.25 * np.sin(2.0 * np.pi * gy / 6000.0 + width_phase))
    beyond = (gy - y_tip) if north_open else (y_tip - gy)
    along = np.where(beyond <= 0.0, 1.0, np.exp(-0.5 * (np.maximum(beyond, 0.0) / 900.0) ** 2))
    return crest * np.exp(-0.5 * ((gx - spine) / sigma) ** 2) * along


def paper_heights(
    x: np.ndarray,
    y: np.ndarray,
    seed: int,
    ridge_height: float,
    hill_height: float,
    n_hills: int,
) -> np.ndarray:
    """Seabed height grid z[j, i] of the paper world (vectorised; about 10 ms at 200 m)."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(x, y)
    spacing = float(x[1] - x[0])
    rough = fbm(rng, gx.shape, spacing, hurst=0.8, octaves=5, largest=16000.0)
    base = BASE_RANGE[0] + (BASE_RANGE[1] - BASE_RANGE[0]) * rough
    # ridge A from the south edge, tip north of the line; ridge B from the north, tip south of it
    xa = rng.uniform(6000.0, 8000.0)
    xb = rng.uniform(13500.0, 15500.0)
    tip_a = _line_y(xa) + rng.uniform(1000.0, 1600.0)
    tip_b = _line_y(xb) - rng.uniform(1000.0, 1600.0)
    ridges = np.maximum(
        _ridge(gx, gy, rng, xa, tip_a, True, ridge_height),
        _ridge(gx, gy, rng, xb, tip_b, False, ridge_height),
    )
    lo, hi = np.array([0.0, 0.0]), np.array([EXTENT[0], EXTENT[1]])
    centres = place_away(rng, n_hills, lo, hi, [START, GOAL], CALM_RADIUS[1])
    heights = hill_height * rng.uniform(0.6, 1.0, len(centres))
    sigmas = rng.uniform(700.0, 1500.0, len(centres))
    features = np.maximum(ridges, gaussian_hills(gx, gy, centres, heights, sigmas))
    dist = np.minimum(np.hypot(gx - START[0], gy - START[1]), np.hypot(gx - GOAL[0], gy - GOAL[1]))
    calm = np.clip((dist - CALM_RADIUS[0]) / (CALM_RADIUS[1] - CALM_RADIUS[0]), 0.0, 1.0)
    calm = calm * calm * (3.0 - 2.0 * calm)
    return np.maximum(base, calm * features)


class PaperWorld(WorldFactory):
    """Table 1 of Che, Liu and Yu (2020): 22 x 20 x 2 km, lambda = (1, 1, 0.2) km.

    `seed` 0 is the fixed evaluation terrain; other seeds move the ridges and seamounts but keep
    the design (both ridges cross the straight line, passages open at their tips).
    `ridge_height` at or above 1900 m makes the ridges impassable for a 100 m sphere below the
    2000 m surface; `hill_height` is the tallest seamount between them.
    """

    param_constraints: ClassVar[dict[str, Interval]] = {
        "seed": SEED,
        "resolution": Interval(25.0, 2000.0),
        "ridge_height": Interval(0.0, 2000.0),
        "hill_height": Interval(0.0, 2000.0),
        "n_hills": Interval(0, 40, integer=True),
        **ENDPOINTS,
    }

    def __init__(
        self,
        seed: int = 0,
        resolution: float = 200.0,
        start: Any = None,
        goal: Any = None,
        lattice_spacing: Any = None,
        ridge_height: float = 1950.0,
        hill_height: float = 1500.0,
        n_hills: int = 6,
    ):
        self.seed = seed
        self.resolution = resolution
        self.start = start
        self.goal = goal
        self.lattice_spacing = lattice_spacing
        self.ridge_height = ridge_height
        self.hill_height = hill_height
        self.n_hills = n_hills

    def build(self) -> World:
        self.validate_params()
        x, y = grid_axes(EXTENT[0], EXTENT[1], float(self.resolution))
        spacing = parse_spacing(self.lattice_spacing, SPACING)
        # the design's promise, on the paper's own problem: its forward lattice reaches the goal
        promised = self.start is None and self.goal is None and self.lattice_spacing is None
        for attempt in range(MAX_DRAWS):
            z = paper_heights(x, y, _draw_seed(int(self.seed), attempt), float(self.ridge_height),
                              float(self.hill_height), int(self.n_hills))
            world = assemble(
                "paper",
                Heightfield(x, y, z),
                EXTENT[2],
                spacing,
                self.start,
                self.goal,
                self.get_params(),
                "Table 1 of Che, Liu & Yu (2020) on our own seabed: two ridges force a slalom",
                default_start=START,
                default_goal=GOAL,
            )
            if not promised or int(self.seed) == 0 or forward_passable(world):
                return world
        return world  # the planners fail on it, honestly: no draw in MAX_DRAWS kept the promise


MAX_DRAWS = 20  # terrain draws per seed until the forward lattice reaches the goal


def _draw_seed(seed: int, attempt: int) -> int:
    """The terrain seed of draw `attempt`: the seed itself first (every seed whose first draw
    keeps the promise builds the terrain it always had), then seeds derived from it."""
    if attempt == 0:
        return seed
    return int(np.random.SeedSequence([seed, attempt]).generate_state(1, np.uint32)[0])


def forward_passable(world: World) -> bool:
    """The paper's planners can reach the goal: a path of the forward lattice (Table 1's window,
    the default vehicle's safety sphere) from the start node to the goal node. On a rare draw a
    seamount or a ridge's meander closes the passage the slalom needs; `build` draws again."""
    from bench.lattice import window_half_widths
    from bench.vehicle import Vehicle

    vehicle = Vehicle()
    lattice = world.lattice(vehicle.safety_radius)
    wy, wz = window_half_widths(world.lattice_spacing, 1.0, vehicle.max_yaw_deg, vehicle.max_pitch_deg)
    edges = lattice.forward_edge_free(wy, wz)
    start, goal = lattice.nearest_index(world.start), lattice.nearest_index(world.goal)
    reached = np.zeros(lattice.shape[1:], dtype=bool)
    reached[start[1], start[2]] = True
    for i in range(start[0], goal[0]):
        step = np.zeros_like(reached)
        for dj in range(-wy, wy + 1):
            for dk in range(-wz, wz + 1):
                j, k = np.nonzero(reached & edges[i, :, :, dj + wy, dk + wz])
                inside = (j + dj >= 0) & (j + dj < reached.shape[0]) & (k + dk >= 0) & (k + dk < reached.shape[1])
                step[j[inside] + dj, k[inside] + dk] = True
        reached = step
    return bool(reached[goal[1], goal[2]])


@hookimpl
def bench_register_worlds() -> list[WorldSpec]:
    return [
        WorldSpec(
            id="paper",
            entry_point="worlds.paper:PaperWorld",
            description="Che, Liu & Yu (2020) Table 1 scenario, 22 x 20 x 2 km, our seabed",
        )
    ]
