"""`kill -9` of a real `bench run` mid-campaign, then `--resume`: nothing lost, nothing twice."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from bench.storage import load_trials
from tests.processes import alive, bench_env, bench_run_cmd, children, mounted_tmpfs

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


def _start(root: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(bench_run_cmd(*CAMPAIGN, *extra, "--results-dir", str(root)), env=bench_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(root: Path, proc: subprocess.Popen, records: int) -> Path:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        journals = list(root.glob("*/trials.jsonl"))
        if journals and len(journals[0].read_text().splitlines()) >= records:
            return journals[0].parent
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("the campaign did not get going")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_stop_like_ctrl_c_and_resume_completes(tmp_path, sig):
    proc = _start(tmp_path)
    run_dir = _wait_for(tmp_path, proc, 6)
    workers = children(proc.pid)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and f"interrupted: {sig.name}" in err and "resume with" in err
    saved = load_trials(run_dir)  # the tables were written before exiting
    keys = _journal_keys(run_dir)
    assert 6 <= len(saved) == len(keys) < 24 and saved.run_key.is_unique
    time.sleep(0.5)
    assert workers and not [p for p in workers if alive(p)]
    resumed = subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                             capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr
    final = _journal_keys(run_dir)
    assert len(final) == len(set(final)) == 24 and final[: len(keys)] == keys


def test_two_resumes_of_one_folder_cannot_run_at_once(tmp_path):
    proc = _start(tmp_path, "--planner-param", "t_sleep.seconds=1.0")
    run_dir = _wait_for(tmp_path, proc, 3)
    workers = children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 30
    while [p for p in workers if alive(p)] and time.monotonic() < deadline:
        time.sleep(0.05)  # the killed run's workers die with it (and release the folder)
    first = subprocess.Popen(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = run_dir / "bench.lock"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # until the first resume holds the lock
        if lock.exists() and lock.read_text().split()[:1] == [str(first.pid)]:
            break
        assert first.poll() is None, first.communicate()
        time.sleep(0.02)
    second = subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                            capture_output=True, text=True, timeout=120)
    lines = [x for x in second.stderr.splitlines() if x.strip()]
    assert second.returncode == 2 and len(lines) == 1 and "in use by another bench process" in lines[0], second.stderr
    assert first.wait(timeout=180) == 0, first.communicate()
    keys = _journal_keys(run_dir)
    assert len(keys) == len(set(keys)) == 24  # nothing ran twice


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


@pytest.fixture
def small_disk(tmp_path):
    """A 16 MB tmpfs (root needed; skipped where it cannot be mounted)."""
    yield from mounted_tmpfs(tmp_path / "disk", "size=16m")


def _fill(folder: Path) -> Path:
    """Take every free byte of the file system `folder` is on."""
    filler = folder / "filler.bin"
    with open(filler, "wb", buffering=0) as fh:  # unbuffered: closing has nothing left to flush
        block = b"\0" * 65536
        try:
            while True:
                fh.write(block)
        except OSError:
            pass
    return filler


def test_disk_full_mid_campaign_stops_cleanly_and_resume_completes(tmp_path, small_disk):
    slow = ("--planner-param", "t_sleep.seconds=0.5")
    reference = subprocess.run(bench_run_cmd(*CAMPAIGN, *slow, "--results-dir", str(tmp_path / "ref")),
                               env=bench_env(), capture_output=True, text=True, timeout=180)
    assert reference.returncode == 0, reference.stderr
    (ref_dir,) = (tmp_path / "ref").iterdir()
    proc = _start(small_disk, *slow)
    run_dir = _wait_for(small_disk, proc, 4)
    filler = _fill(small_disk)
    out, err = proc.communicate(timeout=120)
    lines = [x for x in err.splitlines() if x.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "disk full" in lines[0] and "--resume" in lines[0], err
    before = _journal_keys(run_dir)
    assert 4 <= len(before) < 24
    assert not list(run_dir.glob("*.tmp")) and not list(run_dir.glob("worlds/*.tmp"))
    filler.unlink()
    resumed = subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                             capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr
    keys = _journal_keys(run_dir)
    assert len(keys) == len(set(keys)) == 24 and keys[: len(before)] == before
    final = load_trials(run_dir)[COMPARED].sort_values("run_key").reset_index(drop=True)
    expected = load_trials(ref_dir)[COMPARED].sort_values("run_key").reset_index(drop=True)
    pd.testing.assert_frame_equal(final, expected)


def test_a_deleted_lock_file_does_not_let_a_second_process_in(tmp_path):
    """Deleting bench.lock while a run owns the folder: a resume is still refused, one line,
    and no trial runs twice."""
    proc = _start(tmp_path, "--planner-param", "t_sleep.seconds=1.9", "--trials", "20")  # 20 s at least
    run_dir = _wait_for(tmp_path, proc, 3)
    (run_dir / "bench.lock").unlink()
    second = subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                            capture_output=True, text=True, timeout=120)
    assert proc.poll() is None, "the first run ended before the second tried: nothing was tested"
    lines = [x for x in second.stderr.splitlines() if x.strip()]
    assert second.returncode == 2 and len(lines) == 1 and "in use by another bench process" in lines[0], second.stderr
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    keys = _journal_keys(run_dir)
    assert len(keys) == len(set(keys)) == 60  # nothing ran twice


@pytest.fixture
def few_inodes(tmp_path):
    """A tmpfs of 64 MB but 400 inodes (root needed; skipped where it cannot be mounted)."""
    yield from mounted_tmpfs(tmp_path / "inodes", "size=64m,nr_inodes=400")


def _take_inodes_until_exit(folder: Path, proc: subprocess.Popen) -> list[Path]:
    """Every free inode, as empty files, and each one freed (a log dropped) as it frees, until
    `proc` exits: its workers cannot create their logs any more."""
    taken: list[Path] = []
    while proc.poll() is None:
        path = folder / f"inode-{len(taken)}"
        try:
            path.touch(exist_ok=False)
            taken.append(path)
        except OSError:
            time.sleep(0.002)
    return taken


def test_no_free_inode_mid_campaign_stops_cleanly_and_resume_completes(tmp_path, few_inodes):
    """Workers that cannot create their log file: one line, exit 2, no trial recorded as a
    crash or as 'not run'; the resume runs what is missing and equals an uninterrupted run."""
    reference = subprocess.run(bench_run_cmd(*CAMPAIGN, "--results-dir", str(tmp_path / "ref")),
                               env=bench_env(), capture_output=True, text=True, timeout=180)
    assert reference.returncode == 0, reference.stderr
    (ref_dir,) = (tmp_path / "ref").iterdir()
    proc = _start(few_inodes)
    run_dir = _wait_for(few_inodes, proc, 4)
    taken = _take_inodes_until_exit(few_inodes, proc)
    out, err = proc.communicate(timeout=120)
    lines = [x for x in err.splitlines() if x.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "disk full" in lines[0] and "--resume" in lines[0], err
    before = _journal_keys(run_dir)
    statuses = [json.loads(line)["row"]["status"] for line in (run_dir / "trials.jsonl").read_text().splitlines()]
    assert 4 <= len(before) <= 24 and not {"crash", "error"} & set(statuses)
    for path in taken:
        path.unlink()
    resumed = subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                             capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr
    keys = _journal_keys(run_dir)
    assert len(keys) == len(set(keys)) == 24 and keys[: len(before)] == before
    final = load_trials(run_dir)[COMPARED].sort_values("run_key").reset_index(drop=True)
    expected = load_trials(ref_dir)[COMPARED].sort_values("run_key").reset_index(drop=True)
    pd.testing.assert_frame_equal(final, expected)
