"""The plugin API of seabench: every hook a plugin may implement.

Built-in planners, worlds, metrics, currents, costs and smoothers are registered through exactly
these hooks, like any third-party plugin. Hooks return declarations (specs), never built objects.
The API's version is `bench.PLUGIN_API`; `versionadded` below gives the plugin API version of
each hook (docs/plugin_hooks.md, "Versions").
"""

from __future__ import annotations

import pluggy

from bench.registry import CostSpec, CurrentSpec, MetricSpec, PlannerSpec, SmootherSpec, WorldSpec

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

    .. versionadded:: 1.0
    """


@hookspec
def bench_register_worlds() -> list[WorldSpec]:
    """Declare world factories.

    :return: a list of `WorldSpec`; each id must be unique across all plugins.

    .. versionadded:: 1.0
    """


@hookspec
def bench_register_metrics() -> list[MetricSpec]:
    """Declare per-trial metrics, computed by the harness after every trial.

    :return: a list of `MetricSpec` whose function takes a `bench.metrics.MetricContext` and
        returns a dict of column name to value; `columns` declares each as a
        `bench.schema.Column`.

    .. versionadded:: 1.0
    .. versionchanged:: 2.0 columns are `bench.schema.Column` (plain names are read as float64).
    """


@hookspec
def bench_register_currents() -> list[CurrentSpec]:
    """Declare ocean current fields.

    :return: a list of `CurrentSpec(id, entry_point, kwargs={}, description="")`; each id must be
        unique across all plugins. The entry point is a `bench.currents.CurrentFactory` subclass:
        its constructor keywords are the parameters (`--current-param KEY=VALUE`), and
        `build(world)` returns a `bench.currents.CurrentField` for that world (vectorised
        `velocity(points, t)` in m/s, NaN where there is no water; `steady`, `max_speed`,
        `length_scale_m`, `time_scale_s`; its `key` is derived by the harness). Raise
        `bench.errors.CurrentsError` (one line) for bad input.

    Called once per plugin-manager session; results of all plugins are merged. The built-ins
    (`none`, `uniform`, `shear`, `double_gyre`, `eddy`, `tidal`, `file`) come from the `currents`
    package through this hook.

    .. versionadded:: 2.1
    """


@hookspec
def bench_register_costs() -> list[CostSpec]:
    """Declare path cost models (what planners minimise and rows are scored by).

    :return: a list of `CostSpec(id, entry_point, kwargs={}, description="")`; each id must be
        unique across all plugins. The entry point is a `bench.cost.CostModel` subclass whose
        constructor keywords are its parameters; a `Problem` binds it to its vehicle, currents,
        start time and effort counter (`bind`). It provides `edge_costs(a, b, depart_s=None)`,
        `path_cost(path)`, an admissible `lower_bound(a, b)` and `time_dependent`.

    Called once per plugin-manager session. The built-ins (`length`, `time`, `energy`) come from
    `bench.cost` through this hook.

    .. versionadded:: 2.1
    """


@hookspec
def bench_register_smoothers() -> list[SmootherSpec]:
    """Declare path smoothers: post-processing of a planner's path, an experiment factor.

    :return: a list of `SmootherSpec(id, entry_point, kwargs={}, description="")`; each id must
        be unique across all plugins. `entry_point` names a `bench.smoothing.Smoother` subclass
        (or is the class): constructor keywords are its parameters, and
        `smooth(path, problem) -> np.ndarray` returns the smoothed (N, 3) path from the same
        start to the same end. `problem` is the trial's `bench.Problem` (world, checker,
        vehicle, and a generator `rng` of its own, so a seeded smoother is reproducible).

    Contract: a smoother must never return a colliding path when its input was collision-free;
    when it cannot improve a path safely it returns the input and says why in its `fallback_`
    attribute. `bench.smoothing.apply_smoother` enforces this for every smoother: it checks the
    output with the world's FCL checker, falls back to the input when the output collides, moves
    the end points or is malformed, and records the time and the fallback.

    Called once per plugin-manager session; results of all plugins are merged. The built-ins
    (`none`, `shortcut`, `bspline`, `turns`) are registered by the `smoothers` package.

    .. versionadded:: 2.2
    """
