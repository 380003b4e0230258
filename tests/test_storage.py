"""The results folder under faults: a second process, torn and foreign journal lines, a full disk,
100,000 trials in bounded memory, and column types that do not depend on what the trials did."""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
import uuid
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench import Planner, PlannerCapabilities, PlanResult, PlanStatus, storage
from bench.errors import UsageError
from bench.executor import Limits, LocalExecutor
from bench.problem import Budget
from bench.schema import RowSchema
from bench.trial import Component, Trial
from bench.worker import TrialContext, WorkItem
from tests.conftest import hill_world
from tests.processes import mounted_tmpfs

ROOT = Path(__file__).resolve().parents[1]


def _row(i: int, ok: bool = True, world: str = "w", planner: str | None = None) -> dict:
    return {
        "run_key": f"k{i:07d}", "planner": planner or f"p{i % 3}", "planner_id": "aco",
        "planner_params": "{}", "world": world, "world_id": "paper", "world_params": "{}",
        "trial": i // 3 + 1, "seed": 1000 + i, "status": "exact" if ok else "failed", "success": ok,
        "collision_free": ok, "planning_time_s": 0.5 + i, "cpu_time_s": 0.25, "prepare_time_s": 0.0,
        "compile_time_s": None, "iterations": 100.0 if ok else None,
        "length_m": 22000.0 + i if ok else None, "length_km": 22.0 + i / 1000 if ok else None,
        "n_waypoints": 3 if ok else 0, "error": "" if ok else "no path found",
    }


def _record(i: int, ok: bool = True, **kw) -> dict:
    return {
        "row": _row(i, ok, **kw),
        "path": [[0.0, 0.0, 100.0 + i], [1.0, 2.0, 3.0], [5.0, 5.0, 5.0]] if ok else None,
        "progress": {"iteration": [1, 2], "time_s": [0.1, 0.2], "best_cost": [None, 22000.0 + i]} if ok else None,
    }


def _write_journal(run_dir: Path, lines: list[str | bytes]) -> Path:
    run_dir.mkdir(parents=True, exist_ok=True)
    data = b"".join(x if isinstance(x, bytes) else x.encode() for x in lines)
    (run_dir / storage.JOURNAL).write_bytes(data)
    return run_dir


def _line(record: dict) -> str:
    return json.dumps(record) + "\n"


def _child(code: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})


