"""Problem suites: the shipped files read as plain TOML, re-make byte for byte, and hold what the
documentation promises (feasible, in the water, forward along x, stratified by measured
difficulty); checked with tomllib, hashlib and FCL directly, not through the suite code."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import sys
from pathlib import Path

import fcl
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from bench.cli_suite import suite_app
from bench.errors import UsageError
from bench.plugins import load_registry
from bench.problem import Problem
from bench.suites import (
    Strata,
    SuiteError,
    builtin_suites,
    dumps_suite,
    load_suite,
    resolve_suite,
    show_suite,
    suite_from_dict,
)
from bench.suites.make import make_suite, remake_suite
from bench.suites.model import Difficulty
from bench.suites.worldspec import parse_world, parse_worlds, split_top_level
from bench.termination import never
from planners.lattice_optimum import LatticeOptimum

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
SUITES = ROOT / "suites"
BUILTIN = ("auv-small-v1", "small-train-v1", "small-test-v1", "auv-large-v1")


def shared_data() -> Path | None:
    env = os.environ.get("SEABENCH_SHARED_DATA")
    candidates = [Path(env)] if env else [ROOT.parent / "shared" / "data", Path("/work/shared/data")]
    return next((p for p in candidates if p.is_dir()), None)


@pytest.fixture(scope="module")
def registry():
    return load_registry()


@pytest.fixture(scope="module")
def small():
    return resolve_suite("auv-small")


# -- the files, without seabench ---------------------------------------------------------------------
def _independent_hash(problem: dict) -> str:
    definition = {k: problem[k] for k in ("world", "start", "goal", "vehicle", "cost", "currents")}
    blob = json.dumps(definition, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_file_reads_as_plain_toml(name):
    data = tomllib.loads((SUITES / f"{name}.toml").read_text())
    assert data["format"] == "seabench-suite" and data["format_version"] == 1
    assert f"{data['name']}-v{data['version']}" == name
    problems = data["problems"]
    assert len(problems) == data["generator"]["problems"]
    ids = [p["id"] for p in problems]
    assert len(set(ids)) == len(ids)
    for p in problems:
        assert len(p["start"]) == 3 and len(p["goal"]) == 3
        assert p["stratum"] in data["strata"]["names"]
        assert p["cost"] == {"id": "length", "params": {}}
        assert p["currents"] == {"id": "none", "params": {}}
        assert p["difficulty"]["current_speed_ratio"] == 0.0
        assert p["hash"] == _independent_hash(p)  # the hash is reproducible from the file alone
        assert "start" not in p["world"]["params"] and "goal" not in p["world"]["params"]


def test_small_suite_is_remade_byte_for_byte(small, registry):
    text = (SUITES / "auv-small-v1.toml").read_bytes()
    assert dumps_suite(small).encode() == text  # loading and writing back changes nothing
    assert dumps_suite(remake_suite(small, registry)).encode() == text
    assert not re.search(rb"\d{4}-\d{2}-\d{2}", text)  # no dates or timestamps in it


def test_same_seed_same_bytes_other_seed_other_problems(registry):
    a = make_suite("t", "paper,canyon", 4, seed=5, registry=registry)
    b = make_suite("t", "paper,canyon", 4, seed=5, registry=registry)
    c = make_suite("t", "paper,canyon", 4, seed=6, registry=registry)
    assert dumps_suite(a) == dumps_suite(b)
    assert {p.hash for p in a.problems}.isdisjoint(p.hash for p in c.problems)


def test_train_and_test_splits_share_no_terrain():
    train, test = resolve_suite("small-train"), resolve_suite("small-test")
    assert train.terrain_keys().isdisjoint(test.terrain_keys())
    assert {p.hash for p in train.problems}.isdisjoint(p.hash for p in test.problems)
    assert test.generator["excluded"] == "small-train-v1"


# -- what the problems are ---------------------------------------------------------------------------
_SEABEDS: dict[int, fcl.CollisionObject] = {}


def _fcl_sphere_free(world, point, radius) -> bool:
    """Independent of the checker's shortcuts: the sphere's bottom above the mesh and no FCL hit."""
    if id(world) not in _SEABEDS:
        mesh = world.heightfield.to_mesh()
        model = fcl.BVHModel()
        model.beginModel(len(mesh.vertices), len(mesh.faces))
        model.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
        model.endModel()
        _SEABEDS[id(world)] = fcl.CollisionObject(model, fcl.Transform())
    seabed = _SEABEDS[id(world)]
    sphere = fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(np.asarray(point, float)))
    hit = fcl.collide(sphere, seabed, fcl.CollisionRequest(), fcl.CollisionResult())
    above = point[2] - radius > float(world.heightfield.height_at(point[0], point[1]))
    return above and not hit


def test_small_suite_problems_hold_the_documented_properties(small, registry):
    assert {p.stratum for p in small.problems} == set(small.strata.names)
    assert {p.world.id for p in small.problems} == {"paper", "seamounts", "canyon", "fractal"}
    worlds = {}
    min_distance = small.generator["min_distance_m"]
    for p in small.problems:
        if p.terrain_key not in worlds:
            worlds[p.terrain_key] = registry.make_world_factory(p.world.id, **p.world.params).build()
        world = worlds[p.terrain_key]
        start, goal = np.array(p.start), np.array(p.goal)
        r = p.vehicle.safety_radius
        assert np.linalg.norm(goal - start) >= min_distance
        lattice = world.lattice(r)
        assert lattice.nearest_index(goal)[0] > lattice.nearest_index(start)[0]  # forward along x
        for point in (start, goal):
            assert lattice.is_node(point)
            assert point[2] + r <= world.bounds[1, 2]  # under the surface
            assert _fcl_sphere_free(world, point, r)
        # built with the world component a trial uses, the endpoints are the problem's
        trial_world = registry.make_world_factory(p.world.id, **p.world_component().params).build()
        assert np.array_equal(trial_world.start, start) and np.array_equal(trial_world.goal, goal)
        result = LatticeOptimum().solve(Problem(world, start, goal, p.vehicle), never())
        assert result.cost == pytest.approx(p.difficulty.optimum_cost, abs=1e-3)
        assert p.difficulty.optimum_ratio == pytest.approx(
            p.difficulty.optimum_cost / np.linalg.norm(goal - start), abs=2e-6)
        assert p.difficulty.free_lattice_cost <= p.difficulty.optimum_cost + 1e-6
        assert small.strata.classify(p.difficulty) == p.stratum


def test_free_fraction_matches_one_at_a_time_fcl_checks(small, registry):
    for p in small.problems[::6]:
        world = registry.make_world_factory(p.world.id, **p.world.params).build()
        start, goal = np.array(p.start), np.array(p.goal)
        n = max(2, math.ceil(np.linalg.norm(goal - start) / small.generator["line_step_m"]) + 1)
        pts = start + np.linspace(0, 1, n)[:, None] * (goal - start)
        free = [_fcl_sphere_free(world, q, p.vehicle.safety_radius) for q in pts]
        assert np.mean(free) == pytest.approx(p.difficulty.free_fraction, abs=1e-6)


# -- strata and specs --------------------------------------------------------------------------------
def _d(detour=1.0, free=1.0, current=0.0) -> Difficulty:
    return Difficulty(10000.0, 10000.0 * detour, 10000.0, detour, detour, free, current)


def test_strata_follow_the_documented_thresholds():
    s = Strata()
    assert s.classify(_d()) == "easy"
    assert s.classify(_d(detour=1.02)) == "easy"
    assert s.classify(_d(detour=1.03)) == "medium"
    assert s.classify(_d(free=0.99)) == "medium"
    assert s.classify(_d(detour=1.10)) == "hard"
    assert s.classify(_d(free=0.6)) == "hard"
    assert s.classify(_d(current=0.5)) == "hard"
    assert s.classify(_d(current=0.2)) == "medium"
    with pytest.raises(SuiteError):
        Strata(easy_max_detour=1.2, hard_min_detour=1.1)


def test_world_specs_parse():
    specs = parse_worlds('seamounts,canyon(wall_height=800, extent="30000,20000,2500"),grid:a b.nc(cell_size=500)')
    assert [(s.id, s.params) for s in specs] == [
        ("seamounts", {}),
        ("canyon", {"wall_height": 800, "extent": "30000,20000,2500"}),
        ("grid", {"path": "a b.nc", "cell_size": 500}),
    ]
    assert parse_world("paper(seed=0)").params == {"seed": 0}
    for bad in ("paper:x.nc", "canyon(wall)", "canyon(a=1", "", "9x"):
        with pytest.raises(SuiteError):
            parse_worlds(bad)


spec_part = st.builds(
    lambda name, n, text: f"{name}(a={n},b=\"{text}\")" if text is not None else name,
    st.sampled_from(["paper", "canyon", "grid:x.nc"]), st.integers(0, 999),
    st.none() | st.text("0123456789,()", max_size=6),
)


@given(st.lists(spec_part, min_size=1, max_size=5))
def test_split_top_level_inverts_join(parts):
    assert split_top_level(",".join(parts)) == parts


toml_scalars = (st.integers(-2**62, 2**62) | st.floats(allow_nan=False) | st.booleans()
                | st.text(st.characters(blacklist_categories=("Cs",)), max_size=12))


@settings(max_examples=60, deadline=None)
@given(params=st.dictionaries(st.text("abcxyz_019", min_size=1, max_size=8),
                              toml_scalars | st.lists(toml_scalars, max_size=3), max_size=5))
def test_any_world_params_round_trip_through_the_file(params, small):
    p = small.problems[0]
    problem = type(p)(p.id, type(p.world)(p.world.id, params), p.start, p.goal, p.vehicle,
                      stratum=p.stratum, difficulty=p.difficulty)
    suite = type(small)("x", 1, (problem,), strata=small.strata)
    text = dumps_suite(suite)
    data = tomllib.loads(text)
    assert data["problems"][0]["world"]["params"] == params
    again = suite_from_dict(data)
    assert again.problems[0].hash == problem.hash and dumps_suite(again) == text


# -- names, files and mistakes -----------------------------------------------------------------------
def test_resolve_by_name_version_and_path(small):
    assert set(builtin_suites()) == set(BUILTIN)
    assert resolve_suite("auv-small-v1").problems == small.problems
    assert resolve_suite(str(SUITES / "auv-small-v1.toml")).problems == small.problems
    with pytest.raises(SuiteError, match="did you mean 'auv-small'"):
        resolve_suite("auv-smal")
    with pytest.raises(SuiteError, match="not found"):
        resolve_suite("missing/suite.toml")


def test_edited_or_foreign_files_are_one_line_errors(tmp_path):
    text = (SUITES / "auv-small-v1.toml").read_text()
    edited = tmp_path / "edited.toml"
    edited.write_text(text.replace("start = [", "start = [5", 1))  # moves the first start
    foreign = tmp_path / "foreign.toml"
    foreign.write_text('format = "other"\n')
    broken = tmp_path / "broken.toml"
    broken.write_text("format = [")
    for path, needle in ((edited, "hash"), (foreign, "not a seabench suite"), (broken, "TOML")):
        with pytest.raises(UsageError, match=needle) as info:
            load_suite(path)
        assert "\n" not in str(info.value)


def _without_first_hash(text: str) -> str:
    lines = text.splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if line.startswith("hash = "))
    return "".join(lines[:first] + lines[first + 1:])


def test_a_missing_hash_is_an_error_unless_the_file_is_hand_written(tmp_path, small):
    """Deleting a problem's `hash` line used to load it unchecked."""
    text = (SUITES / "auv-small-v1.toml").read_text()
    edited = tmp_path / "edited.toml"
    edited.write_text(_without_first_hash(text).replace("start = [", "start = [5", 1))
    with pytest.raises(SuiteError, match="problem 'paper-001' has no hash") as info:
        load_suite(edited)
    assert str(edited) in str(info.value) and "\n" not in str(info.value)
    hand = tmp_path / "hand.toml"
    hand.write_text("hand_written = true\n" + _without_first_hash(text))
    loaded = load_suite(hand)
    assert [p.hash for p in loaded.problems] == [p.hash for p in small.problems]
    assert dumps_suite(loaded) == dumps_suite(small)  # a run's copy holds every hash again
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("hand_written = true\n" + text.replace("start = [", "start = [5", 1))
    with pytest.raises(SuiteError, match="does not match"):  # a hash given is still checked
        load_suite(wrong)
    for marker in ('"yes"', "1"):
        odd = tmp_path / "odd.toml"
        odd.write_text(f"hand_written = {marker}\n" + text)
        with pytest.raises(SuiteError, match="hand_written must be true or false"):
            load_suite(odd)


