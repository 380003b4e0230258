"""The plugin API third parties rely on: a published version, every declaration checked at
registration (one line naming the plugin, the spec and the field, exit 2), and the plugins
written against every earlier documented form still loading and running.

The frozen plugins of tests/plugins/legacy/ are never updated: each runs here on every change,
with its rows and columns checked against independent values (the stored paths).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bench
from bench.errors import PluginAPIWarning, PluginError, RegistrationError
from bench.plugin_api import CURRENT, OLDEST_SUPPORTED, check_declared_api, parse_api
from bench.registry import (
    CostSpec,
    CurrentSpec,
    MetricSpec,
    PlannerSpec,
    Registry,
    SmootherSpec,
    WorldSpec,
)
from bench.schema import Column

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = ROOT / "tests" / "plugins"
LEGACY = PLUGINS / "legacy"
DOC = (ROOT / "docs" / "plugin_hooks.md").read_text()
TINY = ["--trials", "1", "--time-limit", "0.5", "--quiet"]


def bench_cli(*args: str, cwd: Path, env: dict | None = None, timeout: float = 240) -> subprocess.CompletedProcess:
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "250", **(env or {})}
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=full_env)


def stderr_lines(proc: subprocess.CompletedProcess | dict) -> list[str]:
    text = proc["stderr"] if isinstance(proc, dict) else proc.stderr
    return [line for line in text.splitlines() if line.strip()]


def run_rows(proc: subprocess.CompletedProcess, cwd: Path) -> tuple[pd.DataFrame, Path]:
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = cwd / proc.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    return pd.read_parquet(run_dir / "runs.parquet"), run_dir


def stored_path(run_dir: Path, run_key: str) -> np.ndarray:
    paths = pd.read_parquet(run_dir / "paths.parquet")
    one = paths[paths["run_key"] == run_key].sort_values("index")
    return one[["x", "y", "z"]].to_numpy(float)


# -- the published version --------------------------------------------------------------------------
def _changelog_versions() -> list[str]:
    section = DOC.split("## Versions", 1)[1]
    return re.findall(r"^\| (\d+\.\d+) \|", section, flags=re.M)


def test_the_version_is_published_and_is_the_last_in_the_changelog():
    assert bench.PLUGIN_API == "2.4" and parse_api(bench.PLUGIN_API) == CURRENT
    versions = _changelog_versions()
    assert versions[0] == OLDEST_SUPPORTED and versions[-1] == bench.PLUGIN_API
    assert [parse_api(v) for v in versions] == sorted(parse_api(v) for v in versions)
    assert "PLUGIN_API" in bench.__all__


def test_every_hook_says_the_version_that_added_it():
    from bench import hookspecs

    versions = set(_changelog_versions())
    for name in dir(hookspecs):
        if name.startswith("bench_register_"):
            added = re.search(r"versionadded:: (\S+)", getattr(hookspecs, name).__doc__)[1]
            assert added in versions and parse_api(added) <= CURRENT, name


@given(st.integers(0, 10**6), st.integers(0, 10**6))
def test_parse_api_reads_every_major_minor(major, minor):
    assert parse_api(f"{major}.{minor}") == (major, minor)


@given(st.one_of(st.text(max_size=12), st.floats(), st.integers(), st.none(), st.tuples(st.integers())))
def test_parse_api_refuses_everything_else(value):
    if isinstance(value, str) and re.fullmatch(r"\s*\d+\.\d+\s*", value):
        return
    with pytest.raises(ValueError):
        parse_api(value)


class _Declares:
    def __init__(self, value):
        self.SEABENCH_PLUGIN_API = value


def test_declared_versions_are_checked():
    assert check_declared_api(object(), "p") == ""
    assert check_declared_api(_Declares("2.4"), "p") == "2.4"
    assert check_declared_api(_Declares("1.0"), "p") == "1.0"  # older: read by its forms
    with pytest.warns(PluginAPIWarning, match="written for plugin API 2.7"):
        check_declared_api(_Declares("2.7"), "p")
    for value, needle in (("3.0", "needs seabench plugin API 3.0"), ("0.2", "reads 1.0 to 2.4"),
                          (2.4, "must be a 'MAJOR.MINOR' string"), ("v2", "must be")):
        with pytest.raises(PluginError, match=re.escape(needle)) as exc:
            check_declared_api(_Declares(value), "p")
        assert "plugin 'p'" in str(exc.value) and "\n" not in str(exc.value)


# -- registration checks, in process ---------------------------------------------------------------
class _Planner(bench.Planner):
    def __init__(self, a: int = 1):
        self.a = a


def _fn(ctx):
    return {}


GOOD = {
    PlannerSpec: dict(id="p", entry_point=_Planner, kwargs={"a": 2}, description="d"),
    WorldSpec: dict(id="w", entry_point="worlds.paper:PaperWorld", kwargs={}, description=""),
    MetricSpec: dict(id="m", fn=_fn, description="", columns=(Column("m_x", "float64"),)),
    CurrentSpec: dict(id="c", entry_point="currents.analytic:NoCurrents"),
    CostSpec: dict(id="k", entry_point="bench.cost:PathLength"),
    SmootherSpec: dict(id="s", entry_point="smoothers.builtin:NoSmoothing"),
}
ANY = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8),
                st.lists(st.integers(), max_size=2), st.dictionaries(st.integers(), st.integers(), max_size=2),
                st.just(_fn), st.just(_Planner), st.just(object()))


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(list(GOOD)), st.data())
def test_a_garbage_field_is_one_line_naming_the_plugin_spec_and_field(spec_type, data):
    fields = dict(GOOD[spec_type])
    name = data.draw(st.sampled_from(sorted(fields)))
    fields[name] = data.draw(ANY)
    registry = Registry()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginAPIWarning)
        try:
            spec = registry.add(spec_type(**fields), "my_plugin")
        except RegistrationError as exc:
            message = str(exc)
            assert message.startswith(f"plugin 'my_plugin': {spec_type.__name__} ") and "\n" not in message
            assert f"field {name!r}" in message, message
            return
    assert spec.plugin == "my_plugin" and getattr(spec, name) is not None


def test_good_specs_are_registered_with_their_plugin():
    registry = Registry()
    for spec_type, fields in GOOD.items():
        spec = registry.add(spec_type(**fields), "mine")
        assert spec.plugin == "mine" and spec == spec_type(**fields)
    assert registry.make_planner("p").get_params() == {"a": 2}
    assert registry.metrics["m"].columns == (Column("m_x", "float64"),)


def test_string_columns_are_float_columns_with_a_warning():
    registry = Registry()
    with pytest.warns(PluginAPIWarning, match=r"plugin 'old': MetricSpec 'depth' field 'columns'.*'d1', 'd2'"):
        spec = registry.add(MetricSpec("depth", _fn, "", ("d1", "d2")), "old")
    assert spec.columns == (Column("d1", "float64"), Column("d2", "float64"))
    assert [c.dtype for c in registry.metrics["depth"].columns] == ["float64", "float64"]


@pytest.mark.parametrize(
    ("specs", "needle"),
    [
        (PlannerSpec("p", _Planner), "returned a single PlannerSpec 'p', not a list"),
        ("p", "must return a list of PlannerSpec, got 'p'"),
        ([PlannerSpec("p", _Planner), 3], "returned 3 as item 1"),
        ([WorldSpec("w", "worlds.paper:PaperWorld")], "returned a WorldSpec 'w' as item 0"),
    ],
)
def test_a_malformed_hook_result_is_one_line(specs, needle):
    with pytest.raises(RegistrationError, match=re.escape(needle)):
        Registry().add_declarations("bench_register_planners", specs, "mine")


def test_a_hook_returning_none_declares_nothing_with_a_warning():
    registry = Registry()
    with pytest.warns(PluginAPIWarning, match="returned None, read as no declarations"):
        registry.add_declarations("bench_register_metrics", None, "mine")
    assert not registry.metrics


# -- registration checks, through the CLI -----------------------------------------------------------
_HEAD = '''
import bench
from bench import CostSpec, CurrentSpec, MetricSpec, PlannerSpec, SmootherSpec, WorldSpec, hookimpl
from bench.schema import Column


class P(bench.Planner):
    def __init__(self, a: int = 1):
        self.a = a

    def solve(self, problem, ptc):
        raise NotImplementedError


class W(bench.WorldFactory):
    def build(self):
        raise NotImplementedError


def f(ctx):
    return {}
'''

# name -> (hook, body, what the one line says)
MALFORMED = {
    "id_space": ("planners", 'return [PlannerSpec("my planner", P)]', "PlannerSpec 'my planner' field 'id'"),
    "id_int": ("planners", "return [PlannerSpec(3, P)]", "PlannerSpec 3 field 'id'"),
    "ep_not_module_attr": ("planners", 'return [PlannerSpec("p", "mymodule.P")]', "PlannerSpec 'p' field 'entry_point': 'mymodule.P' is not a 'module:Attr'"),
    "ep_function": ("planners", 'return [PlannerSpec("p", f)]', "PlannerSpec 'p' field 'entry_point': must be a bench.Planner subclass"),
    "ep_instance": ("planners", 'return [PlannerSpec("p", P())]', "PlannerSpec 'p' field 'entry_point': is an instance of P"),
    "ep_wrong_base": ("planners", 'return [PlannerSpec("p", W)]', "PlannerSpec 'p' field 'entry_point': class W is not a subclass of bench.Planner"),
    "kwargs_list": ("planners", 'return [PlannerSpec("p", P, [("a", 1)])]', "PlannerSpec 'p' field 'kwargs': must be a dict"),
    "kwargs_unknown": ("planners", 'return [PlannerSpec("p", P, {"nope": 1})]', "PlannerSpec 'p' field 'kwargs': P has no parameter 'nope'"),
    "description_none": ("planners", 'return [PlannerSpec("p", P, description=None)]', "PlannerSpec 'p' field 'description'"),
    "world_base": ("worlds", 'return [WorldSpec("w", P)]', "WorldSpec 'w' field 'entry_point': class P is not a subclass of bench.WorldFactory"),
    "metric_fn": ("metrics", 'return [MetricSpec("m", 42)]', "MetricSpec 'm' field 'fn'"),
    "columns_string": ("metrics", 'return [MetricSpec("m", f, "", "depth")]', "MetricSpec 'm' field 'columns': must be a tuple of bench.schema.Column"),
    "columns_tuple": ("metrics", 'return [MetricSpec("m", f, "", (("depth", "float64"),))]', "MetricSpec 'm' field 'columns': ('depth', 'float64') is not a bench.schema.Column"),
    "columns_core": ("metrics", 'return [MetricSpec("m", f, "", (Column("cost", "float64"),))]', "MetricSpec 'm' field 'columns': 'cost' is a core column"),
    "columns_bad_name": ("metrics", 'return [MetricSpec("m", f, "", ("my depth",))]', "MetricSpec 'm' field 'columns': column name 'my depth'"),
    "columns_twice": ("metrics", 'return [MetricSpec("m", f, "", ("d", Column("d", "int64")))]', "MetricSpec 'm' field 'columns': 'd' is declared twice"),
    "currents_base": ("currents", 'return [CurrentSpec("c", P)]', "CurrentSpec 'c' field 'entry_point': class P is not a subclass of bench.currents.CurrentFactory"),
    "cost_kwargs": ("costs", 'return [CostSpec("c", "mod:X", kwargs=None)]', "CostSpec 'c' field 'kwargs'"),
    "smoother_int": ("smoothers", 'return [SmootherSpec("s", 3)]', "SmootherSpec 's' field 'entry_point'"),
    "single_spec": ("planners", 'return PlannerSpec("p", P)', "bench_register_planners returned a single PlannerSpec 'p', not a list"),
    "garbage": ("planners", 'return "p"', "bench_register_planners must return a list of PlannerSpec"),
    "wrong_kind": ("planners", 'return [WorldSpec("w", W)]', "bench_register_planners returned a WorldSpec 'w' as item 0"),
    "garbage_item": ("planners", 'return [PlannerSpec("p", P), 3]', "returned 3 as item 1"),
    "hook_raises": ("planners", 'raise RuntimeError("boom\\nand more")', "failed in bench_register_planners: RuntimeError: boom and more"),
    "duplicate": ("planners", 'return [PlannerSpec("aco", P)]', "planner id 'aco' is registered twice: by 'bad_duplicate.py' and by 'planners.aco'"),
}
EXTRA = {  # whole-module faults: file name -> (source, what the one line says)
    "unknown_hook": (_HEAD + "\n\n@hookimpl\ndef bench_register_planner():\n    return []\n",
                     "implements bench_register_planner, which is not a hook of seabench's plugin API 2.4"),
    "hook_argument": (_HEAD + "\n\n@hookimpl\ndef bench_register_planners(config):\n    return []\n",
                      "hook implementation bench_register_planners(config)"),
    "api_3_0": ('SEABENCH_PLUGIN_API = "3.0"\n' + _HEAD, "needs seabench plugin API 3.0 (SEABENCH_PLUGIN_API); this seabench provides 2.4"),
    "api_float": ("SEABENCH_PLUGIN_API = 2.4\n" + _HEAD, "SEABENCH_PLUGIN_API must be a 'MAJOR.MINOR' string"),
    "api_0_9": ('SEABENCH_PLUGIN_API = "0.9"\n' + _HEAD, "declares plugin API 0.9; this seabench reads 1.0 to 2.4"),
    "import_fails": ('raise ValueError("first\\nsecond")\n', "failed to import: ValueError: first second"),
}
RUN_TOO = {"ep_wrong_base", "world_base", "columns_tuple", "currents_base", "cost_kwargs", "smoother_int",
           "single_spec", "unknown_hook", "api_3_0"}  # one per kind of spec and of fault: `bench run` too

# Many CLI calls, each in a process of its own, forked from one interpreter that imported bench.cli
# and the built-in plugins (python -m bench.cli for each would pay that start-up every time).
_DRIVER = r"""
import importlib, json, os, sys
import bench.cli
from bench.plugins import DEFAULT_PLUGINS
for name in DEFAULT_PLUGINS:
    importlib.import_module(name)
