"""Path cost models: length (the paper's, the default), travel time and energy in currents.

Planners that optimise a cost ask `problem.cost` for edge costs, so a planner written for length
optimises time or energy unchanged. Cost models are plugins (`bench_register_costs`, built-ins
registered from this module); a `Problem` binds its cost to its vehicle, currents, start time
and effort counter (`CostModel.bind`), and every edge evaluation is counted in
`problem.effort.cost_evals`.

Travel time of a segment (docs/currents.md): the vehicle holds its through-water speed s and
steers so that its ground track follows the segment. With unit direction d and current c, the
ground speed is V = c.d + sqrt(s^2 - |c - (c.d) d|^2) (the velocity triangle); the segment is
infeasible (cost inf) where s is below the cross-track current or V is below 1 % of s. A field
that varies along the segment is integrated over equal pieces no longer than the sub-step: a
steady one with two Gauss points per piece (exact for a uniform field, which takes one piece),
a time-varying one by classic Runge-Kutta on dt/ds = 1 / V(x(s), t) (both fourth order).

Energy: E = (hotel_power_w + drag_k s^3) t. With `speed="optimal"` each segment takes the
through-water speed in [min_speed, max_speed] that minimises its energy (golden-section search;
E(s) is quasi-convex because it is a positive convex function over a positive concave one).

`score_path` is the one integrator the harness scores every stored path with.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from bench.currents import CurrentField, StillWater
from bench.effort import EffortCounter
from bench.hookspecs import hookimpl
from bench.identity import canonical_json, object_identity
from bench.params import Choice, Interval, Parameterized
from bench.registry import CostSpec
from bench.vehicle import Vehicle

MIN_GROUND_FRACTION = 0.01  # ground speed below 1 % of the through-water speed: infeasible
MAX_PIECES = 256  # sub-steps per segment at most
_CHUNK_POINTS = 1_000_000  # segments x pieces per vectorised batch (bounds memory)
_GOLDEN_ITERATIONS = 48  # brackets shrink to 0.618^48 ~ 1e-10 of the speed range


class PathCost(Protocol):
    @property
    def name(self) -> str: ...

    @property
    def cache_key(self) -> str:
        """What its edge costs depend on (`CostModel.cache_key`)."""

    def edge_costs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Cost of each straight segment a[i] -> b[i] (arrays of shape (..., 3))."""

    def path_cost(self, path: np.ndarray) -> float:
        """Cost of a whole (N, 3) waypoint path."""


# -------------------------------------------------------------------------------------------------
# The velocity triangle and the integrator along segments
# -------------------------------------------------------------------------------------------------


def ground_speed(current: np.ndarray, direction: np.ndarray, speed: Any) -> np.ndarray:
    """Speed over ground along unit `direction` when holding through-water `speed` in `current`.

    NaN where the vehicle cannot keep the track (cross-track current above its speed, a ground
    speed below `MIN_GROUND_FRACTION` of its speed, or no water: a NaN current).
    """
    s = np.asarray(speed, dtype=float)
    along = np.sum(current * direction, axis=-1)
    cross2 = np.maximum(np.sum(current * current, axis=-1) - along**2, 0.0)
    disc = s**2 - cross2
    v = along + np.sqrt(np.maximum(disc, 0.0))
    ok = (disc >= 0.0) & (v > MIN_GROUND_FRACTION * s) & np.isfinite(v)
    return np.where(ok, v, np.nan)


def substep_for(field: CurrentField, speed: float, substep_m: float | None) -> float | None:
    """Longest piece a segment is integrated over; None when one piece is exact.

    `substep_m`, or a quarter of the field's length scale and the distance covered in a 48th of
    its time scale at the fastest ground speed; a steady uniform field needs no sub-steps.
    """
    if substep_m is not None:
        return float(substep_m)
    candidates = []
    if field.length_scale_m is not None:
        candidates.append(field.length_scale_m / 4.0)
    if not field.steady and field.time_scale_s is not None:
        candidates.append(field.time_scale_s / 48.0 * (speed + field.max_speed))
    return min(candidates) if candidates else None


