"""Analytic current fields, scaled to the world they are built for.

Every factory takes its parameters as constructor keywords and builds a vectorised field for a
world (`factory.build(world)`): positions are taken relative to the world's bounds, depths below
its sea surface (`world.surface_z`), so the same parameters give comparable fields on worlds of
different sizes. Formulas and sources are in docs/currents.md.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from bench.currents import CurrentFactory, CurrentField, StillWater, depth_below_surface
from bench.errors import ParameterError
from bench.params import Choice, Constraint, Interval, Vector
from bench.world import World, parse_point

FINITE = Interval(-20.0, 20.0)  # m/s: anything faster is a typo, not an ocean
SPEED = Interval(0.0, 20.0)
POSITIVE = Interval(1e-9, 1e7)  # metres: lengths and depths up to the worlds' coordinate bound
TIME_PERIOD = Interval(1.0, 1e10)  # seconds (about 300 years)
LAMB_OSEEN_PEAK = 1.1209064  # r / r_c of the peak tangential speed of a Lamb-Oseen vortex
LAMB_OSEEN_FACTOR = (1.0 - math.exp(-(LAMB_OSEEN_PEAK**2))) / LAMB_OSEEN_PEAK  # 0.6382


def _decay(points: np.ndarray, surface_z: float, decay_depth: float | None) -> np.ndarray:
    """exp(-depth / decay_depth) below the surface (1 at and above it); 1 without a decay."""
    if decay_depth is None:
        return np.ones(np.shape(points)[:-1])
    depth = np.maximum(depth_below_surface(points, surface_z), 0.0)
    return np.exp(-depth / float(decay_depth))


def _times(points: np.ndarray, t: Any) -> np.ndarray:
    return np.broadcast_to(np.asarray(t, dtype=float), np.shape(points)[:-1])


# -------------------------------------------------------------------------------------------------
# Fields
# -------------------------------------------------------------------------------------------------


class UniformField(CurrentField):
    """The same velocity everywhere; periodic in time when `amplitude` is set (tides)."""

    def __init__(
        self,
        mean: np.ndarray,
        amplitude: np.ndarray | None = None,
        period_s: float = 1.0,
        phase_rad: float = 0.0,
        key: str = "",
        name: str = "uniform",
    ):
        self.mean = np.asarray(mean, float)
        self.amplitude = None if amplitude is None else np.asarray(amplitude, float)
        self.period_s = float(period_s)
        self.phase_rad = float(phase_rad)
        tidal = self.amplitude is not None and bool(np.any(self.amplitude != 0))
        self.steady = not tidal
        self.time_scale_s = self.period_s if tidal else None
        self.length_scale_m = None
        peak = np.abs(self.mean) + (np.abs(self.amplitude) if tidal else 0.0)
        self.max_speed = float(np.linalg.norm(peak))  # componentwise peaks: an upper bound
        self.key = key or f"{name}{self.mean.tolist()}"
        self.name = name

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        tt = _times(points, t)
        out = np.broadcast_to(self.mean, (*tt.shape, 3)).copy()
        if not self.steady:
            phase = np.cos(2.0 * np.pi * tt / self.period_s + self.phase_rad)
            out += phase[..., None] * self.amplitude
        return out


class ShearField(CurrentField):
    """Horizontal current whose speed varies with depth, between a surface and a bottom value."""

    def __init__(
        self,
        surface: np.ndarray,
        bottom: np.ndarray,
        surface_z: float,
        column_m: float,
        profile: str,
        e_folding_m: float | None,
        key: str,
    ):
        self.surface = np.asarray(surface, float)
        self.bottom = np.asarray(bottom, float)
        self.surface_z = float(surface_z)
        self.column_m = float(column_m)
        self.profile = profile
        self.e_folding_m = e_folding_m
        self.steady = True
        self.length_scale_m = (e_folding_m if profile == "exponential" else column_m) or column_m
        self.max_speed = float(max(np.linalg.norm(self.surface), np.linalg.norm(self.bottom)))
        self.key = key
        self.name = "shear"

    def weight(self, points: np.ndarray) -> np.ndarray:
        """1 at the surface, falling to 0 at the bottom of the world (linear) or with depth."""
        depth = np.maximum(depth_below_surface(points, self.surface_z), 0.0)
        if self.profile == "exponential":
            return np.exp(-depth / float(self.e_folding_m))
        return np.clip(1.0 - depth / self.column_m, 0.0, 1.0)

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        w = self.weight(np.asarray(points, float))[..., None]
        out = self.bottom + w * (self.surface - self.bottom)
        return np.broadcast_to(out, (*np.broadcast_shapes(w.shape[:-1], np.shape(t)), 3)).copy()


class DoubleGyreField(CurrentField):
    """The time-periodic double gyre (Shadden, Lekien and Marsden 2005) over the world.

    Stream function psi = C sin(pi f(x', t)) sin(pi y'), f = a(t) x'^2 + b(t) x',
    a = eps sin(omega t), b = 1 - 2 eps sin(omega t), on x' = 2 (x - x0) / Lx in [0, 2] and
    y' = (y - y0) / Ly in [0, 1]; u = -dpsi/dy, v = dpsi/dx in metres, so the field is
    divergence-free in the world frame. C is chosen so that `max_speed` bounds the speed.
    """

    def __init__(
        self,
        origin: np.ndarray,
        extent: np.ndarray,
        speed: float,
        epsilon: float,
        period_s: float,
        phase_rad: float,
        surface_z: float,
        decay_depth_m: float | None,
        key: str,
    ):
        self.x0, self.y0 = float(origin[0]), float(origin[1])
        self.lx, self.ly = float(extent[0]), float(extent[1])
        self.epsilon = float(epsilon)
        self.omega = 2.0 * np.pi / float(period_s)
        self.phase_rad = float(phase_rad)
        self.surface_z = float(surface_z)
        self.decay_depth_m = decay_depth_m
        # |u| <= C pi / Ly and |v| <= C pi (2 / Lx) max|df/dx'|, max|df/dx'| = 1 + 2 eps
        bound = np.pi * math.hypot(1.0 / self.ly, 2.0 * (1.0 + 2.0 * abs(self.epsilon)) / self.lx)
        self.c = float(speed) / bound
        self.max_speed = float(speed)
        self.steady = self.epsilon == 0.0
        self.time_scale_s = None if self.steady else float(period_s)
        self.length_scale_m = min(self.lx / 2.0, self.ly)
        self.key = key
        self.name = "double_gyre"

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        p = np.asarray(points, float)
        tt = _times(p, t)
        xs = 2.0 * (p[..., 0] - self.x0) / self.lx
        ys = (p[..., 1] - self.y0) / self.ly
        s = np.sin(self.omega * tt + self.phase_rad)
        a = self.epsilon * s
        b = 1.0 - 2.0 * self.epsilon * s
        f = a * xs**2 + b * xs
        dfdx = 2.0 * a * xs + b
        decay = _decay(p, self.surface_z, self.decay_depth_m)
        u = -self.c * np.pi / self.ly * np.sin(np.pi * f) * np.cos(np.pi * ys)
        v = self.c * np.pi * (2.0 / self.lx) * np.cos(np.pi * f) * np.sin(np.pi * ys) * dfdx
        out = np.zeros((*np.broadcast_shapes(xs.shape, tt.shape), 3))
        out[..., 0] = u * decay
        out[..., 1] = v * decay
        return out


class EddyField(CurrentField):
    """A Lamb-Oseen vortex: tangential speed Gamma / (2 pi r) (1 - exp(-r^2 / r_c^2))."""

    def __init__(
        self,
        centre: np.ndarray,
        core_radius_m: float,
        speed: float,
        sign: float,
        surface_z: float,
        decay_depth_m: float | None,
        key: str,
    ):
        self.cx, self.cy = float(centre[0]), float(centre[1])
        self.rc = float(core_radius_m)
        self.gamma = float(speed) * 2.0 * np.pi * self.rc / LAMB_OSEEN_FACTOR * sign
        self.surface_z = float(surface_z)
        self.decay_depth_m = decay_depth_m
        self.max_speed = float(speed)
        self.steady = True
        self.length_scale_m = self.rc
        self.key = key
        self.name = "eddy"

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        p = np.asarray(points, float)
        dx, dy = p[..., 0] - self.cx, p[..., 1] - self.cy
        r2 = dx**2 + dy**2
        safe = np.where(r2 > 0, r2, 1.0)
        # v_theta / r = Gamma (1 - exp(-r^2/rc^2)) / (2 pi r^2); finite (-> Gamma / (2 pi rc^2)) at 0
        omega = np.where(
            r2 > 0,
            self.gamma * -np.expm1(-r2 / self.rc**2) / (2.0 * np.pi * safe),
            self.gamma / (2.0 * np.pi * self.rc**2),
        )
        omega = omega * _decay(p, self.surface_z, self.decay_depth_m)
        out = np.zeros((*np.broadcast_shapes(dx.shape, np.shape(t)), 3))
        out[..., 0] = -omega * dy
        out[..., 1] = omega * dx
        return out


# -------------------------------------------------------------------------------------------------
# Factories (the plugins)
# -------------------------------------------------------------------------------------------------


class NoCurrents(CurrentFactory):
    """Still water everywhere (the default)."""

    def build(self, world: World) -> CurrentField:
        return StillWater()


class Uniform(CurrentFactory):
    """The same current everywhere and always.

    Parameters
    ----------
    u, v, w : east (x), north (y) and up (z) components in m/s.
    """

    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "u": FINITE,
        "v": FINITE,
        "w": FINITE,
    }

    def __init__(self, u: float = 0.5, v: float = 0.0, w: float = 0.0):
        self.u = u
        self.v = v
        self.w = w

    def build(self, world: World) -> CurrentField:
        self.validate_params()
        return UniformField([self.u, self.v, self.w], key=self.field_key(world))


class Tidal(CurrentFactory):
    """A uniform current that oscillates in time: mean + amplitude cos(2 pi t / period + phase).

    Parameters
    ----------
    u, v : amplitude of the east and north components (m/s).
    mean_u, mean_v : the residual (mean) current (m/s).
    period_s : period in seconds (default the M2 tide, 12.42 h).
    phase_deg : phase at t = 0 in degrees.
    """

    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "u": FINITE,
        "v": FINITE,
        "mean_u": FINITE,
        "mean_v": FINITE,
        "period_s": TIME_PERIOD,
        "phase_deg": Interval(-360.0, 360.0),
    }

    def __init__(
        self,
        u: float = 0.5,
        v: float = 0.0,
        mean_u: float = 0.0,
        mean_v: float = 0.0,
        period_s: float = 44_714.0,
        phase_deg: float = 0.0,
    ):
        self.u = u
        self.v = v
        self.mean_u = mean_u
        self.mean_v = mean_v
        self.period_s = period_s
        self.phase_deg = phase_deg

    def build(self, world: World) -> CurrentField:
        self.validate_params()
        return UniformField(
            [self.mean_u, self.mean_v, 0.0],
            [self.u, self.v, 0.0],
            float(self.period_s),
            math.radians(float(self.phase_deg)),
            key=self.field_key(world),
            name="tidal",
        )


class Shear(CurrentFactory):
    """A horizontal current whose speed varies with depth.

    Parameters
    ----------
    u, v : the current at the sea surface (m/s).
    bottom_u, bottom_v : the current at the bottom of the world (linear) or at depth (m/s).
    profile : "linear" (from the surface value at the surface to the bottom value at the world's
        lowest z) or "exponential" (bottom + (surface - bottom) exp(-depth / e_folding_m)).
    e_folding_m : e-folding depth of the exponential profile (None: a quarter of the column).
    """

    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "u": FINITE,
        "v": FINITE,
        "bottom_u": FINITE,
        "bottom_v": FINITE,
        "profile": Choice(("linear", "exponential")),
        "e_folding_m": POSITIVE,
    }

    def __init__(
        self,
        u: float = 0.5,
        v: float = 0.0,
        bottom_u: float = 0.0,
        bottom_v: float = 0.0,
        profile: str = "linear",
        e_folding_m: float | None = None,
    ):
        self.u = u
        self.v = v
        self.bottom_u = bottom_u
        self.bottom_v = bottom_v
        self.profile = profile
        self.e_folding_m = e_folding_m

    def build(self, world: World) -> CurrentField:
        self.validate_params()
        column = float(world.surface_z - world.bounds[0, 2])
        efold = self.e_folding_m if self.e_folding_m is not None else column / 4.0
        return ShearField(
            [self.u, self.v, 0.0],
            [self.bottom_u, self.bottom_v, 0.0],
            world.surface_z,
            column,
            self.profile,
            float(efold),
            self.field_key(world),
        )


class DoubleGyre(CurrentFactory):
    """The time-periodic double gyre (Shadden et al. 2005), stretched over the world's extent.

    Parameters
    ----------
    speed : upper bound of the current speed (m/s); the gyres' peak speeds come close to it.
    epsilon : amplitude of the gyres' oscillation (0 gives two steady gyres; standard 0.25).
    period_s : period of the oscillation (standard 10 in the nondimensional form; here seconds).
    phase_deg : phase of the oscillation at t = 0.
    decay_depth_m : the current falls as exp(-depth / decay_depth_m); None: no decay.
    """

    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "speed": SPEED,
        "epsilon": Interval(0.0, 1.0),
        "period_s": TIME_PERIOD,
        "phase_deg": Interval(-360.0, 360.0),
        "decay_depth_m": POSITIVE,
    }

    def __init__(
        self,
        speed: float = 0.5,
        epsilon: float = 0.25,
        period_s: float = 86_400.0,
        phase_deg: float = 0.0,
        decay_depth_m: float | None = 1000.0,
    ):
        self.speed = speed
        self.epsilon = epsilon
        self.period_s = period_s
        self.phase_deg = phase_deg
        self.decay_depth_m = decay_depth_m

    def build(self, world: World) -> CurrentField:
        self.validate_params()
        extent = world.bounds[1] - world.bounds[0]
        return DoubleGyreField(
            world.bounds[0],
            extent,
            float(self.speed),
            float(self.epsilon),
            float(self.period_s),
            math.radians(float(self.phase_deg)),
            world.surface_z,
            None if self.decay_depth_m is None else float(self.decay_depth_m),
            self.field_key(world),
        )


class Eddy(CurrentFactory):
    """A Lamb-Oseen vortex (a mesoscale eddy), steady.

    Parameters
    ----------
    speed : peak tangential speed (m/s), reached at 1.12 core radii from the centre.
    core_radius_m : core radius r_c (None: a sixth of the world's shorter horizontal side).
    centre : "x,y" of the centre in world metres (None: the centre of the world).
    direction : "ccw" (counter-clockwise seen from above: cyclonic in the north) or "cw".
    decay_depth_m : the current falls as exp(-depth / decay_depth_m); None: no decay.
    """

    param_constraints: ClassVar[dict[str, Constraint]] = {
        "speed": SPEED,
        "core_radius_m": POSITIVE,
        "centre": Vector(2, -1e7, 1e7, form="x,y in world metres"),
        "direction": Choice(("ccw", "cw")),
        "decay_depth_m": POSITIVE,
    }

    def __init__(
        self,
        speed: float = 0.5,
        core_radius_m: float | None = None,
        centre: Any = None,
        direction: str = "ccw",
        decay_depth_m: float | None = 1000.0,
    ):
        self.speed = speed
        self.core_radius_m = core_radius_m
        self.centre = centre
        self.direction = direction
        self.decay_depth_m = decay_depth_m

    def build(self, world: World) -> CurrentField:
        self.validate_params()
        lo, hi = world.bounds
        centre = (lo[:2] + hi[:2]) / 2.0 if self.centre is None else _parse_xy(self.centre)
        radius = self.core_radius_m
        if radius is None:
            radius = float(min(hi[:2] - lo[:2])) / 6.0
        return EddyField(
            centre,
            float(radius),
            float(self.speed),
            1.0 if self.direction == "ccw" else -1.0,
            world.surface_z,
            None if self.decay_depth_m is None else float(self.decay_depth_m),
            self.field_key(world),
        )


def _parse_xy(value: Any) -> np.ndarray:
    text = value if isinstance(value, str) else ",".join(str(v) for v in value)
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) == 2:
        parts.append("0")
    try:
        point = parse_point(",".join(parts), "centre")
    except Exception:
        raise ParameterError(f"centre must be x,y in world metres, got {value!r}") from None
    return np.asarray(point)[:2]
