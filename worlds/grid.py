"""Real bathymetry from a grid file: netCDF-3, netCDF-4 (HDF5), ESRI ASCII grid or .npy.

Frame: x east, y north, metres, origin at the south-west corner of the grid; world
z = elevation - min(elevation) + floor_margin, so the deepest point is at z = floor_margin. The top
of the bounds is the sea surface (elevation 0) when the grid has any point below sea level, else
the highest point plus a tenth of the relief (and at least 100 m). Seabed at or above the surface
is land. netCDF is read with xarray (CF `units`, `positive`, `scale_factor`/`add_offset`/
`_FillValue` honoured). Geographic grids (degrees) are projected with pyproj (azimuthal
equidistant about the grid centre, `bench.geo`) and resampled onto a regular world grid; their
longitudes may be -180..180 or 0..360 and cross the antimeridian or the prime meridian (the axis
is unwrapped, never compared as absolute values), and grids one such projection cannot serve
(a pole, 180 degrees of longitude or more, a scale error over `scale_error_limit_pct`) are
refused.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from scipy.ndimage import distance_transform_edt

from bench.errors import WorldError
from bench.geo import (
    MAX_SCALE_ERROR_PCT,
    WARN_SCALE_ERROR_PCT,
    GeoFrame,
    check_lonlat,
    convention_west,
    frame_for,
    lon_near,
    unwrap_longitudes,
)
from bench.hookspecs import hookimpl
from bench.input_files import readable_file
from bench.params import Choice, Constraint, Interval, Text
from bench.registry import WorldSpec
from bench.terrain import Heightfield
from bench.world import ClearProblemWarning, World, WorldFactory, parse_point
from worlds._terrain_gen import (
    ENDPOINTS,
    GEO_POINT,
    Room,
    assemble,
    geo_endpoint,
    parse_spacing,
    problem_spacing,
    straight_line_clear,
)

if TYPE_CHECKING:
    from bench.vehicle import Vehicle

X_NAMES = ("x", "lon", "longitude", "easting")
Y_NAMES = ("y", "lat", "latitude", "northing")
Z_NAMES = ("z", "elevation", "elev", "topo", "height", "depth", "bathymetry", "band1")
GEO_NAMES = ("lon", "lat", "longitude", "latitude")
LENGTH_UNITS = {
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
    "km": 1000.0, "kilometer": 1000.0, "kilometers": 1000.0, "kilometre": 1000.0,
    "kilometres": 1000.0, "cm": 0.01, "ft": 0.3048, "feet": 0.3048, "foot": 0.3048,
    "fathom": 1.8288, "fathoms": 1.8288,
}


@dataclass
class RawGrid:
    """Values as read: `z[j, i]` at `x[i]`, `y[j]` (both increasing), NaN where missing."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    geographic: bool | None  # None: the file does not say
    positive_down: bool | None = None  # the file says its values are depths (None: silent)


# -- readers ----------------------------------------------------------------------------------------
def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.dtype.kind in "SO" and value.size == 1:
        return _text(value.reshape(-1)[0])
    return str(value)


def _pick(names: list[str], wanted: tuple[str, ...]) -> str | None:
    lower = {n.lower(): n for n in names}
    return next((lower[w] for w in wanted if w in lower), None)


def length_factor(attrs: dict[str, Any], label: str) -> float:
    """Metres per unit of a length variable (CF `units`); 1 when it has none."""
    units = _text(attrs.get("units", "")).strip()
    key = units.lower()
    if not key:
        return 1.0
    if key in LENGTH_UNITS:
        return LENGTH_UNITS[key]
    raise ValueError(f"{label} has units {units!r}; use metres, kilometres or degrees")


def _positive_down(attrs: dict[str, Any]) -> bool | None:
    """CF: `positive = "down"` (or a depth standard_name) means values are depths."""
    positive = _text(attrs.get("positive", "")).strip().lower()
    if positive in ("down", "up"):
        return positive == "down"
    standard = _text(attrs.get("standard_name", "")).lower()
    if "depth" in standard:
        return True
    if "height" in standard or "altitude" in standard or "elevation" in standard:
        return False
    return None


