"""A user's first run: empty numba cache, a planner that compiles inside solve, what is printed.

Compilation is never part of a trial: the harness compiles every kernel before the first trial
(the manifest says how long), and JIT work that still falls inside `solve` is measured
(`compile_time_s`) and kept out of the budget and of the worker's hard limit.
"""

from __future__ import annotations

import json
import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from bench.experiment import Entry, Experiment
from bench.harness import run_experiment
from bench.plugins import load_registry

ROOT = Path(__file__).resolve().parents[1]
JIT_PLUGIN = ROOT / "tests" / "plugins" / "jit_planner.py"


def test_compilation_inside_solve_is_measured_and_outside_the_budget(tmp_path: Path) -> None:
    """A 0.05 s budget and no grace: the hard limit is 0.05 s, the kernel takes about a second to
    compile in the worker's first trial. The trial must not be killed, its budget must not be
    spent on compiling, and the compilation is its compile_time_s, not its planning time."""
    registry = load_registry([JIT_PLUGIN])
    exp = Experiment(planners=(Entry("compiles_in_solve"),), trials=3, time_limit=0.05, grace=0.0,
                     reference="none", jobs=1)
    _, trials = run_experiment(exp, registry, tmp_path)
    assert trials["status"].tolist() == ["exact"] * 3, trials["error"].tolist()
    first, *later = trials.sort_values("trial").to_dict("records")
    assert first["compile_time_s"] > 0.2, first["compile_time_s"]  # measured, not NaN
    assert first["planning_time_s"] < 0.05
    assert [r["compile_time_s"] for r in later] == [0.0, 0.0]  # one shared worker compiled once


def test_built_in_kernels_compile_before_the_first_trial(tmp_path: Path) -> None:
    """With an empty numba cache (a new install), every trial of the kernel planners succeeds in
    its budget, none compiles inside solve, and the manifest records the compile phase."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "bench.cli", "run", "--planners", "astar,theta_star,aco_pso",
         "--trials", "2", "--time-limit", "2", "--results-dir", str(tmp_path / "results")],
        capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    elapsed = time.monotonic() - t0
    run_dir = next((tmp_path / "results").iterdir())
    trials = pd.read_parquet(run_dir / "runs.parquet")
    assert trials["success"].all(), trials[["planner", "status", "error"]]
    assert (trials["planning_time_s"] < 2.0).all()
    assert (trials["compile_time_s"] == 0.0).all(), trials[["planner", "compile_time_s"]]
    warm = json.loads((run_dir / "manifest.json").read_text())["warm_up"]
    assert warm["numba_cache_dir"] == str(tmp_path / "numba-cache")
    assert sum(warm["compiled_kernels"].values()) > 0  # the cache was empty: they compiled
    assert 0 < warm["total_s"] < elapsed
    assert {"collision checker", "planner 'astar'", "planner 'aco_pso'"} <= set(warm["seconds"])


def _first_output_s(args: list[str], env: dict, cwd: Path) -> tuple[float, int, str]:
    """Seconds until the command, in a terminal, prints anything; its exit code and output."""
    t0 = time.monotonic()
    pid, fd = pty.fork()
    if pid == 0:  # pragma: no cover (the child)
        os.chdir(cwd)
        os.execve(sys.executable, [sys.executable, "-m", "bench.cli", *args], env)
    first, out = None, b""
    while True:
        ready, _, _ = select.select([fd], [], [], 1.0)
        if ready:
            try:
                chunk = os.read(fd, 65536)
            except OSError:
                break
            if not chunk:
                break
            first = time.monotonic() - t0 if first is None else first
            out += chunk
    _, status = os.waitpid(pid, 0)
    return (first if first is not None else float("inf")), os.waitstatus_to_exitcode(status), out.decode(errors="replace")


def test_a_terminal_sees_what_the_set_up_is_doing_first(tmp_path: Path) -> None:
    """In a terminal the first output is the set-up's spinner (before the plugins load), and
    each phase is named; how soon it comes is measured by benchmarks/bench_startup.py (< 2 s)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    first, code, out = _first_output_s(
        ["run", "--planners", "aco_pso", "--trials", "1", "--results-dir", str(tmp_path)], env, tmp_path)
    assert code == 0, out[-2000:]
    assert out.index("loading plugins") < out.index("solving the reference optimum") < out.index("Results:")
    assert "building world 'paper'" in out and first < float("inf")
