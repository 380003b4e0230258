"""Shared pieces of the built-in worlds: parameter parsing, terrain generators, endpoint choice.

Everything here is vectorised numpy and deterministic given a `numpy.random.Generator`, so a world
built twice from the same seed has identical heights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.ndimage import maximum_filter

from bench.errors import WorldError, in_context
from bench.geo import GeoFrame
from bench.lattice import check_lattice_size
from bench.params import Interval, Vector
from bench.terrain import Heightfield
from bench.world import World, parse_point

if TYPE_CHECKING:
    from bench.vehicle import Vehicle

# Constraints shared by the built-in worlds (metres). 1e7 m is about the Earth's quarter meridian:
# larger coordinates, extents or spacings are typos, and would only overflow the grids.
MAX_COORDINATE = 1e7
SEED = Interval(0, 2**63 - 1, integer=True)
POINT = Vector(3, -MAX_COORDINATE, MAX_COORDINATE, form="x,y,z in metres")  # start, goal, offset
SPACING = Vector(3, high=MAX_COORDINATE, positive=True, form="three spacings x,y,z in metres")
EXTENT = Vector(3, high=MAX_COORDINATE, positive=True)  # x, y, z size of a procedural world
ENDPOINTS = {"start": POINT, "goal": POINT, "lattice_spacing": SPACING}
GEO_POINT = Vector(3, -12_000.0, 12_000.0, form="lon,lat,depth_m (degrees, degrees, metres below sea level)")

DEFAULT_RADIUS = 100.0  # safety radius (m) the default start and goal are chosen for
DEFAULT_CLEARANCE = 300.0  # wanted gap (m) between that sphere and the seabed at start and goal


@dataclass(frozen=True)
class Room:
    """What a default start or goal leaves room for: a sphere of `radius` with `clearance` to
    the seabed (relaxed to a half and a quarter where no node offers it), under the surface.

    `Room()` is the fixed 100 m sphere of the procedural and paper worlds. `Room.for_vehicle`
    is an experiment's vehicle: its safety radius, its depth band, and a ladder that keeps
    halving the clearance down to the least gap the vehicle needs (`min_gap`: its minimum
    altitude above the seabed, and at least 5 % of its radius), so a small vehicle on a shallow
    shelf still gets endpoints.
    """

    radius: float = DEFAULT_RADIUS
    clearance: float = DEFAULT_CLEARANCE
    min_gap: float | None = None  # None: the ladder stops at clearance / 4
    min_depth: float = 0.0  # metres below the surface of the sphere's centre
    max_depth: float = math.inf

    @classmethod
    def for_vehicle(cls, vehicle: Vehicle | None) -> Room:
        if vehicle is None:
            return cls()
        radius = float(vehicle.safety_radius)
        return cls(
            radius=radius,
            min_gap=max(float(vehicle.min_altitude) - radius, 0.05 * radius),
            min_depth=float(vehicle.min_depth),
            max_depth=float(vehicle.max_depth),
        )

    def gaps(self) -> list[float]:
        """The clearances tried, largest first."""
        out = [self.clearance, self.clearance / 2, self.clearance / 4]
        if self.min_gap is not None:
            while out[-1] / 2 > self.min_gap:
                out.append(out[-1] / 2)
            if out[-1] > self.min_gap:
                out.append(self.min_gap)
        return out

    def describe(self) -> str:
        band = ""
        if self.min_depth > 0 or math.isfinite(self.max_depth):
            band = f" between {self.min_depth:g} and {self.max_depth:g} m below sea level"
        return f"a {self.radius:g} m sphere in the water{band}"


# -- parameters -------------------------------------------------------------------------------------
def parse_vector(value: Any, n: int, label: str, positive: bool = True) -> np.ndarray:
    """An "a,b,c" string or an n-sequence of finite numbers (positive unless told otherwise)."""
    parts = value.replace(" ", "").split(",") if isinstance(value, str) else value
    try:
        vec = np.array([float(p) for p in parts], dtype=float)
    except (TypeError, ValueError):
        raise WorldError(f"{label} must be {n} comma-separated numbers, got {value!r}") from None
    if vec.shape != (n,) or not np.all(np.isfinite(vec)):
        raise WorldError(f"{label} must be {n} finite numbers, got {value!r}")
    if positive and np.any(vec <= 0):
        raise WorldError(f"{label} must be positive, got {value!r}")
    return vec


def parse_range(value: Any, label: str, low: float = 0.0) -> tuple[float, float]:
    """A (min, max) pair with low <= min <= max."""
    lo, hi = parse_vector(value, 2, label, positive=False)
    if lo < low or hi < lo:
        raise WorldError(f"{label} must be 'min,max' with {low:g} <= min <= max, got {value!r}")
    return float(lo), float(hi)


def parse_spacing(value: Any, default: Sequence[float]) -> np.ndarray:
    return parse_vector(default if value is None else value, 3, "lattice_spacing")


def grid_axes(length_x: float, length_y: float, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid coordinates from 0 to the extent with (about) `resolution` metres between samples."""
    if not (np.isfinite(resolution) and resolution > 0):
        raise WorldError(f"resolution must be a positive number of metres, got {resolution!r}")
    nx = max(2, int(round(length_x / resolution)) + 1)
    ny = max(2, int(round(length_y / resolution)) + 1)
    if nx * ny > 4_000_000:
        raise WorldError(
            f"resolution {resolution:g} m gives a {nx} x {ny} height grid; use a coarser resolution"
        )
    return np.linspace(0.0, length_x, nx), np.linspace(0.0, length_y, ny)