def read_netcdf(path: Path, z_name: str | None, engine: str) -> RawGrid:
    """netCDF-3 (xarray's scipy engine) or netCDF-4 (h5netcdf): CF packing, units, `positive`."""
    import xarray as xr

    extra = {"mmap": False} if engine == "scipy" else {}  # data copied, the file closes cleanly
    with xr.open_dataset(
        path, engine=engine, decode_times=False, mask_and_scale=True, **extra
    ) as ds:
        names = [str(n) for n in ds.variables]
        if not names:
            raise ValueError("the netCDF file has no variables (an empty file)")
        from currents.ocean_files import is_roms

        if is_roms(ds) and z_name is None:
            raise ValueError("this is ROMS/CROCO model output, not a bathymetry grid: use "
                             "--world ocean_model --world-param path=... (its seabed, coast and currents)")
        one_d = [n for n in names if ds[n].ndim == 1]
        xn = _pick(one_d, X_NAMES)
        yn = _pick(one_d, Y_NAMES)
        if xn is None or yn is None:
            found = ", ".join(names[:12]) + (f" and {len(names) - 12} more" if len(names) > 12 else "")
            raise ValueError(f"no x/lon and y/lat coordinate variables (found: {found})")
        two_d = [n for n in names if ds[n].ndim == 2]
        zn = z_name if z_name is not None else _pick(two_d, Z_NAMES)
        if zn is None and len(two_d) == 1:
            zn = two_d[0]
        if zn is None or zn not in ds.variables:
            raise ValueError(f"no 2-D elevation variable (looked for {z_name or 'z'}; 2-D: {two_d})")
        zvar, xvar, yvar = ds[zn], ds[xn], ds[yn]
        if zvar.ndim != 2:
            raise ValueError(f"variable {zn!r} has {zvar.ndim} dimensions, expected 2 (y, x)")
        z = np.asarray(zvar.values, dtype=float)
        if tuple(zvar.dims) == (xvar.dims[0], yvar.dims[0]):
            z = z.T
        x = np.asarray(xvar.values, dtype=float)
        y = np.asarray(yvar.values, dtype=float)
        if z.shape != (len(y), len(x)):
            raise ValueError(
                f"{zn!r} has shape {z.shape} but the coordinates give ({len(y)}, {len(x)})"
            )
        units = [_text(v.attrs.get("units", "")).strip().lower() for v in (xvar, yvar)]
        geographic: bool | None = None
        if any("degree" in u for u in units) or xn.lower() in GEO_NAMES or yn.lower() in GEO_NAMES:
            geographic = True
        elif all(u in LENGTH_UNITS for u in units):
            geographic = False
            x = x * length_factor(xvar.attrs, xn)
            y = y * length_factor(yvar.attrs, yn)
        z = z * length_factor(zvar.attrs, zn)
        return RawGrid(x, y, z, geographic, _positive_down(zvar.attrs))


def read_ascii(path: Path) -> RawGrid:
    """ESRI ASCII grid: a key-value header, then rows from north to south."""
    lines = path.read_text(encoding="ascii", errors="strict").splitlines()
    header: dict[str, str] = {}
    n_header = 0
    for line in lines:
        parts = line.split()
        if len(parts) != 2 or not parts[0][0].isalpha():
            break
        header[parts[0].lower()] = parts[1]
        n_header += 1
    for key in ("ncols", "nrows", "cellsize"):
        if key not in header:
            raise ValueError(f"ASCII grid header has no {key!r}")
    ncols, nrows, cell = int(header["ncols"]), int(header["nrows"]), float(header["cellsize"])
    if ncols < 2 or nrows < 2 or not cell > 0:
        raise ValueError(f"ASCII grid header gives {ncols} x {nrows} cells of size {cell}")
    values = np.array(" ".join(lines[n_header:]).split(), dtype=float)
    if values.size != ncols * nrows:
        raise ValueError(f"ASCII grid has {values.size} values, the header says {nrows} x {ncols}")
    z = np.flipud(values.reshape(nrows, ncols))
    nodata = header.get("nodata_value")
    if nodata is not None:
        z[z == float(nodata)] = np.nan
    if "xllcenter" in header:
        x0, y0 = float(header["xllcenter"]), float(header["yllcenter"])
    else:
        x0 = float(header["xllcorner"]) + cell / 2.0
        y0 = float(header["yllcorner"]) + cell / 2.0
    return RawGrid(x0 + cell * np.arange(ncols), y0 + cell * np.arange(nrows), z, None)