# -- the lock -------------------------------------------------------------------------------------------
def _in_child(fn) -> tuple[int, str]:
    """Run `fn() -> str` in a forked process (a real second process); its pid and its answer."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        os.close(read)
        try:
            answer = fn()
        except BaseException as exc:
            answer = f"{type(exc).__name__}: {exc}"
        os.write(write, answer.encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as fh:
        answer = fh.read()
    os.waitpid(pid, 0)
    return pid, answer


def _try_lock(run_dir: Path):
    def attempt() -> str:
        try:
            with storage.RunLock(run_dir):
                return "acquired"
        except storage.RunLocked as exc:
            return f"refused: {exc}"
    return attempt


def test_a_second_process_is_refused_with_one_line_naming_the_folder(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with storage.RunLock(run_dir):
        _, answer = _in_child(_try_lock(run_dir))
    assert answer.startswith("refused: "), answer
    assert "\n" not in answer and str(run_dir) in answer and f"pid {os.getpid()}" in answer
    assert _in_child(_try_lock(run_dir))[1] == "acquired"  # released on exit


def test_the_lock_dies_with_its_holder(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    ready_r, ready_w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the holder
        storage.RunLock(run_dir).acquire()
        os.write(ready_w, b"held")
        time.sleep(60)
        os._exit(0)
    try:
        assert os.read(ready_r, 4) == b"held"
        with pytest.raises(storage.RunLocked, match=f"in use by another bench process \\(pid {pid} "):
            storage.RunLock(run_dir).acquire()
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        with storage.RunLock(run_dir) as lock:  # the kernel dropped the dead holder's lock
            assert lock.held
    finally:
        with contextlib.suppress(ProcessLookupError, ChildProcessError):
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        os.close(ready_r)
        os.close(ready_w)


# -- journal repair ---------------------------------------------------------------------------------------
def test_damaged_lines_are_skipped_with_a_warning_naming_each(tmp_path: Path) -> None:
    good = [_record(i) for i in range(4)]
    lines = [
        _line(good[0]),
        "this is not json\n",                                      # 2: garbage
        '["a", "list"]\n',                                         # 3: foreign JSON
        _line({"row": {"planner": "x", "world": "w", "trial": 1}}),  # 4: no run_key
        _line({**good[1], "row": {**good[1]["row"], "trial": "one"}}),  # 5: wrong type
        _line({**good[1], "path": [[1, 2], [3, 4]]}),              # 6: path not x, y, z
        _line({**good[1], "progress": {"iteration": [1], "time_s": [], "best_cost": [1]}}),  # 7: ragged
        b"\xff\xfe broken utf-8\n",                                # 8: not UTF-8
        b"\x00\x00\x00\x00\n",                                     # 9: zeros (a crash on ext4)
        _line({**good[1], "row": {**good[1]["row"], "success": "yes"}}),  # 10: not a bool
        _line(good[1]),
        _line(good[2]),
        _line({**good[0], "row": {**good[0]["row"], "status": "failed", "success": False}}),  # last wins
        _line(good[3])[:40],                                       # 14: torn by a kill
    ]
    run_dir = _write_journal(tmp_path / "run", lines)
    with pytest.warns(storage.JournalWarning) as caught:
        records = storage.read_journal(run_dir)
    named = {int(str(w.message).split(":")[1]) for w in caught if str(w.message).count(":") >= 2
             and str(w.message).split(":")[1].isdigit()}
    assert named == {2, 3, 4, 5, 6, 7, 8, 9, 10, 14}
    assert [r["row"]["run_key"] for r in records] == ["k0000000", "k0000001", "k0000002", "k0000000"]
    with pytest.warns(storage.JournalWarning):
        trials = storage.finalize(run_dir)
    assert list(trials["run_key"]) == ["k0000000", "k0000001", "k0000002"]
    assert trials.set_index("run_key").loc["k0000000", "status"] == "failed"  # the last record won

    with pytest.warns(storage.JournalWarning, match="dropped an incomplete last line"):
        journal = storage.Journal(run_dir)  # repairs the torn tail, then appends on its own line
    journal.append(_row(3), np.array(good[3]["path"]), None)
    journal.close()
    with pytest.warns(storage.JournalWarning):
        assert [r["row"]["run_key"] for r in storage.read_journal(run_dir)][-1] == "k0000003"
    assert (run_dir / storage.JOURNAL).read_bytes().endswith(b"\n")


_JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers(min_value=-(10**30), max_value=10**30)
    | st.text(st.characters(), max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=4),
    max_leaves=20,
)


def _same(a: object, b: object) -> bool:
    """Equal values of equal types all the way down (NaN equals NaN, 1 is not 1.0)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    return a == b


def _assert_read_as_json_reads(line: bytes) -> None:
    """`loads_line` gives what json.loads gives (values and types), or fails as it fails."""
    try:
        expected = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        with pytest.raises(type(exc)):
            storage.loads_line(line)
        return
    assert _same(storage.loads_line(line), expected)


@settings(max_examples=400, deadline=None)
@given(_JSON_VALUES, st.booleans())
def test_journal_lines_read_exactly_as_the_json_module_reads_them(value: object, ascii_only: bool) -> None:
    """The fast reader (orjson where it agrees) gives json.loads's values and types, NaN, inf,
    huge integers and lone surrogates included, and fails where it fails."""
    line = json.dumps(value, ensure_ascii=ascii_only).encode("utf-8", "surrogatepass")
    _assert_read_as_json_reads(line)


@pytest.mark.parametrize("line", [b'{"a":99999999999999999999}', b'{"a":-9223372036854775809}', b'{"a":1e400}',
                                  b'{"a":NaN,"b":-Infinity}', b'{"a":"\\ud800"}', b'{"a":1,"a":2.5}',
                                  b'{"a":-0.0,"b":5e-324}', b'\xff\xfe', b"[1, 2", b""])
def test_journal_line_edge_cases_read_as_json_reads_them(line: bytes) -> None:
    _assert_read_as_json_reads(line)


def test_many_damaged_lines_give_a_bounded_number_of_warnings(tmp_path: Path) -> None:
    run_dir = _write_journal(tmp_path / "run", ["junk\n"] * 500 + [_line(_record(1))])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert len(storage.read_journal(run_dir)) == 1
    assert len(caught) == storage.MAX_LINE_WARNINGS + 1 and "490 more" in str(caught[-1].message)


