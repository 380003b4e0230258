"""A plugin written against seabench's plugin API 2.2: the smoothers hook as of 2102071
(2026-12-15). FROZEN: never update it to a later API; it checks that plugins of that time still
load and run (tests/test_plugin_api.py).

The 2.2 forms it uses: a `SmootherSpec` with a lazy "module:Class" entry point naming a
`bench.smoothing.Smoother` subclass of this very module, whose `smooth(path, problem)` returns
an (N, 3) path from the same start to the same end, and sets `fallback_` when it keeps the input.
"""

from __future__ import annotations

import numpy as np

from bench import SmootherSpec, hookimpl
from bench.params import Interval
from bench.smoothing import Smoother


class Subdivide(Smoother):
    """Every segment cut into `pieces` equal parts: the same curve, more waypoints."""

    param_constraints = {"pieces": Interval(1, 100, integer=True)}

    def __init__(self, pieces: int = 2):
        self.pieces = pieces

    def smooth(self, path, problem):
        path = np.asarray(path, dtype=float)
        if len(path) < 2:
            self.fallback_ = "nothing to subdivide"
            return path
        t = np.arange(self.pieces)[None, :, None] / self.pieces
        inner = path[:-1, None, :] + t * (path[1:, None, :] - path[:-1, None, :])
        return np.vstack([inner.reshape(-1, 3), path[-1:]])


@hookimpl
def bench_register_smoothers():
    return [SmootherSpec("legacy22_subdivide", f"{__name__}:Subdivide", {"pieces": 3},
                         "every segment cut in equal parts (plugin API 2.2)")]
