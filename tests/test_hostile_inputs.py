"""Hostile numbers: every numeric parameter of every registered planner, world, smoother, current
field and cost, fed NaN, +-inf, 0, -1 and 1e308, is refused with one line or has a meaning written
down here.

Each case runs in-process through `registry.make_planner` / `make_world_factory(...).build()` /
`make_smoother` / `make_currents(...).build(world)` / `make_cost` (which call `validate_params`)
on small worlds; a few go end to end through `bench run`.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bench.errors import ParameterError, ResourceLimitError, UsageError, WorldError
from bench.params import Choice, Interval, Text, Vector
from bench.plugins import load_registry
from bench.world import MIN_START_GOAL_DISTANCE

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf, "zero": 0, "negative": -1, "huge": 1e308}

# (plugin id, parameter, case) -> what the accepted value means. Anything not listed must be a
# one-line UsageError. Vectors get the hostile value in every component.
_OMPL_SAMPLERS = ("rrt", "rrtstar", "informed_rrtstar", "sorrtstar")
_RRT_LIKE = (*_OMPL_SAMPLERS, "rrtconnect")
VALID_MEANINGS: dict[tuple[str, str, str], str] = {
    **{(p, "heuristic_weight", "zero"): "uniform-cost search (Dijkstra): no heuristic"
       for p in ("astar", "theta_star")},
    **{(p, w, "zero"): f"a window half-width of 0: no {'lateral' if w == 'window_y' else 'vertical'} moves"
       for p in ("lattice_optimum", "aco_pso", "aco") for w in ("window_y", "window_z")},
    ("aco_pso", "r1", "zero"): "Eq. (7) without the pull towards the personal best",
    ("aco_pso", "r2", "zero"): "Eq. (7) without the pull towards the global best",
    ("aco_pso", "rho", "zero"): "no local evaporation in Eq. (11)",
    ("aco_pso", "rho_global", "zero"): "no global evaporation in Eq. (14)",
    ("aco_pso", "q0", "zero"): "never the greedy choice: always the roulette of Eq. (10)",
    ("aco_pso", "delta_tau", "zero"): "no local deposit in Eq. (11)",
    ("aco_pso", "turn_penalty", "zero"): "the fitness of Eq. (12) is the path length",
    ("aco", "alpha", "zero"): "pheromone ignored: choices by edge length only",
    ("aco", "beta", "zero"): "edge length ignored: choices by pheromone only",
    ("aco", "rho", "zero"): "no evaporation",
    **{(p, "range", "zero"): "0, like None: OMPL picks 20% of the longest extent" for p in _RRT_LIKE},
    **{(p, "goal_bias", "zero"): "the goal is never sampled on purpose" for p in _OMPL_SAMPLERS},
    ("bitstar", "prune_threshold_fraction", "zero"): "prune on any improvement",
    **{(w, "seed", "zero"): "terrain seed 0 (the default)"
       for w in ("paper", "seamounts", "canyon", "fractal", "mesh")},
    ("mesh", "offset", "zero"): "mesh files are not moved (the default)",
    ("mesh", "offset", "negative"): "mesh files move by (-1, -1, -1) m",
    ("grid", "surface", "zero"): "the sea surface at elevation 0 of the file",
    ("grid", "surface", "negative"): "the surface 1 m below the file's elevation 0 (a lake, a datum)",
    ("grid", "floor_margin", "zero"): "the deepest point at z = 0 (the default)",
    ("ocean_model", "floor_margin", "zero"): "the deepest point at z = 0 (the default)",
    ("ocean_model", "time_origin_s", "zero"): "plan from the model's first record (model time 0)",
    ("ocean_model", "time_origin_s", "negative"): "depart 1 s before the first record (held at it)",
    ("seamounts", "count", "zero"): "no seamounts: the rough plain alone",
    ("seamounts", "height_range", "zero"): "seamounts of height 0: the rough plain alone",
    ("canyon", "wall_height", "zero"): "no rim walls",
    ("canyon", "meander", "zero"): "a straight canyon",
    ("fractal", "amplitude", "zero"): "a flat seabed",
    ("paper", "ridge_height", "zero"): "no ridges",
    ("paper", "hill_height", "zero"): "flat seamounts",
    ("paper", "n_hills", "zero"): "no seamounts between the ridges",
    ("turns", "radius_margin", "zero"): "fillets at exactly the minimum turning radius",
    ("turns", "pitch_margin_deg", "zero"): "the envelope climbs and dives at exactly the limits",
    **{(c, "speed", "zero"): "still water" for c in ("double_gyre", "eddy")},
    ("double_gyre", "epsilon", "zero"): "the steady double gyre (no oscillation)",
    **{(c, "phase_deg", case): f"a phase of {v} degrees" for c in ("double_gyre", "tidal")
       for case, v in (("zero", 0), ("negative", -1))},
    ("eddy", "centre", "zero"): "the eddy centred on the world's corner (0, 0)",
    ("eddy", "centre", "negative"): "the eddy centred 1 m outside the world's corner",
    ("file", "time_origin_s", "zero"): "t = 0 is the model's time 0",
    ("file", "time_origin_s", "negative"): "t = 0 is 1 s before the model's time 0",
    ("file", "anchor", "zero"): "the world's centre at 0 E, 0 N",
    ("file", "anchor", "negative"): "the world's centre at 1 W, 1 S",
    **{(c, k, case): f"a current of {v} m/s along {k[-1]}"
       for c, keys in (("uniform", "uvw"), ("tidal", ("u", "v", "mean_u", "mean_v")),
                       ("shear", ("u", "v", "bottom_u", "bottom_v")))
       for k in keys for case, v in (("zero", 0), ("negative", -1))},
}
FAST = {"resolution": 1000.0}  # coarse height grids: every world builds in milliseconds


@pytest.fixture(scope="module")
def registry():
    return load_registry()


@pytest.fixture(scope="module")
def base_params(tmp_path_factory) -> dict[str, dict]:
    from tests.test_currents import write_roms

    folder = tmp_path_factory.mktemp("grid")
    npy = folder / "tiny.npy"
    np.save(npy, -1000.0 + 50.0 * np.add.outer(np.arange(12.0), np.arange(10.0)))
    roms = folder / "roms.nc"
    write_roms(roms, 2)
    return {"paper": FAST, "seamounts": FAST, "canyon": FAST, "fractal": FAST, "mesh": {},
            "grid": {"path": str(npy), "cell_size": 500.0}, "ocean_model": {"path": str(roms)}}


def _numeric(cls: type) -> list[tuple[str, Interval | Vector]]:
    return [(n, c) for n, c in cls.param_constraints.items() if isinstance(c, (Interval, Vector))]


KINDS = {"planner": "planners", "world": "worlds", "smoother": "smoothers", "currents": "currents",
         "cost": "costs"}  # kind -> its Registry table: every kind of plugin with parameters


def _cases(registry) -> list[tuple[str, str, str, str]]:
    out = []
    for kind, attribute in KINDS.items():
        for pid, spec in sorted(getattr(registry, attribute).items()):
            for name, _ in _numeric(spec.load()):
                out += [(kind, pid, name, case) for case in HOSTILE]
    return out


def _assert_one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text.strip() and "\n" not in text and "\r" not in text, text


def test_every_parameter_has_a_constraint_with_finite_bounds(registry) -> None:
    """A new parameter without a constraint, or with an open numeric side, fails here."""
    for attribute in KINDS.values():
        for pid, spec in getattr(registry, attribute).items():
            cls = spec.load()
            for name in cls.param_names():
                c = cls.param_constraints.get(name)
                assert isinstance(c, (Interval, Vector, Choice, Text)), f"{pid}.{name} has no constraint"
                if isinstance(c, Interval):
                    assert c.low is not None and c.high is not None, f"{pid}.{name}: open bound"
                    assert math.isfinite(c.low) and math.isfinite(c.high) and not c.allow_inf
                if isinstance(c, Vector):
                    assert c.high is not None and (c.low is not None or c.positive), f"{pid}.{name}"


def test_every_documented_meaning_is_a_real_case(registry) -> None:
    cases = {(pid, name, case) for _, pid, name, case in _cases(registry)}
    assert set(VALID_MEANINGS) <= cases, sorted(set(VALID_MEANINGS) - cases)


def test_hostile_numbers_are_refused_in_one_line_or_documented(registry, base_params) -> None:
    from bench.currents import build_field, check_field

    small = registry.make_world_factory("paper", **FAST).build()
    makers = {"planner": registry.make_planner, "smoother": registry.make_smoother,
              "currents": registry.make_currents, "cost": registry.make_cost}
    problems = []
    for kind, pid, name, case in _cases(registry):
        cls = getattr(registry, KINDS[kind])[pid].load()
        constraint = cls.param_constraints[name]
        value = HOSTILE[case] if isinstance(constraint, Interval) else [HOSTILE[case]] * constraint.n
        try:
            if kind == "world":
                world = registry.make_world_factory(pid, **{**base_params[pid], name: value}).build()
                assert np.linalg.norm(world.goal - world.start) >= MIN_START_GOAL_DISTANCE
                assert np.all(np.isfinite(world.heightfield.z))
            else:
                obj = makers[kind](pid, **{name: value})
                assert getattr(obj, name) == value  # kept as given, not replaced
                if kind == "currents" and pid != "file":  # the field it builds keeps the contract
                    check_field(build_field(obj, small), small, 0.0)
        except UsageError as exc:
            _assert_one_line(exc)
            if (pid, name, case) in VALID_MEANINGS:
                problems.append(f"{pid}.{name}={case} is documented as valid but refused: {exc}")
            continue
        if (pid, name, case) not in VALID_MEANINGS:
            problems.append(f"{pid}.{name}={case} ({value!r}) was accepted without a documented meaning")
    assert not problems, "\n".join(problems)


@given(st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**30, 10**30))
def test_interval_accepts_exactly_its_finite_members(x) -> None:
    for closed in ("both", "left", "right", "neither"):
        c = Interval(-1.5, 2.0, closed=closed)
        inside = math.isfinite(x) and (
            (x >= -1.5 if closed in ("both", "left") else x > -1.5)
            and (x <= 2.0 if closed in ("both", "right") else x < 2.0)
        )
        try:
            c.check("p", x)
            accepted = True
        except ParameterError as exc:
            _assert_one_line(exc)
            accepted = False
        assert accepted == inside
    open_ended = Interval(0, None, allow_inf=True)
    try:
        open_ended.check("p", x)
        assert x >= 0 and not (isinstance(x, float) and math.isnan(x))
    except ParameterError:
        assert not x >= 0 or math.isnan(x)


def test_choice_compares_types_and_integers_reject_nan() -> None:
    with pytest.raises(ParameterError):
        Choice((True, False)).check("flag", 1)
    with pytest.raises(ParameterError, match="NaN"):
        Interval(0, 10, integer=True).check("n", math.nan)  # int(nan) used to raise ValueError
    with pytest.raises(ParameterError, match="finite"):
        Interval(0, 10, integer=True).check("n", math.inf)


def test_lattice_size_is_refused_before_any_allocation(registry) -> None:
    """lattice_spacing=10,10,10 on paper grew to 24 GB; 1,1,1 took 145 s to fail."""
    import time

    for spacing, nodes in (("10,10,10", "885,244,401"), ("1,1,1", "880,524,044,001")):
        t0 = time.perf_counter()
        with pytest.raises(ResourceLimitError) as info:
            registry.make_world_factory("paper", lattice_spacing=spacing, **FAST).build()
        assert time.perf_counter() - t0 < 2.0
        _assert_one_line(info.value)
        text = str(info.value)
        assert f"= {nodes} nodes" in text and ("GiB" in text or "TiB" in text)
        assert "memory budget" in text and "SEABENCH_MEMORY_BUDGET_MB" in text


def test_the_budget_override_is_the_limit(registry, monkeypatch) -> None:
    world = registry.make_world_factory("paper", **FAST).build()  # 23 x 21 x 11 nodes
    monkeypatch.setenv("SEABENCH_MEMORY_BUDGET_MB", "0.5")  # 5313 nodes x 240 B = 1.2 MB
    with pytest.raises(ResourceLimitError, match="SEABENCH_MEMORY_BUDGET_MB=0.5"):
        world.lattice(100.0)
    monkeypatch.setenv("SEABENCH_MEMORY_BUDGET_MB", "2")
    assert world.lattice(100.0).n_nodes == 23 * 21 * 11


def test_start_equal_to_goal_is_a_world_error(registry) -> None:
    start = "1000,10000,800"
    for goal in (start, "1000,10000,800.5"):
        with pytest.raises(WorldError, match="apart") as info:
            registry.make_world_factory("paper", start=start, goal=goal, **FAST).build()
        _assert_one_line(info.value)
    world = registry.make_world_factory("paper", start=start, goal="1000,10000,801.5", **FAST).build()
    assert np.linalg.norm(world.goal - world.start) == pytest.approx(1.5)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--planners", "astar", "--planner-param", "astar.heuristic_weight=nan"], "heuristic_weight"),
        (["--planners", "astar", "--world-param", "lattice_spacing=10,10,10"], "nodes"),
        (["--planners", "rrtstar", "--world-param", "goal=1000,10000,800", "--world-param",
          "start=1000,10000,800"], "apart"),
        (["--planners", "rrtstar", "--world", "mesh", "--world-param", "scale=nan"], "scale"),
        (["--planners", "astar", "--smoothers", "shortcut", "--smoother-param",
          "shortcut.iterations=1e308"], "iterations must be an integer in [1, 100000]"),
    ],
)
def test_bench_run_refuses_hostile_numbers_in_one_line(tmp_path, args, words) -> None:
    refused(tmp_path, ["run", *args], words)


def refused(tmp_path: Path, args: list[str], words: str, env: dict[str, str] | None = None,
            timeout: float = 120) -> str:
    """`bench ARGS --trials 1` (for `run`) exits 2 with one line holding `words`, and no results
    folder exists; returns the line."""
    run = ["--trials", "1", "--quiet", "--results-dir", str(tmp_path / "r")] if "run" in args else []
    proc = subprocess.run([sys.executable, "-m", "bench.cli", *args, *run], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT, env={**os.environ, **(env or {})})
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], proc.stderr
    assert not (tmp_path / "r").exists()  # refused before a results folder was made
    return lines[0]


def test_an_obstacle_with_a_nan_corner_is_refused_in_one_line(tmp_path) -> None:
    """It was accepted with a hole where the corner's faces had been: astar flew through, "success"."""
    import trimesh

    box = trimesh.creation.box(extents=(2000.0, 2000.0, 1000.0))
    box.apply_translation((11000.0, 10000.0, 600.0))
    path = tmp_path / "wreck.obj"
    corners = [f"v {'nan' if i == 0 else x} {y} {z}" for i, (x, y, z) in enumerate(box.vertices.tolist())]
    path.write_text("\n".join(corners + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces.tolist()]))
    line = refused(tmp_path, ["run", "--planners", "astar", "--world", "mesh", "--world-param",
                              f"obstacles={path}"], "NaN or infinite coordinates")
    assert str(path) in line


