"""The `file` currents: real ocean model output (ROMS/CROCO or CF products), in the world frame.

`FileCurrents(path=...).build(world)` reads the file with xarray (`currents.ocean_files`),
projects its cell centres into the world's frame (the world's own `geo` frame, or one anchored
with `anchor=lon,lat` at the world's centre for worlds without one), resamples east/north
velocities and level depths onto a regular world grid, turns east/north into world x/y
components (meridian convergence) and returns a `GriddedField`. Built fields are cached per
process (file, modification time, parameters, world), so forked trials reuse the parent's.

What the field does beyond the file's levels and records is a parameter (`depth_policy`,
`time_policy`), recorded in the field's `info["policies"]`; the files read are
`info["inputs"]` and the extrapolations a campaign meets `info["warnings"]` (added by
`GriddedField.extrapolations`, which the harness calls with the experiment's vehicle).
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from bench.currents import (
    DEPTH_POLICIES,
    TIME_POLICIES,
    CurrentFactory,
    CurrentField,
    GriddedField,
)
from bench.errors import CurrentsError, ParameterError
from bench.geo import GeoFrame
from bench.params import Choice, Constraint, Interval, Text, Vector
from bench.world import World
from currents.ocean_files import (
    IndexMap,
    ModelData,
    describe_time,
    read_model,
    source_spacing_m,
    world_components,
)

_FIELDS: OrderedDict[tuple, GriddedField] = OrderedDict()
_DATA: OrderedDict[tuple, ModelData] = OrderedDict()
_CACHE_SIZE = 4


def _stamp(path: str | None) -> tuple:
    if path is None:
        return (None,)
    file = Path(path).expanduser().resolve()
    try:
        st = file.stat()
    except OSError:
        return (str(file),)
    return (str(file), st.st_mtime_ns, st.st_size)


def load_model(path: str, grid: str | None = None) -> ModelData:
    """`read_model`, cached on the files' names, sizes and modification times."""
    key = (_stamp(path), _stamp(grid))
    if key not in _DATA:
        _DATA[key] = read_model(path, grid)
        while len(_DATA) > _CACHE_SIZE:
            _DATA.popitem(last=False)
    return _DATA[key]


def parse_lonlat(value: Any, label: str) -> tuple[float, float]:
    text = value if isinstance(value, str) else ",".join(str(v) for v in value)
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        lon, lat = (float(p) for p in parts)
    except ValueError:
        raise CurrentsError(f"{label} must be lon,lat in degrees, got {value!r}") from None
    if not (np.isfinite(lon) and np.isfinite(lat) and -180 <= lon <= 360 and -90 <= lat <= 90):
        raise CurrentsError(f"{label} must be lon,lat in degrees, got {value!r}")
    return lon, lat


def world_frame(world: World, anchor: Any) -> GeoFrame:
    """The world's own projection, or one centred at `anchor` (lon,lat) on the world's centre."""
    if anchor is None:
        if world.geo is None:
            raise CurrentsError(
                f"world {world.name!r} has no geographic frame: give the current file an "
                "anchor=lon,lat (the position of the world's centre)"
            )
        return world.geo
    lon, lat = parse_lonlat(anchor, "anchor")
    centre = (world.bounds[0, :2] + world.bounds[1, :2]) / 2.0
    return GeoFrame(lon, lat, -float(centre[0]), -float(centre[1]))


def _policies(factory: FileCurrents, data: ModelData, world: World) -> dict[str, Any]:
    """The extrapolation choices, resolved and checked against the file."""
    period = factory.time_period_s
    if factory.time_policy == "periodic" and period is None and len(data.times) > 1:
        span = float(data.times[-1] - data.times[0])
        period = span * len(data.times) / (len(data.times) - 1)  # one mean step after the last
    if period is not None and len(data.times) > 1 and period < float(data.times[-1] - data.times[0]):
        raise CurrentsError(
            f"time_period_s = {period:g} s is shorter than the records of {data.source} "
            f"({data.time_span()})"
        )
    layer = factory.surface_layer_m
    if factory.depth_policy == "surface_layer":
        bottom = data.elev[0] if data.elev.ndim == 1 else data.elev[:, 0][:, data.water]
        deepest = float(-np.min(bottom))  # the bottom of the file's coverage, anywhere
        if layer < deepest - 1e-6:
            raise CurrentsError(
                f"surface_layer_m = {layer:g} m is above the deepest level of {data.source} "
                f"({deepest:,.4g} m): the file has data below it (use depth_policy = hold or "
                "refuse, or a deeper surface_layer_m)"
            )
    return {
        "depth_policy": factory.depth_policy,
        "surface_layer_m": None if layer is None else float(layer),
        "time_policy": factory.time_policy,
        "time_period_s": None if period is None else float(period),
        "steady": bool(factory.steady),
    }