def read_npy(path: Path, cell_size: float | None) -> RawGrid:
    """A 2-D array of elevations; row 0 is the southern edge (like `Heightfield.z[j, i]`)."""
    if cell_size is None or not cell_size > 0:
        raise ValueError("a .npy grid has no coordinates: pass cell_size=<metres>")
    z = np.load(path, allow_pickle=False)
    if z.ndim != 2 or z.dtype.kind not in "iuf":
        raise ValueError(f"expected a 2-D numeric array, got shape {z.shape} of {z.dtype}")
    ny, nx = z.shape
    return RawGrid(cell_size * np.arange(nx), cell_size * np.arange(ny), z.astype(float), False)


def read_grid(path: Path, cell_size: float | None = None, z_name: str | None = None) -> RawGrid:
    """Dispatch on the file's magic bytes (netCDF, HDF5) or its suffix (.npy, .asc). Axes are as
    the file writes them (`sorted_axes` orders them, after longitudes are unwrapped)."""
    with open(path, "rb") as f:
        magic = f.read(8)
    if not magic:
        raise ValueError("the file is empty (0 bytes)")
    if magic[:3] == b"CDF":
        raw = read_netcdf(path, z_name, "scipy")
    elif magic == b"\x89HDF\r\n\x1a\n":
        raw = read_netcdf(path, z_name, "h5netcdf")
    elif magic[:6] == b"\x93NUMPY":
        raw = read_npy(path, cell_size)
    elif path.suffix.lower() in (".asc", ".txt", ".grd") or magic[:5].lower() == b"ncols":
        raw = read_ascii(path)
    else:
        raise ValueError("unknown format (expected netCDF-3/4, ESRI ASCII .asc or .npy)")
    if len(raw.x) < 2 or len(raw.y) < 2:
        raise ValueError(f"grid is {len(raw.y)} x {len(raw.x)}; at least 2 x 2 points are needed")
    if not (np.all(np.isfinite(raw.x)) and np.all(np.isfinite(raw.y))):
        raise ValueError("grid coordinates contain missing (NaN) or infinite values")
    return raw


def sorted_axes(raw: RawGrid, names: tuple[str, str] = ("x", "y")) -> RawGrid:
    """Flip decreasing axes (north-up files); reject duplicate or unordered coordinates."""
    x, y, z = raw.x, raw.y, raw.z
    if x[-1] < x[0]:
        x, z = x[::-1], z[:, ::-1]
    if y[-1] < y[0]:
        y, z = y[::-1], z[::-1]
    for name, axis in zip(names, (x, y), strict=True):
        steps = np.diff(axis)
        if not np.all(steps > 0):
            at = int(np.argmax(steps <= 0))
            raise ValueError(
                f"the {name} coordinates are not strictly monotonic ({axis[at]:g} then "
                f"{axis[at + 1]:g} after ordering)"
            )
    return RawGrid(x, y, z, raw.geographic, raw.positive_down)


# -- conversion to the world frame ------------------------------------------------------------------
def looks_geographic(x: np.ndarray, y: np.ndarray) -> bool:
    """Degrees, by range: inside [-180, 360] x [-90, 90] with cells under a degree (longitude
    steps measured on the unwrapped axis, so a grid across the antimeridian still counts)."""
    in_range = x.min() >= -180 and x.max() <= 360 and y.min() >= -90 and y.max() <= 90
    steps_x, steps_y = np.abs(np.diff(unwrap_longitudes(x))), np.abs(np.diff(y))
    return bool(in_range and steps_x.max() < 1.0 and steps_y.max() < 1.0)