BAD_CURRENTS = str(ROOT / "tests" / "plugins" / "bad_currents.py")


@pytest.mark.parametrize("mode, words", [
    ("hang", "did not finish within 2 s (checking its velocity() on sample points"),
    ("shape", "returned shape (2, 2) for points of shape (2, 3)"),
    ("strings", "velocity() returned <U4 values, not floats"),
    ("raises", "failed: ZeroDivisionError: the plugin divided by zero"),
    ("infinite", "velocity() is infinite at"),
    ("max_speed", "max_speed is 0.1 m/s, but the current at"),
    ("nan_max_speed", "max_speed must be a finite number"),
    ("steady", "steady must be True or False, got 'yes'"),
    ("length_scale", "length_scale_m must be None or a positive finite number, got -5.0"),
    ("unsteady", "but the field says steady = True"),
])
def test_current_plugins_that_break_the_contract_are_one_line_before_any_folder(tmp_path, mode, words):
    """A hanging velocity() used to hang the run past 720 s; a wrong shape, strings or a raise
    were a Python exception name (rc 1) or trial errors in a half-made folder."""
    line = refused(tmp_path, ["--plugin", BAD_CURRENTS, "run", "--planners", "astar", "--currents",
                              "t_bad", "--current-param", f"mode={mode}"], words,
                   env={"BENCH_CURRENT_CHECK_TIMEOUT_S": "2"})
    assert line.startswith("error: currents 't_bad' on world 'paper'")


