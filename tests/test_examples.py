"""Every example plugin of examples/ runs as its docstring says (`bench --plugin examples/X.py run
...`, one CLI run each), its effect is in runs.parquet checked against values computed here
from the stored paths, and it passes the conformance checks of its kind. The planner example
is an installable package: tests/test_plugins.py installs and runs it; its checks are here.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.currents import CurrentField, build_field
from bench.plugins import load_plugin_file, load_registry
from bench.problem import Budget
from bench.testing import check_cost, check_currents, check_planner, check_smoother, check_world
from bench.vehicle import Vehicle
from tests.conftest import hill_world
from tests.test_plugin_api import bench_many, stored_path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
RUNS = {  # example file -> the arguments of the `bench run` command its docstring shows first
    "world_shelf.py": ["--world", "shelf", "--planners", "aco,rrtconnect"],
    "metric_altitude.py": ["--planners", "aco"],
    "currents_jet.py": ["--planners", "aco", "--currents", "jet", "--cost", "time"],
    "cost_depth_change.py": ["--planners", "aco", "--cost", "depth_change"],
    "smoother_chaikin.py": ["--planners", "aco", "--smoothers", "none,chaikin"],
}
SPEED = Vehicle().speed
RADIUS = Vehicle().safety_radius


def example(name: str):
    return load_plugin_file(EXAMPLES / name)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[pd.DataFrame, Path]]:
    """Each example's run, all forked from one interpreter (tests/test_plugin_api.py's driver)."""
    folder = tmp_path_factory.mktemp("examples")
    argv = [["--plugin", str(EXAMPLES / name), "run", *args, "--trials", "1", "--time-limit", "1", "--quiet",
             "--name", Path(name).stem] for name, args in RUNS.items()]
    out = {}
    for name, got in zip(RUNS, bench_many(argv, folder), strict=True):
        assert got["code"] == 0, (name, got["stderr"][-3000:])
        run_dir = folder / got["stdout"].strip().splitlines()[-1].removeprefix("Results: ").strip()
        rows = pd.read_parquet(run_dir / "runs.parquet")
        assert len(rows) and (rows["error"] == "").all(), (name, rows["error"].tolist())
        out[name] = rows, run_dir
    return out


def test_every_example_is_run_and_documented():
    files = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert files == sorted(RUNS)
    readme = (EXAMPLES / "README.md").read_text()
    hooks_doc = (ROOT / "docs" / "plugin_hooks.md").read_text()
    for name, args in RUNS.items():
        module = example(name)
        assert module.SEABENCH_PLUGIN_API == "2.4" and module.__doc__
        command = f"bench --plugin examples/{name} run {' '.join(args)}"
        assert command in module.__doc__, command  # the run of `runs` is the documented one
        assert f"examples/{name}" in readme and f"examples/{name}" in hooks_doc
    assert "examples/custom_planner" in readme


def test_world_example(runs):
    rows, run_dir = runs["world_shelf.py"]
    shelf = example("world_shelf.py")
    world = shelf.Shelf().build()
    checker = world.checker(RADIUS)
    assert not checker.segment_free(world.start, world.goal)  # the straight line runs into the shelf
    assert set(rows["world"]) == {"shelf"} and set(rows["planner"]) == {"aco", "rrtconnect"}
    for row in rows.itertuples():
        path = stored_path(run_dir, row.run_key)
        assert row.status == "exact" and row.success and len(path) > 2
        assert np.allclose(path[0], shelf.START) and np.allclose(path[-1], shelf.GOAL, atol=1.0)
        assert checker.validate_path(path)[0]
    check_world(shelf.Shelf())


def test_world_example_refuses_a_shelf_too_shallow_in_one_line():
    from bench.errors import WorldError

    with pytest.raises(WorldError, match=r"^shelf_depth_m=150: the goal at depth 100 m would be 50 m above the shelf"):
        example("world_shelf.py").Shelf(shelf_depth_m=150.0).build()


def test_metric_example(runs):
    rows, run_dir = runs["metric_altitude.py"]
    assert str(rows["altitude_min_m"].dtype) == "float64" and str(rows["altitude_mean_m"].dtype) == "float64"
    world = load_registry().make_world_factory("paper").build()
    for row in rows.itertuples():
        path = stored_path(run_dir, row.run_key)
        at_vertices = path[:, 2] - world.heightfield.height_at(path[:, 0], path[:, 1])
        # the samples include the waypoints; the sphere's clearance bounds the vertical distance
        assert row.altitude_min_m <= at_vertices.min() + 1e-9
        assert row.altitude_min_m >= row.min_clearance_m + RADIUS - 1e-6
        assert row.altitude_min_m <= row.altitude_mean_m


def test_currents_example(runs):
    rows, _ = runs["currents_jet.py"]
    jet = example("currents_jet.py")
    for row in rows.itertuples():
        assert row.currents == "jet" and row.cost_name == "time" and row.success
        assert math.isclose(row.cost, row.travel_time_s, rel_tol=1e-9)
        # the paper's mission runs from x = 1 km to x = 21 km, down the +x jet of at most 0.6 m/s
        assert row.length_m / (SPEED + 0.6) < row.travel_time_s < row.length_m / SPEED
    world = hill_world(3, n_hills=1, ridge=False)
    field = jet.Jet().build(world)
    assert "key" not in vars(field) and type(field).key == CurrentField.key == ""  # no hand-written key
    assert build_field(jet.Jet(), world).key == jet.Jet().field_key(world) != build_field(jet.Jet(speed=0.5), world).key
    check_currents(jet.Jet())


def test_cost_example(runs):
    rows, run_dir = runs["cost_depth_change.py"]
    cost = example("cost_depth_change.py")
    (row,) = rows.itertuples()
    path = stored_path(run_dir, row.run_key)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert row.cost_name == "depth_change" and math.isclose(row.length_m, length, rel_tol=1e-9)
    assert math.isclose(row.cost, length + 2.0 * np.abs(np.diff(path[:, 2])).sum(), rel_tol=1e-9)
    # the reference optimised the same cost on the same lattice, and aco plans on that lattice
    assert math.isfinite(row.optimum_cost) and row.length_m <= row.cost and row.optimum_cost <= row.cost + 1e-6
    check_cost(cost.DepthChange())


def _corner_cut(path: np.ndarray) -> np.ndarray:
    """Chaikin's scheme written out point by point: P0, then the 1/4 and 3/4 points of each leg
    except the first leg's 1/4 point and the last leg's 3/4 point, then the end."""
    out = [path[0]]
    for i in range(len(path) - 1):
        if i > 0:
            out.append(0.75 * path[i] + 0.25 * path[i + 1])
        if i < len(path) - 2:
            out.append(0.25 * path[i] + 0.75 * path[i + 1])
    return np.array([*out, path[-1]])


def test_smoother_example(runs):
    rows, run_dir = runs["smoother_chaikin.py"]
    raw = rows[rows["smoother"] == "none"].iloc[0]
    cut = rows[rows["smoother"] == "chaikin"].iloc[0]
    assert cut.planner == "aco+chaikin" and cut.success and not cut.smoothing_fell_back
    assert cut.raw_length_m == raw.length_m and cut.length_m < raw.length_m
    planned = stored_path(run_dir, raw.run_key)
    assert cut.n_waypoints == 4 * len(planned) - 6  # two passes: n -> 2n - 2 -> 4n - 6
    assert np.allclose(stored_path(run_dir, cut.run_key), _corner_cut(_corner_cut(planned)), rtol=0, atol=1e-9)
    assert re.fullmatch(r'\{"passes": ?2\}', cut.smoother_params)
    check_smoother(example("smoother_chaikin.py").Chaikin())


def test_planner_example_passes_the_planner_checks(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES / "custom_planner"))
    from seabench_greedy import GreedyLattice

    check_planner(GreedyLattice(), hill_world(3, n_hills=1, ridge=False), Budget(time_limit=1.0))
