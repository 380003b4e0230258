"""The vehicle model: what the planner must respect about the AUV.

Two groups of fields. The paper's: a collision sphere and Table 1's symmetric +-22 degree
attitude bounds, which also size the lattice window. The flight limits of a real survey AUV
(issue 13): climb and dive pitch, the horizontal turning radius, the altitude and depth band.
`bench.flyability` checks a path against the flight limits; docs/vehicle.md gives every default
and where it comes from. Every field is settable by name (`Vehicle.with_values`, `[vehicle]` in an
experiment file, `--vehicle KEY=VALUE`); `vehicle_problems` lists impossible values.

Power model (for the `energy` cost): P(s) = hotel_power_w + drag_k * s^3 at through-water speed
s. The defaults are a REMUS-100-class survey AUV (about 1.6-2 m, 37 kg, 1 kWh battery). Its
datasheet (Hydroid / Kongsberg, "REMUS 100") quotes an endurance of 22 h at 3 kn and 8 h at
5 kn on 1 kWh, i.e. 45.5 W at 1.54 m/s and 125 W at 2.57 m/s; fitting the two-term model to
those two points gives hotel_power_w = 23.5 W and drag_k = 5.96 W s^3/m^3 (docs/currents.md).
Its energy-optimal speed in still water is (hotel / (2 drag_k))^(1/3) = 1.26 m/s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from bench.errors import ConfigError


@dataclass(frozen=True)
class Vehicle:
    """An AUV as a sphere of `safety_radius` with attitude limits and flight limits (metres, degrees)."""

    safety_radius: float = 100.0  # metres; every collision query is for this sphere
    max_pitch_deg: float = 22.0  # Table 1 |theta| bound; sets the paper's lattice window in z
    max_yaw_deg: float = 22.0  # Table 1 |psi| bound (heading from the main direction x); window in y
    speed: float = 1.5  # m/s through the water, held along every segment (time cost)

    # -- power model (issue 12; docs/currents.md) ---------------------------------------------------
    hotel_power_w: float = 23.5  # W: electronics, sensors, computer (REMUS-100-class fit)
    drag_k: float = 5.96  # W s^3 / m^3: propulsion power = drag_k * s^3 (REMUS-100-class fit)
    min_speed: float = 0.5  # m/s: slowest controllable through-water speed (about 1 kn)
    max_speed: float = 2.6  # m/s: top through-water speed (about 5 kn)

    # -- flight limits (issue 13; sources in docs/vehicle.md) --------------------------------------
    max_climb_deg: float = 22.0  # steepest climb (nose up) along the flown path
    max_dive_deg: float = 22.0  # steepest dive (nose down), as a positive angle
    min_turn_radius: float = 25.0  # metres, of the horizontal track (the yaw rate follows)
    min_altitude: float = 10.0  # metres of the vehicle's centre above the seabed below it
    min_depth: float = 0.0  # metres below the surface (the top of the world's bounds); 0: may surface
    max_depth: float = 4500.0  # metres below the surface (depth rating)

    def to_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in _FIELD_NAMES}

    def power_w(self, speed: float) -> float:
        return self.hotel_power_w + self.drag_k * speed**3

    def problems(self) -> list[str]:
        """What is wrong with these values (empty when nothing is), one line each."""
        return vehicle_problems(self)

    @property
    def max_yaw_rate_deg_s(self) -> float:
        """Yaw rate of the tightest level turn at `speed`: speed / min_turn_radius (derived)."""
        if self.min_turn_radius <= 0:
            return math.inf
        return math.degrees(self.speed / self.min_turn_radius)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def with_values(self, values: Mapping[str, Any]) -> Vehicle:
        """A copy with fields set by name (`--vehicle KEY=VALUE`, `[vehicle]`): numbers or numeric
        strings; an unknown name or a non-number is a one-line `ConfigError`."""
        known = self.field_names()
        changes: dict[str, float] = {}
        for key, value in values.items():
            if key not in known:
                raise ConfigError(f"[vehicle]: unknown key {key!r}; known: {', '.join(known)}")
            changes[key] = _number(key, value)
        return replace(self, **changes)


_FIELD_NAMES = tuple(f.name for f in fields(Vehicle))  # every field is a float: no deep copy


def parse_vehicle_assignment(text: str) -> tuple[str, float]:
    """`"min_turn_radius=40"` -> ("min_turn_radius", 40.0); the name is checked, the value parsed."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--vehicle takes KEY=VALUE, got {text!r}")
    if key not in Vehicle.field_names():
        raise ConfigError(
            f"--vehicle: unknown key {key!r}; known: {', '.join(Vehicle.field_names())}"
        )
    return key, _number(key, value.strip())


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"[vehicle] {key} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"[vehicle] {key} must be a number, got {value!r}") from None


