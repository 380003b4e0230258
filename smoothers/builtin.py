"""The built-in smoothers: none, collision-checked shortcutting, a checked B-spline, and turns.

Each one keeps the path's start and end, and none returns a colliding path when its input was
collision-free: it keeps the input and says why (`fallback_`). `turns` produces the path the
flyability check flies (`bench.flyability.fly`) with a small margin, raising the height profile
where a fillet would climb or dive too steeply, so its result passes the check whenever the
corners leave room for the turns.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from scipy.interpolate import BSpline as _SciPyBSpline

from bench.flyability import check_flyability, fly
from bench.hookspecs import hookimpl
from bench.params import Choice, Interval
from bench.problem import Problem
from bench.registry import SmootherSpec
from bench.smoothing import Smoother

# Every parameter has finite bounds (docs/inputs-and-limits.md): `iterations=1e308` made every
# trial smooth until its record limit killed it.
MAX_SHORTCUTS = 100_000  # pairs tried, one swept-sphere check each: 10 s on the paper world
MAX_LENGTH_M = 1e7  # spacings and steps: the coordinate bound of the worlds (+-1e7 m)


class NoSmoothing(Smoother):
    """The planner's path, unchanged (the baseline level of the smoother factor)."""

    def smooth(self, path: np.ndarray, problem: Problem) -> np.ndarray:
        return path


class Shortcut(Smoother):
    """Random shortcutting: pick two points along the path (uniform in arc length, from the
    smoother's seeded generator); when the sphere swept straight between them is free, replace
    the part of the path between them by that segment. Collision-free by construction: only
    checked segments are added.

    Parameters
    ----------
    iterations : pairs of points tried.
    """

    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "iterations": Interval(1, MAX_SHORTCUTS, integer=True)
    }

    def __init__(self, iterations: int = 100):
        self.iterations = iterations

    def smooth(self, path: np.ndarray, problem: Problem) -> np.ndarray:
        checker, rng = problem.checker, problem.rng
        p = _dedupe(path)
        for _ in range(int(self.iterations)):
            if len(p) < 3:
                break
            s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
            a, b = np.sort(rng.uniform(0.0, s[-1], 2))
            ia = min(int(np.searchsorted(s, a, side="right")) - 1, len(p) - 2)
            ib = min(int(np.searchsorted(s, b, side="right")) - 1, len(p) - 2)
            if ia == ib:
                continue  # both on one segment: nothing to cut
            qa, qb = _point_at(p, s, ia, a), _point_at(p, s, ib, b)
            if checker.segment_free(qa, qb):
                p = _dedupe(np.vstack([p[: ia + 1], qa, qb, p[ib + 1 :]]))
        return p


class BSplineSmoother(Smoother):
    """A clamped cubic B-spline whose control points lie every `control_spacing` metres along
    the path (its vertices included), sampled every `sample_step` metres.

    Where the curve collides, the path's vertex nearest the first collision is pinned (its
    control point is repeated three times, so the curve runs along the path's own legs into
    that corner) and the curve is built again, until it is collision-free. The result is
    accepted when it is collision-free and within the vehicle's limits (or the input was not
    within them either); otherwise the control spacing is halved, up to `attempts` times, and
    then the input is kept.

    Parameters
    ----------
    control_spacing : metres between control points on the first attempt.
    sample_step : metres between samples of the curve.
    attempts : how many spacings (halving each time) are tried.
    """

    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "control_spacing": Interval(1.0, MAX_LENGTH_M),
        "sample_step": Interval(0.1, MAX_LENGTH_M),
        "attempts": Interval(1, 10, integer=True),
    }

    def __init__(self, control_spacing: float = 400.0, sample_step: float = 25.0, attempts: int = 3):
        self.control_spacing = control_spacing
        self.sample_step = sample_step
        self.attempts = attempts

    def smooth(self, path: np.ndarray, problem: Problem) -> np.ndarray:
        p = _dedupe(path)
        if len(p) < 3:
            return p
        base_ok = check_flyability(p, problem).within_limits
        checker = problem.checker
        spacing = float(self.control_spacing)
        last = ""
        for _ in range(int(self.attempts)):
            ctrl, vertex_at = _resample_indexed(p, spacing)
            pinned: set[int] = set()
            while True:
                curve, origin = _bspline(ctrl, vertex_at, pinned, float(self.sample_step))
                hits = ~checker.segments_free(curve[:-1], curve[1:])
                if not hits.any():
                    break
                bad = int(np.argmax(hits))
                # the interior vertex whose control point is nearest the first collision
                near = int(np.argmin(np.abs(vertex_at[1:-1] - origin[bad]))) + 1
                if near in pinned:
                    unpinned = [i for i in range(1, len(p) - 1) if i not in pinned]
                    if not unpinned:
                        break
                    near = min(unpinned, key=lambda i: abs(vertex_at[i] - origin[bad]))
                pinned.add(near)
            report = check_flyability(curve, problem)
            if report.collision_free and (report.within_limits or not base_ok):
                return curve
            last = report.first_violation
            spacing /= 2.0
        self.fallback_ = (
            f"no B-spline down to {spacing * 2:g} m control spacing was collision-free and "
            f"within the limits (the last one broke: {last})"
        )
        return path


