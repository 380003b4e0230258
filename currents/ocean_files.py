"""Ocean model output read with xarray: ROMS/CROCO history files and CF gridded products.

`read_model(path, grid=None)` returns a `ModelData` in geographic coordinates: east and north
velocities at the model's cell centres (ROMS: averaged from the staggered Arakawa-C u/v points
and rotated by the grid's `angle`), the elevation of every level (ROMS: from the terrain-following
s-coordinate, `Vtransform` 1 or 2, with the free surface of each record), the water mask and the
record times in seconds. `IndexMap` resamples such a grid onto a regular world x/y grid.

Land is land, not still water: ROMS velocities where the mask says land (zeros in the file) and
CF cells masked with fill values are not data. They are replaced, for interpolation only, by the
nearest water value, and the water mask records where the land is. NaN in the water (a masked or
NaN value where the model says water) is an error, not a hole to fill.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import distance_transform_edt

from bench.errors import CurrentsError
from bench.geo import GeoFrame, rotate_east_north
from bench.input_files import readable_file

EAST_NAMES = ("uo", "water_u", "eastward_velocity", "u_eastward", "ugos", "u")
NORTH_NAMES = ("vo", "water_v", "northward_velocity", "v_northward", "vgos", "v")
EAST_STANDARD = ("eastward_sea_water_velocity", "surface_geostrophic_eastward_sea_water_velocity")
NORTH_STANDARD = ("northward_sea_water_velocity", "surface_geostrophic_northward_sea_water_velocity")
LON_NAMES = ("lon", "longitude", "nav_lon", "x")
LAT_NAMES = ("lat", "latitude", "nav_lat", "y")
DEPTH_NAMES = ("depth", "z", "lev", "level", "deptht", "depthu")
TIME_NAMES = ("ocean_time", "time", "scrum_time", "t")
LENGTH_UNITS = {
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
    "km": 1000.0, "kilometer": 1000.0, "kilometers": 1000.0, "kilometre": 1000.0,
    "kilometres": 1000.0, "cm": 0.01, "centimeter": 0.01, "centimeters": 0.01,
    "ft": 0.3048, "feet": 0.3048, "foot": 0.3048, "fathom": 1.8288, "fathoms": 1.8288,
}
SPEED_UNITS = {
    "m/s": 1.0, "m s-1": 1.0, "m s**-1": 1.0, "meter second-1": 1.0, "meters second-1": 1.0,
    "meter/second": 1.0, "meters/second": 1.0, "metre second-1": 1.0, "ms-1": 1.0,
    "cm/s": 0.01, "cm s-1": 0.01, "centimeter second-1": 0.01, "knots": 0.514444, "kt": 0.514444,
}
TIME_UNITS = {
    "s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "min": 60.0, "minute": 60.0,
    "minutes": 60.0, "h": 3600.0, "hr": 3600.0, "hour": 3600.0, "hours": 3600.0,
    "d": 86400.0, "day": 86400.0, "days": 86400.0,
}


@dataclass
class ModelData:
    """Currents of one model file at its cell centres (geographic), before resampling."""

    lon: np.ndarray  # (ny, nx) degrees east
    lat: np.ndarray  # (ny, nx) degrees north
    times: np.ndarray  # (nt,) seconds on the file's time axis
    east: np.ndarray  # (nt, K, ny, nx) m/s, land filled from the nearest water
    north: np.ndarray  # (nt, K, ny, nx)
    elev: np.ndarray  # (K,) or (nt, K, ny, nx): metres above mean sea level, increasing in K
    water: np.ndarray  # (ny, nx) bool
    depth: np.ndarray | None  # (ny, nx) seabed depth below sea level (ROMS `h`), else None
    kind: str  # "roms" or "cf"
    source: str
    vtransform: int | None = None

    @property
    def extent(self) -> str:
        return (
            f"lon {np.nanmin(self.lon):.2f}..{np.nanmax(self.lon):.2f}, "
            f"lat {np.nanmin(self.lat):.2f}..{np.nanmax(self.lat):.2f}"
        )


# -------------------------------------------------------------------------------------------------
# Opening
# -------------------------------------------------------------------------------------------------


def open_dataset(path: str | Path) -> Any:
    """xarray dataset of a netCDF-3 (scipy engine) or netCDF-4/HDF5 (h5netcdf engine) file."""
    import xarray as xr

    file = readable_file(path, "ocean model file", CurrentsError)
    with open(file, "rb") as f:
        magic = f.read(8)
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


def _is_roms(ds: Any) -> bool:
    return "u" in ds and "v" in ds and "xi_u" in ds["u"].dims and "eta_v" in ds["v"].dims


def read_model(path: str | Path, grid: str | Path | None = None) -> ModelData:
    """ROMS/CROCO (staggered u/v, s-levels, masks) or a CF gridded product (lon/lat/depth/time)."""
    ds = open_dataset(path)
    name = Path(path).name
    try:
        if grid is not None:
            gds = open_dataset(grid)
            missing = [v for v in gds.variables if v not in ds.variables]
            ds = ds.assign({v: gds[v] for v in missing if set(gds[v].dims) <= set(ds.dims) | set(gds[v].dims)})
        if _is_roms(ds):
            return _read_roms(ds, name)
        return _read_cf(ds, name)
    except CurrentsError:
        raise
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise CurrentsError(f"ocean model file {name}: {reason}") from None
    finally:
        ds.close()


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


def _times(ds: Any, dims: tuple[str, ...], name: str) -> np.ndarray:
    tdim = dims[0]
    tname = next((t for t in TIME_NAMES if t in ds.variables and ds[t].dims == (tdim,)), None)
    if tname is None:
        tname = tdim if tdim in ds.variables else None
    if tname is None:
        return np.arange(ds.sizes[tdim], dtype=float)
    factor = unit_factor(ds[tname].attrs, TIME_UNITS, 1.0, f"{name}: time variable {tname!r}")
    times = np.asarray(ds[tname].values, float) * factor
    if len(times) > 1 and not np.all(np.diff(times) > 0):
        raise CurrentsError(f"{name}: the record times are not increasing")
    return times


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


def _read_roms(ds: Any, name: str) -> ModelData:
    for var in ("h", "lon_rho", "lat_rho", "s_rho"):
        if var not in ds.variables:
            raise CurrentsError(
                f"{name}: a ROMS/CROCO file needs {var!r} (pass grid=<the grid file> if it is there)"
            )
    u = ds["u"]
    v = ds["v"]
    if u.ndim == 3:  # (time, eta, xi) without levels: a single layer
        u = u.expand_dims("s_rho", axis=1)
        v = v.expand_dims("s_rho", axis=1)
    if u.ndim != 4 or v.ndim != 4:
        raise CurrentsError(f"{name}: u and v must be (time, s_rho, eta, xi), got {u.dims}")
    factor_u = unit_factor(u.attrs, SPEED_UNITS, 1.0, f"{name}: u")
    factor_v = unit_factor(v.attrs, SPEED_UNITS, 1.0, f"{name}: v")
    uu = np.asarray(u.values, float) * factor_u
    vv = np.asarray(v.values, float) * factor_v
    lon = np.asarray(ds["lon_rho"].values, float)
    lat = np.asarray(ds["lat_rho"].values, float)
    h = np.asarray(ds["h"].values, float)
    ny, nx = lon.shape
    if uu.shape[2:] != (ny, nx - 1) or vv.shape[2:] != (ny - 1, nx):
        raise CurrentsError(
            f"{name}: u {uu.shape} and v {vv.shape} are not on the Arakawa-C points of a "
            f"{ny} x {nx} rho grid"
        )
    mask = np.asarray(ds["mask_rho"].values, float) if "mask_rho" in ds else np.ones((ny, nx))
    mask = np.nan_to_num(mask) > 0.5
    mask_u = np.asarray(ds["mask_u"].values, float) > 0.5 if "mask_u" in ds else mask[:, :-1] & mask[:, 1:]
    mask_v = np.asarray(ds["mask_v"].values, float) > 0.5 if "mask_v" in ds else mask[:-1] & mask[1:]
    for label, vals, m in (("u", uu, mask_u), ("v", vv, mask_v)):
        bad = int((~np.isfinite(vals) & m[None, None]).sum())
        if bad:
            raise CurrentsError(f"{name}: {bad} {label} values are NaN or missing in the water")
    u_rho = _to_rho(uu, mask_u, axis=-1)
    v_rho = _to_rho(vv, mask_v, axis=-2)
    angle = np.asarray(ds["angle"].values, float) if "angle" in ds else np.zeros((ny, nx))
    if "angle" in ds and _text(ds["angle"].attrs.get("units", "radians")).startswith("deg"):
        angle = np.radians(angle)
    # grid (xi, eta) components to east/north: rotate by the angle between XI and EAST
    east = u_rho * np.cos(angle) - v_rho * np.sin(angle)
    north = u_rho * np.sin(angle) + v_rho * np.cos(angle)
    s = np.atleast_1d(np.asarray(ds["s_rho"].values, float))
    cs_name = "Cs_rho" if "Cs_rho" in ds.variables else "Cs_r" if "Cs_r" in ds.variables else None
    if cs_name is not None:
        cs = np.atleast_1d(np.asarray(ds[cs_name].values, float))
    elif "Cs_rho" in ds.attrs:
        cs = np.atleast_1d(np.asarray(ds.attrs["Cs_rho"], float))
    else:
        raise CurrentsError(f"{name}: no Cs_rho stretching curve for the s-levels")
    if len(cs) != len(s) or len(s) != uu.shape[1]:
        raise CurrentsError(f"{name}: {len(s)} s-levels, {len(cs)} Cs values, u has {uu.shape[1]}")
    hc = _value(ds, "hc")
    if hc is None:
        raise CurrentsError(f"{name}: no hc (critical depth) for the s-levels")
    vt = _vtransform(ds)
    times = _times(ds, u.dims, name)
    nt = len(times)
    zeta = np.asarray(ds["zeta"].values, float) if "zeta" in ds else np.zeros((nt, ny, nx))
    zeta = np.nan_to_num(zeta.reshape(nt, ny, nx))
    safe_h = np.where(h > 0, h, 1.0)
    elev = roms_level_elevations(safe_h, zeta, s, cs, float(hc), vt)
    order = np.argsort(s)
    east, north, elev = east[:, order], north[:, order], elev[:, order]
    east, north = fill_from_water(east, mask), fill_from_water(north, mask)
    return ModelData(lon, lat, times, east, north, elev, mask, h, "roms", name, vt)


# -------------------------------------------------------------------------------------------------
# CF gridded products (HYCOM, CMEMS)
# -------------------------------------------------------------------------------------------------


def _read_cf(ds: Any, name: str) -> ModelData:
    en = _find(ds, EAST_NAMES, EAST_STANDARD)
    nn = _find(ds, NORTH_NAMES, NORTH_STANDARD)
    if en is None or nn is None:
        raise CurrentsError(
            f"{name} has no current velocities: looked for ROMS u/v on xi_u/eta_v points, "
            "uo/vo, water_u/water_v, or standard names eastward/northward_sea_water_velocity"
        )
    u, v = ds[en], ds[nn]
    if u.dims != v.dims:
        raise CurrentsError(f"{name}: {en} and {nn} have different dimensions")
    dims = list(u.dims)
    lon_dim = next((d for d in dims if d.lower() in LON_NAMES), None)
    lat_dim = next((d for d in dims if d.lower() in LAT_NAMES), None)
    if lon_dim is None or lat_dim is None:
        raise CurrentsError(f"{name}: {en} has no lon/lat dimensions ({', '.join(dims)})")
    depth_dim = next((d for d in dims if d.lower() in DEPTH_NAMES), None)
    time_dim = next((d for d in dims if d not in (lon_dim, lat_dim, depth_dim)), None)
    extra = [d for d in dims if d not in (lon_dim, lat_dim, depth_dim, time_dim)]
    if extra:
        raise CurrentsError(f"{name}: {en} has unexpected dimensions {extra}")
    order = [d for d in (time_dim, depth_dim, lat_dim, lon_dim) if d is not None]
    u, v = u.transpose(*order), v.transpose(*order)
    uu = np.asarray(u.values, float) * unit_factor(u.attrs, SPEED_UNITS, 1.0, f"{name}: {en}")
    vv = np.asarray(v.values, float) * unit_factor(v.attrs, SPEED_UNITS, 1.0, f"{name}: {nn}")
    if time_dim is None:
        uu, vv = uu[None], vv[None]
    if depth_dim is None:
        uu, vv = uu[:, None], vv[:, None]
    lon1 = np.asarray(ds[lon_dim].values, float)
    lat1 = np.asarray(ds[lat_dim].values, float)
    if lon1.ndim != 1 or lat1.ndim != 1:
        raise CurrentsError(f"{name}: lon/lat coordinates must be 1-D for a CF product")
    if depth_dim is not None and depth_dim in ds.variables:
        dvar = ds[depth_dim]
        depth = np.asarray(dvar.values, float) * unit_factor(
            dvar.attrs, LENGTH_UNITS, 1.0, f"{name}: {depth_dim}"
        )
        positive = _text(dvar.attrs.get("positive", "down")).lower()
        elev = depth if positive == "up" else -depth
    else:
        elev = np.zeros(uu.shape[1])
    times = _times(ds, (time_dim,), name) if time_dim is not None else np.zeros(1)
    # order: levels increasing in elevation, lon/lat increasing
    k_order = np.argsort(elev)
    elev = elev[k_order]
    uu, vv = uu[:, k_order], vv[:, k_order]
    if lon1[-1] < lon1[0]:
        lon1, uu, vv = lon1[::-1], uu[..., ::-1], vv[..., ::-1]
    if lat1[-1] < lat1[0]:
        lat1, uu, vv = lat1[::-1], uu[..., ::-1, :], vv[..., ::-1, :]
    valid = np.isfinite(uu) & np.isfinite(vv)
    water = valid[:, -1].any(axis=0)  # a column with data at its top level is water
    _check_cf_holes(valid, water, name)
    uu = _hold_deepest(uu, valid)
    vv = _hold_deepest(vv, valid)
    uu, vv = fill_from_water(uu, water), fill_from_water(vv, water)
    lon, lat = np.meshgrid(lon1, lat1)
    return ModelData(lon, lat, times, uu, vv, elev, water, None, "cf", name)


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


def fill_from_water(values: np.ndarray, water: np.ndarray) -> np.ndarray:
    """Land (and any NaN left) takes the nearest water value: for interpolation, not as data."""
    finite = np.all(np.isfinite(values.reshape(-1, *water.shape)), axis=0)
    known = water & finite
    if not known.any():
        return np.where(np.isfinite(values), values, 0.0)
    _, (jj, ii) = distance_transform_edt(~known, return_indices=True)
    return values[..., jj, ii]


# -------------------------------------------------------------------------------------------------
# Resampling onto the world grid
# -------------------------------------------------------------------------------------------------


class IndexMap:
    """Fractional (i, j) indices of regular world grid points in a (curvilinear) source grid.

    Each world point is mapped back to lon/lat (inverse projection). On a grid whose longitudes
    vary only along i and latitudes only along j (regular lon/lat grids, most ROMS grids) the
    indices come from the 1-D axes exactly; on a truly curvilinear grid they are interpolated
    linearly on a triangulation of the source lon/lat (exact at the source points). Values are
    then sampled bilinearly in index space. Points outside the source grid are `outside`.
    """

    def __init__(
        self, lon: np.ndarray, lat: np.ndarray, frame: GeoFrame, x: np.ndarray, y: np.ndarray
    ):
        ny, nx = lon.shape
        gx, gy = np.meshgrid(x, y)
        tlon, tlat = frame.to_lonlat(gx, gy)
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