def test_built_in_current_fields_keep_the_contract(registry, tmp_path) -> None:
    """The contract check refuses no built-in field (analytic ones with currents, a ROMS file)."""
    from bench.currents import build_field, check_field
    from tests.test_currents import write_roms

    world = registry.make_world_factory("paper", **FAST).build()
    for cid, params in (("uniform", {"u": 0.5, "v": -0.3, "w": 0.01}), ("tidal", {"u": 0.4, "v": 0.1}),
                        ("eddy", {"speed": 1.0}), ("double_gyre", {"speed": 0.8}), ("shear", {"u": 0.7})):
        field = build_field(registry.make_currents(cid, **params), world)
        assert field.max_speed > 0
        check_field(field, world, 0.0)
        check_field(field, world, 5e5)
    write_roms(tmp_path / "roms.nc", 2)
    ocean = registry.make_world_factory("ocean_model", path=str(tmp_path / "roms.nc")).build()
    check_field(build_field(ocean.currents, ocean), ocean, 0.0)
    from tests.plugins.bad_currents import BadFactory

    check_field(build_field(BadFactory("good"), world), world, 0.0)  # the plugin's control


@pytest.mark.parametrize("value", ["0", "soon"])
def test_a_bad_current_check_limit_is_one_line(tmp_path, value) -> None:
    refused(tmp_path, ["run", "--planners", "astar", "--currents", "uniform"],
            "$BENCH_CURRENT_CHECK_TIMEOUT_S", env={"BENCH_CURRENT_CHECK_TIMEOUT_S": value})


