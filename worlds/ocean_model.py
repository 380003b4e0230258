"""One real coupled ocean from a ROMS/CROCO file: its seabed (`h`), land (`mask_rho`) and currents.

The model grid's cell centres are projected about the grid's centre (azimuthal equidistant,
WGS84, `bench.geo`); the world is the largest axis-aligned rectangle inside the projected grid,
sampled at the model's own spacing (at most `max_cells` cells a side). Depth `h` is interpolated
bilinearly; a world cell whose nearest model cell is land (mask_rho = 0) is land, raised
`land_height_m` above sea level, so it is solid up to the surface and above. World z is
elevation + the deepest water depth (+ `floor_margin`): the deepest seabed is at z = floor_margin
and the top of the bounds is the sea surface. The world carries the model's currents as a `file`
current factory (`World.currents`), which the harness uses when the experiment chooses none.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from bench.errors import CurrentsError, WorldError
from bench.geo import GeoFrame, frame_for
from bench.hookspecs import hookimpl
from bench.params import Choice, Constraint, Interval, Text
from bench.registry import WorldSpec
from bench.terrain import Heightfield
from bench.world import World, WorldFactory
from currents.file import FileCurrents, load_model
from currents.ocean_files import IndexMap, ModelData, source_spacing_m
from worlds._terrain_gen import ENDPOINTS, GEO_POINT
from worlds.grid import build_endpoints_world

CURRENT_POLICY_PARAMS = ("depth_policy", "surface_layer_m", "time_policy", "time_period_s")

if TYPE_CHECKING:
    from bench.vehicle import Vehicle


def inscribed_frame(data: ModelData) -> tuple[GeoFrame, float, float]:
    """A frame whose origin is the south-west corner of the largest axis-aligned rectangle inside
    the projected model grid, and that rectangle's width and height."""
    try:  # the reader checked the file's own longitudes, then made them continuous (may pass -180)
        frame = frame_for(data.lon, data.lat)
    except ValueError as exc:
        raise WorldError(f"{data.source}: {exc}") from None
    sx, sy = frame.to_world(data.lon, data.lat)
    x0, x1 = float(sx[:, 0].max()), float(sx[:, -1].min())
    y0, y1 = float(sy[0, :].max()), float(sy[-1, :].min())
    if not (x1 > x0 and y1 > y0):
        raise WorldError(f"{data.source}: the model grid has no interior after projection")
    shifted = GeoFrame(frame.lon0, frame.lat0, frame.x_offset + x0, frame.y_offset + y0, frame.lon_west)
    return shifted, x1 - x0, y1 - y0