# -- generators -------------------------------------------------------------------------------------
def smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def fbm(
    rng: np.random.Generator,
    shape: tuple[int, int],
    spacing: float,
    hurst: float,
    octaves: int,
    largest: float,
) -> np.ndarray:
    """Fractional Brownian surface by spectral synthesis, scaled to [0, 1].

    Amplitudes fall as f^-(H+1) (power f^-(2H+2), the 2-D fBm spectrum) between the wavelength
    `largest` and `largest / 2**octaves`; the surface is synthesised on a grid twice as large and
    cropped so that it does not wrap around at the edges.
    """
    ny, nx = shape
    py, px = 2 * ny, 2 * nx
    fx = np.fft.rfftfreq(px, d=spacing)
    fy = np.fft.fftfreq(py, d=spacing)
    f = np.hypot(fx[None, :], fy[:, None])
    f_low = 1.0 / largest
    f_high = f_low * 2.0**octaves
    band = (f >= f_low * 0.999) & (f <= f_high)
    amp = np.zeros_like(f)
    amp[band] = f[band] ** -(hurst + 1.0)
    coeff = amp * (rng.standard_normal(f.shape) + 1j * rng.standard_normal(f.shape))
    surface = np.fft.irfft2(coeff, s=(py, px))[:ny, :nx]
    span = surface.max() - surface.min()
    if span <= 0:  # no frequency in band (a grid smaller than one wavelength): flat
        return np.zeros(shape)
    return (surface - surface.min()) / span


def gaussian_hills(
    gx: np.ndarray,
    gy: np.ndarray,
    centres: np.ndarray,
    heights: np.ndarray,
    sigmas: np.ndarray,
) -> np.ndarray:
    """Upper envelope (max) of isotropic Gaussian hills, so that hills never stack up."""
    out = np.zeros_like(gx)
    for (cx, cy), h, s in zip(centres, heights, sigmas, strict=True):
        reach = 4.0 * s  # only touch the window where the hill is above 0.03 % of its height
        cols = (gx[0] >= cx - reach) & (gx[0] <= cx + reach)
        rows = (gy[:, 0] >= cy - reach) & (gy[:, 0] <= cy + reach)
        if not cols.any() or not rows.any():
            continue
        win = np.ix_(rows, cols)
        d2 = (gx[win] - cx) ** 2 + (gy[win] - cy) ** 2
        out[win] = np.maximum(out[win], h * np.exp(-0.5 * d2 / s**2))
    return out


def place_away(
    rng: np.random.Generator,
    n: int,
    lo: np.ndarray,
    hi: np.ndarray,
    avoid: Sequence[np.ndarray],
    min_dist: float,
) -> np.ndarray:
    """`n` uniform points in the box [lo, hi] (2-D), none within `min_dist` of `avoid` points."""
    out = np.empty((0, 2))
    avoid_xy = np.array([a[:2] for a in avoid]) if len(avoid) else np.empty((0, 2))
    for _ in range(50):  # rejection sampling in batches; deterministic given rng
        cand = rng.uniform(lo, hi, size=(4 * n + 4, 2))
        if len(avoid_xy):
            d = np.linalg.norm(cand[:, None, :] - avoid_xy[None, :, :], axis=-1).min(axis=1)
            cand = cand[d >= min_dist]
        out = np.vstack([out, cand])[:n]
        if len(out) == n:
            break
    return out


# -- endpoints --------------------------------------------------------------------------------------
def column_max(hf: Heightfield, px: np.ndarray, py: np.ndarray, reach: float) -> np.ndarray:
    """Upper bound of the seabed within horizontal distance `reach` of each (px, py)."""
    cell = float(min(np.diff(hf.x).min(), np.diff(hf.y).min()))
    cells = int(np.ceil(reach / cell)) + 1
    table = maximum_filter(hf.cell_max, size=2 * cells + 1, mode="nearest")
    i, j = hf.cell_index(np.asarray(px, float), np.asarray(py, float))
    return table[j, i]


