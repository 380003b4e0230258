"""ACO and ACO-PSO: determinism, lattice moves, collision-free paths, budgets and statuses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench import Budget, Problem
from bench.errors import ParameterError
from bench.plugins import load_registry
from bench.status import PlanStatus
from bench.termination import never, timed
from planners.aco import ACO, ACOPSO
from tests.test_lattice_optimum import SPACING, brute_force, random_world

VARIANTS = [
    ("aco_pso", {}),
    ("aco_pso", {"heuristic": "literal", "global_update": "iteration"}),
    ("aco_pso", {"turn_penalty": 300.0, "delta_tau": 0.0, "heuristic": "pso_via"}),
    ("aco_pso", {"heuristic": "pso_goal", "eta_draw": "candidate", "global_attractor": "best"}),
    ("aco_pso", {"heuristic": "literal", "eta_draw": "candidate"}),
    ("aco", {}),
    ("aco", {"pheromone_on": "node", "rho": 1.0}),
]


def make(planner_id: str, **params: object) -> ACO | ACOPSO:
    return load_registry().make_planner(planner_id, **params)


def check_lattice_path(problem: Problem, path: np.ndarray, wy: int, wz: int) -> None:
    """One plane forward per step, inside the window, on nodes, from start to goal, FCL-free."""
    lattice = problem.lattice
    np.testing.assert_allclose(path[0], problem.start)
    np.testing.assert_allclose(path[-1], problem.goal)
    assert all(lattice.is_node(p) for p in path)
    step = np.diff(path, axis=0)
    np.testing.assert_allclose(step[:, 0], SPACING[0])
    assert np.all(np.abs(step[:, 1]) <= wy * SPACING[1] + 1e-6)
    assert np.all(np.abs(step[:, 2]) <= wz * SPACING[2] + 1e-6)
    ok, bad = problem.checker.validate_path(path)
    assert ok, f"segment {bad} collides"


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 100_000),
    trial=st.integers(0, 2**31),
    variant=st.sampled_from(VARIANTS),
)
def test_paths_are_valid_lattice_paths(seed: int, trial: int, variant: tuple) -> None:
    planner_id, params = variant
    world = random_world(seed, n_planes=8, ny=6, nz=5)
    problem = Problem(world, world.start, world.goal, rng=np.random.default_rng(trial))
    result = make(planner_id, n_iterations=10, **params).plan(problem)
    if not result.status:  # only when the goal is unreachable on this lattice
        assert result.status == PlanStatus.FAILED and "reach" in result.message
        return
    assert result.status == PlanStatus.EXACT
    check_lattice_path(problem, result.path, 1, 2)
    assert result.cost == pytest.approx(problem.cost.path_cost(result.path))


@pytest.mark.parametrize("variant", VARIANTS)
def test_same_seed_same_path(variant: tuple) -> None:
    planner_id, params = variant
    world = random_world(11, n_planes=10, ny=7, nz=5)
    paths = []
    for seed in (5, 5):
        problem = Problem(world, world.start, world.goal, rng=np.random.default_rng(seed))
        paths.append(make(planner_id, n_iterations=20, **params).plan(problem).path)
    np.testing.assert_array_equal(paths[0], paths[1])


def test_iteration_budget_and_progress() -> None:
    world = random_world(2, n_planes=10, ny=7, nz=5)
    for planner_id in ("aco", "aco_pso"):
        problem = Problem(world, world.start, world.goal, budget=Budget(max_iterations=7))
        result = make(planner_id).plan(problem)
        assert result.stats["iterations"] == 7
        assert 0 <= result.stats["best_iteration"] < 7
        best = result.progress["best_cost"].to_numpy()
        assert len(best) == 7 and np.all(np.diff(best) <= 0)
        assert list(result.progress["iteration"]) == list(range(7))
        assert best[-1] == pytest.approx(result.stats["best_fitness"])


def test_termination_condition_is_polled() -> None:
    world = random_world(2, n_planes=10, ny=7, nz=5)
    problem = Problem(world, world.start, world.goal)
    planner = make("aco_pso", n_iterations=10**7)
    planner.prepare(problem)
    stopped = never()
    stopped.terminate()
    result = planner.solve(problem, stopped)
    assert result.status == PlanStatus.FAILED and result.stats["iterations"] == 0
    result = planner.solve(problem, timed(0.2))
    assert result.status == PlanStatus.EXACT  # a time-out with a path is still a solution
    assert 0 < result.stats["iterations"] < 10**7


def test_off_lattice_start_and_exact_goal() -> None:
    world = random_world(7)
    start = world.start + [120.0, -60.0, 40.0]
    problem = Problem(world, start, world.goal)
    result = make("aco_pso", n_iterations=5).plan(problem)
    assert result.status == PlanStatus.EXACT
    np.testing.assert_allclose(result.path[0], start)
    assert problem.checker.validate_path(result.path)[0]
    assert np.linalg.norm(result.path[1] - start) < np.linalg.norm(SPACING)


def test_unreachable_goal_and_bad_endpoints() -> None:
    world = random_world(4)
    goal = world.goal.copy()
    goal[1] = 0.0 if world.start[1] > 2000.0 else 4000.0  # two rows away from the start row
    problem = Problem(world, world.start, goal)
    result = make("aco", window_y=0).plan(problem)
    assert result.status == PlanStatus.FAILED and "widen" in result.message
    below = np.array([0.0, 1000.0, 10.0])
    assert make("aco_pso").plan(Problem(world, below, goal)).status == PlanStatus.INVALID_START


def test_parameters_are_validated() -> None:
    with pytest.raises(ParameterError, match="heuristic"):
        make("aco_pso", heuristic="greedy")
    with pytest.raises(ParameterError, match="rho"):
        make("aco", rho=1.5)
    assert ACOPSO().get_params()["n_ants"] == 10 and ACO().get_params()["n_iterations"] == 100


def test_more_iterations_do_not_hurt() -> None:
    """Best-so-far can only improve: the 50-iteration run extends the 10-iteration one."""
    world = random_world(9, n_planes=12, ny=8, nz=5)
    for planner_id in ("aco", "aco_pso"):
        costs = []
        for n in (10, 50):
            problem = Problem(world, world.start, world.goal, rng=np.random.default_rng(3))
            costs.append(make(planner_id, n_iterations=n).plan(problem).cost)
        assert costs[1] <= costs[0] + 1e-9


@pytest.mark.parametrize("planner_id", ["aco", "aco_pso", "lattice_optimum"])
def test_public_conformance_checks(planner_id: str) -> None:
    from bench.testing import check_planner

    world = random_world(1, n_planes=8, ny=6, nz=5, height=300.0)
    check_planner(make(planner_id), world, Budget(time_limit=1.0))


def test_window_wider_than_the_lattice_is_clipped() -> None:
    """Regression: Eq. (4)-(6) asking for more rows than the lattice has (here lx = 5 gives
    half-widths (2, 10) on 2 x 4 rows) used to crash; the window is clipped to (1, 3)."""
    world = random_world(5, n_planes=7, ny=2, nz=4)
    problem = Problem(world, world.start, world.goal)
    expected = brute_force(problem, 1, 3)
    assert np.isfinite(expected)
    best = make("lattice_optimum", lx=5.0).plan(problem)
    assert best.status == PlanStatus.EXACT and best.cost == pytest.approx(expected, rel=1e-12)
    for planner_id in ("aco", "aco_pso"):
        p = Problem(world, world.start, world.goal, rng=np.random.default_rng(1))
        result = make(planner_id, lx=5.0, n_iterations=10).plan(p)
        assert result.status == PlanStatus.EXACT and result.stats["window"] == [1, 3]
        check_lattice_path(p, result.path, 1, 3)
        assert result.cost >= best.cost - 1e-6
    assert make("aco_pso", window_z=9).plan(problem).stats["window"] == [1, 3]
