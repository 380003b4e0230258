"""Plugin discovery: built-ins through the same hooks, entry points, plugin files, docs coverage."""

from __future__ import annotations

import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bench import hookspecs
from bench.errors import ParameterError, PluginError, RegistrationError, UnknownPlanner
from bench.plugins import (
    DEFAULT_PLUGINS,
    ESSENTIAL_PLUGINS,
    _sort_plugin_args,
    build_registry,
    get_plugin_manager,
    load_registry,
    trace_hook_calls,
)
from bench.registry import PlannerSpec, Registry
from tests.test_plugin_api import bench_many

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
    # autoload off, but allow-listed by its entry-point name; and autoload on, but blocked
    allowed = subprocess.run([sys.executable, "-m", "bench.cli", "--plugin", "greedy", "plugins"], capture_output=True,
                             text=True, env={**env, "BENCH_DISABLE_PLUGIN_AUTOLOAD": "1", "COLUMNS": "250"}, timeout=120)
    assert re.search(r"│ greedy +│ entry point of seabench-greedy 0.2.0 +│ 2.4 +│ planner: greedy ", allowed.stdout), allowed.stdout
    refused = subprocess.run([sys.executable, "-m", "bench.cli", "--plugin", "no:greedy", "plugins"], capture_output=True,
                             text=True, env={**env, "COLUMNS": "250"}, timeout=120)
    assert refused.returncode == 0 and "seabench-greedy" not in refused.stdout, refused.stderr
    assert refused.stdout.strip().splitlines()[-1] == "Blocked: greedy"


# -- switches: no:NAME, the allow-list, tracing -----------------------------------------------------
def test_a_blocked_plugin_is_not_loaded_and_its_ids_are_unknown():
    registry = build_registry(get_plugin_manager(["no:planners.ompl_planners", "no:worlds.procedural"]))
    assert not {"rrtstar", "bitstar", "prmstar"} & set(registry.planners) and "aco_pso" in registry.planners
    assert "seamounts" not in registry.worlds and "paper" in registry.worlds
    with pytest.raises(UnknownPlanner, match="unknown planner 'rrtstar'"):
        registry.make_planner("rrtstar")


def test_a_blocked_plugin_file_is_not_even_imported(tmp_path):
    plugin = tmp_path / "never.py"
    plugin.write_text("raise SystemExit('imported')\n")
    pm = get_plugin_manager([str(plugin), "no:bench_plugin_never"])
    assert pm.is_blocked("bench_plugin_never") and "bench_plugin_never" not in sys.modules


@pytest.mark.parametrize(("name", "needle"), [
    ("worlds.paper", "cannot be blocked; seabench needs it for the default world, paper"),
    ("planners.lattice_optimum", "the reference planner"),
    ("planners.acoo", "no plugin is named 'planners.acoo' (as `bench plugins` names them); did you mean 'planners.aco'?"),
])
def test_essential_and_unknown_names_cannot_be_blocked(name, needle):
    with pytest.raises(PluginError, match=re.escape(needle)):
        get_plugin_manager([f"no:{name}"])
    assert set(ESSENTIAL_PLUGINS) <= set(DEFAULT_PLUGINS)


def test_block_switches_from_the_command_line_are_one_line_and_exit_2(tmp_path):
    unknown, essential = bench_many([
        ["--plugin", "no:planners.aco", "run", "--planners", "aco_pso", "--trials", "1", "--quiet"],
        ["--plugin", "no:worlds.paper", "list"],
    ], tmp_path)
    for got, needle in ((unknown, "error: unknown planner 'aco_pso'"),
                        (essential, "error: no:worlds.paper: the built-in plugin 'worlds.paper' cannot be blocked")):
        lines = [line for line in got["stderr"].splitlines() if line.strip()]
        assert got["code"] == 2 and len(lines) == 1 and lines[0].startswith(needle), got["stderr"]


def test_plugin_arguments_are_files_blocks_or_entry_point_names():
    class EntryPoint:
        name = "greedy"

    files, blocked, named = _sort_plugin_args(["a.py", "no:planners.aco", "greedy", "sub/greedy.py"], [EntryPoint()])
    assert files == ["a.py", "sub/greedy.py"] and blocked == ["planners.aco"] and named == {"greedy"}
    with pytest.raises(PluginError, match=r"plugin 'greedi': no such plugin file, and no installed plugin has that "
                                          r"entry-point name \(installed: greedy\)"):
        _sort_plugin_args(["greedi"], [EntryPoint()])


def test_tracing_prints_every_hook_call(monkeypatch, capsys):
    monkeypatch.setenv("BENCH_TRACE_PLUGINS", "1")
    build_registry(get_plugin_manager())
    lines = capsys.readouterr().err.splitlines()
    assert "trace: bench_register_planners() calls planners.aco" in lines
    assert "trace: bench_register_planners() of planners.aco returned 2 PlannerSpec (aco_pso, aco)" in lines
    assert "trace: bench_register_smoothers() of smoothers.builtin returned 4 SmootherSpec (none, shortcut, bspline, turns)" in lines
    called = {line.split("()")[0].removeprefix("trace: ") for line in lines}
    assert called == {f"bench_register_{kind}" for kind in ("planners", "worlds", "metrics", "currents", "costs", "smoothers")}
    assert len(lines) == 2 * sum(len(getattr(get_plugin_manager().hook, h).get_hookimpls()) for h in called)


def test_tracing_names_a_hook_that_raises(tmp_path):
    plugin = tmp_path / "raises.py"
    plugin.write_text("from bench import hookimpl\n@hookimpl\ndef bench_register_worlds():\n    raise ValueError('no worlds today')\n")
    pm = get_plugin_manager([str(plugin)])
    lines: list[str] = []
    trace_hook_calls(pm, lines.append)
    with pytest.raises(PluginError, match="failed in bench_register_worlds: ValueError: no worlds today"):
        build_registry(pm)
    assert "trace: bench_register_worlds() of raises.py raised ValueError: no worlds today" in lines
