"""Issue 12 through the harness: campaigns in currents under the time cost, the stored travel
time and energy against independent computations, the reference optimum under the same cost and
currents, scoring on a second field, the Benguela model, and bad current input as one line."""

from __future__ import annotations

import heapq
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.cost import PathLength
from bench.errors import ConfigError
from bench.experiment import Entry, Experiment
from bench.harness import prepare_campaign, run_experiment
from bench.lattice_problem import get_lattice_problem
from bench.plugins import load_registry
from bench.problem import Problem
from bench.vehicle import Vehicle
from planners.lattice_optimum import LatticeOptimum
from tests.conftest import SHARED_DATA
from tests.test_costs import triangle_time

REGISTRY = load_registry()
LATTICE_PLANNERS = ("aco", "aco_pso", "lattice_optimum")


def stored_paths(run_dir: Path) -> dict[str, np.ndarray]:
    paths = pd.read_parquet(run_dir / "paths.parquet")
    return {key: g.sort_values("index")[["x", "y", "z"]].to_numpy(float) for key, g in paths.groupby("run_key")}


def triangle(path: np.ndarray, current: np.ndarray, speed: float) -> list[float]:
    """Per-segment times of `path` in a uniform `current`, by the independent velocity triangle."""
    return [triangle_time(a, b, current, speed) for a, b in zip(path[:-1], path[1:], strict=True)]


def paper_in_current(**kw) -> Experiment:
    base = dict(
        planners=(Entry("aco"), Entry("aco_pso"), Entry("lattice_optimum"),
                  Entry("rrtstar", {"stop_at_first_solution": True})),
        trials=2, time_limit=5.0, max_iterations=400, jobs=2,
        currents=Entry("uniform", {"u": 0.5}), cost=Entry("time"),
    )
    base.update(kw)
    return Experiment(**base)


def _table_rows(lines: list[str], header_has: str, sep: str) -> dict[str, dict[str, str]]:
    """planner -> {column: cell} of the first text table whose header holds `header_has`
    (rich's box characters or Markdown pipes as `sep`)."""
    at = next(i for i, line in enumerate(lines) if header_has in line and line.strip().startswith(sep[0]))
    names = [c.strip() for c in lines[at].strip().strip(sep[0]).split(sep[0])]
    rows: dict[str, dict[str, str]] = {}
    for line in lines[at + 1:]:
        if not line.strip().startswith(sep[1]):
            if rows:
                break
            continue
        cells = [c.strip() for c in line.strip().strip(sep[1]).split(sep[1])]
        if len(cells) == len(names) and not set(cells[0]) <= set("-: "):
            row = dict(zip(names, cells, strict=True))
            rows[row.get("planner") or row["Planner"]] = row
    return rows


def assert_scores_everywhere(run_dir: Path, trials: pd.DataFrame, field: str) -> None:
    """The scored travel time, energy and reached count per planner, computed here from the runs
    table, are the numbers of bench run's summary, the report (Markdown and summary.csv) and the
    OMPL database, and each names the second field with its parameters."""
    import sqlite3

    from rich.console import Console

    from bench import cli
    from bench.report import build_report, export_ompl

    expected = {}
    for planner, g in trials.groupby("planner"):
        kept = g[g["success"] & g["score_reached"].astype(bool)]
        expected[planner] = (len(kept), len(g), kept["score_travel_time_s"].mean() / 3600,
                             kept["score_energy_j"].mean() / 1000)
    console = Console(width=400, record=True)
    original, cli.out = cli.out, console
    try:
        cli.print_tables(_with_dir(trials, run_dir))
    finally:
        cli.out = original
    text = console.export_text()
    assert field in " ".join(text.split())
    shown = _table_rows(text.splitlines(), "scored h", "┃│")
    report_dir = build_report([run_dir]).parent
    md = _table_rows((report_dir / "report.md").read_text().splitlines(), "Scored in", "||")
    csv = pd.read_csv(report_dir / "tables" / "summary.csv").set_index("planner")
    db = export_ompl(run_dir, "ompl-db", run_dir / "runs.db")
    with sqlite3.connect(db) as conn:
        runs = pd.read_sql("SELECT plannerConfigs.name AS planner, runs.* FROM runs JOIN plannerConfigs"
                           " ON runs.plannerid = plannerConfigs.id", conn)
        (named,) = conn.execute("SELECT score_currents FROM experiments").fetchone()
    assert named == field
    for planner, (k, n, hours, kj) in expected.items():
        numbers = (f"{hours:.3f}", f"{kj:.1f}")
        cli_row, md_row = shown[planner], md[planner]
        assert (cli_row["scored h"], cli_row["scored kJ"]) == (numbers if k else ("-", "-"))
        assert cli_row["reached"] == md_row["Reached in score field"] == f"{k}/{n}"
        assert md_row["Scored in"] == field
        assert (md_row["Mean travel time in score field (h)"], md_row["Mean energy in score field (kJ)"]) == (
            numbers if k else ("\u2013", "\u2013"))
        assert csv.loc[planner, "score_reached"] == k and csv.loc[planner, "score_field"] == field
        if k:
            assert csv.loc[planner, "mean_score_travel_time_h"] == pytest.approx(hours, rel=1e-12)
            assert csv.loc[planner, "mean_score_energy_kj"] == pytest.approx(kj, rel=1e-12)
        mine = runs[runs["planner"] == planner]
        flown = mine[(mine["solved"] == 1) & (mine["score_reached"] == 1)]
        assert len(flown) == k and len(mine) == n
        if k:
            assert flown["score_travel_time"].mean() / 3600 == pytest.approx(hours, rel=1e-12)
            assert flown["score_energy"].mean() / 1000 == pytest.approx(kj, rel=1e-12)