# name, lowest, highest, lowest allowed, highest allowed, unit. The paper's window angles keep the
# range they always had, (0, 90]; a flight limit of 90 degrees or more is not a limit.
_RANGES: tuple[tuple[str, float, float, bool, bool, str], ...] = (
    ("safety_radius", 0.0, 10_000.0, False, True, "metres"),
    ("max_pitch_deg", 0.0, 90.0, False, True, "degrees"),
    ("max_yaw_deg", 0.0, 90.0, False, True, "degrees"),
    ("speed", 0.0, 50.0, False, True, "m/s"),
    ("hotel_power_w", 0.0, 1e6, True, True, "W"),
    ("drag_k", 0.0, 1e6, True, True, "W s^3/m^3"),
    ("min_speed", 0.0, 50.0, False, True, "m/s"),
    ("max_speed", 0.0, 50.0, False, True, "m/s"),
    ("max_climb_deg", 0.0, 90.0, True, False, "degrees"),
    ("max_dive_deg", 0.0, 90.0, True, False, "degrees"),
    ("min_turn_radius", 0.0, 1e6, True, True, "metres"),
    ("min_altitude", 0.0, 12_000.0, True, True, "metres"),
    ("min_depth", 0.0, 12_000.0, True, True, "metres"),
    ("max_depth", 0.0, 12_000.0, False, True, "metres"),
)


def vehicle_problems(vehicle: Vehicle) -> list[str]:
    """Every impossible value of `vehicle`, one message each ([] when all are possible).

    Values must be finite numbers; flight-limit angles lie in [0, 90) degrees (a climb or dive
    limit of 0 forbids climbing or diving), radii and depths are not negative, and the depth band
    is not empty. The experiment validation shows these as one line (exit 2).
    """
    problems = []
    for name, low, high, low_ok, high_ok, unit in _RANGES:
        value = getattr(vehicle, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f"[vehicle] {name} must be a number, got {value!r}")
            continue
        ok = math.isfinite(value) and (value >= low if low_ok else value > low)
        ok = ok and (value <= high if high_ok else value < high)
        if not ok:
            problems.append(
                f"[vehicle] {name} must be {_range_text(low, high, low_ok, high_ok)} {unit}, got {value}"
            )
    band = (vehicle.min_depth, vehicle.max_depth)
    if all(isinstance(v, (int, float)) and math.isfinite(v) for v in band) and band[0] > band[1]:
        problems.append(
            f"[vehicle] min_depth ({band[0]:g} m) must not exceed max_depth ({band[1]:g} m)"
        )
    speeds = (vehicle.min_speed, vehicle.max_speed)
    if all(isinstance(v, (int, float)) and math.isfinite(v) for v in speeds) and speeds[1] < speeds[0]:
        problems.append(f"[vehicle] max_speed ({speeds[1]}) must be >= min_speed ({speeds[0]})")
    if vehicle.hotel_power_w == 0 and vehicle.drag_k == 0:
        problems.append("[vehicle] hotel_power_w and drag_k are both 0: energy would be 0")
    return problems


def _range_text(low: float, high: float, low_ok: bool, high_ok: bool) -> str:
    if not math.isfinite(high):
        return ">= 0" if low_ok else "> 0"
    return f"in {'[' if low_ok else '('}{low:g}, {high:g}{']' if high_ok else ')'}"
