"""Every registered planner passes the public conformance checks on an easy world."""

from __future__ import annotations

import pytest

from bench.plugins import load_registry
from bench.problem import Budget
from bench.testing import check_planner, parametrize_with_checks
from tests.conftest import hill_world

REGISTRY = load_registry()
FAST = {"time_limit": 1.0}
PLANNERS = [REGISTRY.make_planner(pid) for pid in sorted(REGISTRY.planners)]
EASY = hill_world(3, n_hills=1, ridge=False)


@parametrize_with_checks(PLANNERS)
def test_planner_conformance(planner, check):
    check(planner, EASY, Budget(**FAST))


def test_check_planner_catches_a_colliding_planner():
    from bench.testing import PlannerCheckError
    from tests.plugins.faulty import Straight

    with pytest.raises(PlannerCheckError, match="collides"):
        check_planner(Straight(), hill_world(0), Budget(**FAST))
