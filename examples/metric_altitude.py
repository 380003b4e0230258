"""Example metric plugin: the vehicle's altitude above the seabed along the recorded path.

A survey AUV's sonar works within an altitude band, so "how high did it fly" is a column worth
having in every row. The metric samples the path every `STEP_M` metres (its waypoints included)
and reads the seabed under each sample from the world's height grid.

    bench --plugin examples/metric_altitude.py run --planners aco

Every registered metric runs unless an experiment file lists `metrics = [...]`. What it shows: a `MetricSpec` whose function takes a `bench.metrics.MetricContext` (the problem,
the result, the harness's collision verdict) and returns a dict of column to value, with every
column declared as a typed `bench.schema.Column`; None is a column's missing value (no path).
"""

from __future__ import annotations

import numpy as np

from bench import MetricSpec, hookimpl
from bench.metrics import MetricContext
from bench.schema import Column

SEABENCH_PLUGIN_API = "2.4"  # the plugin API this example is written for (bench.PLUGIN_API)

STEP_M = 25.0  # sample spacing along the path


def samples_along(path: np.ndarray, step: float = STEP_M) -> np.ndarray:
    """Points every `step` metres along each segment of `path`, the waypoints included."""
    a, d = path[:-1], np.diff(path, axis=0)
    pieces = np.maximum(np.ceil(np.linalg.norm(d, axis=1) / step), 1).astype(np.int64)
    segment = np.repeat(np.arange(len(d)), pieces)  # the segment of each sample
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)  # the index of its segment's first sample
    fraction = (np.arange(len(segment)) - first) / pieces[segment]
    return np.vstack([a[segment] + fraction[:, None] * d[segment], path[-1:]])


def altitude(context: MetricContext) -> dict[str, float | None]:
    path = context.result.path
    if path is None or len(path) < 2:
        return {"altitude_min_m": None, "altitude_mean_m": None}
    points = samples_along(np.asarray(path, dtype=float))
    seabed = context.problem.world.heightfield.height_at(points[:, 0], points[:, 1])
    above = points[:, 2] - seabed
    return {"altitude_min_m": float(above.min()), "altitude_mean_m": float(above.mean())}


@hookimpl
def bench_register_metrics() -> list[MetricSpec]:
    return [
        MetricSpec(
            "altitude",
            altitude,
            "altitude of the vehicle's centre above the seabed, sampled every 25 m",
            (
                Column("altitude_min_m", "float64", "lowest altitude above the seabed along the path (m)"),
                Column("altitude_mean_m", "float64", "mean altitude above the seabed along the path (m)"),
            ),
        )
    ]