class Turns(Smoother):
    """Fillet every corner with the vehicle's minimum turning radius, as the flyability check
    flies it (`bench.flyability.fly`), and return the dense flown path.

    The radius is `min_turn_radius` x (1 + `radius_margin`) and arcs are sampled every
    `arc_step_deg`, so that the check, which fillets the dense path's own tiny corners again,
    still finds every turn at or above the vehicle's radius. A fillet shortens the horizontal
    track, so it climbs (dives) more steeply than its legs; with `vertical="envelope"` the height
    profile is then replaced by the lowest profile at or above it whose climb and dive stay
    `pitch_margin_deg` within the limits (raising the path never brings it nearer the seabed
    below; it is collision-checked like the rest). `vertical="linear"` keeps the fillet's linear
    height. Corners too sharp for the radius between short legs stay infeasible fillets: the
    result is then not within the limits, and the flyability columns say so.

    Parameters
    ----------
    radius_margin : relative margin on the turning radius.
    arc_step_deg : largest heading change per chord of a sampled arc.
    vertical : "envelope" or "linear" (see above).
    pitch_margin_deg : margin below the climb and dive limits for the envelope.
    """

    param_constraints: ClassVar[dict[str, Interval | Choice]] = {
        "radius_margin": Interval(0.0, 1.0),
        "arc_step_deg": Interval(0.1, 10.0),
        "vertical": Choice(("envelope", "linear")),
        "pitch_margin_deg": Interval(0.0, 5.0),
    }

    def __init__(
        self,
        radius_margin: float = 0.01,
        arc_step_deg: float = 3.0,
        vertical: str = "envelope",
        pitch_margin_deg: float = 0.1,
    ):
        self.radius_margin = radius_margin
        self.arc_step_deg = arc_step_deg
        self.vertical = vertical
        self.pitch_margin_deg = pitch_margin_deg

    def smooth(self, path: np.ndarray, problem: Problem) -> np.ndarray:
        """The first flyable of (the path itself, its envelope fillet, its plain fillet); the
        path as planned when none is (never a path that is less flyable than its input)."""
        if check_flyability(path, problem).flyable:
            return path  # already flyable as the check flies it: filleting again adds nothing
        v = problem.vehicle
        radius = float(v.min_turn_radius) * (1.0 + float(self.radius_margin))
        flown = fly(path, radius, float(self.arc_step_deg)).points
        candidates = [flown]
        if self.vertical == "envelope":
            climb = math.tan(math.radians(max(v.max_climb_deg - self.pitch_margin_deg, 0.0)))
            dive = math.tan(math.radians(max(v.max_dive_deg - self.pitch_margin_deg, 0.0)))
            step = 0.5 * float(min(np.diff(problem.world.heightfield.x).min(), np.diff(problem.world.heightfield.y).min()))
            candidates.insert(0, pitch_envelope(flown, climb, dive, step))
        for c in candidates:
            if check_flyability(c, problem).flyable:
                return c
        self.fallback_ = "no filleted version of the path is flyable; kept the planner's path"
        return path


