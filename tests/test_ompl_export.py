"""The OMPL log must round-trip through OMPL's own parser into the same runs and values."""

from __future__ import annotations

import io
import math
import shutil
import sqlite3
import subprocess
import sys
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.errors import UsageError
from bench.report import export_ompl
from bench.report.ompl_log import STATUSES
from bench.report.synthetic import write_results

ompl_stats = pytest.importorskip("ompl._benchmark_statistics")


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_results(tmp_path_factory.mktemp("run") / "20240501-120000-paper")


def _parse(log: Path, db: Path) -> sqlite3.Connection:
    with redirect_stdout(io.StringIO()):
        ompl_stats.readBenchmarkLog(str(db), [str(log)], False)
    return sqlite3.connect(db)


def _runs(conn: sqlite3.Connection) -> pd.DataFrame:
    return pd.read_sql(
        "SELECT plannerConfigs.name AS planner, runs.* FROM runs JOIN plannerConfigs"
        " ON runs.plannerid = plannerConfigs.id ORDER BY runs.id",
        conn,
    )


def _close(a: object, b: float) -> bool:
    if a is None or (isinstance(a, float) and math.isnan(a)):
        return not np.isfinite(b)
    return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-12)


def test_log_parses_into_the_same_runs(results_dir: Path, tmp_path: Path) -> None:
    log = export_ompl(results_dir, "ompl-log", tmp_path / "bench.log")
    conn = _parse(log, tmp_path / "parsed.db")
    runs = _runs(conn)
    trials = pd.read_parquet(results_dir / "runs.parquet").sort_values(["planner", "trial"])
    assert len(runs) == len(trials)
    assert runs.groupby("planner").size().to_dict() == trials.groupby("planner").size().to_dict()
    for (_, run), (_, trial) in zip(runs.iterrows(), trials.iterrows(), strict=True):
        assert run["planner"] == trial["planner"] and run["trial"] == trial["trial"]
        assert int(run["seed"]) == int(trial["seed"])
        assert bool(run["solved"]) == bool(trial["success"])
        assert STATUSES[int(run["status"])] == trial["status"]
        assert _close(run["time"], trial["planning_time_s"])
        assert _close(run["solution_length"], trial["length_m"])
        assert _close(run["cpu_time"], trial["cpu_time_s"])
        assert _close(run["solution_clearance"], trial["min_clearance_m"])
    enums = conn.execute("SELECT description FROM enums WHERE name='status' ORDER BY value")
    assert [r[0] for r in enums] == STATUSES
    exp = conn.execute(
        "SELECT name, runcount, timelimit, seed, world_id FROM experiments"
    ).fetchall()
    assert exp == [("paper", 8, 5.0, "7", "paper")]


def test_progress_rows_match(results_dir: Path, tmp_path: Path) -> None:
    log = export_ompl(results_dir, "ompl-log", tmp_path / "bench.log")
    conn = _parse(log, tmp_path / "parsed.db")
    db = pd.read_sql(
        "SELECT runs.seed, runs.trial, plannerConfigs.name AS planner, progress.* "
        "FROM progress JOIN runs ON progress.runid = runs.id JOIN plannerConfigs "
        "ON runs.plannerid = plannerConfigs.id",
        conn,
    )
    progress = pd.read_parquet(results_dir / "progress.parquet")
    assert len(db) == len(progress.drop_duplicates(["run_key", "time_s"]))
    merged = progress.merge(
        db,
        left_on=["planner", "trial", "time_s"],
        right_on=["planner", "trial", "time"],
        how="inner",
    )
    assert len(merged) == len(progress)
    finite = np.isfinite(merged["best_cost_x"])
    assert np.allclose(
        merged.loc[finite, "best_cost_x"], merged.loc[finite, "best_cost_y"].astype(float)
    )
    assert merged.loc[~finite, "best_cost_y"].isna().all()  # inf (no solution yet) -> NULL
    iters = merged["iteration"].notna()
    assert (merged.loc[iters, "iteration"] == merged.loc[iters, "iterations"]).all()
    assert merged.loc[~iters, "iterations"].isna().all()
    assert set(db["planner"]) == {"aco", "aco_pso", "rrtstar"}  # lattice_optimum records none


