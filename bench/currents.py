"""Ocean current fields: (u, v, w) in m/s at world points (x, y, z) and times t (seconds).

A `CurrentField` is what costs and planners query; a `CurrentFactory` (a plugin, registered
through `bench_register_currents`) builds one for a world, so that analytic fields can scale to
the world's extent and model output can be reprojected into the world frame. Every query is
vectorised: `field.velocity(points, t)` takes points of shape (..., 3) and times that broadcast
against them, and returns (..., 3). NaN means "no water here": land, or outside the data.

What a fast evaluator needs besides the velocity:

- `steady`: the field does not change with time (costs need no departure time);
- `max_speed`: an upper bound of |(u, v, w)| over the world at all times (admissible heuristics);
- `length_scale_m` / `time_scale_s`: the scales over which the field changes (None: uniform in
  space / steady), from which costs choose their integration sub-step;
- `key`: the field's identity (cache keys for lattice edge tables), derived by the harness from
  the factory's id, its resolved parameters (files by content) and the world (`build_field`);
  a field nothing identifies gets a key of its own (`identity`), never another field's.

`GriddedField` is the one gridded representation (regular world x/y axes, terrain-following or
fixed levels, records in time); it is what model files are resampled to. Beyond its levels and
its records it extrapolates as its `depth_policy` and `time_policy` say (hold, refuse: NaN,
still water below a surface layer, periodic records), and `extrapolations` states, in one line
each, what a campaign's missions will meet of that (docs/currents.md).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit  # a dependency (the collision kernels need it too)

from bench.errors import CurrentsError
from bench.identity import object_identity, unique_token
from bench.params import Parameterized, _describe

if TYPE_CHECKING:
    from bench.vehicle import Vehicle
    from bench.world import World

DEPTH_POLICIES = ("hold", "refuse", "surface_layer")
TIME_POLICIES = ("hold", "refuse", "periodic")
NO_WATER = "no water in the current field (it is NaN there: land, or outside its data)"


class ExtrapolationWarning(UserWarning):
    """A current field used beyond its data (below its levels, after its records): one line."""


class CurrentField:
    """Base class: override `velocity`; set the attributes in `__init__`."""

    steady: bool = True
    max_speed: float = 0.0  # m/s, upper bound of the speed everywhere, at all times
    length_scale_m: float | None = None  # None: the same everywhere
    time_scale_s: float | None = None  # None: steady
    key: str = ""
    name: str = ""

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        """(..., 3) velocities (m/s, world x/y/z components) at (..., 3) points and times t."""
        raise NotImplementedError

    @property
    def uniform(self) -> bool:
        return self.length_scale_m is None

    def warm_up(self) -> None:
        """Compile (or load) the kernels `velocity` calls, before the first trial (as
        `bench.Planner.warm_up`); the harness calls it once per built field."""

    @property
    def identity(self) -> str:
        """The cache key of this field: `key` as derived by `build_field` (or given by whoever
        built it), else a token no other field shares."""
        if not self.key:
            self.key = unique_token(self)
        return self.key

    def no_data_reasons(self, points: np.ndarray, t: Any = 0.0) -> list[str]:
        """Why the field is NaN at each point ("" where it is not): land, outside the data."""
        c = np.asarray(self.velocity(np.asarray(points, float).reshape(-1, 3), t), float)
        return ["" if np.all(np.isfinite(v)) else NO_WATER for v in c]

    def extrapolations(
        self, world: World, vehicle: Vehicle, start_time_s: float, speed: float
    ) -> list[str]:
        """What missions of `vehicle` in `world` from `start_time_s` at through-water `speed`
        meet beyond the field's data, one line each (raises where the field refuses them).
        Analytic fields are defined everywhere: nothing."""
        return []

    def describe(self) -> dict[str, Any]:
        """Plain values for summaries and reports."""
        return {
            "currents": self.name or type(self).__name__,
            "steady": self.steady,
            "max_speed_m_s": float(self.max_speed),
            "length_scale_m": self.length_scale_m,
            "time_scale_s": self.time_scale_s,
        }

    def __repr__(self) -> str:
        return self.identity


class StillWater(CurrentField):
    """No current anywhere: the default."""

    name = "none"
    key = "none"

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        shape = np.broadcast_shapes(np.shape(points)[:-1], np.shape(t))
        return np.zeros((*shape, 3))


def still_water() -> CurrentField:
    return StillWater()


class CurrentFactory(Parameterized):
    """Base class of current plugins: parameters in `__init__`, the field built in `build`."""

    def build(self, world: World) -> CurrentField:
        raise NotImplementedError

    def field_key(self, world: World) -> str:
        """Identity of the field this factory builds for `world`: the factory's id and resolved
        parameters (files by content) and the world's content."""
        return f"{object_identity(self)}@{world.identity}"


