"""Plugin discovery: built-ins through the same hooks, entry points, plugin files, docs coverage."""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench import hookspecs
from bench.errors import ParameterError, RegistrationError, UnknownPlanner
from bench.plugins import DEFAULT_PLUGINS, build_registry, get_plugin_manager, load_registry
from bench.registry import PlannerSpec, Registry

ROOT = Path(__file__).resolve().parents[1]


def test_builtins_registered_through_hooks():
    pm = get_plugin_manager()
    names = {name for name, _ in pm.list_name_plugin()}
    assert set(DEFAULT_PLUGINS) <= names
    registry = build_registry(pm)
    assert registry.sources[("planner", "aco_pso")] == "planners.aco"
    assert registry.sources[("world", "paper")] == "worlds.paper"
    assert {"rrtstar", "informed_rrtstar", "bitstar", "prmstar", "rrtconnect", "fmt"} <= set(registry.planners)
    assert {"aco", "aco_pso", "lattice_optimum", "astar", "theta_star"} <= set(registry.planners)
    assert {"paper", "seamounts", "canyon", "fractal", "grid", "mesh"} <= set(registry.worlds)


def test_duplicate_id_is_an_error():
    registry = Registry()
    registry.add(PlannerSpec("x", "planners.aco:ACO"), "one")
    with pytest.raises(RegistrationError, match="registered twice: by 'one' and by 'two'"):
        registry.add(PlannerSpec("x", "planners.aco:ACO"), "two")


def test_make_planner_merges_kwargs_and_rejects_unknown():
    registry = load_registry()
    planner = registry.make_planner("aco_pso", n_ants=4)
    assert planner.get_params()["n_ants"] == 4
    assert planner.clone().get_params() == planner.get_params()
    with pytest.raises(ParameterError, match="no parameter 'ants'"):
        registry.make_planner("aco_pso", ants=4)
    with pytest.raises(UnknownPlanner, match="did you mean 'aco_pso'"):
        registry.make_planner("aco_psp")


def test_every_hook_documented():
    doc = (ROOT / "docs" / "plugin_hooks.md").read_text()
    pm = get_plugin_manager()
    for name in dir(pm.hook):
        if name.startswith("bench_"):
            spec = getattr(pm.hook, name).spec
            signature = f"{name}({', '.join(spec.argnames)})"
            assert signature in doc, f"{signature} is not documented in docs/plugin_hooks.md"
            assert inspect.getdoc(getattr(hookspecs, name))


def test_entry_point_plugin_package_installs_and_runs(tmp_path):
    """The example package, installed into this environment by pip, appears in `bench list`."""
    example = ROOT / "examples" / "custom_planner"
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps",
         "--target", str(target), str(example)],
        check=True, capture_output=True, timeout=240,
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), str(ROOT)])}
    listed = subprocess.run([sys.executable, "-m", "bench.cli", "list"], capture_output=True,
                            text=True, env={**env, "COLUMNS": "250"}, timeout=120)
    assert listed.returncode == 0, listed.stderr
    assert "greedy" in listed.stdout and "seabench-greedy 0.2.0" in listed.stdout
    ran = subprocess.run(
        [sys.executable, "-m", "bench.cli", "run", "--planners", "greedy,lattice_optimum", "--trials", "2", "--quiet"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=240,
    )
    assert ran.returncode == 0, ran.stderr
    assert "greedy" in ran.stdout and ran.stdout.strip().splitlines()[-1].startswith("Results: ")
    blocked = subprocess.run([sys.executable, "-m", "bench.cli", "list"], capture_output=True, text=True,
                             env={**env, "BENCH_DISABLE_PLUGIN_AUTOLOAD": "1", "COLUMNS": "250"}, timeout=120)
    assert "greedy" not in blocked.stdout and "aco_pso" in blocked.stdout
