"""Every registered planner, world, current field, cost and smoother passes the public
conformance checks, and each check fails on a plugin broken on purpose for it (so no check can
pass everything)."""

from __future__ import annotations

import pytest

from bench.plugins import load_registry
from bench.problem import Budget
from bench.testing import (
    CostCheckError,
    CurrentsCheckError,
    PlannerCheckError,
    SmootherCheckError,
    WorldCheckError,
    check_anytime_progress,
    check_cost,
    check_cost_edges,
    check_cost_lower_bound,
    check_cost_path_sum,
    check_currents,
    check_currents_bounds,
    check_currents_deterministic,
    check_currents_steady,
    check_currents_velocity,
    check_iteration_budget,
    check_lattice_nodes,
    check_parameters,
    check_params_unchanged,
    check_planner,
    check_repeatable_in_one_process,
    check_reproducible,
    check_smoother,
    check_smoother_collision_free,
    check_smoother_deterministic,
    check_smoother_keeps_ends,
    check_solution,
    check_time_limit,
    check_world_builds,
    check_world_deterministic,
    check_world_parameters,
    parametrize_with_checks,
    ridge_world,
)
from tests.conftest import hill_world, shared_file
from tests.plugins import broken

REGISTRY = load_registry()
FAST = Budget(time_limit=1.0)
PLANNERS = [REGISTRY.make_planner(pid) for pid in sorted(REGISTRY.planners)]
EASY = hill_world(3, n_hills=1, ridge=False)
RIDGE = hill_world(0)  # the straight line hits its central hill; over the top is free
WORLDS = [REGISTRY.make_world_factory(wid) for wid in ("paper", "seamounts", "canyon", "fractal")]
# `file` needs a model file: test_file_currents_conformance below runs it on one
CURRENTS = [REGISTRY.make_currents(cid) for cid in sorted(REGISTRY.currents) if cid != "file"]
COSTS = [REGISTRY.make_cost(cid) for cid in sorted(REGISTRY.costs)]
SMOOTHERS = [REGISTRY.make_smoother(sid) for sid in sorted(REGISTRY.smoothers)]


@parametrize_with_checks(PLANNERS)
def test_planner_conformance(obj, check):
    check(obj, EASY, FAST)


@parametrize_with_checks(WORLDS)
def test_world_conformance(obj, check):
    check(obj, 100.0)


@parametrize_with_checks([*CURRENTS, *COSTS, *SMOOTHERS])
def test_currents_cost_and_smoother_conformance(obj, check):
    check(obj)


def test_every_builtin_of_each_kind_is_checked():
    assert {c.spec.id for c in CURRENTS} == set(REGISTRY.currents) - {"file"}
    assert {c.spec.id for c in COSTS} == set(REGISTRY.costs) and len(COSTS) >= 3
    assert {s.spec.id for s in SMOOTHERS} == set(REGISTRY.smoothers) and len(SMOOTHERS) >= 4


def test_file_currents_conformance():
    """The `file` currents on the world of the same ocean model (its own currents)."""
    path = shared_file("croco_his.nc")
    with pytest.warns(UserWarning, match="already clear"):
        world = REGISTRY.make_world_factory("ocean_model", path=str(path)).build()
    check_currents(REGISTRY.make_currents("file", path=str(path)), world)