def geographic_axes(raw: RawGrid) -> tuple[RawGrid, float]:
    """Longitudes and latitudes checked as written, the longitude axis unwrapped (a grid across
    the antimeridian or the prime meridian in either convention), both sorted; and the file's
    longitude convention (`bench.geo.convention_west`)."""
    check_lonlat(raw.x, raw.y)
    west = convention_west(raw.x)
    unwrapped = RawGrid(unwrap_longitudes(raw.x), raw.y, raw.z, raw.geographic, raw.positive_down)
    return sorted_axes(unwrapped, ("longitude", "latitude")), west


def project_grid(
    lon: np.ndarray,
    lat: np.ndarray,
    values: np.ndarray,
    lon_west: float | None = None,
    max_scale_error_pct: float = MAX_SCALE_ERROR_PCT,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, GeoFrame]:
    """A regular world x/y grid over the projected lon/lat grid, with the values resampled.

    `lon` is increasing and unwrapped (it may run past 180 or below -180). The projection is
    azimuthal equidistant about the grid centre (`bench.geo`). A regular lon/lat grid becomes
    curved in metres, so the world covers the largest axis-aligned rectangle inside it, sampled
    with as many points as the source; each world point is mapped back to lon/lat, taken within
    180 degrees of the grid's centre (never compared as absolute longitudes), and the values are
    interpolated bilinearly there.
    """
    glon, glat = np.meshgrid(lon, lat)
    frame = frame_for(glon, glat, max_scale_error_pct, lon_west)
    sx, sy = frame.to_world(glon, glat)
    x0, x1 = float(sx[:, 0].max()), float(sx[:, -1].min())
    y0, y1 = float(sy[0, :].max()), float(sy[-1, :].min())
    if not (x1 > x0 and y1 > y0):
        raise ValueError("the projected grid has no interior")
    frame = GeoFrame(frame.lon0, frame.lat0, frame.x_offset + x0, frame.y_offset + y0, frame.lon_west)
    x = np.linspace(0.0, x1 - x0, len(lon))
    y = np.linspace(0.0, y1 - y0, len(lat))
    tx, ty = np.meshgrid(x, y)
    tlon, tlat = frame.to_lonlat(tx, ty)
    tlon = lon_near(tlon, float(lon[0] + lon[-1]) / 2.0)
    slack_lon, slack_lat = 0.01 * float(np.diff(lon).min()), 0.01 * float(np.diff(lat).min())
    if (tlon.min() < lon[0] - slack_lon or tlon.max() > lon[-1] + slack_lon
            or tlat.min() < lat[0] - slack_lat or tlat.max() > lat[-1] + slack_lat):
        raise ValueError(
            "the projected grid is too curved for a rectangular world (meridians converge "
            "towards the pole): crop it, or give a projected grid (x/y in metres)"
        )
    fi = np.interp(tlon, lon, np.arange(len(lon), dtype=float))
    fj = np.interp(tlat, lat, np.arange(len(lat), dtype=float))
    i0 = np.clip(np.floor(fi).astype(int), 0, len(lon) - 2)
    j0 = np.clip(np.floor(fj).astype(int), 0, len(lat) - 2)
    a, b = fi - i0, fj - j0
    z = (
        values[j0, i0] * (1 - a) * (1 - b)
        + values[j0, i0 + 1] * a * (1 - b)
        + values[j0 + 1, i0] * (1 - a) * b
        + values[j0 + 1, i0 + 1] * a * b
    )
    return x, y, z, frame


def fill_nearest(z: np.ndarray) -> np.ndarray:
    missing = ~np.isfinite(z)
    _, (jj, ii) = distance_transform_edt(missing, return_indices=True)
    return z[jj, ii]


