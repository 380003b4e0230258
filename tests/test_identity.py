"""Identity is derived, never hand-written: cache keys come from ids, resolved parameters, file
contents and the world's content, so a plugin that declares nothing still gets a correct key."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench import lattice_problem
from bench.cost import TravelTime
from bench.currents import build_field
from bench.identity import component_identity, file_sha256, with_file_contents
from bench.plugins import load_registry
from bench.problem import Budget, Problem
from bench.vehicle import Vehicle
from planners.lattice_optimum import LatticeOptimum
from tests.conftest import hill_world

PLUGIN = Path(__file__).parent / "plugins" / "keyless_currents.py"
REGISTRY = load_registry([PLUGIN])


def _optimum(world, field, vehicle=Vehicle()) -> float:
    problem = Problem(world, world.start, world.goal, vehicle, Budget(), cost=TravelTime(), currents=field)
    result = LatticeOptimum().plan(problem)
    assert result.status == "exact", result.message
    return float(result.cost)


def test_two_fields_of_one_keyless_plugin_class_get_their_own_optimum() -> None:
    world = hill_world()
    east = build_field(REGISTRY.make_currents("t_drift", u=0.8), world)
    west = build_field(REGISTRY.make_currents("t_drift", u=-0.8), world)
    assert east.key != west.key  # derived from the resolved parameters
    together = (_optimum(world, east), _optimum(world, west))  # one process, one lattice cache
    lattice_problem._CACHE.clear()
    alone_west = _optimum(world, west)
    lattice_problem._CACHE.clear()
    alone_east = _optimum(world, east)
    assert together == (alone_east, alone_west)
    assert alone_west > alone_east  # the goal lies east: against the drift is slower


def test_fields_nothing_identifies_never_share_a_key() -> None:
    world = hill_world()
    factory = REGISTRY.make_currents("t_drift", u=0.8)
    a, b = factory.build(world), factory.build(world)  # built outside the harness: no key
    assert a.identity != b.identity and a.identity == a.identity
    assert build_field(factory, world).key == build_field(factory, world).key  # same config, same key


def test_a_field_key_follows_the_world_content() -> None:
    factory = REGISTRY.make_currents("t_drift", u=0.8)
    one, same = hill_world(seed=0), hill_world(seed=0)
    other = hill_world(seed=1)  # same name and bounds, another seabed
    assert factory.field_key(one) == factory.field_key(same)
    assert factory.field_key(one) != factory.field_key(other)


def test_cost_cache_key_covers_the_whole_vehicle_and_the_field() -> None:
    world = hill_world()
    field = build_field(REGISTRY.make_currents("t_drift", u=0.8), world)
    keys = set()
    for vehicle in (Vehicle(), Vehicle(max_climb_deg=10.0), Vehicle(speed=1.2)):
        for start_time in (0.0, 60.0):
            cost = TravelTime().bind(vehicle, field, start_time)
            keys.add(cost.cache_key)
    assert len(keys) == 6
    calm = build_field(REGISTRY.make_currents("t_drift", u=0.0), world)
    assert TravelTime().bind(Vehicle(), calm).cache_key != TravelTime().bind(Vehicle(), field).cache_key


def test_file_parameters_count_by_content(tmp_path: Path) -> None:
    grid = tmp_path / "grid.nc"
    grid.write_bytes(b"first version")
    before = component_identity("grid", {"path": str(grid), "max_cells": 100})
    elsewhere = tmp_path / "copy.nc"
    elsewhere.write_bytes(b"first version")
    assert component_identity("grid", {"path": str(elsewhere), "max_cells": 100}) == before
    grid.write_bytes(b"second version, longer")
    assert component_identity("grid", {"path": str(grid), "max_cells": 100}) != before
    assert with_file_contents({"path": str(grid), "name": "not a file"}) == {
        "path": {"file_sha256": file_sha256(grid)}, "name": "not a file"}


@pytest.mark.parametrize("value", ["", "x\0y", "/nonexistent/file.nc", 3.0, None, "../../etc"])
def test_values_that_name_no_file_are_kept_as_they_are(value) -> None:
    assert with_file_contents({"v": value}) == {"v": value}