def straight_line_clear(
    hf: Heightfield, top: float, start: np.ndarray, goal: np.ndarray, radius: float
) -> bool:
    """Whether a `radius` sphere flown straight from `start` to `goal` surely misses the seabed
    and stays under the surface (`top`).

    The segment is sampled every half cell or finer. Every point of the sweep is within half a
    step of a sample, horizontally and vertically, so it is enough that each sample's sphere,
    lowered by half the vertical step, clears the seabed's upper bound within the radius plus
    half the horizontal step (`column_max`). Conservative: True means free; a line that only
    just clears may read as blocked.
    """
    a, b = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return False
    cell = float(min(np.diff(hf.x).min(), np.diff(hf.y).min()))
    n = max(2, int(np.ceil(2.0 * float(np.linalg.norm(b[:2] - a[:2])) / cell)) + 1)
    points = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    half_xy = float(np.linalg.norm(b[:2] - a[:2])) / (n - 1) / 2.0
    half_z = abs(float(b[2] - a[2])) / (n - 1) / 2.0
    floor = column_max(hf, points[:, 0], points[:, 1], float(radius) + half_xy)
    under = max(a[2], b[2]) + radius <= top
    return bool(under and np.all(points[:, 2] - half_z - radius > floor))


def node_grid(bounds: np.ndarray, spacing: np.ndarray) -> list[np.ndarray]:
    """Coordinates of the lattice planes along x, y and z (origin = bounds low corner)."""
    counts = np.floor((bounds[1] - bounds[0]) / spacing + 1e-9).astype(int) + 1
    return [bounds[0, a] + np.arange(counts[a]) * spacing[a] for a in range(3)]


def feasible_nodes(
    hf: Heightfield,
    bounds: np.ndarray,
    spacing: np.ndarray,
    target: np.ndarray,
    room: Room | None = None,
) -> np.ndarray:
    """Lattice nodes whose sphere has the room's clearance to the seabed and the surface, and
    lies in its depth band, nearest first.

    The clearance is reduced (`Room.gaps`) for shallow worlds where no node offers it.
    """
    room = Room() if room is None else room
    radius = room.radius
    xs, ys, zs = node_grid(bounds, spacing)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    floor = column_max(hf, gx, gy, radius + room.clearance)  # (nx, ny)
    top = bounds[1, 2]
    depth = top - zs
    in_band = (depth >= room.min_depth) & (depth <= room.max_depth)
    for gap in room.gaps():
        ok = (zs[None, None, :] - radius - gap >= floor[:, :, None]) & (
            zs[None, None, :] + radius + min(gap, radius) <= top
        ) & in_band[None, None, :]
        if ok.any():
            cand = np.argwhere(ok)
            pos = np.column_stack([xs[cand[:, 0]], ys[cand[:, 1]], zs[cand[:, 2]]])
            return pos[np.argsort(np.linalg.norm(pos - target, axis=1), kind="stable")]
    return np.empty((0, 3))


def feasible_node(
    hf: Heightfield,
    bounds: np.ndarray,
    spacing: np.ndarray,
    target: np.ndarray,
    label: str,
    room: Room | None = None,
) -> np.ndarray:
    """The feasible lattice node nearest `target` (see `feasible_nodes`)."""
    room = Room() if room is None else room
    cand = feasible_nodes(hf, bounds, spacing, target, room)
    if len(cand) == 0:
        raise WorldError(
            f"no lattice node has room for {room.describe()} for the default {label}; pass "
            f"{label}=x,y,z or a finer lattice_spacing"
        )
    return cand[0]


def resolve_endpoint(
    value: Any, default: np.ndarray, label: str, bounds: np.ndarray, hf: Heightfield
) -> np.ndarray:
    """A user-given endpoint must lie inside the bounds, in the water and above the seabed.

    The top of the bounds is the sea surface; messages give depths below it.
    """
    point = parse_point(value, label)
    if point is None:
        return default
    surface = float(bounds[1, 2])
    if np.any(point < bounds[0]) or np.any(point > bounds[1]):
        raise WorldError(
            f"{label} {point.tolist()} is outside the world bounds "
            f"{bounds[0].tolist()} .. {bounds[1].tolist()} (depth {surface - point[2]:.0f} m "
            "below sea level)"
        )
    seabed = float(hf.height_at(point[0], point[1]))
    if seabed >= surface:
        raise WorldError(f"{label} {point.tolist()} is on land")
    if point[2] <= seabed:
        raise WorldError(
            f"{label} {point.tolist()} is {surface - point[2]:.0f} m below sea level, below the "
            f"seabed, which is {surface - seabed:.0f} m deep there"
        )
    return point