class GridWorld(WorldFactory):
    """A seabed from a bathymetry grid file (`path`); see the module docstring for the frame.

    `positive="down"` reads the values as depths (None: as the file says, else elevations).
    `surface` (an elevation in the file's frame) overrides the top of the bounds. Grids with more
    than `max_cells` cells along a side are resampled by linear interpolation on the mesh
    triangles (peaks narrower than a new cell can be lowered). Missing values are an error unless
    `fill_nodata` (nearest valid value). Endpoints are world `start=x,y,z` or, on geographic
    grids, `start_geo=lon,lat,depth_m` (metres below sea level); likewise the goal. A geographic
    grid whose projection's scale error would exceed `scale_error_limit_pct` (percent) is refused.
    """

    param_constraints: ClassVar[dict[str, Constraint]] = {
        "path": Text(),
        "cell_size": Interval(0.0, 1e6, closed="right"),
        "variable": Text(100),
        "max_cells": Interval(2, 5000, integer=True),
        "positive": Choice((None, "up", "down")),
        "geographic": Choice((None, True, False)),
        "fill_nodata": Choice((True, False)),
        "surface": Interval(-1e5, 1e5),  # an elevation in the file's frame (metres)
        "floor_margin": Interval(0.0, 1e5),
        "scale_error_limit_pct": Interval(0.0, 20.0, closed="right"),
        **ENDPOINTS,
        "start_geo": GEO_POINT,
        "goal_geo": GEO_POINT,
    }

    def __init__(
        self,
        path: str | None = None,
        cell_size: float | None = None,
        variable: str | None = None,
        geographic: bool | None = None,
        positive: str | None = None,
        fill_nodata: bool = False,
        max_cells: int = 400,
        surface: float | None = None,
        floor_margin: float = 0.0,
        scale_error_limit_pct: float = MAX_SCALE_ERROR_PCT,
        start: Any = None,
        goal: Any = None,
        start_geo: Any = None,
        goal_geo: Any = None,
        lattice_spacing: Any = None,
    ):
        self.path = path
        self.cell_size = cell_size
        self.variable = variable
        self.geographic = geographic
        self.positive = positive
        self.fill_nodata = fill_nodata
        self.max_cells = max_cells
        self.surface = surface
        self.floor_margin = floor_margin
        self.scale_error_limit_pct = scale_error_limit_pct
        self.start = start
        self.goal = goal
        self.start_geo = start_geo
        self.goal_geo = goal_geo
        self.lattice_spacing = lattice_spacing

    def read(self) -> RawGrid:
        if self.path is None:
            raise WorldError("world 'grid' needs path=<bathymetry file (.nc, .asc or .npy)>")
        path = readable_file(self.path, "bathymetry grid", WorldError)
        try:
            raw = read_grid(path, self.cell_size, self.variable)
        except WorldError:
            raise
        except Exception as exc:  # corrupt files fail in many ways inside the readers
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise WorldError(f"cannot read bathymetry grid {path}: {reason}") from None
        missing = int((~np.isfinite(raw.z)).sum())
        if missing == raw.z.size:
            raise WorldError(f"bathymetry grid {path} has no valid values")
        if missing and not self.fill_nodata:
            raise WorldError(
                f"bathymetry grid {path} has {missing} missing values; pass fill_nodata=true "
                "to fill them from the nearest valid cell"
            )
        if missing:
            raw.z = fill_nearest(raw.z)
        return raw

    def heightfield(self) -> tuple[Heightfield, float, GeoFrame | None]:
        """The seabed in the world frame, the z of the top of the bounds, and the projection."""
        raw = self.read()
        down = self.positive == "down" if self.positive is not None else bool(raw.positive_down)
        geographic = self.geographic
        if geographic is None:
            geographic = (
                raw.geographic if raw.geographic is not None else looks_geographic(raw.x, raw.y)
            )
        frame = None
        try:
            if geographic:
                raw, west = geographic_axes(raw)
                x, y, elevation, frame = project_grid(
                    raw.x, raw.y, -raw.z if down else raw.z, west, float(self.scale_error_limit_pct)
                )
            else:
                raw = sorted_axes(raw)
                x, y, elevation = raw.x - raw.x[0], raw.y - raw.y[0], -raw.z if down else raw.z
        except ValueError as exc:
            raise WorldError(f"bathymetry grid {self.path}: {exc}") from None
        lowest, highest = float(elevation.min()), float(elevation.max())
        if self.surface is not None:
            surface = float(self.surface)
        elif lowest < 0.0:
            surface = 0.0
        else:
            surface = highest + max(100.0, 0.1 * (highest - lowest))
        if surface <= lowest:
            raise WorldError(f"surface {surface:g} m is not above the deepest point {lowest:g} m")
        shift = float(self.floor_margin) - lowest
        hf = Heightfield(x - x[0], y - y[0], elevation + shift)
        if max(len(x), len(y)) - 1 > int(self.max_cells):
            hf = hf.resampled(max(hf.x[-1], hf.y[-1]) / int(self.max_cells))
        return hf, surface + shift, frame

    def build(self, vehicle: Vehicle | None = None) -> World:
        """The world; default endpoints have room for `vehicle` (None: a 100 m sphere)."""
        self.validate_params()
        hf, top, frame = self.heightfield()
        info: dict[str, Any] = {"source": Path(str(self.path)).name}
        return build_endpoints_world(
            "grid", hf, top, frame, self, info, f"bathymetry from {info['source']}", vehicle,
            suite_hint=f"--worlds grid:{self.path}",
        )