def pieces_per_segment(lengths: np.ndarray, step: float | None) -> np.ndarray:
    """Equal pieces per segment, none longer than `step` (at most MAX_PIECES): a segment's
    count depends on its own length only, so its cost does not depend on its batch."""
    if step is None:
        return np.ones(len(lengths), dtype=np.int64)
    n = np.ceil(np.asarray(lengths, float) / max(step, 1e-9))
    return np.clip(n, 1, MAX_PIECES).astype(np.int64)


def transit_times(
    a: np.ndarray,
    b: np.ndarray,
    depart: Any,
    field: CurrentField,
    speed: Any,
    substep_m: float | None = None,
) -> np.ndarray:
    """Travel time (s) of each segment a[i] -> b[i] departing at depart[i] (inf: infeasible)."""
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    n_seg = len(a)
    depart = np.broadcast_to(np.asarray(depart, dtype=float), (n_seg,))
    speeds = np.broadcast_to(np.asarray(speed, dtype=float), (n_seg,))
    if n_seg == 0:
        return np.empty(0)
    d = b - a
    lengths = np.linalg.norm(d, axis=1)
    counts = pieces_per_segment(lengths, substep_for(field, float(speeds.max()), substep_m))
    if counts.min() == counts.max():  # the usual case: one batch
        return _transit_chunk(a, d, lengths, depart, field, speeds, int(counts[0]))
    out = np.empty(n_seg)
    for n in np.unique(counts):
        idx = np.flatnonzero(counts == n)
        chunk = max(1, _CHUNK_POINTS // int(n))
        for s in range(0, len(idx), chunk):
            sel = idx[s : s + chunk]
            out[sel] = _transit_chunk(
                a[sel], d[sel], lengths[sel], depart[sel], field, speeds[sel], int(n)
            )
    return out


_GAUSS = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))  # 2-point Gauss on [0, 1]


def _transit_chunk(
    a: np.ndarray,
    d: np.ndarray,
    lengths: np.ndarray,
    depart: np.ndarray,
    field: CurrentField,
    speeds: np.ndarray,
    n: int,
) -> np.ndarray:
    """Steady field: time = integral of ds / V over the segment, two Gauss points per piece
    (exact for a uniform field, fourth order otherwise). Time-varying field: dt/ds = 1 / V(x(s),
    t) integrated with classic Runge-Kutta (fourth order) over the pieces."""
    safe = np.where(lengths > 0, lengths, 1.0)
    unit = d / safe[:, None]
    piece = lengths / n
    if field.steady:
        nodes = np.concatenate([(np.arange(n) + g) / n for g in _GAUSS])
        points = a[:, None, :] + nodes[None, :, None] * d[:, None, :]
        current = field.velocity(points, depart[:, None])
        v = ground_speed(current, unit[:, None, :], speeds[:, None])
        total = np.sum(piece[:, None] / v, axis=1) / 2.0
    else:
        t = depart.copy()
        failed = np.zeros(len(a), dtype=bool)

        def slope(f: float, time: np.ndarray) -> np.ndarray:
            nonlocal failed
            v = ground_speed(field.velocity(a + f * d, np.where(failed, depart, time)), unit, speeds)
            failed |= ~np.isfinite(v)
            return 1.0 / np.where(failed, 1.0, v)

        for k in range(n):
            f0, fm, f1 = k / n, (k + 0.5) / n, (k + 1) / n
            k1 = slope(f0, t)
            k2 = slope(fm, t + 0.5 * piece * k1)
            k3 = slope(fm, t + 0.5 * piece * k2)
            k4 = slope(f1, t + piece * k3)
            t = t + piece * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        total = np.where(failed, np.inf, t - depart)
    total = np.where(lengths > 0, total, 0.0)
    return np.where(np.isfinite(total), total, np.inf)


def uniform_velocity(field: CurrentField) -> tuple[float, float, float]:
    """The one velocity of a steady uniform field (cached on the field)."""
    cached = getattr(field, "_uniform_velocity", None)
    if cached is None:
        c = field.velocity(np.zeros((1, 3)), 0.0)[0]
        cached = (float(c[0]), float(c[1]), float(c[2]))
        field._uniform_velocity = cached  # type: ignore[attr-defined]
    return cached


