"""seabench: benchmark 3D path planners for AUVs over seabed terrain.

The public names below load on first use (PEP 562), so `import bench` (and the `bench` command's
start-up) does not pay for numpy-heavy modules, pandas or trimesh until they are needed.
"""

from __future__ import annotations

import os
from importlib import import_module
from typing import Any

__version__ = "0.1.0"
# The plugin API's version, "MAJOR.MINOR": a new minor only adds (hooks, spec fields, objects), a
# new major changes or removes something plugins relied on. docs/plugin_hooks.md has the
# changelog; a plugin declares the version it was written for as SEABENCH_PLUGIN_API = "2.4".
PLUGIN_API = "2.4"

# pyarrow's default allocator (mimalloc) reserves 1 GiB of address space at its first use, which
# a worker's --memory-limit (RLIMIT_AS) would count as used: the system allocator reserves none.
os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")

_LAZY = {
    "BenchError": "bench.errors",
    "PluginAPIWarning": "bench.errors",
    "UsageError": "bench.errors",
    "CostModel": "bench.cost",
    "PathCost": "bench.cost",
    "PathLength": "bench.cost",
    "PathScore": "bench.cost",
    "score_path": "bench.cost",
    "CurrentFactory": "bench.currents",
    "CurrentField": "bench.currents",
    "CostSpec": "bench.registry",
    "CurrentSpec": "bench.registry",
    "hookimpl": "bench.hookspecs",
    "hookspec": "bench.hookspecs",
    "Choice": "bench.params",
    "Interval": "bench.params",
    "Parameterized": "bench.params",
    "Text": "bench.params",
    "Vector": "bench.params",
    "Planner": "bench.planner",
    "PlannerCapabilities": "bench.planner",
    "Budget": "bench.problem",
    "Problem": "bench.problem",
    "MetricSpec": "bench.registry",
    "PlannerSpec": "bench.registry",
    "WorldSpec": "bench.registry",
    "SmootherSpec": "bench.registry",
    "PlanResult": "bench.result",
    "ProgressRecorder": "bench.result",
    "Column": "bench.schema",
    "PlanStatus": "bench.status",
    "TerminationCondition": "bench.termination",
    "any_of": "bench.termination",
    "all_of": "bench.termination",
    "max_iterations": "bench.termination",
    "max_checks": "bench.termination",
    "never": "bench.termination",
    "timed": "bench.termination",
    "Heightfield": "bench.terrain",
    "Trial": "bench.trial",
    "Vehicle": "bench.vehicle",
    "World": "bench.world",
    "WorldFactory": "bench.world",
}

__all__ = sorted([*_LAZY, "PLUGIN_API"])


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'bench' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
