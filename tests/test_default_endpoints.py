"""Default problems on real grids (issue 18, item 6): endpoints with room for the experiment's
vehicle, a warning when the default straight line is already free, and error prefixes that are
never doubled."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.errors import ConfigError, WorldError, in_context
from bench.experiment import Entry, Experiment
from bench.harness import guarded, prepare_campaign
from bench.plugins import load_registry
from bench.vehicle import Vehicle
from bench.world import ClearProblemWarning, WorldFactory, build_world, takes_vehicle
from worlds._terrain_gen import straight_line_clear
from worlds.grid import GridWorld

REGISTRY = load_registry(())
CELL = 200.0


def shelf(path: Path) -> Path:
    """A shelf sea 40-70 m deep, 8 x 6 km, with a ridge across it up to 15 m below the surface:
    no room for a 100 m sphere anywhere, room for a 5 m one, and no free straight line."""
    jj, ii = np.mgrid[0:31, 0:41]
    depth = 70.0 - 30.0 * jj / 30.0 - 55.0 * np.exp(-((ii - 20) ** 2) / (2 * 2.0**2))
    np.save(path, -depth)
    return path


def built(factory: WorldFactory, vehicle: Vehicle | None):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        world = build_world(factory, vehicle)
    return world, caught


def test_default_endpoints_leave_room_for_the_vehicle(tmp_path: Path) -> None:
    path = shelf(tmp_path / "shelf.npy")
    world, _ = built(GridWorld(path=str(path), cell_size=CELL), None)
    assert "room for a 100 m sphere" in world.endpoint_problem
    small = Vehicle(safety_radius=5.0)
    world, _ = built(GridWorld(path=str(path), cell_size=CELL), small)
    assert world.endpoint_problem == ""
    world.check_endpoints(small.safety_radius)
    for point in (world.start, world.goal):
        seabed = float(world.heightfield.height_at(point[0], point[1]))
        assert point[2] - seabed >= small.min_altitude  # the vehicle's altitude floor
        assert point[2] + small.safety_radius <= world.surface_z
    banded = Vehicle(safety_radius=5.0, min_altitude=12.0, min_depth=20.0, max_depth=30.0)
    world, _ = built(GridWorld(path=str(path), cell_size=CELL), banded)
    for point in (world.start, world.goal):
        depth = world.depth_below_surface(point[2])
        assert 20.0 <= depth <= 30.0
        assert point[2] - float(world.heightfield.height_at(point[0], point[1])) >= 12.0
    impossible = Vehicle(safety_radius=5.0, min_depth=200.0, max_depth=300.0)  # deeper than the sea
    world, _ = built(GridWorld(path=str(path), cell_size=CELL), impossible)
    assert "5 m sphere in the water between 200 and 300 m below sea level" in world.endpoint_problem


def test_the_harness_passes_the_experiments_vehicle(tmp_path: Path) -> None:
    """`bench run --vehicle safety_radius=5` on the shelf: the campaign prepares; with the
    default 100 m sphere it is refused in one line that names the world once."""
    path = shelf(tmp_path / "shelf.npy")
    entry = Entry("grid", {"path": str(path), "cell_size": CELL})
    exp = Experiment(planners=(Entry("rrtstar"),), worlds=(entry,), reference="none", trials=1,
                     vehicle=Vehicle(safety_radius=5.0))
    campaign = prepare_campaign(exp, REGISTRY)
    world = campaign.worlds[0].world
    assert world.endpoint_problem == "" and world.start[2] + 5.0 <= world.surface_z
    with pytest.raises(ConfigError) as info:
        prepare_campaign(Experiment(planners=(Entry("rrtstar"),), worlds=(entry,), reference="none",
                                    trials=1), REGISTRY)
    message = str(info.value)
    assert "\n" not in message and "room for a 100 m sphere" in message
    assert message.count("world 'grid'") == 1, message


def test_world_show_takes_the_vehicle(monkeypatch, capsys, tmp_path: Path) -> None:
    from tests.test_geo_grids import cli

    path = shelf(tmp_path / "shelf.npy")
    args = ("world", "show", "grid", "--world-param", f"path={path}", "--world-param", f"cell_size={CELL:g}")
    code, out, err = cli(monkeypatch, capsys, *args)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and "room for a 100 m sphere" in lines[0]
    assert lines[0].count("world 'grid'") == 1
    code, out, err = cli(monkeypatch, capsys, *args, "--vehicle", "safety_radius=5")
    assert code == 0, err
    assert "start_depth_m" in out
    code, out, err = cli(monkeypatch, capsys, *args, "--safety-radius", "5")
    assert code == 0, err
    code, out, err = cli(monkeypatch, capsys, *args, "--vehicle", "max_depth=-3")
    assert code == 2 and "max_depth" in err


class OldWorld(WorldFactory):
    """A plugin written before worlds took a vehicle."""

    def build(self):
        return GridWorld(path=self.path, cell_size=CELL).build()

    def __init__(self, path: str = ""):
        self.path = path


class NewWorld(OldWorld):
    seen: list = []

    def build(self, vehicle: Vehicle | None = None):
        NewWorld.seen.append(vehicle)
        return GridWorld(path=self.path, cell_size=CELL).build(vehicle)


def test_worlds_without_a_vehicle_keyword_still_build(tmp_path: Path) -> None:
    path = str(shelf(tmp_path / "shelf.npy"))
    small = Vehicle(safety_radius=5.0)
    assert not takes_vehicle(OldWorld(path)) and takes_vehicle(NewWorld(path))
    old, _ = built(OldWorld(path), small)
    assert "100 m sphere" in old.endpoint_problem  # built as it always was
    new, _ = built(NewWorld(path), small)
    assert NewWorld.seen[-1] is small and new.endpoint_problem == ""


def test_results_of_worlds_without_defaults_do_not_change(tmp_path: Path) -> None:
    """Given endpoints are used as they are, whatever the vehicle."""
    path = str(shelf(tmp_path / "shelf.npy"))
    given_ = {"start": "400,3000,40", "goal": "7600,3000,45"}
    a, _ = built(GridWorld(path=path, cell_size=CELL, **given_), Vehicle(safety_radius=5.0))
    b, _ = built(GridWorld(path=path, cell_size=CELL, **given_), None)
    for name in ("start", "goal", "lattice_spacing", "bounds"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert np.array_equal(a.heightfield.z, b.heightfield.z)


# -- a clear default problem -------------------------------------------------------------------
def test_a_free_default_straight_line_is_one_warning(tmp_path: Path) -> None:
    deep = tmp_path / "deep.npy"
    np.save(deep, np.full((21, 31), -3000.0) + np.random.default_rng(0).uniform(0, 50, (21, 31)))
    world, caught = built(GridWorld(path=str(deep), cell_size=1000.0), Vehicle())
    clear = [w for w in caught if issubclass(w.category, ClearProblemWarning)]
    assert len(clear) == 1
    text = str(clear[0].message)
    assert "\n" not in text and "already clear for a 100 m sphere" in text
    assert "bench suite make" in text and f"grid:{deep}" in text and "start_geo" in text
    assert world.checker(100.0).segment_free(world.start, world.goal)  # true: FCL agrees
    _, caught = built(GridWorld(path=str(deep), cell_size=1000.0, start="2000,10000,1500",
                                goal="28000,10000,1500"), Vehicle())
    assert not [w for w in caught if issubclass(w.category, ClearProblemWarning)]  # not a default
    _, caught = built(GridWorld(path=str(shelf(tmp_path / "shelf.npy")), cell_size=CELL),
                      Vehicle(safety_radius=5.0))
    assert not [w for w in caught if issubclass(w.category, ClearProblemWarning)]  # the ridge blocks
    _, caught = built(REGISTRY.make_world_factory("paper"), Vehicle())
    assert not caught


@pytest.fixture(scope="module")
def hills():
    from worlds.procedural import SeamountsWorld

    return SeamountsWorld(seed=3, resolution=500.0).build()


@settings(max_examples=60, deadline=None)
@given(a=st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0.05, 1)),
       b=st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0.05, 1)),
       radius=st.sampled_from([5.0, 50.0, 200.0]))
def test_clear_means_free_for_the_collision_checker(hills, a, b, radius: float) -> None:
    """The straight-line test is conservative: whenever it says clear, FCL's checker finds the
    swept sphere free (the other way round it may say blocked for a line that just clears)."""
    low, high = hills.bounds
    p, q = (low + np.array(a) * (high - low)), (low + np.array(b) * (high - low))
    if straight_line_clear(hills.heightfield, hills.surface_z, p, q, radius):
        checker = hills.checker(radius)
        assert checker.points_free(np.stack([p, q])).all()
        assert checker.segment_free_fcl(p, q)


def test_a_line_into_a_ridge_is_not_clear(hills) -> None:
    hf = hills.heightfield
    j, i = np.unravel_index(np.argmax(hf.z), hf.z.shape)
    peak = np.array([hf.x[i], hf.y[j], hf.z[j, i]])
    start = np.array([hf.x[0] + 1000.0, hf.y[j], peak[2] - 50.0])
    goal = np.array([hf.x[-1] - 1000.0, hf.y[j], peak[2] - 50.0])
    assert not straight_line_clear(hf, hills.surface_z, start, goal, 10.0)


# -- prefixes are composed in one place ---------------------------------------------------------
@pytest.mark.parametrize(("context", "message", "expected"), [
    ("world 'grid'", "world 'grid': no lattice node", "world 'grid': no lattice node"),
    ("world 'grid'", "world 'grid' needs path=<file>", "world 'grid' needs path=<file>"),
    ("approximate", "approximate: the path ends short", "approximate: the path ends short"),
    ("approximate", "Approximate: the path ends short", "Approximate: the path ends short"),
    ("world 'grid' parameters", "world 'grid': bad", "world 'grid' parameters: bad"),
    ("world 'g'", "world 'grid': bad", "world 'g': world 'grid': bad"),
    ("planner 'a'", "planner 'ab' failed", "planner 'a': planner 'ab' failed"),
    ("timeout", "killed after 5 s", "timeout: killed after 5 s"),
    ("error", "errors happen", "error: errors happen"),
    ("", "alone", "alone"),
    ("alone", "", "alone"),
])
def test_in_context(context: str, message: str, expected: str) -> None:
    assert in_context(context, message) == expected


@given(context=st.text(st.characters(codec="ascii"), min_size=1, max_size=20),
       message=st.text(st.characters(codec="ascii"), max_size=40))
def test_in_context_never_says_it_twice(context: str, message: str) -> None:
    once = in_context(context, message)
    assert in_context(context, once) == once  # composing again adds nothing
    assert " ".join(message.split()).split(": ")[-1] in once


def test_guarded_does_not_double_a_plugins_own_prefix() -> None:
    def fails() -> None:
        raise WorldError("world 'grid': no lattice node has room")

    with pytest.raises(ConfigError) as info:
        guarded("world 'grid'", fails)
    assert str(info.value) == "world 'grid': no lattice node has room"


def test_the_console_lists_an_approximate_trial_once(tmp_path: Path) -> None:
    """"approximate: approximate: ..." was the status and OMPL's message glued together."""
    import pandas as pd
    from rich.console import Console

    from bench import cli
    from bench.report.synthetic import write_results

    trials = pd.read_parquet(write_results(tmp_path / "run", planners=["aco", "rrtstar"], trials=3)
                             / "runs.parquet")
    trials.loc[0, ["status", "error"]] = ["approximate", "approximate: the path ends short of the goal region"]
    trials.loc[1, ["status", "error"]] = ["timeout", "killed after [the] hard limit"]
    console = Console(width=200, record=True, highlight=False)
    original_out, original_err = cli.out, cli.err
    cli.out, cli.err = Console(width=200, record=True), console
    try:
        cli.print_tables(trials)
    finally:
        cli.out, cli.err = original_out, original_err
    text = console.export_text()
    assert "approximate: the path ends short of the goal region" in text
    assert "approximate: approximate" not in text
    assert "timeout: killed after [the] hard limit" in text  # brackets are text, not markup


@pytest.mark.parametrize(("world_id", "params"), [
    ("paper", {}), ("seamounts", {"resolution": 1000.0}), ("canyon", {"resolution": 1000.0}),
    ("fractal", {"resolution": 1000.0}), ("mesh", {}), ("grid", {"path": "guinea_bay.nc"}),
])
def test_the_default_vehicle_builds_every_world_as_before(world_id: str, params: dict) -> None:
    """With the default vehicle (a 100 m sphere, the one every default was chosen for) a world
    is the one it was: the harness passing the vehicle changes nothing, bit for bit."""
    from tests.conftest import shared_file

    if "path" in params:
        params = {"path": str(shared_file(params["path"]))}
    plain, _ = built(REGISTRY.make_world_factory(world_id, **params), None)
    with_vehicle, _ = built(REGISTRY.make_world_factory(world_id, **params), Vehicle())
    for name in ("start", "goal", "lattice_spacing", "bounds"):
        assert np.array_equal(getattr(plain, name), getattr(with_vehicle, name)), name
    assert np.array_equal(plain.heightfield.z, with_vehicle.heightfield.z)