def segment_time_uniform(a: Any, b: Any, c: tuple[float, float, float], speed: float) -> float:
    """The velocity triangle for one segment in a steady uniform current, in plain floats."""
    dx, dy, dz = float(b[0]) - float(a[0]), float(b[1]) - float(a[1]), float(b[2]) - float(a[2])
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length == 0.0:
        return 0.0
    along = (c[0] * dx + c[1] * dy + c[2] * dz) / length
    disc = speed * speed - max(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - along * along, 0.0)
    if disc < 0.0:
        return math.inf
    v = along + math.sqrt(disc)
    return length / v if v > MIN_GROUND_FRACTION * speed else math.inf


def energy_optimal_speeds(
    a: np.ndarray,
    b: np.ndarray,
    depart: Any,
    field: CurrentField,
    vehicle: Vehicle,
    substep_m: float | None = None,
) -> np.ndarray:
    """Through-water speed in [min_speed, max_speed] minimising each segment's energy.

    Still water has the closed form (hotel / (2 drag_k))^(1/3), clipped. In a current the search
    is golden-section over the currents met along the segment (sampled on the pieces, at the
    times of a pass at the nominal speed for a time-varying field).
    """
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    n_seg = len(a)
    lo, hi = float(vehicle.min_speed), float(vehicle.max_speed)
    if isinstance(field, StillWater) or field.max_speed == 0.0:
        best = (vehicle.hotel_power_w / (2.0 * max(vehicle.drag_k, 1e-300))) ** (1.0 / 3.0)
        return np.full(n_seg, float(np.clip(best, lo, hi)))
    depart = np.broadcast_to(np.asarray(depart, dtype=float), (n_seg,))
    d = b - a
    lengths = np.linalg.norm(d, axis=1)
    counts = pieces_per_segment(lengths, substep_for(field, hi, substep_m))
    out = np.empty(n_seg)
    for n in np.unique(counts):
        sel = np.flatnonzero(counts == n)
        out[sel] = _optimal_speeds(a[sel], d[sel], lengths[sel], depart[sel], field, vehicle, int(n))
    return out


def _optimal_speeds(
    a: np.ndarray,
    d: np.ndarray,
    lengths: np.ndarray,
    depart: np.ndarray,
    field: CurrentField,
    vehicle: Vehicle,
    n: int,
) -> np.ndarray:
    n_seg = len(a)
    lo, hi = float(vehicle.min_speed), float(vehicle.max_speed)
    unit = d / np.where(lengths > 0, lengths, 1.0)[:, None]
    fractions = (np.arange(n) + 0.5) / n
    mids = a[:, None, :] + fractions[None, :, None] * d[:, None, :]
    if field.steady:
        times = np.broadcast_to(depart[:, None], (n_seg, n))
    else:  # the times a pass at the nominal speed reaches each piece
        t = depart.copy()
        times = np.empty((n_seg, n))
        for k in range(n):
            times[:, k] = t
            v = ground_speed(field.velocity(mids[:, k], t), unit, vehicle.speed)
            t = np.where(np.isfinite(v), t + lengths / n / np.where(np.isfinite(v), v, 1.0), t)
    current = field.velocity(mids, times)
    along = np.sum(current * unit[:, None, :], axis=-1)
    cross2 = np.maximum(np.sum(current * current, axis=-1) - along**2, 0.0)

    def energy_per_length(s: np.ndarray) -> np.ndarray:
        disc = s[:, None] ** 2 - cross2
        v = along + np.sqrt(np.maximum(disc, 0.0))
        ok = (disc >= 0) & (v > MIN_GROUND_FRACTION * s[:, None]) & np.isfinite(v)
        inv = np.where(ok, 1.0 / np.where(ok, v, 1.0), np.inf).mean(axis=1)
        return (vehicle.hotel_power_w + vehicle.drag_k * s**3) * inv

    return golden_minimum(energy_per_length, np.full(n_seg, lo), np.full(n_seg, hi))


