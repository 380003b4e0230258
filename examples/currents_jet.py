"""Example current plugin: a steady jet along x, like a boundary current, over any world.

The current flows in +x with `speed` m/s on its axis, falling off across it as a Gaussian of
half-width `width_fraction` of the world's y extent and with depth below the surface over
`decay_depth_m`. Its axis lies at `axis_fraction` of the way across the world in y, so the same
parameters give a comparable jet on worlds of any size.

    bench --plugin examples/currents_jet.py run --planners aco --currents jet --cost time
    bench --plugin examples/currents_jet.py world show paper --currents jet --current-param speed=1.0

A current plugin is two classes: a `CurrentFactory` (the plugin: constructor keywords are its
parameters, `--current-param KEY=VALUE`) whose `build(world)` returns a `CurrentField` for that
world (vectorised `velocity(points, t)` in m/s; `steady`, an upper bound `max_speed`, the
scales `length_scale_m` and `time_scale_s`). The field sets no `key`: the harness derives it
from the factory's id, its parameters and the world (`bench.currents.build_field`). Parameters
are checked (`param_constraints`) before `build`; a field with inputs of its own (a file) raises
`bench.errors.CurrentsError` with one line for bad ones.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bench import CurrentSpec, hookimpl
from bench.currents import CurrentFactory, CurrentField, depth_below_surface
from bench.params import Interval

SEABENCH_PLUGIN_API = "2.4"  # the plugin API this example is written for (bench.PLUGIN_API)


class JetField(CurrentField):
    """u = speed * exp(-((y - axis) / width)^2) * exp(-depth / decay), v = w = 0."""

    steady = True
    time_scale_s = None  # steady
    name = "jet"

    def __init__(self, speed: float, axis_y: float, width_m: float, surface_z: float, decay_depth_m: float):
        self.speed, self.axis_y, self.width_m = speed, axis_y, width_m
        self.surface_z, self.decay_depth_m = surface_z, decay_depth_m
        self.max_speed = abs(speed)  # the peak, on the axis at the surface
        self.length_scale_m = min(width_m, decay_depth_m)  # costs integrate in pieces of a quarter

    def velocity(self, points: np.ndarray, t: Any = 0.0) -> np.ndarray:
        points = np.asarray(points, dtype=float)
        across = np.exp(-(((points[..., 1] - self.axis_y) / self.width_m) ** 2))
        down = np.exp(-np.maximum(depth_below_surface(points, self.surface_z), 0.0) / self.decay_depth_m)
        shape = np.broadcast_shapes(points.shape[:-1], np.shape(t))
        out = np.zeros((*shape, 3))
        out[..., 0] = self.speed * across * down
        return out


class Jet(CurrentFactory):
    """Builds a `JetField` scaled to the world's extent."""

    param_constraints = {
        "speed": Interval(-3.0, 3.0),
        "axis_fraction": Interval(0.0, 1.0),
        "width_fraction": Interval(0.01, 2.0),
        "decay_depth_m": Interval(1.0, None),
    }

    def __init__(self, speed: float = 0.6, axis_fraction: float = 0.5, width_fraction: float = 0.25,
                 decay_depth_m: float = 1500.0):
        self.speed = speed
        self.axis_fraction = axis_fraction
        self.width_fraction = width_fraction
        self.decay_depth_m = decay_depth_m

    def build(self, world: Any) -> JetField:
        (_, y0, _), (_, y1, _) = world.bounds
        return JetField(float(self.speed), float(y0 + self.axis_fraction * (y1 - y0)),
                        float(self.width_fraction * (y1 - y0)),
                        float(world.surface_z), float(self.decay_depth_m))


@hookimpl
def bench_register_currents() -> list[CurrentSpec]:
    return [CurrentSpec("jet", Jet, description="a steady jet along x, scaled to the world (examples/currents_jet.py)")]