def test_a_declared_schema_refuses_undeclared_columns(tmp_path: Path) -> None:
    run_dir = _write_journal(tmp_path / "run", [_line(_record(0)),
                                                _line({**_record(1), "row": {**_row(1), "rogue": 1}})])
    storage.write_schema(run_dir, storage.default_schema())
    with pytest.warns(storage.JournalWarning, match="undeclared column 'rogue'"):
        assert storage.completed_keys(run_dir) == {"k0000000"}  # k0000001 will be run again


# -- types ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("declared", [True, False])
def test_an_all_failed_run_has_the_dtypes_of_a_successful_one(tmp_path: Path, declared: bool) -> None:
    frames = {}
    for kind, ok in (("ok", True), ("failed", False)):
        run_dir = _write_journal(tmp_path / kind, [_line(_record(i, ok)) for i in range(6)])
        if declared:
            storage.write_schema(run_dir, storage.default_schema())
        storage.write_tables(run_dir)
        frames[kind] = {n: pd.read_parquet(run_dir / n) for n in
                        ("runs.parquet", "paths.parquet", "progress.parquet")}
    for name in frames["ok"]:
        pd.testing.assert_series_equal(frames["ok"][name].dtypes, frames["failed"][name].dtypes)
    runs = frames["failed"]["runs.parquet"]
    assert runs["n_waypoints"].dtype == np.int64 and runs["success"].dtype == bool
    assert runs["length_m"].isna().all() and (runs["error"] == "no path found").all()
    if declared:  # every declared column, even those no row mentions
        assert list(runs.columns) == storage.default_schema().names


def test_tables_hold_every_value_of_the_journal(tmp_path: Path) -> None:
    records = [_record(i, ok=i % 2 == 0, world="b" if i < 3 else "a") for i in range(8)]
    run_dir = _write_journal(tmp_path / "run", [_line(r) for r in reversed(records)])
    trials = storage.finalize(run_dir)
    expected = sorted((r["row"] for r in records), key=lambda r: (r["world"], r["planner"], r["trial"]))
    assert list(trials["run_key"]) == [r["run_key"] for r in expected]
    for col in ("seed", "planning_time_s", "status", "success"):
        assert trials[col].tolist() == [r[col] for r in expected]
    paths = pd.read_parquet(run_dir / "paths.parquet")
    for r in records:
        got = paths[paths.run_key == r["row"]["run_key"]].sort_values("index")[["x", "y", "z"]].to_numpy()
        np.testing.assert_array_equal(got, np.asarray(r["path"] or np.empty((0, 3))))
    progress = pd.read_parquet(run_dir / "progress.parquet")
    assert len(progress) == 2 * sum(r["progress"] is not None for r in records)
    assert progress["best_cost"].isna().sum() == len(progress) // 2  # None is NaN, not lost
    csv = pd.read_csv(run_dir / "runs.csv")
    assert list(csv["run_key"]) == list(trials["run_key"])


# -- atomic files, stale temporaries, the journal fallback --------------------------------------------------
def test_a_failed_atomic_write_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "config.json"
    storage.write_json_atomic(target, {"v": 1})
    with pytest.raises(RuntimeError), storage.atomic_write(target) as fh:
        fh.write(b"half")
        raise RuntimeError("killed here")
    assert json.loads(target.read_text()) == {"v": 1}
    assert not storage.temp_path(target).exists()


def test_stale_temporary_files_are_removed_when_tables_are_written(tmp_path: Path) -> None:
    run_dir = _write_journal(tmp_path / "run", [_line(_record(0))])
    (run_dir / "worlds").mkdir()
    stale = [run_dir / "runs.parquet.tmp", run_dir / "manifest.json.tmp", run_dir / "worlds" / "w.npz.tmp"]
    foreign = run_dir / "notes.txt.tmp"  # not ours: left alone
    for path in (*stale, foreign):
        path.write_text("half-written")
    storage.write_tables(run_dir)
    assert not any(p.exists() for p in stale) and foreign.exists()