def golden_minimum(fn: Any, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Vectorised golden-section search of a quasi-convex `fn` on [lo, hi].

    `fn` may be inf on a low part of the interval (speeds too slow to hold the track): a tie of
    infinities moves the bracket up.
    """
    r = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo.astype(float).copy(), hi.astype(float).copy()
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = fn(c), fn(d)
    for _ in range(_GOLDEN_ITERATIONS):
        left = (fc < fd) | ((fc == fd) & np.isfinite(fc))  # the minimum lies in [a, d]
        a, b = np.where(left, a, c), np.where(left, d, b)
        new_c = np.where(left, b - r * (b - a), d)
        new_d = np.where(left, c, a + r * (b - a))
        f_new = fn(np.where(left, new_c, new_d))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = new_c, new_d
    return (a + b) / 2.0


# -------------------------------------------------------------------------------------------------
# Cost models
# -------------------------------------------------------------------------------------------------


class CostModel(Parameterized):
    """Base of cost plugins: parameters are constructor keywords; `bind` adds the context.

    A bound cost knows its vehicle, currents, start time and effort counter; an unbound one
    behaves as in still water with the default vehicle, departing at t = 0.
    """

    name: ClassVar[str] = ""
    speed_policy: ClassVar[str] = "nominal"  # "nominal" (vehicle.speed) or "optimal" (energy)
    uses_currents: ClassVar[bool] = True

    vehicle: Vehicle = Vehicle()
    currents: CurrentField = StillWater()
    start_time_s: float = 0.0
    effort: EffortCounter | None = None

    def bind(
        self,
        vehicle: Vehicle,
        currents: CurrentField,
        start_time_s: float = 0.0,
        effort: EffortCounter | None = None,
    ) -> CostModel:
        """A copy of this cost for one problem (the original is left as it was)."""
        bound = copy.copy(self)
        bound.vehicle = vehicle
        bound.currents = currents
        bound.start_time_s = float(start_time_s)
        bound.effort = effort
        return bound

    def warm_up(self) -> None:
        """Compile (or load) the kernels the cost calls, before the first trial (as
        `bench.Planner.warm_up`); the field's own are its `warm_up`'s."""

    # -- what planners call ------------------------------------------------------------------------
    @property
    def time_dependent(self) -> bool:
        """Edge costs depend on the departure time (a time-varying field and a current cost)."""
        return self.uses_currents and not self.currents.steady

    @property
    def lb_per_metre(self) -> float:
        """Lower bound of the cost of one metre of straight-line distance."""
        raise NotImplementedError

    def lower_bound(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Admissible lower bound of the cost of any path from a to b (arrays (..., 3))."""
        d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        return np.linalg.norm(d, axis=-1) * self.lb_per_metre

    def edge_costs(self, a: np.ndarray, b: np.ndarray, depart_s: Any = None) -> np.ndarray:
        """Cost of each segment a[i] -> b[i] departing at depart_s (None: the start time)."""
        return self.edge_time_cost(a, b, depart_s)[1]

    def edge_time_cost(
        self, a: np.ndarray, b: np.ndarray, depart_s: Any = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(travel time in s, cost) of each segment; inf where infeasible. Counts the edges."""
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        if a.shape == b.shape:
            shape = a.shape[:-1]
            a2, b2 = a.reshape(-1, 3), b.reshape(-1, 3)
        else:
            shape = np.broadcast_shapes(a.shape, b.shape)[:-1]
            a2 = np.broadcast_to(a, (*shape, 3)).reshape(-1, 3)
            b2 = np.broadcast_to(b, (*shape, 3)).reshape(-1, 3)
        if self.effort is not None:
            self.effort.cost_evals += len(a2)
        if depart_s is None or np.ndim(depart_s) == 0:
            value = self.start_time_s if depart_s is None else float(depart_s)
            depart = np.full(len(a2), value)
        else:
            depart = np.broadcast_to(np.asarray(depart_s, dtype=float), shape).reshape(-1)
        t, c = self._time_cost(a2, b2, depart)
        return t.reshape(shape), c.reshape(shape)

    def _time_cost(
        self, a: np.ndarray, b: np.ndarray, depart: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def motion_cost(self, a: Any, b: Any) -> float:
        """Cost of one segment departing at the start time, as a float: the per-call path of
        callers that ask one motion at a time (OMPL's objective). Counts one edge."""
        return float(self.edge_costs(np.asarray(a, float)[None], np.asarray(b, float)[None])[0])

    def path_cost(self, path: np.ndarray) -> float:
        """Cost of a whole path, departing at the start time (time-varying fields integrated)."""
        path = np.asarray(path, dtype=float)
        if len(path) < 2:
            return 0.0
        return float(self.paths_cost(path[None])[0])

    def paths_cost(self, paths: np.ndarray) -> np.ndarray:
        """Costs of M paths of equal length, (M, N, 3) -> (M,), each from the start time."""
        paths = np.asarray(paths, dtype=float)
        m, n = paths.shape[:2]
        if n < 2:
            return np.zeros(m)
        if not self.time_dependent:
            costs = self.edge_costs(paths[:, :-1], paths[:, 1:])
            return costs.sum(axis=1)
        t = np.full(m, self.start_time_s)
        total = np.zeros(m)
        for k in range(n - 1):
            dt, c = self.edge_time_cost(paths[:, k], paths[:, k + 1], t)
            t = t + dt
            total = total + c
        return total

    @property
    def cache_key(self) -> str:
        """What an edge's cost depends on (the key of lattice edge tables), derived: the cost's
        id and parameters, the whole vehicle, and, for a cost in currents, the field's identity
        and the start time."""
        context = [self.currents.identity, self.start_time_s] if self.uses_currents else []
        return canonical_json([object_identity(self), self.vehicle.to_dict(), *context])

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params_json()})"


class PathLength(CostModel):
    """Euclidean length in metres (the paper's cost)."""

    name = "length"
    uses_currents = False

    @property
    def lb_per_metre(self) -> float:
        return 1.0

    def edge_costs(self, a: np.ndarray, b: np.ndarray, depart_s: Any = None) -> np.ndarray:
        if self.effort is not None:
            self.effort.cost_evals += int(np.prod(np.broadcast_shapes(np.shape(a), np.shape(b))[:-1]))
        return np.linalg.norm(np.asarray(b, float) - np.asarray(a, float), axis=-1)

    def _time_cost(
        self, a: np.ndarray, b: np.ndarray, depart: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        length = np.linalg.norm(b - a, axis=-1)
        return length / self.vehicle.speed, length

    def path_cost(self, path: np.ndarray) -> float:
        path = np.asarray(path, float)
        if len(path) < 2:
            return 0.0
        return float(self.edge_costs(path[:-1], path[1:]).sum())



class TravelTime(CostModel):
    """Travel time in seconds at the vehicle's through-water speed, steering along each segment.

    Parameters
    ----------
    substep_m : longest piece a segment is integrated over (None: from the field's scales).
    """

    name = "time"
    param_constraints: ClassVar[dict[str, Interval | Choice]] = {"substep_m": Interval(1e-3, 1e7)}

    def __init__(self, substep_m: float | None = None):
        self.substep_m = substep_m

    @property
    def lb_per_metre(self) -> float:
        return 1.0 / (self.vehicle.speed + self.currents.max_speed)

    def _time_cost(
        self, a: np.ndarray, b: np.ndarray, depart: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        t = transit_times(a, b, depart, self.currents, self.vehicle.speed, self.substep_m)
        return t, t

    def motion_cost(self, a: Any, b: Any) -> float:
        field = self.currents
        if not (field.steady and field.uniform):
            return super().motion_cost(a, b)
        if self.effort is not None:
            self.effort.cost_evals += 1
        return segment_time_uniform(a, b, uniform_velocity(field), self.vehicle.speed)


class Energy(CostModel):
    """Energy in joules: (hotel_power_w + drag_k s^3) t at through-water speed s.

    Parameters
    ----------
    speed : "nominal" holds the vehicle's speed; "optimal" picks, per segment, the speed in
        [min_speed, max_speed] that minimises the segment's energy.
    substep_m : longest piece a segment is integrated over (None: from the field's scales).
    """

    name = "energy"
    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "speed": Choice(("nominal", "optimal")),
        "substep_m": Interval(1e-3, 1e7),
    }

    def __init__(self, speed: str = "nominal", substep_m: float | None = None):
        self.speed = speed
        self.substep_m = substep_m

    @property
    def speed_policy(self) -> str:  # type: ignore[override]
        return self.speed

    @property
    def lb_per_metre(self) -> float:
        v, c = self.vehicle, self.currents.max_speed
        if self.speed == "nominal":
            return v.power_w(v.speed) / (v.speed + c)
        s = golden_minimum(
            lambda s: (v.hotel_power_w + v.drag_k * s**3) / (s + c),
            np.array([v.min_speed]),
            np.array([v.max_speed]),
        )
        grid = np.linspace(v.min_speed, v.max_speed, 65)  # guard the search's tolerance
        per = np.concatenate([(v.hotel_power_w + v.drag_k * s**3) / (s + c),
                              (v.hotel_power_w + v.drag_k * grid**3) / (grid + c)])
        return float(per.min()) * (1.0 - 1e-9)

    def _time_cost(
        self, a: np.ndarray, b: np.ndarray, depart: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        v = self.vehicle
        if self.speed == "optimal":
            s = energy_optimal_speeds(a, b, depart, self.currents, v, self.substep_m)
        else:
            s = np.full(len(a), float(v.speed))
        t = transit_times(a, b, depart, self.currents, s, self.substep_m)
        return t, (v.hotel_power_w + v.drag_k * s**3) * t


# -------------------------------------------------------------------------------------------------
# The one integrator that scores every stored path
# -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PathScore:
    """A path flown from the start time: length, travel time and energy (NaN when infeasible)."""

    length_m: float
    travel_time_s: float
    energy_j: float

    @property
    def feasible(self) -> bool:
        return bool(np.isfinite(self.travel_time_s))

    def to_row(self) -> dict[str, float]:
        return {
            "length_m": self.length_m,
            "travel_time_s": self.travel_time_s,
            "energy_j": self.energy_j,
        }


def score_path(
    path: np.ndarray | None,
    currents: CurrentField | None,
    vehicle: Vehicle,
    start_time_s: float = 0.0,
    speed: str = "nominal",
    substep_m: float | None = None,
) -> PathScore:
    """Length, travel time and energy of a path flown from `start_time_s` (NaN: infeasible).

    The vehicle holds `vehicle.speed` through the water (`speed="nominal"`) or the
    energy-optimal speed of each segment (`speed="optimal"`, what the `energy` cost with
    `speed="optimal"` plans for); segments are flown one after the other, so a time-varying
    field is met at the times the vehicle gets there.
    """
    nan = float("nan")
    if path is None or len(path) < 2:
        return PathScore(nan if path is None else 0.0, nan if path is None else 0.0, nan if path is None else 0.0)
    path = np.asarray(path, dtype=float)
    field = currents if currents is not None else StillWater()
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    energy_cost = Energy(speed=speed, substep_m=substep_m).bind(vehicle, field, start_time_s)
    t = float(start_time_s)
    energy = 0.0
    if field.steady:
        dt, de = energy_cost.edge_time_cost(path[:-1], path[1:], t)
        total_t, energy = float(dt.sum()), float(de.sum())
    else:
        for a, b in zip(path[:-1], path[1:], strict=True):
            dt, de = energy_cost.edge_time_cost(a[None], b[None], t)
            t += float(dt[0])
            energy += float(de[0])
        total_t = t - float(start_time_s)
    if not (math.isfinite(total_t) and math.isfinite(energy)):
        return PathScore(length, nan, nan)
    return PathScore(length, total_t, energy)


def path_length(path: np.ndarray) -> float:
    return PathLength().path_cost(path)


@hookimpl
def bench_register_costs() -> list[CostSpec]:
    return [
        CostSpec("length", PathLength, description="Euclidean path length in metres (the paper's)"),
        CostSpec(
            "time",
            TravelTime,
            description="travel time in s at the vehicle's speed through the water, in currents",
        ),
        CostSpec(
            "energy",
            Energy,
            description="energy in J: (hotel + drag_k s^3) x time; speed nominal or optimal",
        ),
    ]
