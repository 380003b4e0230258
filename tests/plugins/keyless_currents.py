"""A third-party current plugin written without a hand-made `key`: its fields must still never
share a cache entry (a lattice edge table) with another field of the same class."""

import numpy as np

from bench import CurrentFactory, CurrentField, CurrentSpec, hookimpl


class Drift(CurrentField):
    """A uniform drift (u, v): no key, no name, as a plugin author would first write it."""

    def __init__(self, u: float, v: float):
        self.mean = np.array([u, v, 0.0])
        self.max_speed = float(np.hypot(u, v))

    def velocity(self, points, t=0.0):
        shape = np.broadcast_shapes(np.shape(points)[:-1], np.shape(t))
        return np.broadcast_to(self.mean, (*shape, 3)).copy()


class DriftFactory(CurrentFactory):
    def __init__(self, u: float = 0.0, v: float = 0.0):
        self.u = u
        self.v = v

    def build(self, world):
        return Drift(float(self.u), float(self.v))


@hookimpl
def bench_register_currents():
    return [CurrentSpec("t_drift", DriftFactory, description="a uniform drift without a key")]
