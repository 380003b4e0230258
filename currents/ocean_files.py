"""Ocean model output read with xarray: ROMS/CROCO history files and CF gridded products.

`read_model(path, grid=None)` returns a `ModelData` in geographic coordinates: east and north
velocities at the model's cell centres, the elevation of every level, the water mask, the record
times in seconds, and what the file covers in depth and time. `IndexMap` resamples such a grid
onto a regular world x/y grid.

- **ROMS / CROCO** (`lon_rho`, or u/v on ROMS dimensions): `u`/`v` on the staggered Arakawa-C
  u/v points (averaged onto the rho points between them, water neighbours only) or already on
  the rho points (an A-grid, as subsetting tools and OpenDrift write them). `u`/`v` are grid
  (xi, eta) components, turned to east/north by `angle`, or by the angle of the grid's own xi
  lines (from lon_rho/lat_rho) when the file has none; `u_eastward`/`v_northward` (or u/v whose
  standard names say eastward/northward) are east/north already. Levels come from the
  terrain-following s-coordinate (`Vtransform` 1 or 2) with the free surface `zeta` of each
  record (mean sea level without it); u/v without levels are one layer at the surface.
- **CF products** (CMEMS `uo`/`vo`, HYCOM `water_u`/`water_v`, the standard names
  eastward/northward_sea_water_velocity): 1-D longitude/latitude (found by name, `units`,
  `standard_name` or `axis`) in either convention (0..360 or -180..180, across the antimeridian),
  in either direction, optional depth (positive down unless `positive = "up"`) and time (CF
  units such as "days since 1950-01-01").

Vertical coverage: `elev` holds the file's own levels between two bound levels that carry the
nearest level's values: the top and bottom of what the file covers. ROMS: the w-levels around
the kept s-levels (the seabed and the surface when the file has the whole column); CF: the
surface and the deepest level (or the deepest of its `bounds`). What lies beyond is
extrapolation, which the current field does by its `depth_policy`.

Land is land, not still water: ROMS velocities where the mask says land (zeros in the file) and
CF cells masked with fill values are not data. They are replaced, for interpolation only, by the
nearest water value, and the water mask records where the land is. NaN in the water (a masked or
NaN value where the model says water, or at some records or levels only), infinities, empty
variables and speeds no ocean has (wrong units) are errors, not holes to fill.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import distance_transform_edt

from bench.currents import describe_duration
from bench.errors import CurrentsError
from bench.geo import GeoFrame, rotate_east_north
from bench.input_files import readable_file

EAST_NAMES = ("uo", "water_u", "eastward_velocity", "u_eastward", "ugos", "u")
NORTH_NAMES = ("vo", "water_v", "northward_velocity", "v_northward", "vgos", "v")
EAST_STANDARD = (
    "eastward_sea_water_velocity",
    "surface_geostrophic_eastward_sea_water_velocity",
    "eastward_sea_water_velocity_assuming_no_tide",
    "baroclinic_eastward_sea_water_velocity",
)
NORTH_STANDARD = (
    "northward_sea_water_velocity",
    "surface_geostrophic_northward_sea_water_velocity",
    "northward_sea_water_velocity_assuming_no_tide",
    "baroclinic_northward_sea_water_velocity",
)
LON_NAMES = ("lon", "longitude", "nav_lon", "x")
LAT_NAMES = ("lat", "latitude", "nav_lat", "y")
DEPTH_NAMES = ("depth", "z", "lev", "level", "deptht", "depthu", "depthv")
TIME_NAMES = ("ocean_time", "time", "scrum_time", "t", "time_counter")
ROMS_DIMS = frozenset(("xi_rho", "eta_rho", "xi_u", "eta_u", "xi_v", "eta_v"))
LENGTH_UNITS = {
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
    "km": 1000.0, "kilometer": 1000.0, "kilometers": 1000.0, "kilometre": 1000.0,
    "kilometres": 1000.0, "cm": 0.01, "centimeter": 0.01, "centimeters": 0.01,
    "ft": 0.3048, "feet": 0.3048, "foot": 0.3048, "fathom": 1.8288, "fathoms": 1.8288,
}
SPEED_UNITS = {
    "m/s": 1.0, "m s-1": 1.0, "m s**-1": 1.0, "meter second-1": 1.0, "meters second-1": 1.0,
    "meter/second": 1.0, "meters/second": 1.0, "metre second-1": 1.0, "ms-1": 1.0,
    "metre/second": 1.0, "metres/second": 1.0, "meters per second": 1.0,
    "cm/s": 0.01, "cm s-1": 0.01, "centimeter second-1": 0.01, "centimeters/second": 0.01,
    "knots": 0.514444, "knot": 0.514444, "kt": 0.514444, "kn": 0.514444,
}
TIME_UNITS = {
    "s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "min": 60.0, "minute": 60.0,
    "minutes": 60.0, "h": 3600.0, "hr": 3600.0, "hour": 3600.0, "hours": 3600.0,
    "d": 86400.0, "day": 86400.0, "days": 86400.0,
}
STANDARD_CALENDARS = ("standard", "gregorian", "proleptic_gregorian")
# The fastest ocean currents (tidal races such as the Saltstraumen) reach about 8-10 m/s; a file
# above this, in m/s, almost surely declares the wrong units (cm/s written as m/s).
MAX_PLAUSIBLE_SPEED = 15.0


@dataclass
class ModelData:
    """Currents of one model file at its cell centres (geographic), before resampling.

    `elev`, `east` and `north` carry K + 2 levels, increasing in elevation: the file's K levels
    between the two bounds of its vertical coverage (module docstring).
    """

    lon: np.ndarray  # (ny, nx) degrees east, continuous (no jump at the antimeridian)
    lat: np.ndarray  # (ny, nx) degrees north
    times: np.ndarray  # (nt,) seconds on the file's time axis
    east: np.ndarray  # (nt, K + 2, ny, nx) m/s, land filled from the nearest water
    north: np.ndarray  # (nt, K + 2, ny, nx)
    elev: np.ndarray  # (K + 2,) or (nt, K + 2, ny, nx): metres above mean sea level
    water: np.ndarray  # (ny, nx) bool
    depth: np.ndarray | None  # (ny, nx) seabed depth below sea level (ROMS `h`), else None
    kind: str  # "roms" or "cf"
    source: str
    vtransform: int | None = None
    layout: str = ""  # how the velocities were read
    levels: str = ""  # the file's levels in words
    epoch: Any = None  # pandas Timestamp of time 0 on the time axis (CF "since"), or None
    inputs: tuple[str, ...] = ()  # the files read, absolute paths

    @property
    def extent(self) -> str:
        return (
            f"lon {np.nanmin(self.lon):.2f}..{np.nanmax(self.lon):.2f}, "
            f"lat {np.nanmin(self.lat):.2f}..{np.nanmax(self.lat):.2f}"
        )

    @property
    def n_levels(self) -> int:
        """The file's own levels (without the two coverage bounds)."""
        return int(self.east.shape[1]) - 2

    def time_span(self, origin_s: float = 0.0) -> str:
        return describe_span(self.times, self.epoch, origin_s)