def build_field(factory: CurrentFactory, world: World) -> CurrentField:
    """The field `factory` builds for `world`, its key derived (`field_key`), whatever the
    plugin wrote there: the one place fields are built."""
    built = factory.build(world)
    if isinstance(built, CurrentField):
        built.key = factory.field_key(world)
    return built


def no_data_along(field: CurrentField, a: np.ndarray, b: np.ndarray, t: Any = 0.0,
                  samples: int = 9) -> list[str]:
    """For each segment a[i] -> b[i]: why the field has no data at the first of `samples`
    equally spaced points where it is NaN, or "" where it has data at all of them."""
    a = np.asarray(a, float).reshape(-1, 3)
    b = np.asarray(b, float).reshape(-1, 3)
    frac = np.linspace(0.0, 1.0, samples)
    points = a[:, None] + frac[None, :, None] * (b - a)[:, None]
    with np.errstate(invalid="ignore"):
        nan = ~np.all(np.isfinite(field.velocity(points, t)), axis=-1)
    blocked = np.flatnonzero(nan.any(axis=1))
    out = [""] * len(a)
    if len(blocked):
        first = points[blocked, nan[blocked].argmax(axis=1)]
        for i, why in zip(blocked, field.no_data_reasons(first, t), strict=True):
            out[i] = why or NO_WATER
    return out


def why_infeasible(field: CurrentField, a: np.ndarray, b: np.ndarray, t: Any = 0.0,
                   at_most: int = 50_000) -> str:
    """Why segments that cannot be flown cannot, in words: no current data (land in the current
    file, outside its area, records or levels) or currents stronger than the vehicle. At most
    `at_most` of them are looked at (evenly spaced): the shares are of those."""
    a = np.asarray(a, float).reshape(-1, 3)
    b = np.asarray(b, float).reshape(-1, 3)
    if len(a) == 0:
        return ""
    pick = np.unique(np.linspace(0, len(a) - 1, min(len(a), at_most)).astype(np.int64))
    reasons = no_data_along(field, a[pick], b[pick], t)
    missing = [r for r in reasons if r]
    parts = []
    if missing:
        common = max(set(missing), key=missing.count)
        share = "all" if len(missing) == len(reasons) else f"{len(missing) / len(reasons):.0%}"
        parts.append(f"{share} of them meet no current data ({common})")
    strong = len(reasons) - len(missing)
    if strong:
        share = "all" if strong == len(reasons) else f"{strong / len(reasons):.0%}"
        parts.append(f"{share} of them meet currents across or against them stronger than the "
                     "vehicle's speed through the water")
    return "; ".join(parts)


# -- the field contract, checked before any trial --------------------------------------------------
CHECK_LIMIT_ENV = "BENCH_CURRENT_CHECK_TIMEOUT_S"
CHECK_LIMIT_S = 300.0  # the check's velocity calls; a first call may compile a kernel
SAMPLE_COLUMNS = 6  # sample columns per side of the world
SAMPLE_LEVELS = (0.05, 0.5, 0.95)  # heights in each water column, as fractions from the seabed up
STEADY_LAGS_S = (3600.0, 86400.0)  # a steady field must not change over these