def _with_dir(trials: pd.DataFrame, run_dir: Path) -> pd.DataFrame:
    out = trials.copy()
    out.attrs["run_dir"] = str(run_dir)
    return out


def test_paper_uniform_current_travel_time_is_the_velocity_triangle(tmp_path):
    """`--currents uniform --current-param u=0.5 --cost time` on paper: every stored travel time
    and energy is the velocity triangle's, the score on a second field too, and the time optimum
    is never slower than the length optimum's path in that current."""
    score = np.array([-0.4, 0.3, 0.0])
    exp = paper_in_current(score_currents=Entry("uniform", {"u": float(score[0]), "v": float(score[1])}))
    run_dir, trials = run_experiment(exp, REGISTRY, tmp_path)
    vehicle = Vehicle()
    paths = stored_paths(run_dir)
    assert set(trials["planner"]) == {"aco", "aco_pso", "lattice_optimum", "rrtstar"}
    assert (trials["currents"] == "uniform").all() and (trials["cost_name"] == "time").all()
    assert trials.loc[trials["planner"].isin(LATTICE_PLANNERS), "success"].all()
    checked = 0
    for _, row in trials.iterrows():
        if row["run_key"] not in paths:
            continue
        path = paths[row["run_key"]]
        times = triangle(path, np.array([0.5, 0.0, 0.0]), vehicle.speed)
        assert row["travel_time_s"] == pytest.approx(sum(times), rel=1e-9)
        assert row["energy_j"] == pytest.approx(vehicle.power_w(vehicle.speed) * sum(times), rel=1e-9)
        assert row["cost"] == pytest.approx(row["travel_time_s"], rel=1e-9)  # the cost is the time
        scored = triangle(path, score, vehicle.speed)
        assert row["score_travel_time_s"] == pytest.approx(sum(scored), rel=1e-9)
        assert row["score_reached"] and row["score_currents"] == "uniform"
        checked += 1
    assert checked >= 6
    assert_scores_everywhere(run_dir, trials, "uniform (u=-0.4, v=0.3, w=0)")
    # the reference optimum runs under the same cost and currents: it is the lattice optimum's row
    optimum = trials.loc[trials["planner"] == "lattice_optimum", "cost"]
    assert np.allclose(trials["optimum_cost"], optimum.iloc[0], rtol=1e-12)
    lattice = trials[trials["planner"].isin(LATTICE_PLANNERS)]
    assert (lattice["travel_time_s"] >= optimum.iloc[0] * (1 - 1e-9)).all()  # never beaten
    # the length optimum's path is never faster in this current than the time optimum
    world = REGISTRY.make_world_factory("paper").build()
    shortest = LatticeOptimum().plan(Problem(world, world.start, world.goal, vehicle, cost=PathLength()))
    t_short = sum(triangle(shortest.path, np.array([0.5, 0.0, 0.0]), vehicle.speed))
    assert optimum.iloc[0] <= t_short * (1 + 1e-12)