def resample(
    data: ModelData,
    world: World,
    frame: GeoFrame,
    factory: FileCurrents,
    key: str,
) -> GriddedField:
    """The model's currents on a regular world grid over the world's bounds."""
    policies = _policies(factory, data, world)
    (x0, y0), (x1, y1) = world.bounds[0, :2], world.bounds[1, :2]
    step = factory.resolution_m or source_spacing_m(data.lon, data.lat, frame)
    step = max(float(step), max(x1 - x0, y1 - y0) / int(factory.max_cells))
    x = np.linspace(x0, x1, max(2, int(np.ceil((x1 - x0) / step)) + 1))
    y = np.linspace(y0, y1, max(2, int(np.ceil((y1 - y0) / step)) + 1))
    index = IndexMap(data.lon, data.lat, frame, x, y)
    if index.outside.all():
        raise CurrentsError(
            f"the current file {data.source} ({data.extent}) does not overlap world "
            f"{world.name!r}"
        )
    water = index.nearest(data.water) & ~index.outside
    if not water.any():
        raise CurrentsError(
            f"the current file {data.source} has only land where it overlaps world {world.name!r}"
        )
    ux, uy = world_components(data, index, frame, x, y)
    if data.elev.ndim == 1:
        zlev = data.elev + world.surface_z
    else:
        zlev = index.bilinear(data.elev) + world.surface_z
    origin = float(data.times[0]) if factory.time_origin_s is None else float(factory.time_origin_s)
    times = data.times - origin
    uvw = np.stack([ux, uy, np.zeros_like(ux)], axis=-1)
    notes = []
    if factory.steady and len(times) > 1:  # the field frozen at the origin time
        if not times[0] <= 0.0 <= times[-1]:
            where = describe_time(origin, data.epoch)
            if factory.time_policy == "refuse":
                raise CurrentsError(
                    f"currents from {data.source}: time_origin_s ({where}) is outside its records "
                    f"({data.time_span()}) and time_policy is 'refuse'"
                )
            notes.append(f"currents from {data.source} ({data.time_span()}): steady at "
                         f"time_origin_s ({where}), outside the records: the nearest record is held")
        k = int(np.clip(np.searchsorted(times, 0.0, side="right") - 1, 0, len(times) - 2))
        a = float(np.clip((0.0 - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
        uvw = ((1 - a) * uvw[k] + a * uvw[k + 1])[None]
        if zlev.ndim == 4:
            zlev = ((1 - a) * zlev[k] + a * zlev[k + 1])[None]
        times = np.zeros(1)
    info = {
        "source": data.source,
        "format": data.kind,
        "layout": data.layout,
        "levels": data.levels,
        "model_extent": data.extent,
        "records": int(len(data.times)),
        "record_times_s": [float(t) for t in times[:4]],
        "time_span": data.time_span(),
        "time_epoch": None if data.epoch is None else data.epoch.isoformat(),
        "time_origin_s": origin,
        "world_coverage": float(1.0 - index.outside.mean()),
        "policies": policies,
        "warnings": notes,
        "inputs": list(data.inputs),
    }
    if data.vtransform is not None:
        info["vtransform"] = data.vtransform
    layer = policies["surface_layer_m"]
    return GriddedField(
        x, y, times, zlev, uvw, water, key=key, name="file", info=info,
        depth_policy=policies["depth_policy"],
        still_below_z=None if layer is None else float(world.surface_z) - layer,
        time_policy=policies["time_policy"],
        period_s=policies["time_period_s"],
        frozen=bool(factory.steady),
    )


class FileCurrents(CurrentFactory):
    """Currents from ocean model output: ROMS/CROCO history files or CF gridded products.

    Parameters
    ----------
    path : the netCDF file (netCDF-3 or netCDF-4/HDF5).
    grid : a separate ROMS grid file holding h, mask_rho, lon_rho, ... (optional).
    anchor : "lon,lat" of the world's centre, for worlds without a geographic frame.
    time_origin_s : the time on the file's time axis (seconds) that a trial's t = 0 is;
        None: the first record.
    steady : freeze the field at the origin time (one snapshot) instead of following the records.
    resolution_m : spacing of the world grid the field is resampled to (None: the model's own).
    max_cells : at most this many grid cells along a side.
    depth_policy : beyond the file's levels (below the deepest, above the top): "hold" the
        nearest level's current, "refuse" (no data there: NaN), or "surface_layer": hold down to
        `surface_layer_m` and still water below it.
    surface_layer_m : the depth (m) of the surface layer (depth_policy "surface_layer" only).
    time_policy : before the first and after the last record: "hold" them, "refuse" (no data:
        NaN; a start outside the records is an error), or "periodic": the records repeat.
    time_period_s : the cycle of periodic records (None: their span plus one mean step).
    """

    param_constraints: ClassVar[dict[str, Constraint]] = {
        "time_origin_s": Interval(-1e12, 1e12),
        "steady": Choice((True, False)),
        "resolution_m": Interval(1.0, 1e7),
        "path": Text(),
        "grid": Text(),
        "anchor": Vector(2, -360.0, 360.0, form="lon,lat in degrees"),
        "max_cells": Interval(2, 2000, integer=True),
        "depth_policy": Choice(DEPTH_POLICIES),
        "surface_layer_m": Interval(0.0, 11_000.0, closed="right"),
        "time_policy": Choice(TIME_POLICIES),
        "time_period_s": Interval(0.0, 1e12, closed="right"),
    }

    def __init__(
        self,
        path: str | None = None,
        grid: str | None = None,
        anchor: Any = None,
        time_origin_s: float | None = None,
        steady: bool = False,
        resolution_m: float | None = None,
        max_cells: int = 400,
        depth_policy: str = "hold",
        surface_layer_m: float | None = None,
        time_policy: str = "hold",
        time_period_s: float | None = None,
    ):
        self.path = path
        self.grid = grid
        self.anchor = anchor
        self.time_origin_s = time_origin_s
        self.steady = steady
        self.resolution_m = resolution_m
        self.max_cells = max_cells
        self.depth_policy = depth_policy
        self.surface_layer_m = surface_layer_m
        self.time_policy = time_policy
        self.time_period_s = time_period_s

    def validate_params(self) -> None:
        super().validate_params()
        if (self.depth_policy == "surface_layer") != (self.surface_layer_m is not None):
            raise ParameterError(
                "depth_policy 'surface_layer' needs surface_layer_m=<depth in m>, and "
                "surface_layer_m goes with depth_policy 'surface_layer' only"
            )
        if self.time_period_s is not None and self.time_policy != "periodic":
            raise ParameterError("time_period_s goes with time_policy 'periodic' only")

    def build(self, world: World) -> CurrentField:
        self.validate_params()
        if self.path is None:
            raise CurrentsError("currents 'file' need path=<ocean model netCDF file>")
        frame = world_frame(world, self.anchor)
        key = (
            _stamp(self.path),
            _stamp(self.grid),
            self.params_json(),
            world.name,
            tuple(np.round(world.bounds, 3).ravel()),
            frame.lon0,
            frame.lat0,
            frame.x_offset,
            frame.y_offset,
        )
        if key not in _FIELDS:
            data = load_model(self.path, self.grid)
            stamp = _stamp(self.path)[1:] or ("",)
            _FIELDS[key] = resample(data, world, frame, self, f"{self.field_key(world)}#{stamp[0]}")
            while len(_FIELDS) > _CACHE_SIZE:
                _FIELDS.popitem(last=False)
        return _FIELDS[key]