def check_field(built: Any, world: World, t: float) -> None:
    """The contract of a built field, checked on a sample before any trial (one CurrentsError
    line): a `CurrentField` whose `max_speed` is finite and bounds the sampled speeds, `steady` a
    bool, `length_scale_m` / `time_scale_s` None or positive and finite; `velocity(points, t)`
    gives floats of the points' shape, the same values with `t` as one time or one per point,
    finite or NaN (no water), never infinite, at the start and goal finite; a steady field gives
    the same currents later. The sample: `SAMPLE_COLUMNS`^2 water columns over the world at
    `SAMPLE_LEVELS` of their depth, at the start time `t` (docs/currents.md)."""
    if not isinstance(built, CurrentField):
        raise CurrentsError(f"build() returned {type(built).__name__}, not a bench.CurrentField")
    _check_attributes(built)
    ends = np.stack([world.start, world.goal])
    velocity = _velocity(built, ends, t)
    for label, point, v in zip(("start", "goal"), ends, velocity, strict=True):
        if not np.all(np.isfinite(v)):
            why = built.no_data_reasons(point[None], t)[0] or NO_WATER
            where = ", ".join(f"{c:,.0f}" for c in point)
            raise CurrentsError(f"no current at the {label} ({where}) at start_time_s = {t:g} s: {why}")
    points = sample_points(world)
    grid = _velocity(built, points, t)
    speed = np.linalg.norm(np.nan_to_num(grid, nan=0.0), axis=-1)
    fastest = np.unravel_index(int(np.argmax(speed)), speed.shape)
    if not speed[fastest] <= built.max_speed * (1.0 + 1e-9) + 1e-12:
        raise CurrentsError(f"max_speed is {built.max_speed:g} m/s, but the current at "
                            f"{_where(points[fastest])} is {speed[fastest]:.4g} m/s: max_speed must "
                            "bound the speed everywhere (heuristics and sub-steps rely on it)")
    flat = points.reshape(-1, 3)
    per_point = _velocity(built, flat, np.full(len(flat), float(t)))
    _same(grid.reshape(-1, 3), per_point, flat, f"with t = {t:g} s as one number and as one time "
          "per point: times must broadcast against the points")
    if built.steady:
        for lag in STEADY_LAGS_S:
            _same(grid.reshape(-1, 3), _velocity(built, flat, t + lag), flat,
                  f"at t = {t:g} s and t = {t + lag:g} s, but the field says steady = True")


def sample_points(world: World) -> np.ndarray:
    """(levels, n, n, 3) points in the world's water columns (over land: at the surface)."""
    (x0, y0), (x1, y1) = world.bounds[0, :2], world.bounds[1, :2]
    n = SAMPLE_COLUMNS
    gx, gy = np.meshgrid(np.linspace(x0, x1, n + 2)[1:-1], np.linspace(y0, y1, n + 2)[1:-1])
    seabed = np.minimum(world.heightfield.height_at(gx, gy), world.surface_z)
    levels = np.asarray(SAMPLE_LEVELS)[:, None, None]
    z = seabed + levels * (world.surface_z - seabed)
    shape = z.shape
    return np.stack([np.broadcast_to(gx, shape), np.broadcast_to(gy, shape), z], axis=-1)


def _check_attributes(built: CurrentField) -> None:
    speed = built.max_speed
    if not (_real(speed) and math.isfinite(speed) and speed >= 0):
        raise CurrentsError(f"max_speed must be a finite number of m/s >= 0, got {_describe(speed)}")
    if not isinstance(built.steady, (bool, np.bool_)):
        raise CurrentsError(f"steady must be True or False, got {_describe(built.steady)}")
    for name in ("length_scale_m", "time_scale_s"):
        value = getattr(built, name)
        if value is not None and not (_real(value) and math.isfinite(value) and value > 0):
            raise CurrentsError(f"{name} must be None or a positive finite number, got {_describe(value)}")


def _real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _velocity(built: CurrentField, points: np.ndarray, t: Any) -> np.ndarray:
    """`built.velocity(points, t)`, checked: floats, the points' shape, no infinity."""
    out = np.asarray(built.velocity(points, t))
    if out.shape != points.shape:
        raise CurrentsError(f"velocity() returned shape {out.shape} for points of shape {points.shape}: "
                            "it must return (..., 3), one (u, v, w) per point")
    if out.dtype.kind != "f":
        raise CurrentsError(f"velocity() returned {out.dtype} values, not floats (m/s)")
    infinite = np.isinf(out).any(axis=-1)
    if infinite.any():
        at = np.unravel_index(int(np.argmax(infinite)), infinite.shape)
        raise CurrentsError(f"velocity() is infinite at {_where(points[at])}: a current is finite, "
                            "or NaN where there is no water")
    return out.astype(float, copy=False)