# -------------------------------------------------------------------------------------------------
# Opening
# -------------------------------------------------------------------------------------------------


def open_dataset(path: str | Path) -> Any:
    """xarray dataset of a netCDF-3 (scipy engine) or netCDF-4/HDF5 (h5netcdf engine) file."""
    import xarray as xr

    file = readable_file(path, "ocean model file", CurrentsError)
    with open(file, "rb") as f:
        magic = f.read(8)
    if not magic:
        raise CurrentsError(f"ocean model file {file} is empty (0 bytes)")
    if magic[:3] == b"CDF":
        engine = "scipy"
    elif magic == b"\x89HDF\r\n\x1a\n":
        engine = "h5netcdf"
    else:
        raise CurrentsError(f"{file.name} is not a netCDF-3 or netCDF-4 file")
    try:
        extra = {"mmap": False} if engine == "scipy" else {}  # the file closes cleanly
        return xr.open_dataset(
            file, engine=engine, decode_times=False, mask_and_scale=True, **extra
        )
    except Exception as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise CurrentsError(f"cannot read ocean model file {file.name}: {reason}") from None


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


def unit_factor(attrs: dict[str, Any], table: dict[str, float], default: float, what: str) -> float:
    """Factor from the variable's `units` to SI; `default` when it has none."""
    units = _text(attrs.get("units", "")).strip()
    if not units:
        return default
    key = units.lower().replace("^", "").replace("**", "")
    if key in table:
        return table[key]
    key = key.split(" since ")[0].strip()
    if key in table:
        return table[key]
    raise CurrentsError(f"{what} has units {units!r}, which seabench does not know")


def _find(ds: Any, names: tuple[str, ...], standard: tuple[str, ...] = ()) -> str | None:
    lower = {str(n).lower(): str(n) for n in ds.variables}
    for n in names:
        if n in lower:
            return lower[n]
    for n in ds.variables:
        if _text(ds[n].attrs.get("standard_name", "")) in standard:
            return str(n)
    return None


def is_roms(ds: Any) -> bool:
    """A ROMS/CROCO file (lon_rho, or velocities on ROMS dimensions): for readers of other
    formats to point such a file to the `ocean_model` world."""
    if "lon_rho" in ds.variables:
        return True
    return any(
        n in ds.variables and set(ds[n].dims) & ROMS_DIMS
        for n in ("u", "v", "u_eastward", "v_northward")
    )


def read_model(path: str | Path, grid: str | Path | None = None) -> ModelData:
    """ROMS/CROCO (staggered or rho-point u/v, s-levels, masks) or a CF gridded product."""
    ds = open_dataset(path)
    name = Path(path).name
    inputs = tuple(str(Path(p).expanduser().resolve()) for p in (path, grid) if p is not None)
    try:
        if grid is not None:
            gds = open_dataset(grid)
            missing = [v for v in gds.variables if v not in ds.variables]
            ds = ds.assign({v: gds[v] for v in missing if set(gds[v].dims) <= set(ds.dims) | set(gds[v].dims)})
        data = _read_roms(ds, name) if is_roms(ds) else _read_cf(ds, name)
        data.inputs = inputs
        return data
    except CurrentsError:
        raise
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise CurrentsError(f"ocean model file {name}: {reason}") from None
    finally:
        ds.close()


# -------------------------------------------------------------------------------------------------
# Shared checks: values, units, times
# -------------------------------------------------------------------------------------------------


def _values(da: Any, var: str, name: str) -> np.ndarray:
    """A velocity variable in m/s (its `units` honoured); empty or infinite values refused."""
    if da.size == 0:
        dims = ", ".join(f"{d} {n}" for d, n in zip(da.dims, da.shape, strict=True))
        raise CurrentsError(f"{name}: {var} is empty ({dims})")
    values = np.asarray(da.values, float) * unit_factor(da.attrs, SPEED_UNITS, 1.0, f"{name}: {var}")
    infinite = int(np.isinf(values).sum())
    if infinite:
        raise CurrentsError(f"{name}: {infinite} {var} values are infinite")
    return values


def _check_plausible(ds: Any, var: str, values: np.ndarray, water: np.ndarray, name: str) -> None:
    """Speeds no ocean has: almost surely the wrong declared units."""
    wet = np.abs(values[..., water])
    top = float(np.nanmax(wet)) if wet.size and np.isfinite(wet).any() else 0.0
    if top > MAX_PLAUSIBLE_SPEED:
        units = _text(ds[var].attrs.get("units", "")) or "none, read as m/s"
        raise CurrentsError(
            f"{name}: {var} reaches {top:,.4g} m/s in the water (units: {units}), faster than "
            "any ocean current (at most about 10 m/s): are the units wrong (cm/s declared as m/s)?"
        )