def test_worlds_are_saved_atomically_under_safe_names(tmp_path: Path) -> None:
    world = hill_world()
    for label in ("hills", "../../escaped", "Hills.v2"):
        npz = storage.save_world(tmp_path, label, world, {"world": "hills"})
        assert npz.parent == tmp_path / "worlds" and storage.world_file(tmp_path, label) == npz
        with np.load(npz) as data:
            np.testing.assert_array_equal(data["z"], world.heightfield.z)
        assert json.loads(npz.with_suffix(".json").read_text())["label"] == label
    assert not list(tmp_path.glob("*.tmp")) and not (tmp_path.parent / "escaped.npz").exists()
    assert len(list((tmp_path / "worlds").glob("*.npz"))) == 3


def test_reading_falls_back_to_the_journal(tmp_path: Path) -> None:
    run_dir = _write_journal(tmp_path / "run", [_line(_record(i)) for i in range(5)])
    reference = storage.finalize(run_dir)
    (run_dir / "runs.parquet").unlink()
    with pytest.warns(storage.JournalWarning, match="missing"):
        pd.testing.assert_frame_equal(storage.load_trials(run_dir), reference)
    (run_dir / "runs.parquet").write_bytes(b"PAR1 garbage")
    with pytest.warns(storage.JournalWarning, match="corrupt"):
        pd.testing.assert_frame_equal(storage.load_tables(run_dir).trials, reference)
    (run_dir / "runs.parquet").write_bytes(b"PAR1 garbage")
    with storage.RunLock(run_dir), pytest.warns(storage.JournalWarning):  # a run owns the folder
        pd.testing.assert_frame_equal(storage.load_trials(run_dir), reference)
    assert (run_dir / "runs.parquet").read_bytes() == b"PAR1 garbage"  # its files were left alone
    (run_dir / storage.JOURNAL).unlink()
    with pytest.raises(UsageError, match="corrupt"):
        storage.load_trials(run_dir)


def test_disk_full_is_recognised_through_wrappers() -> None:
    full = OSError(errno.ENOSPC, "No space left on device")
    assert storage.is_disk_full(full) and storage.is_disk_full(OSError(errno.EDQUOT, "quota"))
    assert storage.is_disk_full(OSError("IOError: [Errno 28] No space left on device"))  # pyarrow
    try:
        try:
            raise full
        except OSError as exc:
            raise RuntimeError("worker failed") from exc
    except RuntimeError as wrapped:
        assert storage.is_disk_full(wrapped)
    assert not storage.is_disk_full(OSError(errno.EACCES, "Permission denied"))
    assert not storage.is_disk_full(ValueError("no"))


# -- a full disk (a small tmpfs) ------------------------------------------------------------------------------
@pytest.fixture
def small_disk(tmp_path: Path):
    yield from mounted_tmpfs(tmp_path / "disk", "size=1m")


def _fill(folder: Path) -> Path:
    """Take every free block of the file system (unbuffered, so nothing fails later on close)."""
    filler = folder / f"filler-{uuid.uuid4().hex}"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        with contextlib.suppress(OSError):
            while True:
                os.write(fd, b"\0" * 4096)
    finally:
        os.close(fd)
    return filler


def test_a_full_disk_loses_nothing_and_leaves_no_torn_or_temporary_file(small_disk: Path) -> None:
    run_dir = small_disk / "run"
    run_dir.mkdir()
    storage.write_json_atomic(run_dir / "config.json", {"v": 1})
    journal = storage.Journal(run_dir, sync_interval_s=0.0)
    for i in range(3):
        journal.append(_row(i), np.zeros((3, 3)), None)
    storage.write_tables(run_dir)
    filler = _fill(small_disk)
    big_path = np.random.default_rng(0).uniform(0, 1e4, (20_000, 3))  # about 1 MB of JSON
    with pytest.raises(storage.DiskFullError) as info:
        journal.append(_row(3), big_path, None)
    assert storage.is_disk_full(info.value) and "\n" not in str(info.value)
    lines = (run_dir / storage.JOURNAL).read_bytes().splitlines(keepends=True)
    assert len(lines) == 3 and all(line.endswith(b"\n") and json.loads(line) for line in lines)
    with pytest.raises(storage.DiskFullError):
        storage.write_json_atomic(run_dir / "config.json", {"v": 2, "pad": "x" * 2_000_000})
    assert json.loads((run_dir / "config.json").read_text()) == {"v": 1}
    with pytest.raises(storage.DiskFullError):
        storage.save_world(run_dir, "w", hill_world(cell=50.0), {})
    for i in range(3, 6):  # the journal fits small records in what is left? make sure it does not
        with contextlib.suppress(storage.DiskFullError):
            journal.append(_row(i), big_path, None)
    before = pd.read_parquet(run_dir / "runs.parquet")
    with contextlib.suppress(storage.DiskFullError):  # tables may or may not fit in the slack
        storage.write_tables(run_dir)
    assert not [p for p in run_dir.rglob("*.tmp")]
    pd.testing.assert_frame_equal(pd.read_parquet(run_dir / "runs.parquet").iloc[:3], before)
    filler.unlink()
    journal.close()
    assert storage.write_tables(run_dir) == len(storage.read_journal(run_dir)) >= 3