calls, folder = json.loads(sys.argv[1]), sys.argv[2]
results = []
for i, argv in enumerate(calls):
    out, err = os.path.join(folder, f"{i}.out"), os.path.join(folder, f"{i}.err")
    sys.stdout.flush(); sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        os.dup2(os.open(out, os.O_WRONLY | os.O_CREAT), 1)
        os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT), 2)
        sys.argv = ["bench", *argv]
        code = 0
        try:
            bench.cli.main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        sys.stdout.flush(); sys.stderr.flush()
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    results.append({"code": os.waitstatus_to_exitcode(status), "stdout": open(out).read(), "stderr": open(err).read()})
print(json.dumps(results))
"""


def bench_many(calls: list[list[str]], cwd: Path, env: dict | None = None) -> list[dict]:
    folder = cwd / "calls"
    folder.mkdir()
    done = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps(calls), str(folder)], cwd=cwd,
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "250", **(env or {})})
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def malformed_calls(tmp_path_factory):
    """Every malformed plugin through `bench list`, and some through `bench run` too."""
    folder = tmp_path_factory.mktemp("malformed")
    files = {}
    for name, (hook, body, _) in MALFORMED.items():
        files[name] = folder / f"bad_{name}.py"
        files[name].write_text(_HEAD + f"\n\n@hookimpl\ndef bench_register_{hook}():\n    {body}\n")
    for name, (source, _) in EXTRA.items():
        files[name] = folder / f"bad_{name}.py"
        files[name].write_text(source)
    calls = [(name, "list") for name in files] + [(name, "run") for name in sorted(RUN_TOO)]
    argv = [["--plugin", str(files[name]), *(["list"] if cmd == "list" else ["run", "--planners", "aco", *TINY])]
            for name, cmd in calls]
    return dict(zip(calls, bench_many(argv, folder), strict=True)), folder


@pytest.mark.parametrize("name", [*MALFORMED, *EXTRA])
def test_a_malformed_plugin_is_one_line_and_exit_2(malformed_calls, name):
    calls, folder = malformed_calls
    needle = (MALFORMED.get(name) or EXTRA[name])[-1]
    for cmd in ("list", "run"):
        if cmd == "run" and name not in RUN_TOO:
            continue
        got = calls[(name, cmd)]
        lines = stderr_lines(got)
        assert got["code"] == 2 and len(lines) == 1, (cmd, got["stderr"])
        assert lines[0].startswith("error: ") and "Traceback" not in got["stderr"], lines
        assert needle in lines[0], (cmd, lines[0])
        assert f"bad_{name}.py" in lines[0], lines[0]
    assert not (folder / "results").exists()


def test_lazy_entry_points_fail_when_used_naming_the_plugin(tmp_path):
    plugin = tmp_path / "lazy.py"
    plugin.write_text(_HEAD + '''

@hookimpl
def bench_register_planners():
    return [PlannerSpec("lz_missing", "no_such_module_xyz:P"), PlannerSpec("lz_attr", "bench.planner:Nope"),
            PlannerSpec("lz_kind", "bench.world:World"), PlannerSpec("lz_kwargs", "bench_plugin_lazy:P", {"b": 1})]
''')
    needles = {
        "lz_missing": "PlannerSpec 'lz_missing' field 'entry_point': cannot import 'no_such_module_xyz'",
        "lz_attr": "PlannerSpec 'lz_attr' field 'entry_point': 'bench.planner' has no attribute 'Nope'",
        "lz_kind": "PlannerSpec 'lz_kind' field 'entry_point': 'bench.world:World': class World is not a subclass of bench.Planner",
        "lz_kwargs": "PlannerSpec 'lz_kwargs' field 'kwargs': P has no parameter 'b'",
    }
    calls = [["--plugin", str(plugin), "list"]]
    calls += [["--plugin", str(plugin), "run", "--planners", pid, *TINY] for pid in needles]
    listed, *runs = bench_many(calls, tmp_path)
    assert listed["code"] == 0 and not stderr_lines(listed), listed["stderr"]  # list goes on ...
    listed_text = " ".join(listed["stdout"].split())
    for needle in needles.values():  # ... and says what is wrong in the parameters column
        assert "plugin 'lazy.py': " + needle.split(": ")[0] in listed_text
    for (pid, needle), got in zip(needles.items(), runs, strict=True):
        lines = stderr_lines(got)
        assert got["code"] == 2 and len(lines) == 1 and f"plugin 'lazy.py': {needle}" in lines[0], (pid, got["stderr"])


# -- the frozen plugins of every earlier form, and the one written from the docs -----------------------
def _check_1_0(rows: pd.DataFrame, run_dir: Path) -> None:
    (row,) = rows.itertuples()
    path = stored_path(run_dir, row.run_key)
    assert row.status == "exact" and row.success
    assert row.iterations == 6  # stats["iterations"]: the 1.0 way of counting
    assert rows["legacy10_min_z_m"].dtype == "float64" and rows["legacy10_points"].dtype == "float64"
    assert row.legacy10_min_z_m == path[:, 2].min() and row.legacy10_points == len(path) == row.n_waypoints


def _check_2_0(rows: pd.DataFrame, run_dir: Path) -> None:
    (row,) = rows.itertuples()
    path = stored_path(run_dir, row.run_key)
    assert row.status == "exact" and row.success and row.iterations == len(path) - 1
    assert str(rows["legacy20_segments"].dtype) == "int64" and rows["legacy20_ever_shallower"].dtype == bool
    assert row.legacy20_segments == len(path) - 1
    assert math.isclose(row.legacy20_climb_m, np.clip(np.diff(path[:, 2]), 0, None).sum())
    assert row.legacy20_ever_shallower == (path[:, 2].max() > path[0, 2])


def _check_2_1(rows: pd.DataFrame, run_dir: Path) -> None:
    (row,) = rows.itertuples()
    path = stored_path(run_dir, row.run_key)
    assert row.status == "exact" and row.cost_name == "legacy21_length_plus" and row.currents == "legacy21_drift"
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert math.isclose(row.cost, length + 50.0 * (len(path) - 1), rel_tol=1e-9)  # the spec's kwargs
    assert math.isfinite(row.travel_time_s) and math.isfinite(row.optimum_cost)


def _check_2_2(rows: pd.DataFrame, run_dir: Path) -> None:
    raw = rows[rows["smoother"] == "none"].iloc[0]
    smoothed = rows[rows["smoother"] == "legacy22_subdivide"].iloc[0]
    assert raw.status == smoothed.status == "exact" and not smoothed.smoothing_fell_back
    assert json.loads(smoothed.smoother_params) == {"pieces": 3}
    assert smoothed.n_waypoints == 3 * (raw.n_waypoints - 1) + 1
    assert math.isclose(smoothed.length_m, raw.length_m) and smoothed.success


def _check_2_3(rows: pd.DataFrame, run_dir: Path) -> None:
    (row,) = rows.itertuples()
    assert row.status == "exact" and row.success and row.cached_checks == row.segment_checks > 0
    assert row.legacy23_clearance_margin_m == row.min_clearance_m > 0
    progress = pd.read_parquet(run_dir / "progress.parquet")
    mine = progress[progress["run_key"] == row.run_key]
    assert len(mine) >= 1 and np.all(np.diff(mine["checks"]) > 0) and np.all(np.diff(mine["best_cost"]) < 0)
    assert math.isclose(mine["best_cost"].iloc[-1], row.cost)


def _check_docs(rows: pd.DataFrame, run_dir: Path) -> None:
    for row in rows.itertuples():
        path = stored_path(run_dir, row.run_key)
        assert row.status == "exact" and row.success and row.docs_crossed_ridge
        climb = np.clip(np.diff(path[:, 2]), 0, None).sum()
        assert math.isclose(row.cost, np.linalg.norm(np.diff(path, axis=0), axis=1).sum() + 3.0 * climb)
        assert row.docs_top_z_m == path[:, 2].max() and row.docs_climbs == int((np.diff(path[:, 2]) > 0).sum())
    smoothed = rows[rows["smoother"] == "docs_collinear"].iloc[0]
    assert smoothed.n_waypoints == 4 and not smoothed.smoothing_fell_back  # start, up, across, down


FROZEN = {  # plugin file -> (the ids `bench list` must show, `bench run` arguments, check, warnings)
    "legacy/api_1_0.py": (["legacy10_over", "legacy10_basin", "legacy10_depth"],
                          ["--planners", "legacy10_over", "--world", "legacy10_basin"], _check_1_0, 1),
    "legacy/api_2_0.py": (["legacy20_descent", "legacy20_climb"], ["--planners", "legacy20_descent"], _check_2_0, 0),
    "legacy/api_2_1.py": (["legacy21_drift", "legacy21_length_plus"],
                          ["--planners", "aco", "--currents", "legacy21_drift", "--cost", "legacy21_length_plus"], _check_2_1, 0),
    "legacy/api_2_2.py": (["legacy22_subdivide"], ["--planners", "aco", "--smoothers", "none,legacy22_subdivide"], _check_2_2, 0),
    "legacy/api_2_3.py": (["legacy23_noisy", "legacy23_clearance"], ["--planners", "legacy23_noisy"], _check_2_3, 0),
    "from_the_docs.py": (["docs_over", "docs_ridge", "docs_profile", "docs_steady", "docs_climb", "docs_collinear"],
                         ["--planners", "docs_over", "--world", "docs_ridge", "--currents", "docs_steady",
                          "--cost", "docs_climb", "--smoothers", "none,docs_collinear"], _check_docs, 0),
}


@pytest.mark.parametrize("plugin", list(FROZEN))
def test_plugins_of_every_documented_form_list_and_run(tmp_path, plugin):
    ids, args, check, n_warnings = FROZEN[plugin]
    file = PLUGINS / plugin
    listed = bench_cli("--plugin", str(file), "list", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    for pid in ids:
        assert re.search(rf"│ {pid} +│ {file.name} ", listed.stdout), pid
    warned = stderr_lines(listed)
    assert len(warned) == n_warnings and all(w.startswith(f"warning: plugin '{file.name}'") for w in warned), warned
    ran = bench_cli("--plugin", str(file), "run", *args, "--trials", "1", "--time-limit", "1", "--quiet", cwd=tmp_path)
    rows, run_dir = run_rows(ran, tmp_path)
    assert (rows["error"] == "").all(), rows["error"].tolist()
    check(rows, run_dir)


def test_the_readme_plugin_runs_as_the_readme_says(tmp_path):
    readme = (ROOT / "README.md").read_text().split("## Writing a plugin", 1)[1]
    code = re.search(r"```python\n(.*?)```", readme, flags=re.S)[1]
    command = re.search(r"```bash\n(bench --plugin my_planner.py run [^\n]*)\n```", readme)[1]
    (tmp_path / "my_planner.py").write_text(code)
    args = command.split()[1:]
    ran = bench_cli(*args, *TINY, cwd=tmp_path)
    rows, run_dir = run_rows(ran, tmp_path)
    straight = rows[rows["planner"] == "straight"].iloc[0]
    assert straight.status == "exact" and straight.n_waypoints == 2 and math.isnan(straight.iterations)
    assert np.allclose(stored_path(run_dir, straight.run_key), [[1000, 10000, 800], [21000, 8000, 1000]])
    assert not [line for line in stderr_lines(ran) if line.startswith(("warning:", "error:"))], ran.stderr


def test_bench_plugins_shows_the_declared_api(tmp_path):
    shown = bench_cli("--plugin", str(PLUGINS / "from_the_docs.py"), "--plugin", str(LEGACY / "api_2_0.py"),
                      "plugins", cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    assert "provides plugin API 2.4" in shown.stdout
    assert re.search(r"bench_plugin_from_the_docs +│ file \S+from_the_docs.py +│ 2.4 +│ cost: docs_climb; "
                     r"currents: docs_steady; metric: docs_profile; planner: docs_over; smoother: docs_collinear; "
                     r"world: docs_ridge ", shown.stdout)  # the ids each plugin gives, by kind
    assert re.search(r"bench_plugin_api_2_0 +│ file \S+api_2_0.py +│ undeclared +│ metric: legacy20_climb; "
                     r"planner: legacy20_descent ", shown.stdout)
    assert re.search(r"planners.aco +│ built-in +│ 2.4 +│ planner: aco, aco_pso ", shown.stdout)


# -- installed packages: the example at each earlier form, and entry points that fail ------------------
def _install(package: Path, target: Path) -> dict[str, str]:
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(package)],
                   check=True, capture_output=True, timeout=240)
    return {"PYTHONPATH": os.pathsep.join([str(target), str(ROOT)])}


@pytest.mark.parametrize(("package", "statuses"), [("greedy_1_0", {"exact", "failed"}), ("greedy_2_0", {"exact"})])
def test_the_example_package_of_each_earlier_form_installs_and_runs(tmp_path, package, statuses):
    env = _install(LEGACY / package, tmp_path / "site")
    listed = bench_cli("list", cwd=tmp_path, env=env)
    assert listed.returncode == 0 and not stderr_lines(listed), listed.stderr
    assert re.search(r"│ greedy +│ seabench-greedy 0.1.0 ", listed.stdout)
    shown = bench_cli("plugins", cwd=tmp_path, env=env)
    assert re.search(r"greedy +│ entry point of seabench-greedy 0.1.0 +│ undeclared +│ planner: greedy ", shown.stdout), shown.stdout
    rows, _ = run_rows(bench_cli("run", "--planners", "greedy", "--trials", "2", "--time-limit", "1", "--quiet",
                                 cwd=tmp_path, env=env), tmp_path)
    assert len(rows) == 2 and set(rows["status"]) <= statuses, rows[["status", "error"]].to_dict("records")
    failed = rows[rows["status"] == "failed"]
    assert all(e.startswith("dead end at node") for e in failed["error"])  # the 1.0 greedy's own verdict


def _package(folder: Path, name: str, source: str) -> Path:
    (folder / name).mkdir(parents=True)
    (folder / name / "pyproject.toml").write_text(
        f'[build-system]\nrequires = ["setuptools>=61"]\nbuild-backend = "setuptools.build_meta"\n'
        f'[project]\nname = "{name.replace("_", "-")}"\nversion = "1.2.3"\n'
        f'[project.entry-points.seabench]\n{name} = "{name}"\n[tool.setuptools]\npy-modules = ["{name}"]\n')
    (folder / name / f"{name}.py").write_text(source)
    return folder / name


@pytest.mark.parametrize(
    ("source", "needle"),
    [
        ('SEABENCH_PLUGIN_API = "3.1"\n', "plugin 'sb-future 1.2.3' needs seabench plugin API 3.1"),
        ("import no_such_dependency_xyz\n", "plugin 'sb-future 1.2.3' (entry point sb_future) failed to import: ModuleNotFoundError"),
        (_HEAD + '\n\n@hookimpl\ndef bench_register_metrics():\n    return [MetricSpec("m", f, "", "x")]\n',
         "plugin 'sb-future 1.2.3': MetricSpec 'm' field 'columns'"),
    ],
)
def test_an_installed_package_that_fails_is_one_line_naming_it(tmp_path, source, needle):
    env = _install(_package(tmp_path / "src", "sb_future", source), tmp_path / "site")
    for got in bench_many([["list"], ["run", "--planners", "aco", *TINY]], tmp_path, env):
        lines = stderr_lines(got)
        assert got["code"] == 2 and len(lines) == 1 and needle in lines[0], got["stderr"]