def test_path_sampling_is_refused_before_allocation() -> None:
    """validation_resolution = 1e-6 was a MemoryError after the folder existed."""
    from bench.resources import check_sampling

    what = "validating a path across world 'paper'"
    with pytest.raises(ResourceLimitError, match="29,732,000,001 samples") as info:
        check_sampling(29_732.0, 1e-6, what, "use a larger validation_resolution")
    _assert_one_line(info.value)
    for step in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ResourceLimitError):
            check_sampling(29_732.0, step, what)
    check_sampling(29_732.0, 50.0, what)  # the default: 596 samples


# -- paths -------------------------------------------------------------------------------------------
def _bad_paths(tmp_path: Path) -> dict[str, tuple[str, str]]:
    """kind -> (a bad path, what the one line says)."""
    folder = tmp_path / "a_folder.toml"
    folder.mkdir()
    fifo = tmp_path / "a_fifo.toml"
    os.mkfifo(fifo)  # reading it would block for ever
    locked = tmp_path / "locked.toml"
    locked.write_text("x = 1\n")
    locked.chmod(0)
    paths = {"folder": (str(folder), "is a folder, not a file"),
             "fifo": (str(fifo), "not a regular file (a FIFO"),
             "nul": (str(tmp_path / "a\0b.toml"), "cannot contain a NUL character"),
             "long": (str(tmp_path / ("x" * 5000)) + ".toml", "the path is too long"),
             "missing": (str(tmp_path / "missing.toml"), "not found")}
    if not os.access(locked, os.R_OK):  # root reads it anyway
        paths["unreadable"] = (str(locked), "cannot be read: permission denied")
    return paths


