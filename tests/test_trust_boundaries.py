"""No plugin can change what another trial sees, and the path stored is the path checked.

A planner, a smoother and a metric (tests/plugins/mutators.py) try to write into every array
they are given (start, goal, bounds, seabed, lattice tables, the path); the good planners' rows
must equal those of a campaign without them, at one job and at two, with smoothers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.experiment import Entry, Experiment
from bench.harness import run_experiment
from bench.plugins import load_registry
from tests.test_currents_campaign import stored_paths

PLUGINS = Path(__file__).parent / "plugins"
REGISTRY = load_registry([PLUGINS / "faulty.py", PLUGINS / "mutators.py"])
GOOD = ("t_over", "lattice_optimum", "aco_pso")
COMPARED = ["planner", "trial", "status", "success", "cost", "collision_free", "gap_to_optimum",
            "optimum_cost", "min_clearance_m", "smoothing_fell_back"]


def _campaign(tmp_path: Path, planners: tuple[str, ...], smoothers: tuple[str, ...], jobs: int,
              metrics: tuple[str, ...] | None = None):
    exp = Experiment(
        planners=tuple(Entry(p, {"n_iterations": 8} if p == "aco_pso" else {}) for p in planners),
        worlds=(Entry("test_hills"),), trials=2, time_limit=None, max_iterations=8, jobs=jobs,
        smoothers=tuple(Entry(s) for s in smoothers), metrics=metrics,
    )
    return run_experiment(exp, REGISTRY, tmp_path)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    _, trials = _campaign(tmp_path_factory.mktemp("clean"), GOOD, ("none", "shortcut"), jobs=1,
                          metrics=("clearance",))
    return trials


@pytest.mark.parametrize("jobs", [1, 2])
def test_mutating_plugins_change_no_other_row(tmp_path, clean, jobs) -> None:
    planners = ("t_mutator", *GOOD) if jobs == 1 else (GOOD[0], "t_mutator", *GOOD[1:])
    run_dir, trials = _campaign(tmp_path, planners, ("none", "t_mutating", "shortcut"), jobs,
                                metrics=("clearance", "t_vandal"))
    mutator = trials[trials["planner_id"] == "t_mutator"]
    assert (mutator["status"] == "error").all()
    assert mutator["error"].str.contains("read-only").all(), mutator["error"].tolist()
    assert (trials["vandal_writes"] == 0).all()  # the metric could write nothing, the path included
    smoothed = trials[(trials["smoother"] == "t_mutating") & trials["planner_id"].isin(GOOD)]
    assert smoothed["smoothing_fell_back"].all() and smoothed["smoothing_message"].str.contains("read-only").all()
    good = trials[trials["planner_id"].isin(GOOD) & (trials["smoother"] != "t_mutating")]
    key = ["planner", "trial"]
    mine = good.sort_values(key)[COMPARED].reset_index(drop=True)
    theirs = clean.sort_values(key)[COMPARED].reset_index(drop=True)
    assert mine.equals(theirs), mine.compare(theirs)
    # the stored path is the checked path: it starts at the start, ends at the goal
    paths = stored_paths(run_dir)
    for row in good.itertuples():
        path = paths[row.run_key]
        assert np.allclose(path[0], [1000.0, 4000.0, 1400.0]) and np.allclose(path[-1], [9000.0, 4000.0, 1400.0])


def test_a_smoother_that_exits_or_crashes_costs_its_own_row_only(tmp_path, clean) -> None:
    run_dir, trials = _campaign(tmp_path, ("lattice_optimum",), ("none", "t_exit", "t_segv", "shortcut"), 1,
                                metrics=("clearance",))
    by = trials.set_index(["smoother", "trial"])
    assert by.loc["t_exit", "smoothing_fell_back"].all()  # SystemExit: the planner's path is kept
    assert by.loc["t_exit", "smoothing_message"].str.contains("SystemExit").all()
    assert (by.loc["t_segv", "status"] == "crash").all()
    assert by.loc["t_segv", "error"].str.contains("SIGSEGV").all()
    mine = trials[trials["smoother"].isin(["none", "shortcut"])].sort_values(["planner", "trial"])
    theirs = clean[clean["planner_id"] == "lattice_optimum"].sort_values(["planner", "trial"])
    assert mine[COMPARED].reset_index(drop=True).equals(theirs[COMPARED].reset_index(drop=True))
    # a resume runs the crashed rows again (and only them)
    from bench.harness import completed_keys

    crashed = set(trials.loc[trials["smoother"] == "t_segv", "run_key"])
    assert crashed.isdisjoint(completed_keys(run_dir))
    assert set(trials["run_key"]) - crashed <= completed_keys(run_dir)


def test_only_the_parent_writes_the_journal_and_foreign_records_are_ignored(tmp_path) -> None:
    """A planner writes a forged record into every file it inherited: none reaches the journal.
    Records appended from another campaign are ignored by a resume and by the tables."""
    import warnings

    import pandas as pd

    from bench.harness import run_campaign

    def experiment(seed: int) -> Experiment:
        return Experiment(planners=(Entry("t_forger"), Entry("t_over")), worlds=(Entry("test_hills"),),
                          trials=2, seed=seed, time_limit=None, max_iterations=8, jobs=1)

    mine = run_campaign(experiment(0), REGISTRY, tmp_path / "a").run_dir
    assert b"forged" not in (mine / "trials.jsonl").read_bytes()
    other = run_campaign(experiment(1), REGISTRY, tmp_path / "b").run_dir  # other seeds: other trials
    with open(mine / "trials.jsonl", "ab") as out:
        out.write((other / "trials.jsonl").read_bytes())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        outcome = run_campaign(experiment(0), REGISTRY, tmp_path, resume=mine)
    assert outcome.ran == 0 and outcome.skipped == 4  # the foreign records count for nothing
    assert any("not a trial of this campaign" in str(w.message) for w in caught)
    runs = pd.read_parquet(mine / "runs.parquet")
    assert len(runs) == 4
    assert not set(runs["run_key"]) & set(pd.read_parquet(other / "runs.parquet")["run_key"])


def test_resume_refuses_changed_plugin_code_unless_allowed(tmp_path) -> None:
    """The planner's source changes between a run and its resume: refused in one line naming
    it; with --allow-code-change the new rows carry the new code's hash, the old keep theirs,
    and the manifest keeps both sessions."""
    import json

    import pandas as pd

    from tests.test_cli import _one_line_error, bench

    plugin = tmp_path / "my_planner.py"
    source = (PLUGINS / "faulty.py").read_text()
    plugin.write_text(source)
    args = ("--plugin", str(plugin), "run", "--planners", "t_over", "--world", "test_hills", "--quiet")
    first = bench(*args, "--trials", "2", "--results-dir", str(tmp_path / "r"), cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    run_dir = next((tmp_path / "r").iterdir())
    journal = run_dir / "trials.jsonl"
    lines = journal.read_bytes().splitlines(keepends=True)
    journal.write_bytes(lines[0])  # one trial left to run
    plugin.write_text(source + "\n# a changed planner\n")
    resume = ("--plugin", str(plugin), "run", "--resume", str(run_dir), "--quiet")
    line = _one_line_error(bench(*resume, cwd=tmp_path))
    assert "the code of planner 't_over' changed" in line and "my_planner.py" in line, line
    allowed = bench(*resume, "--allow-code-change", cwd=tmp_path)
    assert allowed.returncode == 0, allowed.stderr
    hashes = pd.read_parquet(run_dir / "runs.parquet").sort_values("trial")["code_hash"].tolist()
    assert len(hashes) == 2 and hashes[0] != hashes[1] and all(hashes)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    first_hash = manifest["code"]["planner 't_over'"]["sha256"]
    assert manifest["resumes"][-1]["code"]["planner 't_over'"]["sha256"] not in (first_hash, None)


def test_no_process_a_planner_leaves_behind_outlives_its_trial(tmp_path) -> None:
    """A process in a session of its own escapes the worker's process group, not the worker: the
    worker is a child subreaper and kills what is left of its trials."""
    import re
    import time

    from tests.processes import alive

    _, trials = _campaign(tmp_path, ("t_orphaner",), ("none",), 1)
    pids = [int(m) for m in re.findall(r"left pid (\d+) behind", " ".join(trials["error"]))]
    assert len(pids) == 2
    deadline = time.monotonic() + 10
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in pids if alive(p)]