def test_a_score_field_stronger_than_the_vehicle_is_not_reached_and_the_report_shows_the_water(tmp_path):
    from bench.report import build_report

    exp = paper_in_current(planners=(Entry("lattice_optimum"),), trials=1, reference="none",
                           score_currents=Entry("uniform", {"u": -3.0}))
    run_dir, trials = run_experiment(exp, REGISTRY, tmp_path)
    row = trials.iloc[0]
    assert row["success"] and math.isfinite(row["travel_time_s"])
    assert not row["score_reached"] and math.isnan(row["score_travel_time_s"]) and math.isnan(row["score_energy_j"])
    # the report draws the currents from the run folder alone: arrows saved with the seabed
    with np.load(run_dir / "worlds" / "paper.npz") as npz:
        u, v = npz["arrow_u"], npz["arrow_v"]
        assert np.nanmax(np.abs(u - 0.5)) < 1e-12 and np.nanmax(np.abs(v)) < 1e-12 and np.isfinite(u).any()
        assert npz["arrows3d"].shape[1] == 6 and len(npz["arrows3d"])
    build_report([run_dir])
    md = (run_dir / "report.md").read_text()
    assert "plan view of paper" in md and (run_dir / "figures" / "plan_paper.png").is_file()
    assert "cost optimised: time" in md and "limits: report" in md
    assert "Mean travel time (h)" in md and "Mean energy (kJ)" in md
    assert_scores_everywhere(run_dir, trials, "uniform (u=-3, v=0, w=0)")  # reached 0/1, no means
    html = (run_dir / "report.html").read_text()
    assert "data:image/png;base64," in html and "(cost optimised: time)" in html


def test_a_path_the_currents_make_impossible_is_infeasible(tmp_path):
    """A path planned without regard to the currents (t_over flies x and back) that a 3 m/s
    cross-current makes impossible to fly is an `infeasible` failure with a clear message."""
    faulty = load_registry([Path(__file__).parent / "plugins" / "faulty.py"])
    exp = Experiment(planners=(Entry("t_over"),), worlds=(Entry("test_hills"),), trials=1, jobs=1,
                     time_limit=1.0, reference="none", cost=Entry("time"),
                     currents=Entry("uniform", {"u": -3.0}))
    _, trials = run_experiment(exp, faulty, tmp_path)
    row = trials.iloc[0]
    assert row["status"] == "infeasible" and not row["success"] and row["collision_free"]
    assert "currents stronger than the vehicle" in row["error"]
    assert math.isnan(row["travel_time_s"]) and math.isnan(row["cost"]) and math.isnan(row["gap_to_optimum"])


def time_dependent_dijkstra(problem: Problem, window: tuple[int, int]) -> float:
    """Earliest arrival at the goal over the lattice problem's allowed edges, by Dijkstra with
    edge times evaluated at each node's own arrival (exact under FIFO); not the planner's DP."""
    lp = get_lattice_problem(problem, *window)
    lat, cost, t0 = lp.lattice, problem.cost, float(problem.start_time_s)
    start = lat.positions(lp.start_node)
    t_start = t0
    if len(lp.prefix):
        t_start += float(cost.edge_time_cost(lp.prefix, start[None], t0)[0][0])
    goal = (lp.n_steps, int(lp.goal_node[1]), int(lp.goal_node[2]))
    best = {(0, *lp.start_jk): t_start}
    queue = [(t_start, 0, *lp.start_jk)]
    while queue:
        t, p, j, k = heapq.heappop(queue)
        if t > best[(p, j, k)]:
            continue
        if (p, j, k) == goal:
            end = lat.positions(lp.goal_node)
            if len(lp.suffix):
                t += float(cost.edge_time_cost(end[None], lp.suffix, t)[0][0])
            return t - t0
        slots = np.flatnonzero(lp.allowed[p, j, k])
        if not len(slots):
            continue
        src = lat.positions(np.array([lp.first_plane + p, j, k]))
        dst = lat.positions(np.column_stack([np.full(len(slots), lp.first_plane + p + 1),
                                             j + lp.dj[slots], k + lp.dk[slots]]))
        dt, _ = cost.edge_time_cost(np.broadcast_to(src, dst.shape), dst, t)
        for s, step in zip(slots, dt, strict=True):
            node = (p + 1, j + int(lp.dj[s]), k + int(lp.dk[s]))
            if math.isfinite(step) and t + step < best.get(node, math.inf):
                best[node] = t + step
                heapq.heappush(queue, (t + step, *node))
    return math.inf