class OceanModelWorld(WorldFactory):
    """Seabed, land and currents of a ROMS/CROCO model file (`path`, optional `grid` file).

    Parameters
    ----------
    path : ROMS/CROCO history (or averages) file with h, mask_rho, lon_rho, lat_rho, u, v.
    grid : the model's grid file, when h / mask_rho / lon_rho are not in `path`.
    land_height_m : elevation given to land cells (m above sea level).
    max_cells : at most this many height-grid cells along a side.
    floor_margin : metres between the bottom of the bounds and the deepest seabed.
    time_origin_s, steady, depth_policy, surface_layer_m, time_policy, time_period_s : passed
        to the `file` currents (the model time of a trial's t = 0; freeze the field at that
        time; what the currents do beyond the file's levels and records).
    start, goal : world "x,y,z" in metres; start_geo, goal_geo : "lon,lat,depth_m" (metres below
        sea level). lattice_spacing : "l1,l2,l3" (default: 20 planes between the endpoints).
    """

    param_constraints: ClassVar[dict[str, Constraint]] = {
        "path": Text(),
        "grid": Text(),
        "land_height_m": Interval(1.0, 10_000.0),
        "max_cells": Interval(2, 2000, integer=True),
        "floor_margin": Interval(0.0, 1e5),
        "time_origin_s": Interval(-1e12, 1e12),
        "steady": Choice((True, False)),
        **{k: FileCurrents.param_constraints[k] for k in CURRENT_POLICY_PARAMS},
        **ENDPOINTS,
        "start_geo": GEO_POINT,
        "goal_geo": GEO_POINT,
    }

    def __init__(
        self,
        path: str | None = None,
        grid: str | None = None,
        land_height_m: float = 100.0,
        max_cells: int = 400,
        floor_margin: float = 0.0,
        time_origin_s: float | None = None,
        steady: bool = False,
        depth_policy: str = "hold",
        surface_layer_m: float | None = None,
        time_policy: str = "hold",
        time_period_s: float | None = None,
        start: Any = None,
        goal: Any = None,
        start_geo: Any = None,
        goal_geo: Any = None,
        lattice_spacing: Any = None,
    ):
        self.path = path
        self.grid = grid
        self.land_height_m = land_height_m
        self.max_cells = max_cells
        self.floor_margin = floor_margin
        self.time_origin_s = time_origin_s
        self.steady = steady
        self.depth_policy = depth_policy
        self.surface_layer_m = surface_layer_m
        self.time_policy = time_policy
        self.time_period_s = time_period_s
        self.start = start
        self.goal = goal
        self.start_geo = start_geo
        self.goal_geo = goal_geo
        self.lattice_spacing = lattice_spacing

    def currents_factory(self) -> FileCurrents:
        return FileCurrents(
            path=self.path,
            grid=self.grid,
            time_origin_s=self.time_origin_s,
            steady=self.steady,
            max_cells=self.max_cells,
            **{k: getattr(self, k) for k in CURRENT_POLICY_PARAMS},
        )

    def build(self, vehicle: Vehicle | None = None) -> World:
        """The world; default endpoints have room for `vehicle` (None: a 100 m sphere)."""
        self.validate_params()
        self.currents_factory().validate_params()  # the policies' combinations, before the file
        if self.path is None:
            raise WorldError("world 'ocean_model' needs path=<ROMS/CROCO netCDF file>")
        try:
            data = load_model(self.path, self.grid)
        except CurrentsError as exc:
            raise WorldError(str(exc)) from None
        if data.kind != "roms" or data.depth is None:
            raise WorldError(
                f"world 'ocean_model' needs a ROMS/CROCO file with h and mask_rho; "
                f"{data.source} is a {data.kind} product (use world 'grid' for its bathymetry "
                "and currents 'file' for its currents)"
            )
        frame, width, height = inscribed_frame(data)
        step = max(source_spacing_m(data.lon, data.lat, frame), max(width, height) / self.max_cells)
        x = np.linspace(0.0, width, max(2, int(np.ceil(width / step)) + 1))
        y = np.linspace(0.0, height, max(2, int(np.ceil(height / step)) + 1))
        index = IndexMap(frame.lon_near(data.lon), data.lat, frame, x, y)  # no jump at 180
        water = index.nearest(data.water) & ~index.outside
        if not water.any():
            raise WorldError(f"{data.source}: the model has no water")
        depth = index.bilinear(np.where(data.water, data.depth, np.nan))
        depth = np.where(np.isfinite(depth), depth, index.nearest(data.depth))
        deepest = float(depth[water].max())
        elevation = np.where(water, -depth, float(self.land_height_m))
        surface = deepest + float(self.floor_margin)
        hf = Heightfield(x, y, elevation + surface)
        info = {
            "source": Path(str(self.path)).name,
            "model": f"ROMS/CROCO, Vtransform {data.vtransform}, {data.levels}, "
            f"{data.time_span()}",
        }
        world = build_endpoints_world(
            "ocean_model", hf, surface, frame, self, info, f"ROMS/CROCO model {info['source']}",
            vehicle,
        )
        world.currents = self.currents_factory()
        return world


@hookimpl
def bench_register_worlds() -> list[WorldSpec]:
    return [
        WorldSpec(
            id="ocean_model",
            entry_point="worlds.ocean_model:OceanModelWorld",
            description="seabed, land and currents of one ROMS/CROCO model file (path=...)",
        )
    ]