def _same(a: np.ndarray, b: np.ndarray, points: np.ndarray, how: str) -> None:
    close = np.isclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True).all(axis=-1)
    if not close.all():
        k = int(np.argmin(close))
        raise CurrentsError(f"velocity() differs at {_where(points[k])} ({_vector(a[k])} and "
                            f"{_vector(b[k])} m/s) {how}")


def _where(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.0f}" for v in point) + ") m"


def _vector(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{c:.4g}" for c in v) + ")"


def depth_below_surface(points: np.ndarray, surface_z: float) -> np.ndarray:
    """Metres below the sea surface (negative above it)."""
    return surface_z - np.asarray(points, dtype=float)[..., 2]


@dataclass(eq=False)
class GriddedField(CurrentField):
    """Currents sampled on a regular world x/y grid, on levels, at record times.

    `zlev` holds the world z of each level: shape (K,) for fixed levels, or (nt, K, ny, nx) for
    terrain-following levels that move with the free surface; levels increase with k. `uvw` has
    shape (nt, K, ny, nx, 3). `water[j, i]` is False on land: queries whose nearest grid column is
    land return NaN. Values are interpolated bilinearly in x/y, linearly between levels and
    linearly in time. Land cells must already hold values extrapolated from the water (so the
    coast does not blend in zeros); `water` decides what is land. Outside the grid the field is
    NaN.

    Beyond the lowest and the top level, `depth_policy`: "hold" the nearest level's value,
    "refuse" (NaN: no data), or "surface_layer": hold, and still water below world z
    `still_below_z`. Outside the records, `time_policy`: "hold" the first or last record,
    "refuse" (NaN), or "periodic": the records repeat every `period_s` (the first record follows
    the last `period_s - (times[-1] - times[0])` after it). `frozen`: one snapshot by choice
    (no records to extrapolate). `info` holds plain values for summaries and the manifest.
    """

    x: np.ndarray  # (nx,) regular, increasing
    y: np.ndarray  # (ny,) regular, increasing
    times: np.ndarray  # (nt,) increasing seconds
    zlev: np.ndarray  # (K,) or (nt, K, ny, nx)
    uvw: np.ndarray  # (nt, K, ny, nx, 3)
    water: np.ndarray  # (ny, nx) bool
    key: str = ""
    name: str = "gridded"
    info: dict[str, Any] = field(default_factory=dict)
    depth_policy: str = "hold"
    still_below_z: float | None = None  # surface_layer: world z below which the water is still
    time_policy: str = "hold"
    period_s: float | None = None  # periodic: the records' cycle
    frozen: bool = False
    records: tuple[float, float] = field(init=False, default=(0.0, 0.0))  # first, last record

    def __post_init__(self) -> None:
        self.x = np.asarray(self.x, float)
        self.y = np.asarray(self.y, float)
        self.times = np.ascontiguousarray(np.atleast_1d(np.asarray(self.times, float)))
        self.zlev = np.ascontiguousarray(self.zlev, dtype=float)
        self.uvw = np.ascontiguousarray(self.uvw, dtype=float)
        self.water = np.ascontiguousarray(self.water, dtype=bool)
        nt, nk, ny, nx = self.uvw.shape[:4]
        if self.uvw.shape != (nt, nk, ny, nx, 3) or (len(self.x), len(self.y)) != (nx, ny):
            raise ValueError(f"gridded currents of shape {self.uvw.shape} do not match the axes")
        if len(self.times) != nt or self.water.shape != (ny, nx):
            raise ValueError("gridded currents: times or water mask do not match the data")
        if self.zlev.shape not in ((nk,), (nt, nk, ny, nx)):
            raise ValueError(f"gridded currents: levels of shape {self.zlev.shape}")
        if self.depth_policy not in DEPTH_POLICIES or self.time_policy not in TIME_POLICIES:
            raise ValueError(f"gridded currents: policies {self.depth_policy!r}, {self.time_policy!r}")
        if (self.depth_policy == "surface_layer") != (self.still_below_z is not None):
            raise ValueError("gridded currents: still_below_z goes with depth_policy 'surface_layer'")
        self.records = (float(self.times[0]), float(self.times[-1]))
        if self.time_policy == "periodic":
            self._close_the_cycle()
            nt = len(self.times)
        self.dx = float(self.x[1] - self.x[0]) if nx > 1 else 1.0
        self.dy = float(self.y[1] - self.y[0]) if ny > 1 else 1.0
        self.steady = nt == 1 or bool(np.all(self.uvw == self.uvw[:1]))
        wet = self.uvw[:, :, self.water]
        self.max_speed = float(np.linalg.norm(wet, axis=-1).max(initial=0.0))
        self.length_scale_m = min(self.dx, self.dy)
        self.time_scale_s = None if self.steady else float(np.diff(self.times).min())
        for array in (self.x, self.y, self.times, self.zlev, self.uvw, self.water):
            array.flags.writeable = False  # one field serves every trial of a process

    def warm_up(self) -> None:
        centre = np.array([[self.x[len(self.x) // 2], self.y[len(self.y) // 2], 0.0]])
        self.velocity(centre, float(self.times[0]))

    def _close_the_cycle(self) -> None:
        """Periodic records: the first record again at times[0] + period_s (unless the last
        record already is that time), so interpolation runs from the last to the first."""
        span = float(self.times[-1] - self.times[0])
        period = self.period_s
        if len(self.times) == 1:  # one record repeating: the same at every time
            return
        if period is None or not math.isfinite(period) or period < span - 1e-9 or period <= 0:
            raise ValueError(f"gridded currents: period_s {period!r} is shorter than the records' span {span:g} s")
        if period > span + 1e-9:
            self.times = np.append(self.times, self.times[0] + period)
            self.uvw = np.ascontiguousarray(np.concatenate([self.uvw, self.uvw[:1]]))
            if self.zlev.ndim == 4:
                self.zlev = np.ascontiguousarray(np.concatenate([self.zlev, self.zlev[:1]]))

    def _field_times(self, t: np.ndarray) -> np.ndarray:
        if self.time_policy == "periodic" and len(self.times) > 1:
            t0 = self.times[0]
            return t0 + np.mod(t - t0, self.times[-1] - t0)
        return t

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        shape = np.broadcast_shapes(p.shape[:-1], np.shape(t))
        p = np.broadcast_to(p, (*shape, 3)).reshape(-1, 3)
        tt = np.broadcast_to(np.asarray(t, dtype=float), shape).reshape(-1)
        tt = np.ascontiguousarray(self._field_times(tt))
        out = np.empty((len(p), 3))
        fixed = self.zlev.ndim == 1
        refuse_t = self.time_policy == "refuse" and not self.frozen
        t_lo, t_hi = self.records if refuse_t else (-math.inf, math.inf)
        _gridded_velocity(
            np.ascontiguousarray(p[:, 0]),
            np.ascontiguousarray(p[:, 1]),
            np.ascontiguousarray(p[:, 2]),
            tt,
            float(self.x[0]),
            float(self.y[0]),
            self.dx,
            self.dy,
            self.times,
            self.zlev if fixed else _NO_LEVELS,
            _NO_GRID if fixed else self.zlev,
            fixed,
            self.uvw,
            self.water,
            t_lo,
            t_hi,
            self.depth_policy == "refuse",
            -math.inf if self.still_below_z is None else float(self.still_below_z),
            out,
        )
        return out.reshape(*shape, 3)

    # -- where the data ends ---------------------------------------------------------------------
    def no_data_reasons(self, points: np.ndarray, t: Any = 0.0) -> list[str]:
        p = np.asarray(points, float).reshape(-1, 3)
        tt = np.broadcast_to(np.asarray(t, float), (len(p),))
        c = self.velocity(p, tt)
        nx, ny = len(self.x), len(self.y)
        fx, fy = (p[:, 0] - self.x[0]) / self.dx, (p[:, 1] - self.y[0]) / self.dy
        inside = (fx >= -1e-9) & (fx <= nx - 1 + 1e-9) & (fy >= -1e-9) & (fy <= ny - 1 + 1e-9)
        jj = np.clip(np.rint(fy), 0, ny - 1).astype(np.int64)
        ii = np.clip(np.rint(fx), 0, nx - 1).astype(np.int64)
        land = ~self.water[jj, ii]
        late = (tt < self.records[0]) | (tt > self.records[1])
        source = self.info.get("source", self.name)
        out = []
        for n in range(len(p)):
            if np.all(np.isfinite(c[n])):
                out.append("")
            elif not inside[n]:
                out.append(f"outside the area of the current data ({source})")
            elif land[n]:
                out.append(f"land in the current data ({source}: no water there)")
            elif late[n] and self.time_policy == "refuse":
                span = self.info.get("time_span", f"t = {self.records[0]:g} .. {self.records[1]:g} s")
                out.append(f"outside the records of {source} ({span}; time_policy 'refuse')")
            else:
                out.append(f"beyond the levels of {source} (depth_policy 'refuse')")
        return out

    def extrapolations(
        self, world: World, vehicle: Vehicle, start_time_s: float, speed: float
    ) -> list[str]:
        """Depth: the vehicle's depth band (below `max(min_depth, safety_radius)`, above
        `max_depth` and the seabed plus its safety radius) against the levels, over the water
        columns of the grid. Time: the straight start-goal passage at through-water `speed`,
        taking between d / (speed + max_speed) (the strongest current behind it: no mission is
        shorter) and d / max(speed - max_speed, speed / 2) (against it) against the records.
        `refuse` raises where even the shortest mission leaves the records; the other policies
        warn. Returns every warning line of the field (those found when it was built too), all
        kept in `info["warnings"]`."""
        lines = [line for line in (self._depth_extrapolation(world, vehicle),
                                   self._time_extrapolation(world, start_time_s, speed)) if line]
        kept = self.info.setdefault("warnings", [])
        kept.extend(line for line in lines if line not in kept)
        return list(kept)

    def _when(self, t: float) -> str:
        """A time of the field (trial clock) in seconds, with its date when the file has one."""
        epoch = self.info.get("time_epoch")
        if not epoch:
            return f"t = {t:,.0f} s"
        import pandas as pd

        try:
            stamp = pd.Timestamp(epoch) + pd.Timedelta(seconds=float(t) + float(self.info.get("time_origin_s", 0.0)))
        except (ValueError, OverflowError):
            return f"t = {t:,.0f} s"
        return f"t = {t:,.0f} s, {stamp.strftime('%Y-%m-%d %H:%M')}"

    def _source(self) -> str:
        return f"currents from {self.info.get('source', self.name)}"

    def _depth_extrapolation(self, world: World, vehicle: Vehicle) -> str | None:
        if self.depth_policy == "refuse":
            return None  # NaN beyond the levels: no data, reported where a path meets it
        gx, gy = np.meshgrid(self.x, self.y)
        surface = float(world.surface_z)
        seabed = np.asarray(world.heightfield.height_at(gx, gy), float)
        r = float(vehicle.safety_radius)
        highest = surface - max(float(vehicle.min_depth), r)
        lowest = np.maximum(seabed + r, surface - float(vehicle.max_depth))
        wet = self.water & (seabed < surface) & (lowest <= highest)
        if not wet.any():
            return None
        if self.zlev.ndim == 1:
            bottom, top = np.full(gx.shape, self.zlev[0]), np.full(gx.shape, self.zlev[-1])
        else:
            bottom, top = self.zlev[:, 0].min(axis=0), self.zlev[:, -1].max(axis=0)
        tol = 1.0  # metres: the free surface and the resampled seabed
        below = wet & (lowest < bottom - tol)
        above = wet & (highest > top + tol)
        if not (below.any() or above.any()):
            return None
        parts = []
        if below.any():
            parts.append(f"up to {float((bottom - lowest)[below].max()):,.0f} m below the deepest "
                         f"level (in {below.sum() / wet.sum():.0%} of the water columns)")
        if above.any():
            parts.append(f"up to {float((highest - top)[above].max()):,.0f} m above the top level "
                         f"(in {above.sum() / wet.sum():.0%} of the water columns)")
        levels = self.info.get("levels", "")
        what = f"{self._source()} ({levels})" if levels else self._source()
        if self.depth_policy == "hold":
            action = ("depth_policy 'hold' holds the nearest level's current there (choose "
                      "depth_policy = refuse, or surface_layer with surface_layer_m)")
        else:
            assert self.still_below_z is not None  # __post_init__: surface_layer comes with it
            action = (f"depth_policy 'surface_layer' holds the deepest level's current down to "
                      f"{surface - float(self.still_below_z):,.0f} m and still water below")
        return (f"{what}: in world {world.name!r} the vehicle may fly {' and '.join(parts)}; "
                f"{action}")

    def _time_extrapolation(self, world: World, start: float, speed: float) -> str | None:
        if self.frozen:
            return None
        d = float(np.linalg.norm(np.asarray(world.goal, float) - np.asarray(world.start, float)))
        shortest = d / (speed + self.max_speed)
        longest = d / max(speed - self.max_speed, speed / 2.0)
        first, last = self.records
        span = self.info.get("time_span", f"{first:,.0f} .. {last:,.0f} s")
        label = self._when
        if self.time_policy == "refuse":
            if start < first or start > last:
                raise CurrentsError(
                    f"{self._source()}: start_time_s = {label(start)} is outside its records "
                    f"({span}) and time_policy is 'refuse' (choose hold or periodic, or another "
                    "start_time_s / time_origin_s)"
                )
            if start + shortest > last:
                raise CurrentsError(
                    f"{self._source()}: even the fastest passage from the start to the goal "
                    f"({describe_duration(shortest)}) from start_time_s = {label(start)} ends after its last "
                    f"record ({span}) and time_policy is 'refuse' (choose hold or periodic, or a "
                    "file with later records)"
                )
            return None
        early = start < first
        late = start + longest > last
        if not (early or late):
            return None
        if self.time_policy == "hold" and len(self.times) == 1:
            return (f"{self._source()} ({span}) on world {world.name!r}: time_policy 'hold' applies "
                    f"its one record throughout a mission of up to ~{describe_duration(longest)} "
                    f"from {label(start)} (steady=true says so; choose time_policy = refuse to refuse it)")
        parts = []
        if early:
            parts.append(f"the start ({label(start)}) is before the first record")
        if late:
            parts.append(f"a mission of up to ~{describe_duration(longest)} from {label(start)} (the "
                         "straight start-goal line against the strongest current) outlasts them")
        if self.time_policy == "hold":
            action = "time_policy 'hold' holds the first and last record outside them"
        else:
            period = float(self.times[-1] - self.times[0]) if len(self.times) > 1 else 0.0
            action = f"time_policy 'periodic' repeats them every {describe_duration(period)}"
        return (f"{self._source()} ({span}) on world {world.name!r}: {' and '.join(parts)}; "
                f"{action} (choose time_policy = refuse, hold or periodic)")

    def describe(self) -> dict[str, Any]:
        nt, nk, ny, nx = self.uvw.shape[:4]
        return {
            **super().describe(),
            "grid": [nx, ny, nk, nt],
            "cell_m": [self.dx, self.dy],
            "water_fraction": float(self.water.mean()),
            **self.info,
        }


def describe_duration(seconds: float) -> str:
    """Seconds in words: s, h or d."""
    s = abs(float(seconds))
    if s >= 2 * 86400:
        return f"{seconds / 86400:.1f} d"
    if s >= 2 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds:,.0f} s"


_NO_LEVELS = np.zeros(1)
_NO_GRID = np.zeros((1, 1, 1, 1))


@njit(cache=True)
def _gridded_velocity(
    px: np.ndarray,
    py: np.ndarray,
    pz: np.ndarray,
    pt: np.ndarray,
    x0: float,
    y0: float,
    dx: float,
    dy: float,
    times: np.ndarray,
    levels: np.ndarray,  # (K,) fixed levels, or unused
    zgrid: np.ndarray,  # (nt, K, ny, nx) moving levels, or unused
    fixed: bool,
    uvw: np.ndarray,  # (nt, K, ny, nx, 3)
    water: np.ndarray,  # (ny, nx)
    t_lo: float,  # NaN before t_lo and after t_hi (time_policy refuse; else infinite)
    t_hi: float,
    nan_beyond: bool,  # NaN above the top and below the lowest level (depth_policy refuse)
    still_below: float,  # zero below this z (surface_layer; else -inf)
    out: np.ndarray,  # (N, 3)
) -> None:
    """GriddedField.velocity for N points: bilinear in x/y, linear in time, then linear between
    levels (held beyond the top and bottom level, or NaN with `nan_beyond`); NaN outside the
    grid, on land or outside [t_lo, t_hi]; zero below `still_below`."""
    nt, nk, ny, nx = uvw.shape[0], uvw.shape[1], uvw.shape[2], uvw.shape[3]
    zc = np.empty(nk)
    vc = np.empty((nk, 3))
    wts = np.empty(8)
    jj = np.empty(8, dtype=np.int64)
    ii = np.empty(8, dtype=np.int64)
    kk = np.empty(8, dtype=np.int64)
    eps = 1e-9
    for n in range(px.shape[0]):
        fx = (px[n] - x0) / dx
        fy = (py[n] - y0) / dy
        if not (fx >= -eps and fx <= nx - 1 + eps and fy >= -eps and fy <= ny - 1 + eps):
            out[n, 0] = np.nan
            out[n, 1] = np.nan
            out[n, 2] = np.nan
            continue
        if not water[min(max(int(np.rint(fy)), 0), ny - 1), min(max(int(np.rint(fx)), 0), nx - 1)]:
            out[n, 0] = np.nan
            out[n, 1] = np.nan
            out[n, 2] = np.nan
            continue
        if not (pt[n] >= t_lo and pt[n] <= t_hi):
            out[n, 0] = np.nan
            out[n, 1] = np.nan
            out[n, 2] = np.nan
            continue
        i = min(max(int(np.floor(fx)), 0), max(nx - 2, 0))
        j = min(max(int(np.floor(fy)), 0), max(ny - 2, 0))
        ax = min(max(fx - i, 0.0), 1.0) if nx > 1 else 0.0
        ay = min(max(fy - j, 0.0), 1.0) if ny > 1 else 0.0
        di = 1 if nx > 1 else 0
        dj = 1 if ny > 1 else 0
        if nt > 1:
            t = pt[n]
            k0 = 0
            while k0 < nt - 2 and times[k0 + 1] <= t:
                k0 += 1
            at = (t - times[k0]) / (times[k0 + 1] - times[k0])
            at = min(max(at, 0.0), 1.0)
            dk = 1
        else:
            k0, at, dk = 0, 0.0, 0
        c = 0
        for step in range(2):
            wt = (1.0 - at) if step == 0 else at
            for corner in range(4):
                oj = dj if corner >= 2 else 0
                oi = di if corner % 2 == 1 else 0
                wx = ax if oi else 1.0 - ax
                wy = ay if oj else 1.0 - ay
                wts[c] = wt * wx * wy
                jj[c] = j + oj
                ii[c] = i + oi
                kk[c] = k0 + (dk if step == 1 else 0)
                c += 1
        for lev in range(nk):
            zsum = 0.0
            u0 = 0.0
            u1 = 0.0
            u2 = 0.0
            for c in range(8):
                w = wts[c]
                if w == 0.0:
                    continue
                u0 += w * uvw[kk[c], lev, jj[c], ii[c], 0]
                u1 += w * uvw[kk[c], lev, jj[c], ii[c], 1]
                u2 += w * uvw[kk[c], lev, jj[c], ii[c], 2]
                if not fixed:
                    zsum += w * zgrid[kk[c], lev, jj[c], ii[c]]
            zc[lev] = levels[lev] if fixed else zsum
            vc[lev, 0] = u0
            vc[lev, 1] = u1
            vc[lev, 2] = u2
        z = pz[n]
        if nan_beyond and (z < zc[0] - 1e-6 or z > zc[nk - 1] + 1e-6):
            out[n, 0] = np.nan
            out[n, 1] = np.nan
            out[n, 2] = np.nan
            continue
        if z < still_below:
            out[n, 0] = 0.0
            out[n, 1] = 0.0
            out[n, 2] = 0.0
            continue
        if nk == 1 or z <= zc[0]:
            lo, hi, w = 0, 0, 0.0
        elif z >= zc[nk - 1]:
            lo, hi, w = nk - 1, nk - 1, 0.0
        else:
            hi = 1
            while zc[hi] < z:
                hi += 1
            lo = hi - 1
            gap = zc[hi] - zc[lo]
            w = (z - zc[lo]) / gap if gap > 0 else 0.0
        for a in range(3):
            out[n, a] = vc[lo, a] + w * (vc[hi, a] - vc[lo, a])