# -- bounded memory --------------------------------------------------------------------------------------------
N_BIG = 100_000
MEMORY_BOUND_MB = 200  # the pre-streaming finalize grew by about 610 MB on this journal


def test_100k_trials_are_written_in_bounded_memory(tmp_path: Path) -> None:
    run_dir = tmp_path / "big"
    run_dir.mkdir()
    t0 = time.perf_counter()
    templates = []  # one rendered record per outcome, with sentinels replaced line by line
    for ok in (False, True):
        record = _record(0, ok)
        record["row"].update(run_key="@KEY@", planner="@P@", trial=987654321, seed=123456789)
        templates.append(_line(record).replace('"@KEY@"', '"k%07d"').replace('"@P@"', '"p%d"')
                         .replace("987654321", "%d").replace("123456789", "%d"))  # in this order
    with open(run_dir / storage.JOURNAL, "w") as fh:
        for i in range(N_BIG):
            fh.write(templates[i % 3 != 0] % (i, i % 4, i // 4 + 1, i))
    measure = _child(f"""
        import resource, sys
        from pathlib import Path
        from bench import storage
        warm = Path({str(tmp_path / "warm")!r}); warm.mkdir()
        (warm / storage.JOURNAL).write_text(open({str(run_dir / storage.JOURNAL)!r}).readline())
        storage.write_tables(warm)  # imports and first-use allocations out of the measurement
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        n = storage.write_tables(Path({str(run_dir)!r}))
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(n, (peak - base) / 1024)
    """, timeout=120)
    assert measure.returncode == 0, measure.stderr
    n, grown_mb = measure.stdout.split()
    assert int(n) == N_BIG
    assert float(grown_mb) < MEMORY_BOUND_MB, f"finalize grew by {grown_mb} MB"
    runs = pd.read_parquet(run_dir / "runs.parquet", columns=["run_key", "success"])
    assert len(runs) == N_BIG and runs["run_key"].is_unique and runs["success"].sum() == N_BIG * 2 // 3
    assert len(pd.read_parquet(run_dir / "paths.parquet", columns=["x"])) == 3 * runs["success"].sum()
    print(f"100k trials: {time.perf_counter() - t0:.1f} s, grew {grown_mb} MB")


def test_row_schema_round_trips_through_schema_json(tmp_path: Path) -> None:
    schema = storage.default_schema()
    storage.write_schema(tmp_path, schema)
    back = storage.read_schema(tmp_path)
    assert isinstance(back, RowSchema) and back.to_json() == schema.to_json()
    (tmp_path / storage.SCHEMA_FILE).write_text("{broken")
    with pytest.warns(storage.JournalWarning, match="inferred"):
        assert storage.read_schema(tmp_path) is None


# -- no write inside a results folder follows a link ------------------------------------------------------
SECRET = b"a file outside the results folder\n"


def _outside(tmp_path: Path) -> Path:
    target = tmp_path / "outside" / "secret.txt"
    target.parent.mkdir(exist_ok=True)
    target.write_bytes(SECRET)
    return target


def _append_one(run_dir: Path) -> None:
    journal = storage.Journal(run_dir)
    try:
        journal.append(_row(1), None, None)
    finally:
        journal.close()


PLANTED = {  # the link bench would write through -> what writes there
    storage.LOCK_FILE: lambda run: storage.RunLock(run).acquire().release(),
    "config.json.tmp": lambda run: storage.write_json_atomic(run / "config.json", {"v": 1}),
    "schema.json.tmp": lambda run: storage.write_schema(run, storage.default_schema()),
    "runs.parquet.tmp": storage.write_tables,
    "runs.csv.tmp": storage.write_tables,
    "out/paths.parquet.tmp": lambda run: storage.write_tables(run, run / "out"),
    storage.JOURNAL: _append_one,
    "worlds/hills.npz.tmp": lambda run: storage.save_world(run, "hills", hill_world(), {}),
    "worlds/hills.json.tmp": lambda run: storage.save_world(run, "hills", hill_world(), {}),
}


@pytest.mark.parametrize("name", list(PLANTED))
def test_a_link_planted_where_bench_writes_is_never_followed(tmp_path: Path, name: str) -> None:
    """A symbolic link in a results folder (bench.lock, a temporary file, the journal) would
    make bench (as root) overwrite or truncate its target: the target stays as it was."""
    run_dir = _write_journal(tmp_path / "run", [_line(_record(0))])
    target = _outside(tmp_path)
    link = run_dir / name
    link.parent.mkdir(parents=True, exist_ok=True)
    link.unlink(missing_ok=True)
    link.symlink_to(target)
    with contextlib.suppress(storage.LinkRefused):  # refused, or the link replaced: never followed
        PLANTED[name](run_dir)
    assert target.read_bytes() == SECRET


@pytest.mark.parametrize("sub", ["worlds", "logs", "tables"])
def test_a_linked_folder_inside_a_results_folder_is_refused(tmp_path: Path, sub: str) -> None:
    run_dir = _write_journal(tmp_path / "run", [_line(_record(0))])
    outside = tmp_path / "outside"
    outside.mkdir()
    (run_dir / sub).symlink_to(outside, target_is_directory=True)
    with storage.RunLock(run_dir):
        with pytest.raises(storage.LinkRefused, match=f"{sub} is a symbolic link") as info:
            if sub == "worlds":
                storage.save_world(run_dir, "hills", hill_world(), {})
            else:
                storage.make_folder(run_dir / sub)
        assert "\n" not in str(info.value)
        with pytest.raises(storage.LinkRefused):  # and no file below it, however it is named
            storage.open_in_run(run_dir / sub / "k.log", os.O_WRONLY | os.O_CREAT)
    assert not list(outside.iterdir())


def test_a_results_folder_that_is_a_link_is_refused(tmp_path: Path) -> None:
    run_dir = _write_journal(tmp_path / "run", [_line(_record(0))])
    link = tmp_path / "link"
    link.symlink_to(run_dir, target_is_directory=True)
    with pytest.raises(storage.LinkRefused, match="is a symbolic link: pass the folder itself"):
        storage.RunLock(link).acquire()
    with storage.RunLock(run_dir) as lock:  # the folder itself is fine
        assert lock.held


def test_deleting_the_lock_file_does_not_free_the_folder(tmp_path: Path) -> None:
    """The lock is the open folder itself: deleting or replacing bench.lock changes nothing."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with storage.RunLock(run_dir):
        (run_dir / storage.LOCK_FILE).unlink()
        _, answer = _in_child(_try_lock(run_dir))
        assert answer.startswith("refused: ") and "in use by another bench process" in answer, answer
        (run_dir / storage.LOCK_FILE).write_text("not a lock\n")
        _, answer = _in_child(_try_lock(run_dir))
        assert answer.startswith("refused: ") and "\n" not in answer, answer
    assert _in_child(_try_lock(run_dir))[1] == "acquired"


# -- a worker that cannot write its log ------------------------------------------------------------------------
class _Prints(Planner):
    capabilities = PlannerCapabilities(counts_iterations=False)

    def solve(self, problem, ptc):
        print("planning")
        return PlanResult(PlanStatus.FAILED, message="no path")


def _run_logged(log_dir: Path, n: int = 3) -> tuple[list, list[str]]:
    world = hill_world()
    ctx = TrialContext(RowSchema.with_metrics([]), [], 50.0, {"hills": world}, {"p": _Prints()})
    items = [WorkItem(Trial(Component("hills"), Component("p"), i + 1, i, Budget(1.0))) for i in range(n)]
    got: list = []
    executor = LocalExecutor(ctx, 1, lambda _: Limits(5, 5, 5), lambda _: False, None, log_dir)
    try:
        executor.run(items, got.append)
    finally:
        executor.shutdown()
    return got, [item.trial.key for item in items]


def test_a_log_that_cannot_be_made_stops_the_run_instead_of_recording_a_crash(tmp_path: Path) -> None:
    """A worker that cannot open its log (here: a link in its place, then a missing folder) is
    the results folder's failure: one line, and no trial recorded as a crash."""
    logs = tmp_path / "run" / "logs"
    logs.mkdir(parents=True)
    got, keys = _run_logged(logs, 1)
    assert [r.row["status"] for r in got] == ["failed"]
    assert (logs / f"{keys[0]}.log").read_text() == "planning\n"  # the log, through its descriptor
    target = _outside(tmp_path)
    (logs / f"{keys[0]}.log").unlink()
    (logs / f"{keys[0]}.log").symlink_to(target)
    with pytest.raises(storage.LinkRefused, match=f"{keys[0]}.log is a symbolic link") as info:
        _run_logged(logs)
    assert target.read_bytes() == SECRET and "\n" not in str(info.value)
    with pytest.raises(storage.FolderWriteError):
        _run_logged(tmp_path / "gone" / "logs")


@pytest.fixture
def read_only_disk(tmp_path: Path):
    """A tmpfs holding a results folder, then made read-only (root needed; skipped otherwise)."""
    mount = tmp_path / "ro"
    mount.mkdir()
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mount)],
                              capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError) as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root / CAP_SYS_ADMIN): {done.stderr.strip()}")
    try:
        _write_journal(mount / "run", [_line(_record(0))])
        (mount / "run" / "logs").mkdir()
        storage.write_json_atomic(mount / "run" / "config.json", {"v": 1})
        subprocess.run(["mount", "-o", "remount,ro", str(mount)], check=True, capture_output=True, timeout=10)
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=10)


