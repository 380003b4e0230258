"""Example smoother plugin: Chaikin's corner cutting, keeping the path's two ends.

Each pass replaces every inner corner by two points a quarter of the way along its legs
(Chaikin 1974), so after `passes` passes the corners are rounded and the path is shorter. Cutting
a corner can clip the seabed, so the result is checked with the trial's own collision checker;
when it collides the smoother keeps the planner's path and says why in `fallback_`.

    bench --plugin examples/smoother_chaikin.py run --planners aco --smoothers none,chaikin
    bench --plugin examples/smoother_chaikin.py run --smoothers none,chaikin --smoother-param chaikin.passes=4

What it shows: a `Smoother` subclass whose `__init__` only stores its keyword parameters,
`smooth(path, problem)` returning an (N, 3) path from the same start to the same end, and the
contract that it never returns a colliding path for a collision-free one (`fallback_`). The
harness checks that again itself (`bench.smoothing.apply_smoother`) and records
`smoothing_fell_back` and `smoothing_message` in the row.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bench import SmootherSpec, hookimpl
from bench.params import Interval
from bench.smoothing import Smoother

SEABENCH_PLUGIN_API = "2.4"  # the plugin API this example is written for (bench.PLUGIN_API)


def chaikin(path: np.ndarray) -> np.ndarray:
    """One pass of corner cutting: the ends stay, each leg gives its 1/4 and 3/4 points."""
    a, b = path[:-1], path[1:]
    cut = np.stack([0.75 * a + 0.25 * b, 0.25 * a + 0.75 * b], axis=1).reshape(-1, 3)
    return np.vstack([path[:1], cut[1:-1], path[-1:]])


class Chaikin(Smoother):
    param_constraints = {"passes": Interval(1, 8, integer=True)}

    def __init__(self, passes: int = 2):
        self.passes = passes

    def smooth(self, path: np.ndarray, problem: Any) -> np.ndarray:
        if len(path) < 3:
            self.fallback_ = "no corner to cut (two waypoints)"
            return path
        out = path
        for _ in range(int(self.passes)):
            out = chaikin(out)
        if not problem.checker.validate_path(out)[0]:
            self.fallback_ = f"the path after {self.passes} passes collides; kept the planner's"
            return path
        return out


@hookimpl
def bench_register_smoothers() -> list[SmootherSpec]:
    return [SmootherSpec("chaikin", Chaikin, description="Chaikin corner cutting, ends kept (examples/smoother_chaikin.py)")]
