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
fixed levels, records in time); it is what model files are resampled to.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.errors import CurrentsError
from bench.identity import object_identity, unique_token
from bench.params import Parameterized, _describe

try:
    from numba import njit
except ImportError:  # pragma: no cover - same code, interpreted (slow but correct)

    def njit(*args: Any, **kwargs: Any) -> Any:
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

if TYPE_CHECKING:
    from bench.world import World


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
    for label, v in zip(("start", "goal"), velocity, strict=True):
        if not np.all(np.isfinite(v)):
            raise CurrentsError(f"no current at the {label} (NaN: land or outside the data at "
                                f"start_time_s = {t:g} s)")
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
    land return NaN. Values are interpolated bilinearly in x/y, linearly between levels (the
    nearest level's value is held above the top level and below the lowest) and linearly in time
    (the first or last record is held outside the records). Land cells must already hold values
    extrapolated from the water (so the coast does not blend in zeros); `water` decides what is
    land. Outside the grid the field is NaN.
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

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        shape = np.broadcast_shapes(p.shape[:-1], np.shape(t))
        p = np.broadcast_to(p, (*shape, 3)).reshape(-1, 3)
        tt = np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=float), shape).reshape(-1))
        out = np.empty((len(p), 3))
        fixed = self.zlev.ndim == 1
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
            out,
        )
        return out.reshape(*shape, 3)

    def describe(self) -> dict[str, Any]:
        nt, nk, ny, nx = self.uvw.shape[:4]
        return {
            **super().describe(),
            "grid": [nx, ny, nk, nt],
            "cell_m": [self.dx, self.dy],
            "water_fraction": float(self.water.mean()),
            **self.info,
        }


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
    out: np.ndarray,  # (N, 3)
) -> None:
    """GriddedField.velocity for N points: bilinear in x/y, linear in time, then linear between
    levels (held beyond the top and bottom level); NaN outside the grid or on land."""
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