def geo_endpoint(value: Any, label: str, geo: GeoFrame | None, surface: float) -> np.ndarray | None:
    """`lon,lat,depth_m` (depth positive down, metres below sea level) as a world point."""
    if value is None:
        return None
    if geo is None:
        raise WorldError(
            f"{label}_geo needs a world built from geographic data (lon/lat); give {label}=x,y,z"
        )
    try:
        lon, lat, depth = parse_vector(value, 3, f"{label}_geo", positive=False)
    except WorldError:
        raise WorldError(
            f"{label}_geo must be lon,lat,depth_m (depth in metres below sea level), got {value!r}"
        ) from None
    if not (-180.0 <= lon <= 360.0 and -90.0 <= lat <= 90.0) or depth < 0:
        raise WorldError(
            f"{label}_geo must be lon,lat,depth_m with depth >= 0 m below sea level, got {value!r}"
        )
    x, y = geo.to_world(lon, lat)
    return np.array([float(x), float(y), surface - float(depth)])


def problem_spacing(
    hf: Heightfield, top: float, start: np.ndarray | None, goal: np.ndarray | None
) -> np.ndarray:
    """Default lattice spacing: 20 planes between start and goal when both are known, else over
    the grid; lambda2 near lambda1 and dividing the y extent; lambda3 a tenth of the column.

    With both endpoints known, lambda1 = dx / n for the n in 16..24 that puts the start closest
    to a plane, so the planes (and the goal's plane) follow the problem, not the whole grid.
    """
    lx, ly = float(hf.x[-1] - hf.x[0]), float(hf.y[-1] - hf.y[0])
    column = float(top - hf.z.min())
    lam1 = lx / 20.0
    if start is not None and goal is not None and abs(goal[0] - start[0]) > 1e-6:
        dx = abs(float(goal[0] - start[0]))
        offset = float(min(start[0], goal[0]) - hf.x[0])
        best = min(
            range(16, 25), key=lambda n: (abs(offset * n / dx - round(offset * n / dx)), abs(n - 20))
        )
        lam1 = dx / best
    planes_y = max(2, int(round(ly / lam1)))
    return np.array([lam1, ly / planes_y, column / 10.0])


def default_targets(
    hf: Heightfield, bounds: np.ndarray, spacing: np.ndarray, radius: float = DEFAULT_RADIUS
) -> list[np.ndarray]:
    """West and east start/goal wishes: one plane in from the edge, mid-y, mid-water column."""
    xs, ys, _ = node_grid(bounds, spacing)
    i0, i1 = (1, len(xs) - 2) if len(xs) >= 3 else (0, len(xs) - 1)
    y_mid = ys[len(ys) // 2]
    out = []
    for x in (xs[i0], xs[i1]):
        seabed = float(column_max(hf, np.array([x]), np.array([y_mid]), radius)[0])
        seabed = min(max(seabed, bounds[0, 2]), bounds[1, 2])  # land: wish for the surface
        out.append(np.array([x, y_mid, (seabed + bounds[1, 2]) / 2.0]))
    return out


def assemble(
    name: str,
    hf: Heightfield,
    top: float,
    spacing: np.ndarray,
    start: Any,
    goal: Any,
    params: dict[str, Any],
    description: str,
    default_start: np.ndarray | None = None,
    default_goal: np.ndarray | None = None,
    geo: GeoFrame | None = None,
    info: dict[str, Any] | None = None,
    room: Room | None = None,
) -> World:
    """A `World` whose default endpoints are feasible lattice nodes nearest the wished positions,
    with `room` (default `Room()`) for the vehicle.

    A user-given endpoint that is unusable is a `WorldError` now; default endpoints that cannot
    be placed are recorded in `World.endpoint_problem` (raised by `check_endpoints`), so the
    world can still be summarised.
    """
    room = Room() if room is None else room
    x0, x1, y0, y1 = hf.extent
    bounds = np.array([[x0, y0, 0.0], [x1, y1, float(top)]])
    if not np.isfinite(top) or top <= 0:
        raise WorldError(f"world {name!r}: the top of the water column must be above z=0")
    check_lattice_size(bounds, spacing, f"the lattice of world {name!r}")  # before the node grids
    wishes = default_targets(hf, bounds, spacing, room.radius)
    wishes = [
        w if d is None else d for w, d in zip(wishes, (default_start, default_goal), strict=True)
    ]
    points = []
    problem = ""
    for label, value, wish in zip(("start", "goal"), (start, goal), wishes, strict=True):
        if value is None:
            try:
                points.append(feasible_node(hf, bounds, spacing, wish, label, room))
            except WorldError as exc:
                problem = problem or in_context(f"world {name!r}", str(exc))
                points.append(np.full(3, np.nan))
        else:
            points.append(resolve_endpoint(value, wish, label, bounds, hf))
    return World(
        name=name,
        heightfield=hf,
        bounds=bounds,
        start=points[0],
        goal=points[1],
        lattice_spacing=spacing,
        params=params,
        description=description,
        geo=geo,
        endpoint_problem=problem,
        info=dict(info or {}),
    )