def _time_variable(ds: Any, tdim: str | None) -> str | None:
    if tdim is None:
        return None
    for t in (tdim, *TIME_NAMES):
        if t in ds.variables and ds[t].dims == (tdim,):
            return t
    return None


def _times(ds: Any, tdim: str | None, name: str) -> tuple[np.ndarray, Any]:
    """Record times in seconds on the file's axis, and the axis' epoch (or None)."""
    if tdim is None:
        return np.zeros(1), None
    tname = _time_variable(ds, tdim)
    if tname is None:
        if ds.sizes[tdim] > 1:
            raise CurrentsError(f"{name}: {ds.sizes[tdim]} records along {tdim!r} but no time "
                                "variable says when they are")
        return np.zeros(1), None
    attrs = ds[tname].attrs
    factor = unit_factor(attrs, TIME_UNITS, 1.0, f"{name}: time variable {tname!r}")
    times = np.atleast_1d(np.asarray(ds[tname].values, float)) * factor
    if not np.all(np.isfinite(times)):
        raise CurrentsError(f"{name}: the record times ({tname}) are not all finite")
    if len(times) > 1 and not np.all(np.diff(times) > 0):
        raise CurrentsError(f"{name}: the record times are not increasing")
    return times, time_epoch(attrs)


def time_epoch(attrs: dict[str, Any]) -> Any:
    """The date of time 0 of a CF time axis ("days since 1950-01-01"), or None (no reference
    date, a calendar other than the standard one, or a date pandas cannot read)."""
    import pandas as pd

    units = _text(attrs.get("units", ""))
    calendar = _text(attrs.get("calendar", "standard")).lower()
    if " since " not in units or calendar not in STANDARD_CALENDARS:
        return None
    try:
        stamp = pd.Timestamp(units.split(" since ", 1)[1].strip())
    except (ValueError, TypeError, OverflowError):
        return None
    return stamp.tz_convert(None) if stamp.tzinfo is not None else stamp


def describe_time(seconds: float, epoch: Any) -> str:
    """A time on the axis, as a date when the axis has one, else in seconds."""
    import pandas as pd

    if epoch is not None:
        try:
            return (epoch + pd.Timedelta(seconds=float(seconds))).strftime("%Y-%m-%d %H:%M")
        except (ValueError, OverflowError):
            pass
    return f"{seconds:,.0f} s"


def describe_span(times: np.ndarray, epoch: Any, origin_s: float = 0.0) -> str:
    """The records in words: count, first and last, and their span."""
    times = np.asarray(times, float)
    first = describe_time(times[0] + origin_s, epoch)
    if len(times) == 1:
        return f"1 record, at {first}"
    last = describe_time(times[-1] + origin_s, epoch)
    return f"{len(times)} records, {first} .. {last} ({describe_duration(times[-1] - times[0])})"


def fill_from_water(values: np.ndarray, water: np.ndarray) -> np.ndarray:
    """Land (and any NaN left) takes the nearest water value: for interpolation, not as data."""
    finite = np.all(np.isfinite(values.reshape(-1, *water.shape)), axis=0)
    known = water & finite
    if not known.any():
        return np.where(np.isfinite(values), values, 0.0)
    _, (jj, ii) = distance_transform_edt(~known, return_indices=True)
    return values[..., jj, ii]


def wrap_longitude(lon: Any, reference: float) -> np.ndarray:
    """Longitudes shifted by whole turns into [reference - 180, reference + 180)."""
    return (np.asarray(lon, float) - reference + 180.0) % 360.0 - 180.0 + reference


def _check_lonlat(lon: np.ndarray, lat: np.ndarray, name: str) -> None:
    if not (np.all(np.isfinite(lon)) and np.all(np.isfinite(lat))):
        raise CurrentsError(f"{name}: the longitudes or latitudes are not all finite")
    if lon.min() < -180.0 or lon.max() > 360.0:
        raise CurrentsError(
            f"{name}: longitudes {lon.min():,.6g} .. {lon.max():,.6g} are outside -180..360 "
            "degrees (projected coordinates? the reader needs degrees)"
        )
    if lat.min() < -90.0 or lat.max() > 90.0:
        raise CurrentsError(
            f"{name}: latitudes {lat.min():,.6g} .. {lat.max():,.6g} are outside -90..90 degrees"
        )


def _with_bounds(values: np.ndarray, axis: int = 1) -> np.ndarray:
    """The first and last level repeated: the values of the two coverage bound levels."""
    first = np.take(values, [0], axis=axis)
    last = np.take(values, [-1], axis=axis)
    return np.concatenate([first, values, last], axis=axis)


# -------------------------------------------------------------------------------------------------
# ROMS / CROCO
# -------------------------------------------------------------------------------------------------


def _value(ds: Any, name: str) -> float | None:
    """A scalar from a variable, an attribute of s_rho, or a global attribute."""
    if name in ds.variables:
        return float(np.asarray(ds[name].values, float).reshape(-1)[0])
    for attrs in (ds["s_rho"].attrs if "s_rho" in ds.variables else {}, ds.attrs):
        if name in attrs:
            try:
                return float(np.asarray(attrs[name], float).reshape(-1)[0])
            except (TypeError, ValueError):
                continue
    return None


