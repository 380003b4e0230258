"""The OMPL wrappers declare each parameter once (`OMPLParam` tables), and what users see is
exactly what the four hand-written spellings gave before: names in order, defaults,
constraints, tuning spaces and the OMPL setters `configure` calls, with their values and types.

`BEFORE` was recorded from planners/ompl_planners.py as it was before the tables (commit
cc40d01), by calling `configure` on a recorder instead of an OMPL planner; it is never updated.
"""

from __future__ import annotations

import inspect
from typing import Any, NamedTuple

import pytest

from bench.params import Choice, Interval, Real
from planners import ompl_planners
from planners.ompl_planners import OMPLParam, OMPLPlanner


class Declared(NamedTuple):
    defaults: dict[str, Any]
    constraints: dict[str, Any]
    tuning_space: dict[str, Any]
    configure_defaults: list[tuple]
    other: dict[str, Any]  # non-default values of every OMPL setting
    configure_other: list[tuple]


BEFORE = {
    'OMPLPlanner': Declared(
        defaults={'simplify': False, 'stop_at_first_solution': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'stop_at_first_solution': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen'))},
        tuning_space={},
        configure_defaults=[],
        other={},
        configure_other=[],
    ),
    'RRT': Declared(
        defaults={'range': None, 'goal_bias': 0.05, 'simplify': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'range': Interval(low=0.0, high=10000000.0, integer=False, closed='both', allow_inf=False), 'goal_bias': Interval(low=0.0, high=1.0, integer=False, closed='both', allow_inf=False), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen'))},
        tuning_space={},
        configure_defaults=[('setGoalBias', 0.05)],
        other={'range': 500.0, 'goal_bias': 0.035},
        configure_other=[('setRange', 500.0), ('setGoalBias', 0.035)],
    ),
    'RRTConnect': Declared(
        defaults={'range': None, 'simplify': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'range': Interval(low=0.0, high=10000000.0, integer=False, closed='both', allow_inf=False), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen'))},
        tuning_space={},
        configure_defaults=[],
        other={'range': 500.0},
        configure_other=[('setRange', 500.0)],
    ),
    'RRTstar': Declared(
        defaults={'range': None, 'goal_bias': 0.05, 'rewire_factor': 1.1, 'use_k_nearest': True, 'delay_collision_checking': True, 'simplify': False, 'stop_at_first_solution': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'stop_at_first_solution': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen')), 'range': Interval(low=0.0, high=10000000.0, integer=False, closed='both', allow_inf=False), 'goal_bias': Interval(low=0.0, high=1.0, integer=False, closed='both', allow_inf=False), 'rewire_factor': Interval(low=1.0, high=100.0, integer=False, closed='both', allow_inf=False), 'use_k_nearest': Choice(options=(True, False)), 'delay_collision_checking': Choice(options=(True, False))},
        tuning_space={'range': Real(low=100.0, high=10000.0, log=True), 'goal_bias': Real(low=0.0, high=0.3, log=False), 'rewire_factor': Real(low=1.0, high=3.0, log=False)},
        configure_defaults=[('setGoalBias', 0.05), ('setRewireFactor', 1.1), ('setKNearest', True), ('setDelayCC', True)],
        other={'range': 500.0, 'goal_bias': 0.035, 'rewire_factor': 0.56, 'use_k_nearest': False, 'delay_collision_checking': False},
        configure_other=[('setRange', 500.0), ('setGoalBias', 0.035), ('setRewireFactor', 0.56), ('setKNearest', False), ('setDelayCC', False)],
    ),
    'InformedRRTstar': Declared(
        defaults={'range': None, 'goal_bias': 0.05, 'rewire_factor': 1.1, 'use_k_nearest': True, 'delay_collision_checking': True, 'simplify': False, 'stop_at_first_solution': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'stop_at_first_solution': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen')), 'range': Interval(low=0.0, high=10000000.0, integer=False, closed='both', allow_inf=False), 'goal_bias': Interval(low=0.0, high=1.0, integer=False, closed='both', allow_inf=False), 'rewire_factor': Interval(low=1.0, high=100.0, integer=False, closed='both', allow_inf=False), 'use_k_nearest': Choice(options=(True, False)), 'delay_collision_checking': Choice(options=(True, False))},
        tuning_space={'range': Real(low=100.0, high=10000.0, log=True), 'goal_bias': Real(low=0.0, high=0.3, log=False), 'rewire_factor': Real(low=1.0, high=3.0, log=False)},
        configure_defaults=[('setGoalBias', 0.05), ('setRewireFactor', 1.1), ('setKNearest', True), ('setDelayCC', True)],
        other={'range': 500.0, 'goal_bias': 0.035, 'rewire_factor': 0.56, 'use_k_nearest': False, 'delay_collision_checking': False},
        configure_other=[('setRange', 500.0), ('setGoalBias', 0.035), ('setRewireFactor', 0.56), ('setKNearest', False), ('setDelayCC', False)],
    ),
    'SORRTstar': Declared(
        defaults={'range': None, 'goal_bias': 0.05, 'rewire_factor': 1.1, 'use_k_nearest': True, 'delay_collision_checking': True, 'batch_size': 100, 'simplify': False, 'stop_at_first_solution': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'stop_at_first_solution': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen')), 'range': Interval(low=0.0, high=10000000.0, integer=False, closed='both', allow_inf=False), 'goal_bias': Interval(low=0.0, high=1.0, integer=False, closed='both', allow_inf=False), 'rewire_factor': Interval(low=1.0, high=100.0, integer=False, closed='both', allow_inf=False), 'use_k_nearest': Choice(options=(True, False)), 'delay_collision_checking': Choice(options=(True, False)), 'batch_size': Interval(low=1, high=1000000, integer=True, closed='both', allow_inf=False)},
        tuning_space={'range': Real(low=100.0, high=10000.0, log=True), 'goal_bias': Real(low=0.0, high=0.3, log=False), 'rewire_factor': Real(low=1.0, high=3.0, log=False)},
        configure_defaults=[('setGoalBias', 0.05), ('setRewireFactor', 1.1), ('setKNearest', True), ('setDelayCC', True), ('setBatchSize', 100)],
        other={'range': 500.0, 'goal_bias': 0.035, 'rewire_factor': 0.56, 'use_k_nearest': False, 'delay_collision_checking': False, 'batch_size': 107},
        configure_other=[('setRange', 500.0), ('setGoalBias', 0.035), ('setRewireFactor', 0.56), ('setKNearest', False), ('setDelayCC', False), ('setBatchSize', 107)],
    ),
    'AORRTC': Declared(
        defaults={'range': None, 'simplify': False, 'stop_at_first_solution': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'stop_at_first_solution': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen')), 'range': Interval(low=0.0, high=10000000.0, integer=False, closed='both', allow_inf=False)},
        tuning_space={},
        configure_defaults=[],
        other={'range': 500.0},
        configure_other=[('setRange', 500.0)],
    ),
    'BITstar': Declared(
        defaults={'samples_per_batch': 100, 'rewire_factor': 1.1, 'use_k_nearest': True, 'strict_queue_ordering': True, 'pruning': True, 'prune_threshold_fraction': 0.05, 'delay_rewiring': False, 'simplify': False, 'stop_at_first_solution': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'stop_at_first_solution': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen')), 'samples_per_batch': Interval(low=1, high=1000000, integer=True, closed='both', allow_inf=False), 'rewire_factor': Interval(low=1.0, high=100.0, integer=False, closed='both', allow_inf=False), 'use_k_nearest': Choice(options=(True, False)), 'strict_queue_ordering': Choice(options=(True, False)), 'pruning': Choice(options=(True, False)), 'prune_threshold_fraction': Interval(low=0.0, high=1.0, integer=False, closed='both', allow_inf=False), 'delay_rewiring': Choice(options=(True, False))},
        tuning_space={},
        configure_defaults=[('setSamplesPerBatch', 100), ('setRewireFactor', 1.1), ('setUseKNearest', True), ('setStrictQueueOrdering', True), ('setPruning', True), ('setPruneThresholdFraction', 0.05), ('setDelayRewiringUntilInitialSolution', False)],
        other={'samples_per_batch': 107, 'rewire_factor': 0.56, 'use_k_nearest': False, 'strict_queue_ordering': False, 'pruning': False, 'prune_threshold_fraction': 0.035, 'delay_rewiring': True},
        configure_other=[('setSamplesPerBatch', 107), ('setRewireFactor', 0.56), ('setUseKNearest', False), ('setStrictQueueOrdering', False), ('setPruning', False), ('setPruneThresholdFraction', 0.035), ('setDelayRewiringUntilInitialSolution', True)],
    ),
    'PRMstar': Declared(
        defaults={'simplify': False, 'stop_at_first_solution': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'stop_at_first_solution': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen'))},
        tuning_space={},
        configure_defaults=[],
        other={},
        configure_other=[],
    ),
    'FMT': Declared(
        defaults={'num_samples': 1000, 'radius_multiplier': 1.1, 'nearest_k': True, 'cache_collision_checks': True, 'heuristics': False, 'extended': True, 'simplify': False, 'state_space': 'real'},
        constraints={'simplify': Choice(options=(True, False)), 'num_samples': Interval(low=2, high=1000000, integer=True, closed='both', allow_inf=False), 'radius_multiplier': Interval(low=0.1, high=100.0, integer=False, closed='both', allow_inf=False), 'nearest_k': Choice(options=(True, False)), 'cache_collision_checks': Choice(options=(True, False)), 'heuristics': Choice(options=(True, False)), 'extended': Choice(options=(True, False)), 'state_space': Choice(options=('real', 'owen', 'vana', 'vanaowen'))},
        tuning_space={},
        configure_defaults=[('setNumSamples', 1000), ('setRadiusMultiplier', 1.1), ('setNearestK', True), ('setCacheCC', True), ('setHeuristics', False), ('setExtendedFMT', True)],
        other={'num_samples': 1007, 'radius_multiplier': 0.56, 'nearest_k': False, 'cache_collision_checks': False, 'heuristics': True, 'extended': False},
        configure_other=[('setNumSamples', 1007), ('setRadiusMultiplier', 0.56), ('setNearestK', False), ('setCacheCC', False), ('setHeuristics', True), ('setExtendedFMT', False)],
    ),
}


class Recorder:
    """Stands in for an OMPL planner: records each setter call."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def __getattr__(self, name: str) -> Any:
        return lambda *args: self.calls.append((name, *args))


def _typed(calls: list[tuple]) -> list[tuple]:
    return [(name, *((type(a).__name__, a) for a in args)) for name, *args in calls]


def _configured(cls: type, **params: Any) -> list[tuple]:
    recorder = Recorder()
    cls(**params).configure(recorder)
    return _typed(recorder.calls)


CLASSES = {c.__name__: c for c in vars(ompl_planners).values()
           if isinstance(c, type) and issubclass(c, OMPLPlanner)}


def test_every_ompl_planner_class_is_compared():
    assert set(CLASSES) == set(BEFORE)


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_declarations_are_unchanged(name):
    cls, before = CLASSES[name], BEFORE[name]
    assert list(cls.param_defaults().items()) == list(before.defaults.items())  # names in order, defaults
    assert cls.param_names() == list(before.defaults)
    assert cls.param_constraints == before.constraints
    assert dict(cls.tuning_space) == before.tuning_space
    assert _configured(cls) == _typed(before.configure_defaults)
    assert _configured(cls, **before.other) == _typed(before.configure_other)


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_the_table_is_the_one_declaration(name):
    """Signature, constraints, tuning space and setters all come from `ompl_params`."""
    cls = CLASSES[name]
    table = cls.ompl_params
    assert all(isinstance(p, OMPLParam) for p in table.values())
    assert list(inspect.signature(cls).parameters) == list(table)
    assert cls.param_constraints == {k: p.constraint for k, p in table.items()}
    assert cls.tuning_space == {k: p.tune for k, p in table.items() if p.tune is not None}
    obj = cls()
    assert vars(obj) == {k: p.default for k, p in table.items()}  # __init__ only stores them
    assert obj.clone().get_params() == obj.get_params()


def test_the_generated_init_refuses_what_a_written_one_would():
    with pytest.raises(TypeError, match="unexpected keyword argument 'ranges'"):
        ompl_planners.RRT(ranges=3.0)
    with pytest.raises(TypeError, match="multiple values for argument 'range'"):
        ompl_planners.RRT(100.0, range=200.0)
    assert ompl_planners.RRT(100.0, 0.1).get_params() == {**ompl_planners.RRT.param_defaults(), "range": 100.0, "goal_bias": 0.1}
    kinds = {p.kind for p in inspect.signature(ompl_planners.RRTstar).parameters.values()}
    assert kinds == {inspect.Parameter.POSITIONAL_OR_KEYWORD}  # as the written __init__ had
    planner = ompl_planners.BITstar(samples_per_batch=250, pruning=False)
    assert planner.get_params()["samples_per_batch"] == 250 and planner.pruning is False
    assert "samples_per_batch" in ompl_planners.BITstar.__doc__  # the docstring lists the table