def test_benguela_model_time_campaign(tmp_path):
    """`bench run --planners aco_pso,lattice_optimum,astar,rrtstar --world ocean_model
    --world-param path=croco_his.nc --cost time`, with small budgets: the world's own (time-
    varying) currents, paths across the model that never touch land, and the lattice optimum's
    travel time equal to an independent time-dependent Dijkstra and never beaten."""
    path = SHARED_DATA / "croco_his.nc"
    if not path.is_file():
        pytest.skip(f"shared data file {path} is not present")
    world_entry = Entry("ocean_model", {"path": str(path)})
    exp = Experiment(planners=tuple(Entry(p) for p in ("aco_pso", "lattice_optimum", "astar", "rrtstar")),
                     worlds=(world_entry,), trials=1, time_limit=2.0, jobs=2, cost=Entry("time"))
    run_dir, trials = run_experiment(exp, REGISTRY, tmp_path)
    rows = trials.set_index("planner")
    assert set(rows.index) == {"aco_pso", "lattice_optimum", "astar", "rrtstar"}
    assert (trials["currents"] == "file").all()  # the model's own currents, not still water
    assert rows.loc["lattice_optimum", "success"] and rows.loc["aco_pso", "success"]
    world = REGISTRY.make_world_factory("ocean_model", path=str(path)).build()
    for key, points in stored_paths(run_dir).items():
        planner = trials.loc[trials["run_key"] == key, "planner"].iloc[0]
        dense = np.concatenate([np.linspace(a, b, 50) for a, b in zip(points[:-1], points[1:], strict=True)])
        seabed = world.heightfield.height_at(dense[:, 0], dense[:, 1])
        assert (seabed < world.surface_z).all(), f"{planner} crosses land"
    optimum = rows.loc["lattice_optimum", "travel_time_s"]
    assert rows.loc["aco_pso", "travel_time_s"] >= optimum * (1 - 1e-9)
    assert rows.loc["aco_pso", "optimum_cost"] == pytest.approx(rows.loc["lattice_optimum", "cost"], rel=1e-12)
    field = world.currents.build(world)
    problem = Problem(world, world.start, world.goal, Vehicle(), cost=REGISTRY.make_cost("time"), currents=field)
    window = LatticeOptimum().plan(problem).stats["window"]
    assert optimum == pytest.approx(time_dependent_dijkstra(problem, tuple(window)), rel=1e-6)
    # --currents none forces still water on a world that has currents of its own
    still = prepare_campaign(Experiment(planners=(Entry("lattice_optimum"),), worlds=(world_entry,),
                                        currents=Entry("none"), reference="none"), REGISTRY)
    assert next(still.trials()).currents.id == "none"


# -- bad input: one line, before any trial ---------------------------------------------------------
def _config_error(tmp_path: Path, **kw) -> str:
    exp = Experiment(planners=(Entry("lattice_optimum"),), trials=1, **kw)
    with pytest.raises(ConfigError) as info:
        run_experiment(exp, REGISTRY, tmp_path)
    assert not any(tmp_path.iterdir())  # nothing started, nothing written
    return str(info.value)


def test_bad_currents_and_costs_are_one_line_before_any_trial(tmp_path):
    from tests.test_currents import write_cf

    no_uv = tmp_path / "no_uv.nc"
    import xarray as xr

    xr.Dataset({"temp": (("y", "x"), np.zeros((3, 3)))}).to_netcdf(no_uv, engine="scipy")
    hole, far = tmp_path / "hole.nc", tmp_path / "far.nc"
    write_cf(hole, hole=True)
    write_cf(far)
    runs = tmp_path / "runs"
    runs.mkdir()
    cases = [
        ({"currents": Entry("unifrom")}, "unknown currents 'unifrom'; did you mean 'uniform'?"),
        ({"currents": Entry("uniform", {"u": "fast"})}, "u must be a number"),
        ({"currents": Entry("uniform", {"speed": 1.0})}, "no parameter 'speed'"),
        ({"currents": Entry("file", {"path": str(no_uv), "anchor": "5,50"})}, "no current velocities"),
        ({"currents": Entry("file", {"path": str(far), "anchor": "120,-10"})}, "does not overlap"),
        ({"currents": Entry("file", {"path": str(hole), "anchor": "5,50"})}, "NaN"),
        ({"score_currents": Entry("eddyy")}, "did you mean 'eddy'?"),
        ({"cost": Entry("tiem")}, "unknown cost 'tiem'; did you mean 'time'?"),
        ({"cost": Entry("energy", {"speed": "fastest"})}, "speed"),
        ({"start_time_s": math.inf}, "start_time_s"),
    ]
    for kw, needle in cases:
        message = _config_error(runs, **kw)
        assert needle in message and "\n" not in message, (kw, message)


def test_current_flags_reach_the_trials():
    from bench.experiment import parse_assignments, with_overrides

    exp = with_overrides(Experiment(), planners="lattice_optimum", currents="uniform",
                         current_params=parse_assignments(["u=0.5", "v=-0.25"], "--current-param"),
                         cost="energy", cost_params=parse_assignments(["speed=optimal"], "--cost-param"),
                         score_currents="tidal", score_current_params={"period_s": 3600.0})
    campaign = prepare_campaign(exp, REGISTRY)
    trial = next(campaign.trials())
    assert trial.currents.id == "uniform" and trial.currents.params == {"u": 0.5, "v": -0.25, "w": 0.0}
    assert trial.cost.id == "energy" and trial.cost.params["speed"] == "optimal"
    assert trial.score_currents.id == "tidal" and trial.score_currents.params["period_s"] == 3600.0
    with pytest.raises(ConfigError, match="--current-param needs --currents NAME"):
        with_overrides(Experiment(), current_params={"u": 1.0})
