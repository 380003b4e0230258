"""`bench run --suite`: every planner on every problem of a suite, resumable, reported across
problems first."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from bench.suites import resolve_suite

ROOT = Path(__file__).resolve().parents[1]


def bench(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600, env=env)


def test_suite_run_covers_every_problem_and_reports_across_problems(tmp_path):
    suite = resolve_suite("auv-small")
    proc = bench("run", "--suite", "auv-small", "--planners", "lattice_optimum,aco", "--trials", "1",
                 "--time-limit", "2", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Success per stratum" in proc.stdout and "Average rank" in proc.stdout
    run_dir = tmp_path / proc.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    runs = pd.read_parquet(run_dir / "runs.parquet")
    assert len(runs) == 2 * len(suite) and set(runs["problem"]) == {p.id for p in suite.problems}
    assert (runs["world"] == runs["problem"]).all()
    optimum = runs[runs.planner == "lattice_optimum"].set_index("problem")
    stored = {p.id: p.difficulty.optimum_cost for p in suite.problems}
    np.testing.assert_allclose(optimum["optimum_cost"], [stored[p] for p in optimum.index], atol=1e-3)  # mm in the file
    np.testing.assert_allclose(optimum["gap_to_optimum"], 0.0, atol=1e-12)
    assert (run_dir / "suite.toml").read_bytes() == Path(ROOT / "suites" / f"{suite.full_name}.toml").read_bytes()
    again = bench("run", "--resume", str(run_dir), "--quiet", cwd=tmp_path)
    assert again.returncode == 0 and "Nothing to resume" in again.stdout, again.stderr
    report = bench("report", str(run_dir), cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    md = (run_dir / "report.md").read_text()
    assert md.index("Across problems") < md.index(f"World {suite.problems[0].id}")
    assert (run_dir / "figures" / "performance_profile.svg").is_file()
    exported = bench("export", str(run_dir), "--format", "ioh", "-o", str(tmp_path / "ioh"), "--zip",
                     cwd=tmp_path)
    assert exported.returncode == 0, exported.stderr
    metas = sorted((tmp_path / "ioh").glob("*/IOHprofiler_f*.json"))
    assert len(metas) == 2 * len(suite) and (tmp_path / "ioh.zip").is_file()
    ids = {json.loads(m.read_text())["function_name"]: json.loads(m.read_text())["function_id"]
           for m in metas}
    assert ids == {p.id: i for i, p in enumerate(suite.problems, start=1)}  # the suite's order
    not_suite = bench("export", str(tmp_path), "--format", "ioh", cwd=tmp_path)
    lines = [x for x in not_suite.stderr.splitlines() if x.strip()]
    assert not_suite.returncode == 2 and len(lines) == 1 and "not a suite run" in lines[0]


def test_suite_and_worlds_together_are_one_line(tmp_path):
    proc = bench("run", "--suite", "auv-small", "--planners", "aco", "--world", "paper", cwd=tmp_path)
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "--suite replaces the worlds" in lines[0]
    proc = bench("run", "--suite", "auv-smal", "--planners", "aco", cwd=tmp_path)
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "auv-small" in lines[0], proc.stderr


def test_a_single_planner_suite_run_finishes_and_reports(tmp_path):
    """It used to finish its trials and then exit 2: "ranking needs at least 2 planners"."""
    text = (ROOT / "suites" / "auv-small-v1.toml").read_text()
    two = tmp_path / "two-v1.toml"  # the first two problems: a suite file as `make` writes it
    two.write_text("\n[[problems]]\n".join(text.split("\n[[problems]]\n")[:3]))
    proc = bench("run", "--suite", str(two), "--planners", "lattice_optimum", "--trials", "1",
                 "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "ranking needs at least 2 planners and 2 problems; this run has 1 planner" in proc.stdout
    run_dir = tmp_path / proc.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    assert len(pd.read_parquet(run_dir / "runs.parquet")) == 2
    report = bench("report", str(run_dir), cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    md = (run_dir / "report.md").read_text()
    assert "Average ranks: none, ranking needs at least 2 planners" in md
    assert (run_dir / "figures" / "performance_profile.svg").is_file()
    assert not (run_dir / "figures" / "critical_difference.svg").exists()