@pytest.mark.parametrize(
    ("check", "planner", "needle"),
    [
        (check_parameters, broken.ExtraStateInInit(), "__init__"),
        (check_parameters, broken.AcceptsNaN(), "accepts NaN"),
        (check_params_unchanged, broken.MutatesParams(), "changed the planner's parameters"),
        (check_solution, broken.Colliding(), "collides"),
        (check_solution, broken.WrongStatus(), "breaks the contract"),
        (check_time_limit, broken.NeverPolls(), "poll ptc()"),
        (check_iteration_budget, broken.NeverCountsIterations(), "recorded no iterations"),
        (check_iteration_budget, broken.IgnoresIterationBudget(), "under a budget of"),
        (check_reproducible, broken.Unseeded(), "same seed gave different paths"),
        (check_repeatable_in_one_process, broken.LeaksState(), "second identical trial"),
        (check_lattice_nodes, broken.OffLattice(), "not a lattice node"),
        (check_anytime_progress, broken.WorseningProgress(), "best cost increases"),
    ],
    ids=lambda v: "" if isinstance(v, str) else getattr(v, "__name__", type(v).__name__),
)
def test_each_planner_check_fails_on_its_broken_planner(check, planner, needle):
    with pytest.raises(PlannerCheckError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        check(planner, RIDGE, FAST)


@pytest.mark.parametrize(
    ("check", "factory", "needle"),
    [
        (check_world_parameters, broken.WorldAcceptsNaN(), "accepts NaN"),
        (check_world_builds, broken.StartInSeabedWorld(), "endpoints"),
        (check_world_deterministic, broken.UnseededWorld(), "differ"),
    ],
    ids=lambda v: "" if isinstance(v, str) else getattr(v, "__name__", type(v).__name__),
)
def test_each_world_check_fails_on_its_broken_world(check, factory, needle):
    with pytest.raises(WorldCheckError, match=needle):
        check(factory, 100.0)


def test_check_planner_runs_every_check_and_can_declare_expected_failures():
    with pytest.raises(PlannerCheckError, match="collides"):
        check_planner(broken.Colliding(), RIDGE, FAST)
    check_planner(broken.Colliding(), RIDGE, FAST,
                  expected_failed_checks={"check_solution": "draws a straight line on purpose"})


def test_a_well_behaved_planner_passes_every_check():
    check_planner(broken.GoodPlanner(), RIDGE, FAST)


@pytest.mark.parametrize(
    ("check", "plugin", "error", "needle"),
    [
        (check_currents_velocity, broken.WrongShapeCurrents(), CurrentsCheckError, "shape"),
        (check_currents_velocity, broken.PartlyNaNCurrents(), CurrentsCheckError, "some components only"),
        (check_currents_bounds, broken.FasterThanDeclaredCurrents(), CurrentsCheckError, "exceeds max_speed"),
        (check_currents_steady, broken.UnsteadySteadyCurrents(), CurrentsCheckError, "declares steady"),
        (check_currents_deterministic, broken.UnseededCurrents(), CurrentsCheckError, "differ"),
        (check_cost_edges, broken.NegativeCost(), CostCheckError, "negative or NaN"),
        (check_cost_path_sum, broken.PathCostIsNotTheSum(), CostCheckError, "edges sum to"),
        (check_cost_lower_bound, broken.InadmissibleCost(), CostCheckError, "exceeds the segment's cost"),
        (check_smoother_keeps_ends, broken.MovesTheEnd(), SmootherCheckError, "not from the input's start"),
        (check_smoother_collision_free, broken.StraightThroughTheRidge(), SmootherCheckError, "collides although"),
        (check_smoother_deterministic, broken.UnseededSmoother(), SmootherCheckError, "same seed gave different"),
    ],
    ids=lambda v: "" if isinstance(v, (str, type)) else getattr(v, "__name__", type(v).__name__),
)
def test_each_component_check_fails_on_its_broken_plugin(check, plugin, error, needle):
    with pytest.raises(error, match=needle):
        check(plugin, ridge_world())


def test_well_behaved_components_pass_and_failures_can_be_declared():
    check_currents(broken.GoodCurrents())
    check_cost(broken.GoodCost())
    check_smoother(broken.GoodSmoother())
    with pytest.raises(SmootherCheckError, match="collides although"):
        check_smoother(broken.StraightThroughTheRidge())
    check_smoother(broken.StraightThroughTheRidge(),
                   expected_failed_checks={"check_smoother_collision_free": "draws the straight line on purpose"})