def roms_level_elevations(
    h: np.ndarray, zeta: np.ndarray, s: np.ndarray, cs: np.ndarray, hc: float, vtransform: int
) -> np.ndarray:
    """Elevation (m, up, 0 = mean sea level) of every rho level: (nt, K, ny, nx).

    Vtransform 1: S = hc s + (h - hc) Cs, z = S + zeta (1 + S / h);
    Vtransform 2: S = (hc s + h Cs) / (hc + h), z = zeta + (zeta + h) S.
    """
    h = h[None, None]
    zeta = zeta[:, None]
    s = s[None, :, None, None]
    cs = cs[None, :, None, None]
    if vtransform == 1:
        stretched = hc * s + (h - hc) * cs
        return stretched + zeta * (1.0 + stretched / h)
    if vtransform == 2:
        stretched = (hc * s + h * cs) / (hc + h)
        return zeta + (zeta + h) * stretched
    raise CurrentsError(f"Vtransform {vtransform} is not 1 or 2")


def _vtransform(ds: Any) -> int:
    value = _value(ds, "Vtransform")
    if value is None:
        value = 2.0 if _text(ds.attrs.get("VertCoordType", "")).upper() == "NEW" else 1.0
    return int(round(value))


def _to_rho(values: np.ndarray, mask: np.ndarray, axis: int) -> np.ndarray:
    """Average staggered u (axis -1) or v (axis -2) points onto the rho points between them.

    Only water points (mask 1) count; a rho point with no water neighbour gets NaN.
    """
    vals = np.where(mask > 0.5, values, 0.0)
    weight = np.broadcast_to((mask > 0.5).astype(float), values.shape)
    pad = [(0, 0)] * values.ndim
    pad[axis] = (1, 1)
    vals = np.pad(vals, pad)
    weight = np.pad(weight, pad)
    lo = [slice(None)] * values.ndim
    hi = [slice(None)] * values.ndim
    lo[axis] = slice(0, -1)
    hi[axis] = slice(1, None)
    total = vals[tuple(lo)] + vals[tuple(hi)]
    count = weight[tuple(lo)] + weight[tuple(hi)]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1.0), np.nan)


def _roms_velocity_names(ds: Any, name: str) -> tuple[str, str, bool]:
    """The velocity variables and whether they are grid (xi, eta) components to rotate."""
    if "u" in ds.variables and "v" in ds.variables:
        east_std = _text(ds["u"].attrs.get("standard_name", "")) in EAST_STANDARD
        north_std = _text(ds["v"].attrs.get("standard_name", "")) in NORTH_STANDARD
        return "u", "v", not (east_std and north_std)
    if "u_eastward" in ds.variables and "v_northward" in ds.variables:
        return "u_eastward", "v_northward", False
    en, nn = _find(ds, (), EAST_STANDARD), _find(ds, (), NORTH_STANDARD)
    if en is not None and nn is not None:
        return en, nn, False
    raise CurrentsError(
        f"{name}: a ROMS/CROCO file without current velocities: looked for u/v, "
        "u_eastward/v_northward and the standard names eastward/northward_sea_water_velocity"
    )


def _is_time_dim(ds: Any, dim: str) -> bool:
    attrs = ds[dim].attrs if dim in ds.variables else {}
    return (
        "time" in dim.lower()
        or dim in TIME_NAMES
        or _text(attrs.get("axis", "")).upper() == "T"
        or " since " in _text(attrs.get("units", ""))
        or any(t in ds.variables and ds[t].dims == (dim,) for t in TIME_NAMES)
    )


def _roms_layout(ds: Any, var: str, name: str) -> tuple[np.ndarray, str | None, str | None]:
    """A ROMS velocity as (nt, K, eta, xi), with its time and level dimensions (None: absent)."""
    da = ds[var]
    if da.ndim < 2:
        raise CurrentsError(f"{name}: {var} has dimensions {da.dims}, not (..., eta, xi)")
    rest = [str(d) for d in da.dims[:-2]]
    tdims = [d for d in rest if _is_time_dim(ds, d)]
    kdims = [d for d in rest if d not in tdims]
    if len(tdims) > 1 or len(kdims) > 1:
        raise CurrentsError(f"{name}: {var} has dimensions {da.dims}; expected (time, s_rho, eta, xi)")
    values = _values(da, var, name)
    order = [rest.index(d) for d in (*tdims, *kdims)] + [len(rest), len(rest) + 1]
    values = np.transpose(values, order)
    if not tdims:
        values = values[None]
    if not kdims:
        values = values[:, None]
    return values, (tdims[0] if tdims else None), (kdims[0] if kdims else None)