def test_suite_sizes_are_bounded_before_anything_is_built(registry, monkeypatch):
    import bench.suites.files as files
    import bench.suites.make as make

    with pytest.raises(SuiteError, match="at most 100,000, got 1,000,000,000"):
        make_suite("t", "paper", 10**9, registry=registry)
    for kwargs in ({"problems_per_terrain": 10**9}, {"tries_per_problem": 10**6}):
        with pytest.raises(SuiteError, match="tries_per_problem 1 to 10,000"):
            make_suite("t", "paper", 3, registry=registry, **kwargs)
    built = []
    real = make.build_terrain
    monkeypatch.setattr(make, "build_terrain", lambda *a: built.append(1) or real(*a))
    monkeypatch.setenv("SEABENCH_MEMORY_BUDGET_MB", "10")  # 30 paper terrains: about 42 MB
    with pytest.raises(UsageError, match="a suite's 30 terrains of world 'paper'") as info:
        make_suite("t", "paper", 30, problems_per_terrain=1, registry=registry)
    assert len(built) == 1 and "SEABENCH_MEMORY_BUDGET_MB=10" in str(info.value)  # the first only
    monkeypatch.setattr(files, "MAX_PROBLEMS", 23)
    with pytest.raises(SuiteError, match="holds 24 problems; a suite holds at most 23"):
        load_suite(SUITES / "auv-small-v1.toml")
    monkeypatch.setattr(files, "MAX_FILE_BYTES", 10_000)
    with pytest.raises(SuiteError, match="a suite file holds at most 9.8 KiB"):
        load_suite(SUITES / "auv-small-v1.toml")


