"""Executors: shared and fresh workers, faults, memory limits, Dask, Ctrl-C, the journal."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench import Planner, PlannerCapabilities, PlanResult, PlanStatus
from bench.errors import ConfigError
from bench.executor import Limits, LocalExecutor, address_space_mb
from bench.experiment import Entry, Experiment
from bench.harness import run_experiment
from bench.plugins import load_registry
from bench.problem import Budget
from bench.schema import RowSchema
from bench.storage import load_trials
from bench.trial import Component, Trial
from bench.vehicle import Vehicle
from bench.worker import TrialContext, WorkItem
from tests.conftest import hill_world
from tests.processes import PLUGINS, alive, bench_env, bench_run_cmd, children

RESULT_COLUMNS = ["run_key", "planner", "world", "trial", "seed", "status", "success", "length_m", "error"]


@pytest.fixture(scope="module")
def registry():
    return load_registry(PLUGINS)


def _exp(*planners: str, **kw) -> Experiment:
    base = dict(worlds=(Entry("test_hills"),), trials=2, time_limit=1.0, grace=1.0, jobs=2)
    base.update(kw)
    return Experiment(planners=tuple(Entry(p) for p in planners), **base)


def _results(trials: pd.DataFrame) -> pd.DataFrame:
    return trials[RESULT_COLUMNS].sort_values("run_key").reset_index(drop=True)


# -- worker processes -----------------------------------------------------------------------------
class WhoAmI(Planner):
    capabilities = PlannerCapabilities(counts_iterations=False)

    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.FAILED, message=str(os.getpid()))


class FreshWhoAmI(WhoAmI):
    capabilities = PlannerCapabilities(needs_fresh_process=True, counts_iterations=False)


def _run_items(planner: Planner, n: int, jobs: int = 2) -> list:
    world = hill_world()
    ctx = TrialContext(RowSchema.with_metrics([]), [], 50.0, {"hills": world}, {"who": planner})
    items = [WorkItem(Trial(Component("hills"), Component("who"), i + 1, i, Budget(1.0))) for i in range(n)]
    got = []
    fresh = planner.capabilities.needs_fresh_process
    LocalExecutor(ctx, jobs, lambda _: Limits(5, 5, 5), lambda _: fresh).run(items, got.append)
    return got


class HangsInSolve(Planner):
    capabilities = PlannerCapabilities(counts_iterations=False)

    def solve(self, problem, ptc):
        while True:  # ignores ptc on purpose
            time.sleep(0.02)


def test_a_reused_worker_is_held_to_the_limit_of_the_phase_it_is_in():
    """Phase reports travel apart from records; a shared worker that recorded trials before
    (each ending in the record phase) and then hangs in solve is killed at the solve limit."""
    world = hill_world()
    ctx = TrialContext(RowSchema.with_metrics([]), [], 50.0, {"hills": world},
                       {"who": WhoAmI(), "hangs": HangsInSolve()})
    items = [WorkItem(Trial(Component("hills"), Component("who"), i + 1, i, Budget(1.0))) for i in range(3)]
    items.append(WorkItem(Trial(Component("hills"), Component("hangs"), 1, 0, Budget(1.0))))
    got = []
    started = time.monotonic()
    LocalExecutor(ctx, 1, lambda _: Limits(30, 0.5, 60), lambda _: False).run(items, got.append)
    waited = time.monotonic() - started
    assert len({r.row["error"] for r in got[:3]}) == 1  # one worker ran them all (its pid)
    hang = got[3].row
    assert hang["status"] == "timeout" and "0.5 s in solve" in hang["error"], hang["error"]
    assert waited < 20  # not the record limit (60 s) nor the prepare limit (30 s)


@pytest.mark.parametrize(("planner", "expect_fresh"), [(WhoAmI(), False), (FreshWhoAmI(), True)])
def test_shared_workers_are_reused_fresh_planners_get_a_process_each(planner, expect_fresh):
    got = _run_items(planner, 8)
    pids = {int(r.row["error"]) for r in got}
    assert len(got) == 8 and os.getpid() not in pids
    assert len(pids) == 8 if expect_fresh else len(pids) <= 2


def test_results_do_not_depend_on_jobs_or_worker_sharing(registry, tmp_path):
    planners = ("t_random", "t_instant", "t_instant_fresh", "t_over")
    _, serial = run_experiment(_exp(*planners, trials=3, jobs=1), registry, tmp_path / "a")
    _, parallel = run_experiment(_exp(*planners, trials=3, jobs=2), registry, tmp_path / "b")
    pd.testing.assert_frame_equal(_results(serial), _results(parallel))
    assert serial.success.all() and serial.length_m.nunique() > 3  # seeds matter


def test_faults_in_shared_workers_cost_one_trial_each(registry, tmp_path):
    # a hang and a crash take their worker down; later trials get replacement workers
    exp = _exp("t_hang", "t_segfault", "t_raises", "t_nan", "t_random", trials=2, time_limit=0.3, grace=0.5)
    _, trials = run_experiment(exp, registry, tmp_path)
    status = trials.groupby("planner").status.agg(set).to_dict()
    assert status == {
        "t_hang": {"timeout"}, "t_segfault": {"crash"}, "t_raises": {"error"}, "t_nan": {"invalid_result"},
        "t_random": {"exact"},
    }
    assert trials[trials.planner == "t_random"].success.all()


def test_memory_exhaustion_is_a_failed_trial(registry, tmp_path):
    limit = address_space_mb() + 600
    exp = _exp("t_hog", "t_random", trials=2, memory_limit_mb=limit, time_limit=5.0, grace=5.0)
    _, trials = run_experiment(exp, registry, tmp_path)
    hog = trials[trials.planner == "t_hog"]
    assert (hog.status == "error").all() and hog.error.str.contains("out of memory").all()
    assert trials[trials.planner == "t_random"].success.all()


def test_memory_limit_below_what_a_worker_inherits_is_rejected_before_any_trial(registry, tmp_path):
    with pytest.raises(ConfigError, match="memory limit 50 MB is below"):
        run_experiment(_exp("t_over", memory_limit_mb=50.0), registry, tmp_path)
    assert not any(tmp_path.iterdir())


# -- run keys and resume --------------------------------------------------------------------------
_PARAMS = st.dictionaries(st.sampled_from("abcde"), st.integers(-5, 5) | st.text(max_size=3), max_size=3)


def _key(w: dict, p: dict, seed: int, budget: Budget = Budget(1.0), label: str = "", vehicle: Vehicle = Vehicle()) -> str:
    return Trial(Component("w", w), Component("p", p, label), 1, seed, budget, vehicle).key


@settings(max_examples=60, deadline=None)
@given(w=_PARAMS, p=_PARAMS, seed=st.integers(0, 2**32 - 1), key=st.sampled_from("abcde"), value=st.integers(6, 9))
def test_run_key_changes_with_any_parameter_and_ignores_order(w, p, seed, key, value):
    base = _key(w, p, seed)
    assert _key(dict(reversed(list(w.items()))), p, seed) == base
    assert _key({**w, key: value}, p, seed) != base
    assert _key(w, {**p, key: value}, seed) != base
    assert _key(w, p, seed + 1) != base
    assert _key(w, p, seed, Budget(2.0)) != base
    assert _key(w, p, seed, Budget(1.0, clock="cpu")) != base
    assert _key(w, p, seed, label="other") != base  # two labels of one config never share keys
    assert _key(w, p, seed, vehicle=Vehicle(safety_radius=50.0)) != base


def test_resume_with_a_changed_experiment_is_refused(registry, tmp_path):
    run_dir, _ = run_experiment(_exp("t_over", trials=1), registry, tmp_path)
    changed = _exp("t_over", trials=1, worlds=(Entry("test_hills", {"seed": 4}),))
    with pytest.raises(ConfigError, match=r"experiment changed \(worlds\[0\]\.params\.seed"):
        run_experiment(changed, registry, tmp_path, resume=run_dir)
    # execution settings may change: they do not change results
    _, again = run_experiment(_exp("t_over", trials=1, jobs=1), registry, tmp_path, resume=run_dir)
    assert len(again) == 1


def test_each_trial_is_on_disk_before_it_is_reported(registry, tmp_path):
    seen = []

    def on_trial(row):
        run_dir = next(p for p in tmp_path.iterdir())
        keys = [json.loads(line)["row"]["run_key"] for line in (run_dir / "trials.jsonl").read_text().splitlines()]
        seen.append(row["run_key"] in keys)

    run_experiment(_exp("t_instant", "t_sleep", trials=3), registry, tmp_path, on_trial=on_trial)
    assert seen == [True] * 6


# -- Dask -----------------------------------------------------------------------------------------
def test_dask_local_cluster_gives_the_local_executors_results(registry, tmp_path):
    pytest.importorskip("distributed")
    planners = ("t_random", "t_instant_fresh", "t_segfault", "t_hang", "t_chatty")
    local_dir, local = run_experiment(_exp(*planners, time_limit=0.3, grace=1.0), registry, tmp_path / "l")
    dask_dir, dask = run_experiment(
        _exp(*planners, time_limit=0.3, grace=1.0, executor="dask"), registry, tmp_path / "d",
        plugin_files=tuple(str(p) for p in PLUGINS),
    )
    pd.testing.assert_frame_equal(_results(local), _results(dask))
    assert set(dask.status) == {"exact", "crash", "timeout"}
    lp, dp = (pd.read_parquet(d / "paths.parquet").sort_values(["run_key", "index"]) for d in (local_dir, dask_dir))
    np.testing.assert_array_equal(lp[["x", "y", "z"]].to_numpy(), dp[["x", "y", "z"]].to_numpy())
    logs = {p.name: p.read_text() for p in (dask_dir / "logs").glob("*.log")}
    assert logs and sorted(logs) == sorted(p.name for p in (local_dir / "logs").glob("*.log"))
    assert all("debug noise" in text for name, text in logs.items() if name.startswith(tuple(
        dask[dask.planner == "t_chatty"].run_key)))


# -- the command line: Ctrl-C, progress, flags -----------------------------------------------------








def _wait_for_records(results: Path, n: int, proc: subprocess.Popen, timeout: float = 60) -> Path:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for journal in results.glob("*/trials.jsonl"):
            if len(journal.read_text().splitlines()) >= n:
                return journal.parent
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the campaign did not get going")


def test_ctrl_c_stops_cleanly_saves_and_prints_the_resume_command(tmp_path):
    args = ["--planners", "t_sleep", "--planner-param", "t_sleep.seconds=0.4", "--world", "test_hills",
            "--trials", "30", "--jobs", "2", "--results-dir", str(tmp_path), "--quiet"]
    proc = subprocess.Popen(bench_run_cmd(*args), env=bench_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run_dir = _wait_for_records(tmp_path, 2, proc)
    workers = children(proc.pid)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "interrupted: " in err and f"resume with: bench run --resume {run_dir}" in err
    saved = load_trials(run_dir)  # tables finalized
    assert 2 <= len(saved) < 30 and saved.run_key.is_unique
    time.sleep(0.5)
    assert workers and not [p for p in workers if alive(p)]
    resumed = subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                             capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    final = load_trials(run_dir)
    assert len(final) == 30 and final.run_key.is_unique and final.success.all()


def test_resume_refuses_experiment_flags(tmp_path):
    proc = subprocess.run(bench_run_cmd("--resume", str(tmp_path), "--trials", "3"), env=bench_env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "drop --trials" in proc.stderr and "Traceback" not in proc.stderr


def test_progress_lines_without_a_terminal_and_silence_with_quiet(tmp_path):
    args = ["--planners", "t_instant", "--world", "test_hills", "--trials", "3", "--results-dir", str(tmp_path)]
    loud = subprocess.run(bench_run_cmd(*args), env=bench_env(), capture_output=True, text=True, timeout=120)
    quiet = subprocess.run(bench_run_cmd(*args, "--quiet"), env=bench_env(), capture_output=True, text=True, timeout=120)
    assert loud.returncode == 0 and quiet.returncode == 0, loud.stderr + quiet.stderr
    assert "trials 3/3, 0 failed" in loud.stderr and "ETA" in loud.stderr
    assert quiet.stderr.strip() == ""


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (["--executor", "spark"], "unknown executor 'spark'"),
        (["--scheduler", "tcp://localhost:8786"], "needs the dask executor"),
        (["--executor", "dask", "--scheduler", "localhost"], "scheduler must be an address"),
        (["--memory-limit", "-5"], "memory limit must be > 0"),
        (["--jobs", "-1"], "jobs must be 0 to 1024"),
    ],
)
def test_bad_execution_flags_are_one_line(tmp_path, flags, needle):
    proc = subprocess.run(bench_run_cmd("--planners", "t_over", "--world", "test_hills", *flags), env=bench_env(),
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