def build_endpoints_world(
    name: str,
    hf: Heightfield,
    top: float,
    frame: GeoFrame | None,
    factory: WorldFactory,
    info: dict[str, Any],
    description: str,
    vehicle: Vehicle | None = None,
    suite_hint: str = "",
) -> World:
    """Endpoints (world or geographic), the lattice spacing that follows them, then the world.

    Shared by the `grid` and `ocean_model` worlds; `factory` has start, goal, start_geo,
    goal_geo and lattice_spacing parameters. Default endpoints leave room for `vehicle`. Two
    warnings: a projection whose scale error exceeds `WARN_SCALE_ERROR_PCT`, and a default
    problem whose straight line is already free (`ClearProblemWarning`; `suite_hint` is the
    `--worlds` spec of this world for `bench suite make`).
    """
    ends = []
    for label in ("start", "goal"):
        xyz, geo = getattr(factory, label), getattr(factory, f"{label}_geo")
        if xyz is not None and geo is not None:
            raise WorldError(f"give {label}=x,y,z or {label}_geo=lon,lat,depth_m, not both")
        point = geo_endpoint(geo, label, frame, top) if geo is not None else parse_point(xyz, label)
        ends.append(point)
    spacing = parse_spacing(factory.lattice_spacing, problem_spacing(hf, top, ends[0], ends[1]))
    room = Room.for_vehicle(vehicle)
    world = assemble(
        name, hf, top, spacing, ends[0], ends[1], factory.get_params(), description,
        geo=frame, info=info, room=room,
    )
    if frame is not None:
        error_pct = world.geo_summary()["max_scale_error_pct"]
        if error_pct > WARN_SCALE_ERROR_PCT:
            warnings.warn(
                f"world {name!r}: the projection's scale error reaches {error_pct:.1f} % at the "
                f"edge of the world (over {WARN_SCALE_ERROR_PCT:g} %): distances there are off by "
                "up to that much; crop the grid for true distances",
                stacklevel=2,
            )
    defaults = all(ends[i] is None for i in range(2))
    if defaults and not world.endpoint_problem and straight_line_clear(
        hf, top, world.start, world.goal, room.radius
    ):
        hint = f"bench suite make NAME {suite_hint} (docs/suites.md)" if suite_hint else (
            "bench suite make (docs/suites.md)")
        warnings.warn(
            ClearProblemWarning(
                f"world {name!r}: the straight line from the default start to the default goal "
                f"is already clear for a {room.radius:g} m sphere: nothing to plan around; give "
                f"start/goal (or start_geo/goal_geo) across the relief, or make problems with "
                f"{hint}"
            ),
            stacklevel=2,
        )
    return world


@hookimpl
def bench_register_worlds() -> list[WorldSpec]:
    return [
        WorldSpec(
            id="grid",
            entry_point="worlds.grid:GridWorld",
            description="real bathymetry from netCDF-3/4, ESRI ASCII or .npy (path=...)",
        )
    ]