def pitch_envelope(points: np.ndarray, climb: float, dive: float, step: float) -> np.ndarray:
    """The lowest height profile at or above `points`' whose gradient (rise over horizontal run)
    stays within +climb and -dive; the horizontal track is unchanged. Legs are sampled `step`
    metres apart first, so the profile can start climbing before an obstacle's corner."""
    dense = _resample(points, step)
    run = np.r_[0.0, np.hypot(*np.diff(dense[:, :2], axis=0).T)]
    z = dense[:, 2].copy()
    for k in range(1, len(z)):  # going forward, descend no faster than the dive limit
        z[k] = max(z[k], z[k - 1] - dive * run[k])
    for k in range(len(z) - 2, -1, -1):  # going back, fall no faster than the climb limit
        z[k] = max(z[k], z[k + 1] - climb * run[k + 1])
    z[0], z[-1] = dense[0, 2], dense[-1, 2]  # the end points stay (their chords may then be steep)
    dense[:, 2] = z
    return _drop_collinear(dense)


# -- helpers ---------------------------------------------------------------------------------------


def _dedupe(p: np.ndarray) -> np.ndarray:
    keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9]
    return p[keep]


def _point_at(p: np.ndarray, s: np.ndarray, seg: int, at: float) -> np.ndarray:
    length = s[seg + 1] - s[seg]
    t = 0.0 if length <= 0 else (at - s[seg]) / length
    return p[seg] + t * (p[seg + 1] - p[seg])


def _resample(p: np.ndarray, spacing: float) -> np.ndarray:
    """The path's vertices plus points every `spacing` metres or less along each segment."""
    return _resample_indexed(p, spacing)[0]


def _resample_indexed(p: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """`_resample`, and the index of each of the path's vertices in the result."""
    pieces = [p[:1]]
    at = [0]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        pieces.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
        at.append(at[-1] + n)
    return np.concatenate(pieces), np.asarray(at)


def _bspline(
    ctrl: np.ndarray, vertex_at: np.ndarray, pinned: set[int], step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the clamped cubic B-spline over `ctrl` (pinned vertices tripled), and for each
    sample the (fractional) index into `ctrl` it comes from."""
    repeat = np.ones(len(ctrl), dtype=int)
    repeat[vertex_at[sorted(pinned)]] = 3
    points = np.repeat(ctrl, repeat, axis=0)
    source = np.repeat(np.arange(len(ctrl), dtype=float), repeat)
    n = len(points)
    k = min(3, n - 1)
    knots = np.r_[np.zeros(k), np.linspace(0.0, 1.0, n - k + 1), np.ones(k)]
    length = float(np.linalg.norm(np.diff(ctrl, axis=0), axis=1).sum())
    u = np.linspace(0.0, 1.0, max(2, math.ceil(length / step) + 1))
    out = _SciPyBSpline(knots, points, k)(u)
    out[0], out[-1] = ctrl[0], ctrl[-1]  # clamped: exact end points
    origin = _SciPyBSpline(knots, source, k)(u)
    return _dedupe_keep(out, origin)


def _dedupe_keep(p: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9]
    return p[keep], origin[keep]


def _drop_collinear(p: np.ndarray) -> np.ndarray:
    p = _dedupe(p)
    if len(p) < 3:
        return p
    a, b = p[1:-1] - p[:-2], p[2:] - p[1:-1]
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    straight = (cross <= 1e-9 * scale) & (np.sum(a * b, axis=1) > 0)
    return p[np.r_[True, ~straight, True]]


@hookimpl
def bench_register_smoothers() -> list[SmootherSpec]:
    return [
        SmootherSpec("none", NoSmoothing, description="the planner's path, unchanged"),
        SmootherSpec(
            "shortcut", Shortcut, description="seeded random shortcuts, each collision-checked"
        ),
        SmootherSpec(
            "bspline",
            BSplineSmoother,
            description="cubic B-spline, accepted only if collision-free and within the limits",
        ),
        SmootherSpec(
            "turns",
            Turns,
            description="fillet every corner with the minimum turning radius (3D), flyable when the corners allow",
        ),
    ]
