"""Example cost plugin: metres flown plus a charge for every metre of depth change.

An AUV that changes depth trims its buoyancy and pitches, which costs energy and disturbs its
sensors; `depth_weight` says how many metres of level flight one metre of depth change is worth.
Planners that optimise `problem.cost` (every built-in does) then prefer paths that hold their
depth, and every row's `cost` column is scored with it.

    bench --plugin examples/cost_depth_change.py run --planners aco --cost depth_change
    bench --plugin examples/cost_depth_change.py run --cost depth_change --cost-param depth_weight=5

What it shows: a `CostModel` subclass whose constructor keywords are its parameters, with the
two members a cost implements: `lb_per_metre` (a lower bound of the cost of one metre of
straight-line distance, which keeps the planners' heuristics admissible) and
`_time_cost(a, b, depart)`, vectorised over segments, returning (seconds, cost). A `Problem`
binds the cost to its vehicle (`self.vehicle`), currents and start time before planners see it.
"""

from __future__ import annotations

import numpy as np

from bench import CostSpec, hookimpl
from bench.cost import CostModel
from bench.params import Interval

SEABENCH_PLUGIN_API = "2.4"  # the plugin API this example is written for (bench.PLUGIN_API)


class DepthChange(CostModel):
    """length + depth_weight * |dz| per segment, in metres."""

    uses_currents = False  # flown at the vehicle's speed through still water: never time-dependent
    param_constraints = {"depth_weight": Interval(0.0, 1e3)}

    def __init__(self, depth_weight: float = 2.0):
        self.depth_weight = depth_weight

    @property
    def lb_per_metre(self) -> float:
        return 1.0  # every segment costs at least its length: admissible

    def _time_cost(self, a: np.ndarray, b: np.ndarray, depart: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        length = np.linalg.norm(b - a, axis=-1)
        seconds = length / self.vehicle.speed
        return seconds, length + float(self.depth_weight) * np.abs(b[:, 2] - a[:, 2])


@hookimpl
def bench_register_costs() -> list[CostSpec]:
    return [CostSpec("depth_change", DepthChange,
                     description="metres flown plus depth_weight x metres of depth change (examples/cost_depth_change.py)")]
