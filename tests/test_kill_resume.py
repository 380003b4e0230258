"""`kill -9` of a real `bench run` mid-campaign, then `--resume`: nothing lost, nothing twice."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd

from bench.storage import load_trials
from tests.processes import alive, bench_env, bench_run_cmd, children

CAMPAIGN = [
    "--planners", "t_random,t_over,t_sleep", "--planner-param", "t_sleep.seconds=0.25",
    "--world", "test_hills", "--trials", "8", "--jobs", "2", "--time-limit", "2", "--quiet",
]
COMPARED = ["run_key", "planner", "trial", "seed", "status", "success", "length_m", "min_clearance_m"]










def _journal_keys(run_dir: Path) -> list[str]:
    keys = []
    for line in (run_dir / "trials.jsonl").read_text().splitlines():
        try:
            keys.append(json.loads(line)["row"]["run_key"])
        except json.JSONDecodeError:  # the torn line a kill may leave
            continue
    return keys


def test_sigkill_then_resume_equals_an_uninterrupted_run(tmp_path):
    reference = subprocess.run(bench_run_cmd(*CAMPAIGN, "--results-dir", str(tmp_path / "ref")), env=bench_env(),
                               capture_output=True, text=True, timeout=180)
    assert reference.returncode == 0, reference.stderr
    (ref_dir,) = (tmp_path / "ref").iterdir()

    killed_root = tmp_path / "killed"
    proc = subprocess.Popen(bench_run_cmd(*CAMPAIGN, "--results-dir", str(killed_root)), env=bench_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    run_dir = None
    while time.monotonic() < deadline:  # kill once the sleepy trials are under way
        journals = list(killed_root.glob("*/trials.jsonl"))
        if journals and len(journals[0].read_text().splitlines()) >= 18:
            run_dir = journals[0].parent
            break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    assert run_dir is not None, "the campaign did not get going"
    workers = children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    before = _journal_keys(run_dir)
    assert 18 <= len(before) < 24  # really interrupted mid-campaign
    time.sleep(0.5)
    assert workers and not [p for p in workers if alive(p)]  # no orphans

    resumed = subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                             capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr
    keys = _journal_keys(run_dir)
    assert len(keys) == len(set(keys)) == 24  # no trial missing, none run twice
    assert keys[: len(before)] == before  # finished trials were kept, not redone

    final = load_trials(run_dir)[COMPARED].sort_values("run_key").reset_index(drop=True)
    expected = load_trials(ref_dir)[COMPARED].sort_values("run_key").reset_index(drop=True)
    pd.testing.assert_frame_equal(final, expected)
    assert final.success.all()
