"""A plugin written against seabench's plugin API 2.1: the currents and costs hooks as of
d826c6e (2026-12-15). FROZEN: never update it to a later API; it checks that plugins of that
time still load and run (tests/test_plugin_api.py).

The 2.1 forms it uses: a `CurrentSpec` whose `CurrentFactory.build(world)` returns a
`CurrentField` declaring `steady`, `max_speed`, `length_scale_m`, `time_scale_s` and a
hand-written deterministic `key`; a `CostSpec` whose `CostModel` subclass implements
`lb_per_metre` and `_time_cost` as the built-ins did, with lazy "module:Class" entry points for
neither (classes given directly) and a default in `kwargs`.
"""

from __future__ import annotations

import numpy as np

from bench import CostSpec, CurrentSpec, hookimpl
from bench.cost import CostModel
from bench.currents import CurrentFactory, CurrentField
from bench.params import Interval


class SteadyDrift(CurrentField):
    """The same current everywhere, at all times."""

    steady = True
    length_scale_m = None
    time_scale_s = None

    def __init__(self, u: float, v: float):
        self.u, self.v = float(u), float(v)
        self.max_speed = float(np.hypot(u, v))
        self.key = f"legacy21_drift({self.u},{self.v})"
        self.name = "legacy21_drift"

    def velocity(self, points, t=0.0):
        shape = np.broadcast_shapes(np.shape(points)[:-1], np.shape(t))
        out = np.zeros((*shape, 3))
        out[..., 0], out[..., 1] = self.u, self.v
        return out


class Drift(CurrentFactory):
    param_constraints = {"u": Interval(-2.0, 2.0), "v": Interval(-2.0, 2.0)}

    def __init__(self, u: float = 0.3, v: float = 0.0):
        self.u = u
        self.v = v

    def build(self, world):
        return SteadyDrift(self.u, self.v)


class LengthPlusTurns(CostModel):
    """Path length plus a fixed charge per segment (a waypoint costs `per_segment_m` metres)."""

    name = "legacy21_length_plus"
    uses_currents = False
    param_constraints = {"per_segment_m": Interval(0.0, 1e6)}

    def __init__(self, per_segment_m: float = 100.0):
        self.per_segment_m = per_segment_m

    @property
    def lb_per_metre(self) -> float:
        return 1.0

    def _time_cost(self, a, b, depart):
        length = np.linalg.norm(b - a, axis=-1)
        return length / self.vehicle.speed, length + self.per_segment_m


@hookimpl
def bench_register_currents():
    return [CurrentSpec("legacy21_drift", Drift, description="a steady uniform drift (plugin API 2.1)")]


@hookimpl
def bench_register_costs():
    return [CostSpec("legacy21_length_plus", LengthPlusTurns, {"per_segment_m": 50.0},
                     "length plus a charge per segment (plugin API 2.1)")]