def test_a_read_only_file_system_is_one_line_and_nothing_is_recorded(read_only_disk: Path) -> None:
    run_dir = read_only_disk / "run"
    for write in (lambda: storage.new_run_dir(read_only_disk, "x"),
                  lambda: storage.write_json_atomic(run_dir / "config.json", {"v": 2}),
                  lambda: storage.Journal(run_dir),
                  lambda: storage.write_tables(run_dir)):
        with pytest.raises(storage.ReadOnlyError, match="(?i)read-only file system") as info:
            write()
        assert "\n" not in str(info.value) and storage.is_unwritable(info.value)
    assert json.loads((run_dir / "config.json").read_text()) == {"v": 1}
    with pytest.raises(storage.ReadOnlyError):  # a worker cannot make its log: no crash recorded
        _run_logged(run_dir / "logs")


@pytest.fixture
def few_inodes(tmp_path: Path):
    """A tmpfs of plenty of blocks but 64 inodes (root needed; skipped otherwise)."""
    yield from mounted_tmpfs(tmp_path / "inodes", "size=16m,nr_inodes=64")


def _take_inodes(folder: Path) -> list[Path]:
    """Every free inode of the file system `folder` is on, as empty files."""
    taken = []
    with contextlib.suppress(OSError):
        while True:
            path = folder / f"inode-{len(taken)}"
            os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL))
            taken.append(path)
    return taken


