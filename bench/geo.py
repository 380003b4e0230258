"""Geographic frames: longitude/latitude to world metres with a local projection (pyproj).

A world built from a geographic grid (degrees) is projected with an azimuthal equidistant
projection about the centre of its extent on the WGS84 ellipsoid: distances and directions from
the centre are exact, and the scale error grows with the angular distance c from it as about
c / sin(c) - 1 (0.1 % at 500 km, 1 % at 1,600 km, 5 % at 3,450 km or 31 degrees). The frame says
how large that error is over the grid (`scale_error`), and how far grid north turns from true
north (`convergence`), which east/north current components must be rotated by to become world
x/y components.

Longitudes come in two conventions, -180..180 and 0..360, and a grid may cross the antimeridian
(170..190, or 170..180, -180..-170 as a -180..180 file writes it) or the prime meridian (a
0..360 file's 350..360, 0..10). Nothing here compares absolute longitudes: a grid's axis is
unwrapped (`unwrap_longitudes`), and longitudes out of a frame lie within 180 degrees of its
centre (`GeoFrame.lon_near`), so they never jump inside a regional world. Reports give them in
the convention of the data (`GeoFrame.lon_west`: -180 or 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

# Above this scale error (percent) an azimuthal equidistant world is refused: about 31 degrees of
# arc (3,450 km) from the centre to the farthest grid point. Above WARN_SCALE_ERROR_PCT the world
# is built with a warning. docs/worlds.md gives the reasons.
MAX_SCALE_ERROR_PCT = 5.0
WARN_SCALE_ERROR_PCT = 1.0
POLE_MARGIN_DEG = 1e-6  # a latitude this close to +-90 is the pole


def lon_near(lon: Any, centre: float) -> np.ndarray:
    """`lon` moved by whole turns into [centre - 180, centre + 180); values already there are
    returned unchanged (bit for bit)."""
    lon = np.asarray(lon, dtype=float)
    turns = np.floor((lon - centre + 180.0) / 360.0)
    return np.where(turns == 0.0, lon, lon - 360.0 * turns)


def convention_west(lon: Any) -> float:
    """The west end of the data's longitude convention: 0 (0..360) when any value is above 180,
    else -180 (-180..180)."""
    return 0.0 if float(np.nanmax(np.asarray(lon, dtype=float))) > 180.0 else -180.0


def in_convention(lon: Any, west: float, east_edge: bool = False) -> np.ndarray:
    """`lon` in [west, west + 360); an east edge in (west, west + 360], so 170..180 stays so."""
    lon = np.asarray(lon, dtype=float)
    out = lon_near(lon, west + 180.0)
    if east_edge:
        out = np.where(out == west, out + 360.0, out)
    return out


def check_lonlat(lon: np.ndarray, lat: np.ndarray) -> None:
    """Longitudes within -180..360 and latitudes within -90..90, all finite (ValueError)."""
    for name, values, low, high in (("longitude", lon, -180.0, 360.0), ("latitude", lat, -90.0, 90.0)):
        values = np.asarray(values, dtype=float)
        if values.size == 0:
            raise ValueError(f"the grid has no {name}s")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name}s contain missing (NaN) or infinite values")
        outside = np.maximum(low - values, values - high)
        if outside.max() > 0:
            raise ValueError(
                f"{name} {values.flat[int(np.argmax(outside))]:g} is outside {low:g}..{high:g} degrees (wrong units, or not a "
                "geographic grid: pass geographic=false)"
            )


def unwrap_longitudes(lon: np.ndarray) -> np.ndarray:
    """A longitude axis without jumps of a whole turn (170, 180, -170 -> 170, 180, 190), so it can
    be checked for order and interpolated; unchanged where it has no jump."""
    lon = np.asarray(lon, dtype=float)
    if lon.size < 2 or np.all(np.abs(np.diff(lon)) <= 180.0):
        return lon
    return np.unwrap(lon, period=360.0)


@dataclass(eq=False)
class GeoFrame:
    """World x/y (metres east/north of the world origin) <-> lon/lat (degrees, WGS84).

    `lon0`, `lat0` is the projection centre; world x = projected x - `x_offset` (and y alike), so
    the world origin can be the south-west corner of the data. Longitudes out of `to_lonlat` are
    within 180 degrees of `lon0` (continuous across the world, whatever meridian it crosses);
    `lon_west` is the data's convention (-180: -180..180, 0: 0..360), used to report them.
    """

    lon0: float
    lat0: float
    x_offset: float = 0.0
    y_offset: float = 0.0
    lon_west: float = -180.0

    @property
    def convention(self) -> str:
        return "0..360" if self.lon_west == 0.0 else "-180..180"

    @property
    def description(self) -> str:
        lon0 = float(in_convention(self.lon0, self.lon_west))
        return f"azimuthal equidistant about ({lon0:.4f} E, {self.lat0:.4f} N), WGS84"

    @cached_property
    def _crs(self) -> Any:
        import pyproj

        return pyproj.CRS(
            proj="aeqd", lat_0=float(self.lat0), lon_0=float(self.lon0), ellps="WGS84", units="m"
        )

    @cached_property
    def _forward(self) -> Any:
        import pyproj

        return pyproj.Transformer.from_crs("EPSG:4326", self._crs, always_xy=True)

    @cached_property
    def _inverse(self) -> Any:
        import pyproj

        return pyproj.Transformer.from_crs(self._crs, "EPSG:4326", always_xy=True)

    _FIELDS = ("lon0", "lat0", "x_offset", "y_offset", "lon_west")

    def __getstate__(self) -> dict[str, Any]:  # transformers are rebuilt after unpickling
        return {k: getattr(self, k) for k in self._FIELDS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update({"lon_west": -180.0, **state})  # frames pickled before lon_west

    def lon_near(self, lon: Any) -> np.ndarray:
        """Longitudes in this frame's window (within 180 degrees of `lon0`)."""
        return lon_near(lon, float(self.lon0))

    def to_world(self, lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]:
        x, y = self._forward.transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(x) - self.x_offset, np.asarray(y) - self.y_offset

    def to_lonlat(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        lon, lat = self._inverse.transform(
            np.asarray(x, float) + self.x_offset, np.asarray(y, float) + self.y_offset
        )
        return self.lon_near(lon), np.asarray(lat)

    def lon_range(self, lon: Any) -> list[float]:
        """[west, east] edges of frame longitudes in the data's convention; west > east when the
        range crosses the convention's seam (the antimeridian for -180..180)."""
        lon = self.lon_near(lon)
        return [float(in_convention(np.min(lon), self.lon_west)),
                float(in_convention(np.max(lon), self.lon_west, east_edge=True))]

    def convergence(self, lon: Any, lat: Any) -> np.ndarray:
        """Angle (radians, counter-clockwise) from world +y to true north at each point.

        An (east, north) vector becomes world (x, y) by rotating it by this angle.
        """
        factors = self._factors(lon, lat)
        # PROJ's meridian convergence, checked against projected meridians: the counter-clockwise
        # angle from grid north (world +y) to true north
        gamma = np.radians(np.asarray(factors.meridian_convergence, float))
        return gamma.reshape(np.shape(lon))

    def scale_error(self, lon: Any, lat: Any) -> float:
        """Largest relative scale error (meridional or parallel) at the given points, as a
        fraction (0.01 is 1 %)."""
        factors = self._factors(lon, lat)
        h = np.asarray(factors.meridional_scale, float)
        k = np.asarray(factors.parallel_scale, float)
        return float(np.nanmax(np.maximum(np.abs(h - 1.0), np.abs(k - 1.0))))

    def _factors(self, lon: Any, lat: Any) -> Any:
        import pyproj

        return pyproj.Proj(self._crs).get_factors(
            np.asarray(lon, float).ravel(), np.asarray(lat, float).ravel()
        )

    def to_dict(self) -> dict[str, Any]:
        """Everything that defines the frame (a report can draw a graticule from it)."""
        return {
            "projection": self.description,
            "lon0": float(self.lon0),
            "lat0": float(self.lat0),
            "x_offset": float(self.x_offset),
            "y_offset": float(self.y_offset),
            "lon_convention": self.convention,
        }


def _edges(values: np.ndarray) -> np.ndarray:
    """The outer ring of a 2-D array (all of a 1-D one)."""
    if values.ndim < 2:
        return values.ravel()
    return np.concatenate([values[0], values[-1], values[:, 0], values[:, -1]])


def frame_for(
    lon: np.ndarray,
    lat: np.ndarray,
    max_scale_error_pct: float = MAX_SCALE_ERROR_PCT,
    lon_west: float | None = None,
) -> GeoFrame:
    """A frame centred on the extent of the given points, origin at their projected SW corner.

    The points' longitudes may be in either convention, cross either seam and be unwrapped
    (170..190 from a -180..180 file: `lon_west` gives the convention to report them in; None:
    the points' own; `check_lonlat` checks values as written). A grid that reaches a pole, spans 180
    degrees of longitude or more, or whose farthest point has a scale error above
    `max_scale_error_pct` is refused (ValueError): one azimuthal projection would distort it.
    """
    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    if lon.size == 0 or not (np.all(np.isfinite(lon)) and np.all(np.isfinite(lat))):
        raise ValueError("the longitudes or latitudes are empty or contain NaN or infinite values")
    west = convention_west(lon) if lon_west is None else float(lon_west)
    near = lon_near(lon, float(lon.flat[0]))  # a regional grid spans under 180 degrees from any point
    lo, hi = float(near.min()), float(near.max())
    if float(np.max(np.abs(lat))) >= 90.0 - POLE_MARGIN_DEG:
        raise ValueError(
            "the grid reaches a pole (latitude +-90), where a longitude/latitude grid degenerates: "
            "crop it, or give a projected grid (x/y in metres, e.g. polar stereographic)"
        )
    if hi - lo >= 180.0:
        raise ValueError(
            f"the grid spans {hi - lo:.0f} degrees of longitude (a global or hemispheric grid); "
            "one azimuthal projection cannot serve it: crop the region to plan in"
        )
    lon0 = float(in_convention((lo + hi) / 2.0, west))
    lat0 = float((lat.min() + lat.max()) / 2.0)
    frame = GeoFrame(lon0, lat0, lon_west=west)
    error_pct = 100.0 * frame.scale_error(_edges(lon), _edges(lat))
    if not error_pct <= max_scale_error_pct:
        raise ValueError(
            f"the grid is too large for one azimuthal projection: its scale error reaches "
            f"{error_pct:.1f} % at the edges (limit {max_scale_error_pct:g} %, about 31 degrees "
            "from the centre at 5 %); crop the region"
        )
    x, y = frame.to_world(lon, lat)
    return GeoFrame(lon0, lat0, float(np.nanmin(x)), float(np.nanmin(y)), west)


def rotate_east_north(
    east: np.ndarray, north: np.ndarray, angle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) components of an (east, north) vector, `angle` from `GeoFrame.convergence`."""
    c, s = np.cos(angle), np.sin(angle)
    return c * east - s * north, s * east + c * north