def test_db_equals_ompl_script_output(results_dir: Path, tmp_path: Path) -> None:
    """`ompl-db` and OMPL's console script fed with our log give identical tables."""
    db = export_ompl(results_dir, "ompl-db", tmp_path / "arena.db")
    log = export_ompl(results_dir, "ompl-log", tmp_path / "bench.log")
    script_db = tmp_path / "script.db"
    subprocess.run(
        [sys.executable, "-m", "ompl.ompl_benchmark_statistics", str(log), "-d", str(script_db)],
        check=True,
        capture_output=True,
    )
    ours, theirs = sqlite3.connect(db), sqlite3.connect(script_db)
    for table in ("runs", "progress", "plannerConfigs", "enums"):
        a = pd.read_sql(f"SELECT * FROM {table}", ours)
        b = pd.read_sql(f"SELECT * FROM {table}", theirs)
        pd.testing.assert_frame_equal(a, b)
    views = {r[0] for r in ours.execute("SELECT name FROM sqlite_master WHERE type='view'")}
    assert {"bestPlannerConfigs", "bestPlannerConfigsPerExperiment"} <= views
    solved = dict(
        ours.execute(
            "SELECT plannerConfigs.name, AVG(solved) FROM runs JOIN "
            "plannerConfigs ON plannerid = plannerConfigs.id GROUP BY name"
        )
    )
    trials = pd.read_parquet(results_dir / "runs.parquet")
    assert solved == pytest.approx(trials.groupby("planner")["success"].mean().to_dict())
    export_ompl(results_dir, "ompl-db", db)  # overwriting must not append a second experiment
    assert sqlite3.connect(db).execute("SELECT COUNT(*) FROM experiments").fetchone() == (1,)


def test_several_worlds_give_one_log_each(tmp_path: Path) -> None:
    a = write_results(tmp_path / "a", planners=["aco", "rrtstar"], trials=3, world_label="paper-1")
    b = write_results(tmp_path / "b", planners=["aco"], trials=3, world_label="paper-2")
    both = tmp_path / "both"
    shutil.copytree(a, both)
    for name in ("runs", "paths", "progress"):
        frames = [pd.read_parquet(d / f"{name}.parquet") for d in (a, b)]
        frames[1]["run_key"] = frames[1]["run_key"] + "b"  # distinct worlds, distinct trials
        pd.concat(frames).to_parquet(both / f"{name}.parquet")
    shutil.copy(b / "worlds" / "paper-2.npz", both / "worlds")
    out = export_ompl(both, "ompl-log", tmp_path / "logs")
    assert sorted(p.name for p in out.iterdir()) == ["paper-1.log", "paper-2.log"]
    conn = _parse(out / "paper-2.log", tmp_path / "p2.db")
    assert _runs(conn)["planner"].tolist() == ["aco"] * 3
    db = export_ompl(both, "ompl-db", tmp_path / "both.db")
    names = sqlite3.connect(db).execute("SELECT name FROM experiments ORDER BY id").fetchall()
    assert names == [("paper-1",), ("paper-2",)]


def test_huge_seeds_stay_exact(results_dir: Path, tmp_path: Path) -> None:
    run = shutil.copytree(results_dir, tmp_path / "run")
    trials = pd.read_parquet(run / "runs.parquet")
    trials["seed"] = trials["seed"].astype(np.uint64) + np.uint64(2**63)
    trials.to_parquet(run / "runs.parquet")
    conn = _parse(export_ompl(run, "ompl-log", tmp_path / "x.log"), tmp_path / "x.db")
    got = sorted(int(s) for s in _runs(conn)["seed"])
    assert got == sorted(int(s) for s in trials["seed"])


def test_bad_input_is_a_usage_error(results_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="unknown export format"):
        export_ompl(results_dir, "csv", tmp_path / "x")
    with pytest.raises(UsageError, match="does not exist"):
        export_ompl(tmp_path / "nope", "ompl-log", tmp_path / "x.log")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UsageError, match="runs.parquet is missing"):
        export_ompl(tmp_path / "empty", "ompl-db", tmp_path / "x.db")