def test_every_reader_refuses_a_bad_path_in_one_line(registry, tmp_path) -> None:
    """Grid, ocean model, mesh, suite, experiment and plugin files: one check (a folder used to be
    "not found", a long path an OSError, a FIFO a read that never returned)."""
    from bench.experiment import load_experiment
    from bench.plugins import load_plugin_file
    from bench.suites import load_suite, resolve_suite

    world = registry.make_world_factory("paper", **FAST).build()
    readers = {
        "grid": lambda p: registry.make_world_factory("grid", path=p).build(),
        "ocean_model": lambda p: registry.make_world_factory("ocean_model", path=p).build(),
        "file currents": lambda p: registry.make_currents("file", path=p, anchor="5,50").build(world),
        "mesh": lambda p: registry.make_world_factory("mesh", obstacles=p).build(),
        "suite": load_suite, "suite name": resolve_suite,
        "experiment": load_experiment, "plugin": load_plugin_file,
    }
    parameter = {"nul": "must not contain control characters", "long": "at most 4096 characters"}
    for kind, (path, words) in _bad_paths(tmp_path).items():
        for reader, read in readers.items():
            said = words
            if kind in parameter and reader in ("grid", "ocean_model", "file currents", "mesh"):
                said = parameter[kind]  # a path parameter is Text: refused before any file
            with pytest.raises(UsageError, match=re.escape(said)) as info:
                read(path)
            _assert_one_line(info.value)
            assert len(str(info.value)) < 400, f"{reader}: {info.value}"


def test_bench_refuses_bad_paths_in_one_line(tmp_path) -> None:
    """Each way of naming a file on the command line, each with another kind of bad path."""
    bad = _bad_paths(tmp_path)
    unreadable = bad.get("unreadable", bad["missing"])
    cases = [
        (["run", "--planners", "astar", "--world", "grid", "--world-param", f"path={bad['folder'][0]}"],
         "bathymetry grid", bad["folder"][1]),
        (["run", "--planners", "astar", "--currents", "file", "--current-param",
          f"path={bad['fifo'][0]}", "--current-param", "anchor=5,50"], "ocean model file", bad["fifo"][1]),
        (["run", "--planners", "astar", "--suite", bad["long"][0]], "suite file", bad["long"][1]),
        (["--plugin", bad["fifo"][0], "list"], "plugin file", bad["fifo"][1]),
        (["run", unreadable[0]], "experiment file", unreadable[1]),
    ]
    for args, what, words in cases:
        assert what in refused(tmp_path, args, words)
