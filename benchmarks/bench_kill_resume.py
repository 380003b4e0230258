"""The kill/resume table: interrupt a real `bench run` every way a campaign can be interrupted,
resume it, and compare with an uninterrupted run of the same campaign.

Each row interrupts the campaign after a few records: SIGTERM, SIGHUP, SIGINT (Ctrl-C), SIGKILL,
a full disk by blocks and by inodes (a small tmpfs: needs root, else the row says "skipped"),
and the folder's lock deleted mid-run (a second resume must be refused: one folder, one owner).
Then `bench run --resume` finishes it. The table prints, per row, the rows missing, extra and
different (every non-timing column) against the uninterrupted run, and whether every stored path
is identical. Target: 0, 0, 0 and identical on every row.

    python benchmarks/bench_kill_resume.py [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.processes import bench_env, bench_run_cmd  # noqa: E402

CAMPAIGN = [
    "--planners", "t_random,t_over,t_sleep", "--planner-param", "t_sleep.seconds=1.0",
    "--smoothers", "none,shortcut", "--world", "test_hills", "--trials", "8", "--jobs", "2",
    "--time-limit", "2", "--quiet",
]
COMPARED = ["run_key", "planner", "trial", "seed", "status", "success", "cost", "length_m",
            "min_clearance_m", "collision_free", "smoothing_fell_back", "error"]
AFTER_RECORDS = 5


def _records(run_dir: Path) -> int:
    with contextlib.suppress(OSError):
        return sum(1 for line in (run_dir / "trials.jsonl").read_bytes().splitlines() if line.strip())
    return 0


def _start(root: Path) -> subprocess.Popen:
    return subprocess.Popen(bench_run_cmd(*CAMPAIGN, "--results-dir", str(root)), env=bench_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_records(root: Path, proc: subprocess.Popen, n: int) -> Path:
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        dirs = [d for d in root.iterdir() if (d / "trials.jsonl").exists()] if root.exists() else []
        if dirs and _records(dirs[0]) >= n:
            return dirs[0]
        if proc.poll() is not None:
            raise RuntimeError(f"the campaign ended early: {proc.communicate()[1][-500:]}")
        time.sleep(0.02)
    raise RuntimeError("the campaign did not get going")


def _resume(run_dir: Path) -> subprocess.CompletedProcess:
    return subprocess.run(bench_run_cmd("--resume", str(run_dir), "--quiet"), env=bench_env(),
                          capture_output=True, text=True, timeout=600)


def _tables(run_dir: Path) -> tuple[pd.DataFrame, dict[str, list]]:
    runs = pd.read_parquet(run_dir / "runs.parquet")[COMPARED].sort_values("run_key").reset_index(drop=True)
    paths = pd.read_parquet(run_dir / "paths.parquet")
    by_key = {k: g.sort_values("index")[["x", "y", "z"]].to_numpy().tolist() for k, g in paths.groupby("run_key")}
    return runs, by_key


def _compare(run_dir: Path, reference: Path) -> dict:
    mine, my_paths = _tables(run_dir)
    ref, ref_paths = _tables(reference)
    missing = len(set(ref.run_key) - set(mine.run_key))
    extra = len(set(mine.run_key) - set(ref.run_key)) + int(mine.run_key.duplicated().sum())
    both = mine.merge(ref, on="run_key", suffixes=("", "_ref"))
    different = 0
    for _, row in both.iterrows():
        if any(not (row[c] == row[f"{c}_ref"] or (pd.isna(row[c]) and pd.isna(row[f"{c}_ref"])))
               for c in COMPARED if c != "run_key"):
            different += 1
    paths_identical = my_paths == ref_paths
    return {"missing": missing, "extra": extra, "different": different, "paths_identical": paths_identical}


@contextlib.contextmanager
def _tmpfs(folder: Path, options: str):
    folder.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                          capture_output=True, text=True, timeout=10)
    if done.returncode != 0:
        raise PermissionError(done.stderr.strip() or "mount failed")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True, timeout=10)


def _fill_blocks(folder: Path) -> Path:
    filler = folder / "filler.bin"
    with open(filler, "wb", buffering=0) as fh, contextlib.suppress(OSError):
        while True:
            fh.write(b"\0" * 65536)
    return filler


def _fill_inodes(folder: Path) -> list[Path]:
    made = []
    with contextlib.suppress(OSError):
        for i in range(1_000_000):
            path = folder / f"inode-{i}"
            path.touch()
            made.append(path)
    return made


def interrupt(work: Path, reference: Path, how: str) -> dict:
    root = work / how
    if how.startswith("disk"):
        options = "size=64m" if how == "disk_blocks" else "size=256m,nr_inodes=4096"
        try:
            mount = _tmpfs(root, options)
        except (PermissionError, OSError) as exc:
            return {"how": how, "skipped": f"cannot mount a tmpfs ({exc})"}
        with mount:
            proc = _start(root)
            run_dir = _wait_for_records(root, proc, AFTER_RECORDS)
            fillers = [_fill_blocks(root)] if how == "disk_blocks" else _fill_inodes(root)
            _, err = proc.communicate(timeout=300)
            stopped = proc.returncode
            for filler in fillers:
                filler.unlink()
            resumed = _resume(run_dir)
            return {"how": how, "stopped_rc": stopped, "stop_line": err.strip().splitlines()[-1:] or [""],
                    "resume_rc": resumed.returncode, **_compare(run_dir, reference)}
    proc = _start(root)
    run_dir = _wait_for_records(root, proc, AFTER_RECORDS)
    second_rc = None
    if how == "deleted_lock":
        (run_dir / "bench.lock").unlink()
        second = _resume(run_dir)
        second_rc = second.returncode if proc.poll() is None else "first run had finished"
        proc.communicate(timeout=600)
    else:
        sig = {"SIGTERM": signal.SIGTERM, "SIGHUP": signal.SIGHUP, "SIGINT": signal.SIGINT,
               "SIGKILL": signal.SIGKILL}[how]
        proc.send_signal(sig)
        proc.communicate(timeout=120)
    stopped = proc.returncode
    time.sleep(0.5)  # a killed run's workers die with it
    resumed = _resume(run_dir)
    row = {"how": how, "stopped_rc": stopped, "resume_rc": resumed.returncode, **_compare(run_dir, reference)}
    if second_rc is not None:
        row["second_owner_rc"] = second_rc  # 2: refused, the folder had an owner
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="seabench-kill-") as tmp:
        work = Path(tmp)
        ref = subprocess.run(bench_run_cmd(*CAMPAIGN, "--results-dir", str(work / "reference")),
                             env=bench_env(), capture_output=True, text=True, timeout=600)
        if ref.returncode != 0:
            raise SystemExit(f"the uninterrupted run failed: {ref.stderr[-1000:]}")
        (reference,) = (work / "reference").iterdir()
        rows = [interrupt(work, reference, how) for how in
                ("SIGTERM", "SIGHUP", "SIGINT", "SIGKILL", "disk_blocks", "disk_inodes", "deleted_lock")]
    if args.json:
        print(json.dumps(rows))
        return
    print(f"{'interruption':<14} {'stop rc':>7} {'resume rc':>9} {'missing':>7} {'extra':>5} "
          f"{'different':>9}  paths")
    for r in rows:
        if "skipped" in r:
            print(f"{r['how']:<14} skipped: {r['skipped']}")
            continue
        note = f"  (a second owner: rc {r['second_owner_rc']})" if "second_owner_rc" in r else ""
        print(f"{r['how']:<14} {r['stopped_rc']:>7} {r['resume_rc']:>9} {r['missing']:>7} {r['extra']:>5} "
              f"{r['different']:>9}  {'identical' if r['paths_identical'] else 'DIFFERENT'}{note}")


if __name__ == "__main__":
    main()
