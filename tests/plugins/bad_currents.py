"""Current plugins that break the field contract, one way each (`--currents t_bad --current-param
mode=...`): the harness must refuse every one in one line naming it, before any folder is made.

- `hang`: `velocity()` never returns;
- `shape`: returns (n, 2) for (n, 3) points;
- `strings`: returns an array of strings;
- `raises`: raises a ZeroDivisionError;
- `infinite`: returns inf in the water (away from the start and goal, so only a sample finds it);
- `max_speed`: declares max_speed 0.1 m/s and flows at 1 m/s;
- `nan_max_speed`: declares max_speed NaN;
- `steady`: declares steady = "yes";
- `length_scale`: declares length_scale_m = -5;
- `unsteady`: declares itself steady and changes with time;
- `good`: a uniform 0.2 m/s drift that keeps the contract (the control).
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from bench import CurrentFactory, CurrentField, CurrentSpec, hookimpl
from bench.params import Choice

MODES = ("hang", "shape", "strings", "raises", "infinite", "max_speed", "nan_max_speed", "steady",
         "length_scale", "unsteady", "good")


class BadField(CurrentField):
    def __init__(self, mode: str, band: tuple[float, float]):
        self.mode = mode
        self.band = band  # x range of the `infinite` mode: neither the start's nor the goal's
        self.max_speed = {"max_speed": 0.1, "nan_max_speed": float("nan")}.get(mode, 1.0)
        self.steady = "yes" if mode == "steady" else True
        self.length_scale_m = -5.0 if mode == "length_scale" else None
        self.time_scale_s = None

    def velocity(self, points: Any, t: Any = 0.0) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        shape = np.broadcast_shapes(p.shape[:-1], np.shape(t))
        out = np.zeros((*shape, 3))
        out[..., 0] = 1.0 if self.mode in ("max_speed", "infinite") else 0.2
        if self.mode == "hang":
            while True:
                time.sleep(0.05)
        if self.mode == "shape":
            return out[..., :2]
        if self.mode == "strings":
            return np.full(out.shape, "fast")
        if self.mode == "raises":
            raise ZeroDivisionError("the plugin divided by zero")
        if self.mode == "infinite":
            x = np.broadcast_to(p[..., 0], shape)
            out[(x > self.band[0]) & (x < self.band[1]), 0] = np.inf
        if self.mode == "unsteady":
            out[..., 0] = 0.2 + 0.1 * np.sin(np.broadcast_to(np.asarray(t, float), shape) / 600.0)
        return out


class BadFactory(CurrentFactory):
    param_constraints: ClassVar[dict] = {"mode": Choice(MODES)}

    def __init__(self, mode: str = "good"):
        self.mode = mode

    def build(self, world: Any) -> BadField:
        self.validate_params()
        x0, x1 = float(world.bounds[0, 0]), float(world.bounds[1, 0])
        return BadField(self.mode, (x0 + 0.4 * (x1 - x0), x0 + 0.6 * (x1 - x0)))


@hookimpl
def bench_register_currents() -> list[CurrentSpec]:
    return [CurrentSpec("t_bad", BadFactory, description="a field that breaks the contract (tests)")]
