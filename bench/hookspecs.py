"""The plugin API of seabench: every hook a plugin may implement.

Built-in planners, worlds and metrics are registered through exactly these hooks, like any
third-party plugin. Hooks return declarations (specs), never built objects.
"""

from __future__ import annotations

import pluggy

from bench.registry import MetricSpec, PlannerSpec, WorldSpec

hookspec = pluggy.HookspecMarker("seabench")
hookimpl = pluggy.HookimplMarker("seabench")

# -------------------------------------------------------------------------------------------------
# Registration hooks
# -------------------------------------------------------------------------------------------------


@hookspec
def bench_register_planners() -> list[PlannerSpec]:
    """Declare planners.

    :return: a list of `PlannerSpec`; each id must be unique across all plugins.

    Called once per plugin-manager session; results of all plugins are merged.

    .. versionadded:: 0.1
    """


@hookspec
def bench_register_worlds() -> list[WorldSpec]:
    """Declare world factories.

    :return: a list of `WorldSpec`; each id must be unique across all plugins.

    .. versionadded:: 0.1
    """


@hookspec
def bench_register_metrics() -> list[MetricSpec]:
    """Declare per-trial metrics, computed by the harness after every trial.

    :return: a list of `MetricSpec` whose function takes a `bench.metrics.MetricContext` and
        returns a dict of column name to value.

    .. versionadded:: 0.1
    """