def grid_angle(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """Angle (radians) from east to the grid's xi lines, from the rho points' positions."""
    if lon.shape[1] < 2:
        return np.zeros(lon.shape)
    dlon = np.gradient(lon, axis=1) * np.cos(np.radians(lat))
    dlat = np.gradient(lat, axis=1)
    return np.arctan2(dlat, dlon)


def _water_everywhere(values: np.ndarray, label: str, name: str) -> np.ndarray:
    """Points whose value is finite at every record and level (a mask when the file has none);
    a point NaN at some of them only is NaN in the water."""
    finite = np.isfinite(values)
    every, some = finite.all(axis=(0, 1)), finite.any(axis=(0, 1))
    partial = int((some & ~every).sum())
    if partial:
        raise CurrentsError(f"{name}: {partial} {label} points are NaN at some records or levels only")
    return every


def _check_water(values: np.ndarray, mask: np.ndarray, label: str, name: str) -> None:
    bad = int((~np.isfinite(values) & mask[None, None]).sum())
    if bad:
        raise CurrentsError(f"{name}: {bad} {label} values are NaN or missing in the water")


def _roms_mask(ds: Any, var: str, shape: tuple[int, int], name: str) -> np.ndarray | None:
    if var not in ds.variables:
        return None
    mask = np.asarray(ds[var].values, float)
    if mask.shape != shape:
        raise CurrentsError(f"{name}: {var} {mask.shape} does not match lon_rho's grid (wants {shape})")
    return np.nan_to_num(mask) > 0.5


def _roms_east_north(ds: Any, name: str, lon: np.ndarray, lat: np.ndarray) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, str | None, str | None, str
]:
    """East/north at the rho points (nt, K, ny, nx), the water mask, the time and level
    dimensions and a description of what was read."""
    en, nn, rotate = _roms_velocity_names(ds, name)
    uu, tdim, kdim = _roms_layout(ds, en, name)
    vv, tdim_v, kdim_v = _roms_layout(ds, nn, name)
    if (tdim, kdim) != (tdim_v, kdim_v) or uu.shape[:2] != vv.shape[:2]:
        raise CurrentsError(f"{name}: {en} {ds[en].dims} and {nn} {ds[nn].dims} do not match")
    ny, nx = lon.shape
    mask = _roms_mask(ds, "mask_rho", (ny, nx), name)
    if uu.shape[2:] == (ny, nx) and vv.shape[2:] == (ny, nx):
        layout = f"{en}/{nn} on the rho points (A-grid)"
        if mask is None:
            mask = _water_everywhere(uu, en, name) & _water_everywhere(vv, nn, name)
        _check_water(uu, mask, en, name)
        _check_water(vv, mask, nn, name)
        _check_plausible(ds, en, uu, mask, name)
        _check_plausible(ds, nn, vv, mask, name)
        u_rho, v_rho = uu, vv
    elif uu.shape[2:] == (ny, nx - 1) and vv.shape[2:] == (ny - 1, nx):
        layout = f"{en}/{nn} on the Arakawa-C u/v points, averaged onto the rho points"
        mask_u = _roms_mask(ds, "mask_u", (ny, nx - 1), name)
        mask_v = _roms_mask(ds, "mask_v", (ny - 1, nx), name)
        if mask_u is None:
            mask_u = mask[:, :-1] & mask[:, 1:] if mask is not None else _water_everywhere(uu, en, name)
        if mask_v is None:
            mask_v = mask[:-1] & mask[1:] if mask is not None else _water_everywhere(vv, nn, name)
        _check_water(uu, mask_u, en, name)
        _check_water(vv, mask_v, nn, name)
        _check_plausible(ds, en, uu, mask_u, name)
        _check_plausible(ds, nn, vv, mask_v, name)
        u_rho = _to_rho(uu, mask_u, axis=-1)
        v_rho = _to_rho(vv, mask_v, axis=-2)
        if mask is None:
            mask = np.isfinite(u_rho[0, -1]) & np.isfinite(v_rho[0, -1])
    else:
        raise CurrentsError(
            f"{name}: {en} {uu.shape[2:]} and {nn} {vv.shape[2:]} (eta x xi) are neither on the rho "
            f"points of lon_rho ({ny} x {nx}: an A-grid) nor on its Arakawa-C u/v points "
            f"({ny} x {nx - 1} and {ny - 1} x {nx}); is lon_rho from another grid or subset?"
        )
    if not rotate:
        return u_rho, v_rho, mask, tdim, kdim, f"{layout}, east/north components"
    if "angle" in ds.variables and np.shape(ds["angle"]) == (ny, nx):
        angle = np.asarray(ds["angle"].values, float)
        if _text(ds["angle"].attrs.get("units", "radians")).startswith("deg"):
            angle = np.radians(angle)
        how = "turned to east/north by the file's angle"
    else:
        angle = grid_angle(lon, lat)
        how = "turned to east/north by the angle of the grid's xi lines (the file has no angle)"
    if not np.all(np.isfinite(angle)):
        raise CurrentsError(f"{name}: the grid angle is not finite everywhere")
    # grid (xi, eta) components to east/north: rotate by the angle between XI and EAST
    east = u_rho * np.cos(angle) - v_rho * np.sin(angle)
    north = u_rho * np.sin(angle) + v_rho * np.cos(angle)
    return east, north, mask, tdim, kdim, f"{layout}, {how}"


def _stretching(ds: Any, s: np.ndarray, name: str) -> np.ndarray:
    """Cs at the s-levels: the variable, or the global attributes' full curve at these s."""
    for var in ("Cs_rho", "Cs_r"):
        if var in ds.variables and ds[var].size == len(s):
            return np.atleast_1d(np.asarray(ds[var].values, float))
    full_s, full_cs = ds.attrs.get("s_rho"), ds.attrs.get("Cs_rho")
    if full_cs is not None:
        full_cs = np.atleast_1d(np.asarray(full_cs, float))
        if len(full_cs) == len(s):
            return full_cs
        if full_s is not None and np.size(full_s) == len(full_cs):
            order = np.argsort(np.asarray(full_s, float))
            return np.interp(s, np.asarray(full_s, float)[order], full_cs[order])
    raise CurrentsError(f"{name}: no Cs_rho stretching curve for its {len(s)} s-levels")


def _s_bounds(ds: Any, s: np.ndarray) -> tuple[float, float]:
    """The s range the kept levels cover: half a level beyond the outermost ones (the full
    set's spacing 1/N from s_w or the global s_rho, else the spacing of the kept levels)."""
    n = None
    if "s_w" in ds.variables and ds["s_w"].size > 1:
        n = int(ds["s_w"].size) - 1
    elif np.size(ds.attrs.get("s_rho", [])) > 1:
        n = int(np.size(ds.attrs["s_rho"]))
    if n:
        half = 0.5 / n
    elif len(s) > 1:
        half = 0.5 * float(np.median(np.diff(np.sort(s))))
    else:
        half = 0.0
    lo, hi = float(s.min()) - half, float(s.max()) + half
    lo = -1.0 if lo < -1.0 + 1e-6 else lo
    hi = 0.0 if hi > -1e-6 else hi
    return lo, hi