def test_cli_make_refuses_a_huge_suite_in_one_line(tmp_path):
    import subprocess

    proc = subprocess.run([sys.executable, "-m", "bench.cli", "suite", "make", "huge", "--problems",
                           "1000000000", "-o", str(tmp_path / "huge-v1.toml")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0, proc.stderr
    assert "at most 100,000" in proc.stderr and not (tmp_path / "huge-v1.toml").exists()


def test_make_rejects_bad_arguments(registry):
    for kwargs, needle in (({"problems": 0}, "at least one"), ({"seed": -1}, "seed"),
                           ({"cost": "energy"}, "unknown cost"), ({"worlds": "papr"}, "did you mean"),
                           ({"worlds": "paper(start=1)"}, "samples start")):
        args = {"worlds": "paper", "problems": 3, **kwargs}
        with pytest.raises(UsageError, match=needle):
            make_suite("t", registry=registry, **args)
    with pytest.raises(UsageError, match="suite name"):
        make_suite("Bad Name", "paper", 3, registry=registry)


def test_show_returns_the_strata_as_data(small):
    summary = show_suite("auv-small")
    table = summary.strata
    assert list(table["stratum"]) == list(small.strata.names)
    assert table["problems"].sum() == len(small)
    for world in ("paper", "seamounts", "canyon", "fractal"):
        assert table[world].sum() == sum(p.world.id == world for p in small.problems)
    assert "easy" in summary.text() and "detour" in summary.text()


def test_cli_make_and_show(tmp_path):
    runner = CliRunner()
    out = tmp_path / "cli-v1.toml"
    res = runner.invoke(suite_app, ["make", "cli", "--worlds", "canyon,fractal", "--problems", "3",
                                    "--seed", "2", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.is_file() and "Suite: " in res.output and "hard" in res.output
    assert len(load_suite(out)) == 3
    res = runner.invoke(suite_app, ["show", str(out), "--problems"])
    assert res.exit_code == 0 and "canyon-001" in res.output
    res = runner.invoke(suite_app, ["list"])
    assert res.exit_code == 0 and "auv-large-v1" in res.output
    res = runner.invoke(suite_app, ["show", "nope"])
    assert isinstance(res.exception, UsageError) and "\n" not in str(res.exception)


def test_grid_file_worlds_make_problems(registry, tmp_path):
    data = shared_data()
    if data is None or not (data / "mb.par.surf.1km.sq.nc").is_file():
        pytest.skip("shared data folder with mb.par.surf.1km.sq.nc is absent")
    suite = make_suite("g", f"grid:{data / 'mb.par.surf.1km.sq.nc'}", 3, seed=2, registry=registry)
    assert {p.world.params["path"] for p in suite.problems} == {str(data / "mb.par.surf.1km.sq.nc")}
    assert len(suite.terrain_keys()) == 1  # a grid has no seed: one terrain
    # the same file elsewhere gives the same problems: sampling keys on the content, not the path
    elsewhere = tmp_path / "deeper" / "copy.nc"
    elsewhere.parent.mkdir()
    elsewhere.symlink_to(data / "mb.par.surf.1km.sq.nc")
    moved = make_suite("g", f"grid:{elsewhere}", 3, seed=2, registry=registry)
    assert [(p.start, p.goal) for p in moved.problems] == [(p.start, p.goal) for p in suite.problems]


# -- the suite's side of a run -----------------------------------------------------------------------
def test_suite_trials_and_shared_terrain_worlds(small, registry):
    from bench.problem import Budget
    from bench.suites import problem_world, suite_trials
    from bench.trial import Component

    planners = [Component("lattice_optimum"), Component("aco")]
    trials = suite_trials(small, planners, [11, 12], Budget(time_limit=1.0))
    assert len(trials) == len(small) * 2 * 2
    assert len({t.key for t in trials}) == len(trials)
    assert {t.problem for t in trials} == {p.id for p in small.problems}
    cache: dict = {}
    for p in small.problems[:6]:
        trial = next(t for t in trials if t.problem == p.id)
        assert trial.world.label == p.id and trial.vehicle == p.vehicle and trial.cost == p.cost
        shared = problem_world(p, registry, cache)
        direct = registry.make_world_factory(trial.world.id, **trial.world.params).build()
        assert np.array_equal(shared.heightfield.z, direct.heightfield.z)
        problem = trial.make_problem(shared)
        assert np.array_equal(problem.start, direct.start) and np.array_equal(problem.goal, direct.goal)
        result = LatticeOptimum().solve(problem, never())
        assert result.cost == pytest.approx(p.difficulty.optimum_cost, abs=1e-3)
    assert len(cache) < 6  # problems on one terrain shared its world