def test_no_free_inode_is_a_full_disk_that_loses_nothing(few_inodes: Path) -> None:
    """Workers that cannot create their log (no inode left) stop the run as a full disk: no
    trial recorded as a crash; the journal takes records (no inode needed) and the old files stay."""
    run_dir = few_inodes / "run"
    (run_dir / "logs").mkdir(parents=True)
    storage.write_json_atomic(run_dir / "config.json", {"v": 1})
    journal = storage.Journal(run_dir, sync_interval_s=0.0)
    taken = _take_inodes(few_inodes)
    assert taken and os.statvfs(few_inodes).f_ffree == 0
    with pytest.raises(storage.DiskFullError, match="disk full") as info:
        _run_logged(run_dir / "logs")
    assert "\n" not in str(info.value)
    with pytest.raises(storage.DiskFullError):
        storage.write_json_atomic(run_dir / "config.json", {"v": 2})
    assert json.loads((run_dir / "config.json").read_text()) == {"v": 1}
    journal.append(_row(0), np.zeros((3, 3)), None)
    journal.close()
    for path in taken:
        path.unlink()
    assert [r["row"]["run_key"] for r in storage.read_journal(run_dir)] == ["k0000000"]
    assert storage.write_tables(run_dir) == 1 and not list(run_dir.rglob("*.tmp"))