def _stretching_at(ds: Any, s: np.ndarray, cs: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Cs at the coverage bounds: from Cs_w at s_w, else interpolated with Cs(-1) = -1, Cs(0) = 0."""
    if "s_w" in ds.variables and "Cs_w" in ds.variables and ds["s_w"].size == ds["Cs_w"].size:
        sw = np.asarray(ds["s_w"].values, float)
        csw = np.asarray(ds["Cs_w"].values, float)
        order = np.argsort(sw)
        return np.interp(at, sw[order], csw[order])
    order = np.argsort(s)
    return np.interp(at, np.r_[-1.0, s[order], 0.0], np.r_[-1.0, cs[order], 0.0])


def _read_roms(ds: Any, name: str) -> ModelData:
    for var in ("lon_rho", "lat_rho"):
        if var not in ds.variables:
            raise CurrentsError(
                f"{name}: a ROMS/CROCO file needs {var!r} (pass grid=<the grid file> if it is there)"
            )
    lon = np.asarray(ds["lon_rho"].values, float)
    lat = np.asarray(ds["lat_rho"].values, float)
    if lon.ndim != 2 or lon.shape != lat.shape or min(lon.shape) < 1:
        raise CurrentsError(f"{name}: lon_rho/lat_rho must be 2-D and of one shape")
    _check_lonlat(lon, lat, name)
    lon = wrap_longitude(lon, float(lon[lon.shape[0] // 2, lon.shape[1] // 2]))
    east, north, mask, tdim, kdim, layout = _roms_east_north(ds, name, lon, lat)
    ny, nx = lon.shape
    times, epoch = _times(ds, tdim, name)
    nt = len(times)
    if east.shape[0] != nt:
        raise CurrentsError(f"{name}: {east.shape[0]} velocity records but {nt} times")
    h = np.asarray(ds["h"].values, float) if "h" in ds.variables else None
    if h is not None and h.shape != (ny, nx):
        raise CurrentsError(f"{name}: h {h.shape} does not match lon_rho ({ny} x {nx})")
    vt = None
    if kdim is None:  # one layer without s-levels: taken at the surface
        elev = np.zeros(3)
        levels = "1 layer without s-levels, taken at the surface"
    else:
        if "s_rho" not in ds.variables or ds["s_rho"].size != east.shape[1]:
            raise CurrentsError(f"{name}: the velocities have {east.shape[1]} levels along {kdim!r} "
                                "but there is no s_rho of that size")
        if h is None:
            raise CurrentsError(f"{name}: a ROMS/CROCO file needs 'h' for its s-levels "
                                "(pass grid=<the grid file> if it is there)")
        s = np.atleast_1d(np.asarray(ds["s_rho"].values, float))
        cs = _stretching(ds, s, name)
        hc = _value(ds, "hc")
        if hc is None:
            raise CurrentsError(f"{name}: no hc (critical depth) for the s-levels")
        vt = _vtransform(ds)
        zeta = np.asarray(ds["zeta"].values, float) if "zeta" in ds.variables else np.zeros((nt, ny, nx))
        if zeta.size != nt * ny * nx:
            raise CurrentsError(f"{name}: zeta {zeta.shape} does not match {nt} records of {ny} x {nx}")
        zeta = np.nan_to_num(zeta.reshape(nt, ny, nx), posinf=0.0, neginf=0.0)
        order = np.argsort(s)
        s, cs = s[order], cs[order]
        east, north = east[:, order], north[:, order]
        lo, hi = _s_bounds(ds, s)
        cs_bounds = _stretching_at(ds, s, cs, np.array([lo, hi]))
        safe_h = np.where(h > 0, h, 1.0)
        elev = roms_level_elevations(
            safe_h, zeta, np.r_[lo, s, hi], np.r_[cs_bounds[0], cs, cs_bounds[1]], float(hc), vt
        )
        whole = " (the whole water column)" if (lo, hi) == (-1.0, 0.0) else ""
        levels = (f"{len(s)} s-levels (s {s[0]:.4g} .. {s[-1]:.4g}), covering s {lo:.4g} .. "
                  f"{hi:.4g} of each water column{whole}")
    east, north = _with_bounds(east), _with_bounds(north)
    east, north = fill_from_water(east, mask), fill_from_water(north, mask)
    return ModelData(lon, lat, times, east, north, elev, mask, h, "roms", name, vt,
                     layout=layout, levels=levels, epoch=epoch)


# -------------------------------------------------------------------------------------------------
# CF gridded products (HYCOM, CMEMS)
# -------------------------------------------------------------------------------------------------


def _axis_role(ds: Any, dim: str) -> str | None:
    """"lon", "lat", "depth" or "time" from a dimension's name or its coordinate's attributes."""
    attrs = ds[dim].attrs if dim in ds.variables else {}
    lname = dim.lower()
    std = _text(attrs.get("standard_name", "")).lower()
    units = _text(attrs.get("units", "")).lower()
    axis = _text(attrs.get("axis", "")).upper()
    if lname in LON_NAMES or std == "longitude" or units.startswith(("degrees_east", "degree_east")) or axis == "X":
        return "lon"
    if lname in LAT_NAMES or std == "latitude" or units.startswith(("degrees_north", "degree_north")) or axis == "Y":
        return "lat"
    if lname in DEPTH_NAMES or std in ("depth", "height") or "positive" in attrs or axis == "Z":
        return "depth"
    if lname in TIME_NAMES or std == "time" or " since " in units or axis == "T":
        return "time"
    return None


def _cf_depths(ds: Any, dim: str, name: str) -> tuple[np.ndarray, float]:
    """Elevation of each level (m, up) and the depth of the bottom of the deepest (its bounds)."""
    dvar = ds[dim]
    factor = unit_factor(dvar.attrs, LENGTH_UNITS, 1.0, f"{name}: {dim}")
    sign = 1.0 if _text(dvar.attrs.get("positive", "down")).lower() == "up" else -1.0
    elev = sign * np.atleast_1d(np.asarray(dvar.values, float)) * factor
    if not np.all(np.isfinite(elev)) or len(np.unique(elev)) != len(elev):
        raise CurrentsError(f"{name}: the depth levels ({dim}) are not finite and distinct")
    bottom = float(elev.min())
    bounds = _text(dvar.attrs.get("bounds", ""))
    if bounds and bounds in ds.variables:
        b = sign * np.asarray(ds[bounds].values, float) * factor
        if b.size and np.all(np.isfinite(b)):
            bottom = min(bottom, float(b.min()))
    return elev, bottom


def _read_cf(ds: Any, name: str) -> ModelData:
    en = _find(ds, EAST_NAMES, EAST_STANDARD)
    nn = _find(ds, NORTH_NAMES, NORTH_STANDARD)
    if en is None or nn is None:
        raise CurrentsError(
            f"{name} has no current velocities: looked for ROMS u/v (with lon_rho), "
            "uo/vo, water_u/water_v, or standard names eastward/northward_sea_water_velocity"
        )
    u, v = ds[en], ds[nn]
    if u.dims != v.dims:
        raise CurrentsError(f"{name}: {en} and {nn} have different dimensions")
    roles = {str(d): _axis_role(ds, str(d)) for d in u.dims}
    found = {role: d for d, role in roles.items() if role is not None}
    lon_dim, lat_dim = found.get("lon"), found.get("lat")
    if lon_dim is None or lat_dim is None:
        raise CurrentsError(f"{name}: {en} has no lon/lat dimensions ({', '.join(map(str, u.dims))})")
    depth_dim = found.get("depth")
    unknown = [d for d, role in roles.items() if role is None]
    time_dim = found.get("time")
    if time_dim is None and len(unknown) == 1 and u.sizes[unknown[0]] > 1:
        time_dim = unknown.pop()  # an unnamed record dimension
    extra = [d for d in unknown if d != time_dim and u.sizes[d] > 1]
    if extra:
        raise CurrentsError(f"{name}: {en} has unexpected dimensions {extra}")
    order = [d for d in (time_dim, depth_dim, lat_dim, lon_dim) if d is not None]
    single = [d for d in unknown if d != time_dim]  # size-1 dimensions: dropped
    uu = _values(u.isel({d: 0 for d in single}).transpose(*order), en, name)
    vv = _values(v.isel({d: 0 for d in single}).transpose(*order), nn, name)
    if time_dim is None:
        uu, vv = uu[None], vv[None]
    if depth_dim is None:
        uu, vv = uu[:, None], vv[:, None]
    lon1 = np.atleast_1d(np.asarray(ds[lon_dim].values, float)) if lon_dim in ds.variables else None
    lat1 = np.atleast_1d(np.asarray(ds[lat_dim].values, float)) if lat_dim in ds.variables else None
    if lon1 is None or lat1 is None or lon1.ndim != 1 or lat1.ndim != 1:
        raise CurrentsError(f"{name}: lon/lat coordinates must be 1-D for a CF product")
    _check_lonlat(lon1, lat1, name)
    if depth_dim is not None and depth_dim in ds.variables:
        elev, bottom = _cf_depths(ds, depth_dim, name)
    else:
        elev, bottom = np.zeros(uu.shape[1]), 0.0
        if uu.shape[1] > 1:
            raise CurrentsError(f"{name}: {uu.shape[1]} levels along {depth_dim!r} without depths")
    times, epoch = _times(ds, time_dim, name)
    # order: levels increasing in elevation, lon/lat increasing (lon continuous across 180)
    k_order = np.argsort(elev)
    elev = elev[k_order]
    uu, vv = uu[:, k_order], vv[:, k_order]
    lon1 = np.unwrap(lon1, period=360.0) if len(lon1) > 1 else lon1
    if len(lon1) > 1 and lon1[-1] < lon1[0]:
        lon1, uu, vv = lon1[::-1], uu[..., ::-1], vv[..., ::-1]
    if len(lat1) > 1 and lat1[-1] < lat1[0]:
        lat1, uu, vv = lat1[::-1], uu[..., ::-1, :], vv[..., ::-1, :]
    for label, axis in (("longitudes", lon1), ("latitudes", lat1)):
        if len(axis) > 1 and not np.all(np.diff(axis) > 0):
            raise CurrentsError(f"{name}: the {label} are not monotonic")
    if len(lon1) > 1 and lon1[-1] - lon1[0] >= 360.0:
        raise CurrentsError(f"{name}: the longitudes span {lon1[-1] - lon1[0]:g} degrees, more than a turn")
    valid = np.isfinite(uu) & np.isfinite(vv)
    water = valid[:, -1].any(axis=0)  # a column with data at its top level is water
    if not water.any():
        raise CurrentsError(f"{name}: no valid current values ({en}/{nn} are NaN or fill values everywhere)")
    _check_cf_holes(valid, water, name)
    _check_plausible(ds, en, uu, water, name)
    _check_plausible(ds, nn, vv, water, name)
    uu = _hold_deepest(uu, valid)
    vv = _hold_deepest(vv, valid)
    uu, vv = fill_from_water(uu, water), fill_from_water(vv, water)
    lon, lat = np.meshgrid(lon1, lat1)
    depths = -elev[::-1]
    if len(depths) == 1:
        levels = f"1 level, at {depths[0]:,.4g} m"
    else:
        levels = f"{len(depths)} levels, {depths[0]:,.4g} .. {depths[-1]:,.4g} m"
    if bottom < elev[0]:
        levels += f" (the deepest reaching {-bottom:,.4g} m)"
    elev = np.r_[bottom, elev, max(0.0, float(elev[-1]))]
    return ModelData(lon, lat, times, _with_bounds(uu), _with_bounds(vv), elev, water, None, "cf",
                     name, layout=f"{en}/{nn} on a regular lon/lat grid", levels=levels, epoch=epoch)


def _check_cf_holes(valid: np.ndarray, water: np.ndarray, name: str) -> None:
    """NaN in the water: a value missing at some records only, or above valid data in a column."""
    some = valid.any(axis=0)
    every = valid.all(axis=0)
    flicker = int((some & ~every).sum())
    if flicker:
        raise CurrentsError(f"{name}: {flicker} water cells have NaN currents at some records only")
    column = valid[0]  # (K, ny, nx), increasing elevation
    above_valid = np.flip(np.logical_or.accumulate(np.flip(column, 0), axis=0), 0)
    # a NaN level with a valid level below it and the column still water: a hole
    below_valid = np.logical_or.accumulate(column, axis=0)
    holes = int((~column & below_valid & above_valid & water[None]).sum())
    if holes:
        raise CurrentsError(f"{name}: {holes} NaN current values inside water columns")


def _hold_deepest(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Levels below the seabed (NaN under valid data) take the deepest valid value above them."""
    out = values.copy()
    nk = values.shape[1]
    for k in range(nk - 2, -1, -1):
        missing = ~np.isfinite(out[:, k])
        out[:, k] = np.where(missing, out[:, k + 1], out[:, k])
    return out


# -------------------------------------------------------------------------------------------------
# Resampling onto the world grid
# -------------------------------------------------------------------------------------------------


class IndexMap:
    """Fractional (i, j) indices of regular world grid points in a (curvilinear) source grid.

    Each world point is mapped back to lon/lat (inverse projection) and its longitude shifted by
    whole turns next to the source's (so 0..360 files, -180..180 files and grids across the
    antimeridian all match). On a grid whose longitudes vary only along i and latitudes only
    along j (regular lon/lat grids, most ROMS grids) the indices come from the 1-D axes exactly;
    on a truly curvilinear grid they are interpolated linearly on a triangulation of the source
    lon/lat (exact at the source points). Values are then sampled bilinearly in index space.
    Points outside the source grid are `outside`.
    """

    def __init__(
        self, lon: np.ndarray, lat: np.ndarray, frame: GeoFrame, x: np.ndarray, y: np.ndarray
    ):
        ny, nx = lon.shape
        gx, gy = np.meshgrid(x, y)
        tlon, tlat = frame.to_lonlat(gx, gy)
        tlon = wrap_longitude(tlon, float(lon[ny // 2, nx // 2]))
        lon_axis, lat_axis = lon[0], lat[:, 0]
        rectilinear = (
            np.allclose(lon, lon_axis[None, :], atol=1e-7, rtol=0)
            and np.allclose(lat, lat_axis[:, None], atol=1e-7, rtol=0)
            and np.all(np.diff(lon_axis) > 0)
            and np.all(np.diff(lat_axis) > 0)
        )
        if rectilinear:
            fi = np.interp(tlon, lon_axis, np.arange(nx, dtype=float), left=np.nan, right=np.nan)
            fj = np.interp(tlat, lat_axis, np.arange(ny, dtype=float), left=np.nan, right=np.nan)
        else:
            from scipy.interpolate import LinearNDInterpolator

            jj, ii = np.mgrid[0:ny, 0:nx]
            interp = LinearNDInterpolator(
                np.column_stack([lon.ravel(), lat.ravel()]),
                np.column_stack([ii.ravel(), jj.ravel()]).astype(float),
            )
            frac = interp(np.column_stack([tlon.ravel(), tlat.ravel()])).reshape(*gx.shape, 2)
            fi, fj = frac[..., 0], frac[..., 1]
        self.rectilinear = bool(rectilinear)
        self.outside = ~(np.isfinite(fi) & np.isfinite(fj))
        fi = np.nan_to_num(fi)
        fj = np.nan_to_num(fj)
        self.i0 = np.clip(np.floor(fi).astype(np.int64), 0, max(nx - 2, 0))
        self.j0 = np.clip(np.floor(fj).astype(np.int64), 0, max(ny - 2, 0))
        self.ai = np.clip(fi - self.i0, 0.0, 1.0)
        self.aj = np.clip(fj - self.j0, 0.0, 1.0)
        self.inear = np.clip(np.rint(fi).astype(np.int64), 0, nx - 1)
        self.jnear = np.clip(np.rint(fj).astype(np.int64), 0, ny - 1)
        self.di, self.dj = min(1, nx - 1), min(1, ny - 1)
        self.lon, self.lat = tlon, tlat

    def bilinear(self, values: np.ndarray) -> np.ndarray:
        """values[..., ny, nx] at the world grid points: (..., ny_t, nx_t)."""
        i0, j0, ai, aj = self.i0, self.j0, self.ai, self.aj
        return (
            values[..., j0, i0] * (1 - ai) * (1 - aj)
            + values[..., j0, i0 + self.di] * ai * (1 - aj)
            + values[..., j0 + self.dj, i0] * (1 - ai) * aj
            + values[..., j0 + self.dj, i0 + self.di] * ai * aj
        )

    def nearest(self, values: np.ndarray) -> np.ndarray:
        return values[..., self.jnear, self.inear]


def source_spacing_m(lon: np.ndarray, lat: np.ndarray, frame: GeoFrame) -> float:
    """Median distance between neighbouring source cell centres, in world metres."""
    sx, sy = frame.to_world(lon, lat)
    steps = []
    if lon.shape[1] > 1:
        steps.append(np.hypot(np.diff(sx, axis=1), np.diff(sy, axis=1)).ravel())
    if lon.shape[0] > 1:
        steps.append(np.hypot(np.diff(sx, axis=0), np.diff(sy, axis=0)).ravel())
    return float(np.median(np.concatenate(steps))) if steps else 1000.0


def world_components(
    data: ModelData, index: IndexMap, frame: GeoFrame, x: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """East/north velocities resampled at the world grid and turned into world x/y components."""
    east = index.bilinear(data.east)
    north = index.bilinear(data.north)
    return rotate_east_north(east, north, frame.convergence(index.lon, index.lat))
