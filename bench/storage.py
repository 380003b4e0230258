"""The results folder: an append-only journal written trial by trial, tables derived from it.

A trial is on disk (written in one system call, fsynced at most every `sync_interval_s`) as soon
as it ends, so killing `bench run` loses at most the trials in flight. `write_tables` streams the
journal into Parquet/CSV in batches, typed by the campaign's row schema (`schema.json`), so
neither the harness nor the report holds every row at once; it can run again at any time.

Every other file is written atomically (temporary file, fsync, `os.replace`), nothing inside a
results folder is written through a symbolic link (`open_in_run`), and one process at a time
owns a folder (`RunLock`, a lock on the folder itself). Damaged journal lines are skipped with a
`JournalWarning` that names the line, never a crash; a full or read-only disk, or a link where
bench writes, is a one-line `FolderWriteError` (see `write_error`). Exports and reports never
write a results folder's own files (`check_output`). See docs/storage.md.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import io
import itertools
import json
import math
import os
import platform
import re
import stat
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, NoReturn

import numpy as np
import orjson
import pandas as pd

from bench.errors import UsageError
from bench.identity import file_fingerprint
from bench.labels import label_stem
from bench.reference import REFERENCES_FILE
from bench.schema import CORE_COLUMNS, Column, RowSchema, SchemaError
from bench.text import valid_unicode

if TYPE_CHECKING:
    from bench.world import World

JOURNAL = "trials.jsonl"
LOCK_FILE = "bench.lock"
SCHEMA_FILE = "schema.json"
TABLES = ("runs.parquet", "runs.csv", "paths.parquet", "progress.parquet")
OWN_FILES = (*TABLES, "config.json", "manifest.json", SCHEMA_FILE)  # whose .tmp we may delete
PATH_COLUMNS = ["run_key", "planner", "world", "trial", "index", "x", "y", "z"]
PROGRESS_COLUMNS = ["run_key", "planner", "world", "trial", "iteration", "time_s", "best_cost", "checks"]
PROGRESS_FIELDS = ("iteration", "time_s", "best_cost", "checks")
PROGRESS_REQUIRED = PROGRESS_FIELDS[:3]  # journals from before progress recorded checks lack it
REQUIRED_ROW_KEYS: dict[str, type] = {"run_key": str, "planner": str, "world": str, "trial": int}
BATCH_ROWS = 2000  # trials per Parquet row group and per CSV chunk
BATCH_POINTS = 50_000  # path points or progress samples buffered before they are written
MAX_LINE_WARNINGS = 10  # damaged journal lines named one by one; the rest are counted
_PACKAGES = (
    "seabench", "numpy", "numba", "ompl", "python-fcl", "trimesh", "pandas", "pluggy", "scipy",
    "pyarrow", "xarray", "pyproj", "h5netcdf", "optuna", "scikit-posthocs",
)


# -- errors ---------------------------------------------------------------------------------------
class JournalWarning(UserWarning):
    """A journal line that was skipped (torn, foreign, malformed) or a table rebuilt from it."""


class RunLocked(UsageError):
    """Another process holds the results folder's lock."""


class FolderWriteError(UsageError):
    """A results folder (or an output) cannot be written as bench needs: the disk is full, the
    file system is read-only, a symbolic link sits where bench writes, the folder is gone. A
    campaign stops with one line; nothing in flight is recorded, and `bench run --resume` runs
    it again once the cause is fixed."""


class DiskFullError(FolderWriteError):
    """The results folder's file system is full (ENOSPC/EDQUOT, by blocks or by inodes)."""


class ReadOnlyError(FolderWriteError):
    """The results folder's file system is read-only, or bench may not write there."""


class LinkRefused(FolderWriteError):
    """A symbolic link where bench writes inside a results folder: links are never followed."""


_DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})
_DISK_FULL_TEXT = ("no space left on device", "disk quota exceeded")


def _chain(exc: BaseException | None) -> Iterator[BaseException]:
    """`exc` and the exceptions it was raised from (`__cause__`, `__context__`), once each."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        yield exc
        exc = exc.__cause__ or exc.__context__


def is_disk_full(exc: BaseException | None) -> bool:
    """True when `exc`, or an exception it was raised from, says the disk (or quota) is full.

    Looks at `errno` and, for libraries that drop it (pyarrow), at the message; follows
    `__cause__` and `__context__`. A trial that fails this way must be retried, not recorded.
    """
    for e in _chain(exc):
        if isinstance(e, DiskFullError):
            return True
        if isinstance(e, OSError) and e.errno in _DISK_FULL_ERRNOS:
            return True
        if isinstance(e, (OSError, MemoryError, RuntimeError)) and any(
            t in str(e).lower() for t in _DISK_FULL_TEXT
        ):
            return True
    return False


def is_unwritable(exc: BaseException | None) -> bool:
    """True for a full disk (`is_disk_full`) or a read-only file system (EROFS) anywhere in the
    chain: the environment failed, not the trial, so the trial is run again, never recorded."""
    return is_disk_full(exc) or any(
        isinstance(e, ReadOnlyError) or (isinstance(e, OSError) and e.errno == errno.EROFS)
        for e in _chain(exc)
    )


def write_error(where: str | Path, exc: BaseException) -> BaseException:
    """The one-line `FolderWriteError` for an OSError met while writing `where` (a path, or
    words such as "in a worker"); any other exception is returned unchanged."""
    if isinstance(exc, FolderWriteError):
        return exc
    phrase = f"while writing {where}" if isinstance(where, Path) else str(where)
    if is_disk_full(exc):
        return DiskFullError(f"disk full {phrase} ({type(exc).__name__}: {exc}); free some space")
    if not isinstance(exc, OSError):
        return exc
    if exc.errno == errno.EROFS:
        return ReadOnlyError(f"read-only file system {phrase}: make it writable")
    if exc.errno in (errno.EACCES, errno.EPERM):
        return ReadOnlyError(f"permission denied {phrase}: bench may not write there")
    if exc.errno == errno.ELOOP:
        return LinkRefused(f"a symbolic link {phrase}: bench never writes through links inside "
                           "a results folder (remove it)")
    return FolderWriteError(f"{exc.strerror or exc} {phrase}")


def _raise_write_error(where: str | Path, exc: BaseException) -> NoReturn:
    """Re-raise `exc` as its `write_error` (from `exc`), or as itself when it is not one."""
    err = write_error(where, exc)
    if err is exc:
        raise exc
    raise err from exc


# -- small helpers ----------------------------------------------------------------------------------
def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def new_run_dir(root: Path, name: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    safe = "".join(c if c.isalnum() or c in "-_" else "-" for c in name)[:100] or "run"
    path = root / f"{stamp}-{safe}"
    n = 1
    while True:
        try:
            path.mkdir(parents=True)  # exists_ok=False: two runs never share a folder
            return path
        except FileExistsError:
            n += 1
            path = root / f"{stamp}-{safe}-{n}"
        except OSError as exc:  # not a folder, read-only, full: one line, before anything ran
            err = write_error(path, exc)
            raise type(err)(f"cannot make a results folder in {root}: {exc.strerror or exc}") from None


def _jsonable(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def _clean(value: Any) -> Any:
    value = _jsonable(value) if isinstance(value, (np.generic, np.ndarray)) else value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def read_json(path: Path) -> Any:
    """A JSON file's content, or None when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError, RecursionError):
        return None


def encode_record(row: dict[str, Any], path: np.ndarray | None, progress: np.ndarray | None) -> bytes:
    """One journal line: the row, the path and the progress samples (NaN and inf as null)."""
    record = {
        "row": {k: _clean(v) for k, v in row.items()},
        "path": None if path is None else np.asarray(path, float).tolist(),
        "progress": None if progress is None or len(progress) == 0 else {
            c: [_clean(v) for v in np.asarray(progress, float)[:, i].tolist()]
            for i, c in enumerate(PROGRESS_FIELDS)
        },
    }
    return (json.dumps(record, allow_nan=False, default=_jsonable) + "\n").encode()


# -- writing inside a results folder --------------------------------------------------------------------
# Nothing bench writes inside a results folder goes through a symbolic link: each folder from the
# results folder down is opened with O_NOFOLLOW relative to the one above (no window between a
# check and the use), and the file itself with O_NOFOLLOW. The walk starts at the results folder
# this process holds the lock of (itself never a link) when the file is in one, else at `folder`
# when given (opened as named), else at the file's own folder (an output the user named: the
# folder as named, the file itself not followed).
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY
_OWNED: set[Path] = set()  # results folders whose RunLock this process (or its parent) holds


def _absolute(path: Path) -> Path:
    return Path(os.path.abspath(path))  # lexical: a link in the path stays a link, to be refused


def _start(path: Path, folder: Path | None) -> tuple[int, tuple[str, ...]]:
    """An fd of the folder the walk to `path` starts from, and the names below it."""
    path = _absolute(path)
    owned = [f for f in _OWNED if f in path.parents]
    if owned:
        base, strict = max(owned, key=lambda f: len(f.parts)), True
    else:
        base, strict = (_absolute(folder) if folder is not None else path.parent), False
    names = path.relative_to(base).parts
    if not strict or base.parent == base:
        return os.open(base, _DIR_FLAGS), names
    parent = os.open(base.parent, _DIR_FLAGS)
    try:
        return _subfolder(parent, base.name, base, create=False), names
    finally:
        os.close(parent)


def _subfolder(dir_fd: int, name: str, path: Path, create: bool) -> int:
    """The folder `name` in `dir_fd` (made when missing and `create`): a real folder, not a link."""
    try:
        return os.open(name, _DIR_FLAGS | os.O_NOFOLLOW, dir_fd=dir_fd)
    except FileNotFoundError:
        if not create:
            raise
        with contextlib.suppress(FileExistsError):
            os.mkdir(name, 0o777, dir_fd=dir_fd)
        return _subfolder(dir_fd, name, path, create=False)
    except NotADirectoryError:
        if stat.S_ISLNK(os.lstat(name, dir_fd=dir_fd).st_mode):
            raise LinkRefused(f"{path} is a symbolic link inside a results folder: bench never "
                              "writes through links (remove it)") from None
        raise FolderWriteError(f"{path} is not a folder: bench needs a folder there") from None


@contextlib.contextmanager
def _folder_fd(path: Path, folder: Path | None = None, create: bool = False) -> Iterator[int]:
    """An fd of the folder that holds `path`, every folder below the start opened no-follow."""
    fd, names = _start(path, folder)
    try:
        where = _absolute(path)
        for depth, name in enumerate(names[:-1]):
            inner = _subfolder(fd, name, where.parents[len(names) - 2 - depth], create)
            os.close(fd)
            fd = inner
        yield fd
    finally:
        os.close(fd)


def _open_at(dir_fd: int, name: str, flags: int, mode: int, path: Path) -> int:
    try:
        return os.open(name, flags | os.O_NOFOLLOW, mode, dir_fd=dir_fd)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise LinkRefused(f"{path} is a symbolic link inside a results folder: bench never "
                              "writes through links (remove it)") from None
        raise


def open_in_run(path: Path, flags: int, mode: int = 0o666, *, folder: Path | None = None) -> int:
    """`os.open(path, flags, mode)` with no symbolic link followed: not `path` itself, not a
    folder between it and where the walk starts (see above). Missing folders are not made.
    Errors are `FolderWriteError`s (`write_error`): full, read-only, a link, not a folder."""
    path = Path(path)
    try:
        with _folder_fd(path, folder) as dir_fd:
            return _open_at(dir_fd, path.name, flags, mode, path)
    except OSError as exc:
        _raise_write_error(path, exc)


def make_folder(path: Path, *, folder: Path | None = None) -> Path:
    """`path` as a real folder (made with its missing parents), never through a link."""
    path = Path(path)
    try:
        with _folder_fd(path, folder, create=True) as dir_fd:
            os.close(_subfolder(dir_fd, path.name, path, create=True))
    except OSError as exc:
        _raise_write_error(path, exc)
    return path


def remove_in_run(path: Path, *, folder: Path | None = None) -> None:
    """Delete the file `path` (a link is removed, never followed); missing is fine."""
    path = Path(path)
    with contextlib.suppress(FileNotFoundError), _folder_fd(path, folder) as dir_fd:
        os.unlink(path.name, dir_fd=dir_fd)


def _fsync_dir(fd: int) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be fsynced
        os.fsync(fd)


# -- atomic writes ------------------------------------------------------------------------------------
def temp_path(path: Path) -> Path:
    """The temporary file `atomic_write` uses for `path` (`<name>.tmp`, next to it)."""
    return path.with_name(path.name + ".tmp")


@contextlib.contextmanager
def atomic_write(path: Path, *, folder: Path | None = None) -> Iterator[BinaryIO]:
    """Yield a binary file to write; on success it is fsynced and renamed over `path`.

    The temporary file (`temp_path`) is made fresh (a stale one, or a link in its place, is
    removed first, never followed); neither it nor `path` nor a folder on the way goes through a
    link (`open_in_run`, `folder` as there). On any failure the temporary file is removed and
    `path` keeps its old content; OSErrors become `FolderWriteError`s naming the file.
    """
    path = Path(path)
    tmp = temp_path(path).name
    try:
        with _folder_fd(path, folder) as dir_fd:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp, dir_fd=dir_fd)
            fd = _open_at(dir_fd, tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666, path)
            try:
                with os.fdopen(fd, "wb") as fh:
                    yield fh
                    fh.flush()
                    os.fsync(fh.fileno())
                os.replace(tmp, path.name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
            except BaseException:
                with contextlib.suppress(OSError):
                    os.unlink(tmp, dir_fd=dir_fd)
                raise
            _fsync_dir(dir_fd)  # so the rename survives a crash
    except OSError as exc:
        _raise_write_error(path, exc)
    except BaseException as exc:  # pyarrow's errors lose the errno but keep the words
        if is_disk_full(exc):
            _raise_write_error(path, exc)
        raise


def write_bytes_atomic(path: Path, data: bytes, *, folder: Path | None = None) -> None:
    with atomic_write(path, folder=folder) as fh:
        fh.write(data)


def write_text_atomic(path: Path, text: str, *, folder: Path | None = None) -> None:
    write_bytes_atomic(path, text.encode("utf-8"), folder=folder)


def write_json_atomic(path: Path, data: Any, *, folder: Path | None = None) -> None:
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True, default=_jsonable), folder=folder)


def cleanup_temp_files(run_dir: Path) -> list[Path]:
    """Delete the temporary files a killed writer left (ours only); call with the lock held."""
    run_dir = Path(run_dir)
    stale = [temp_path(run_dir / name) for name in OWN_FILES]
    worlds = run_dir / "worlds"
    if worlds.is_dir() and not worlds.is_symlink():
        stale += [worlds / name for name in sorted(os.listdir(worlds)) if name.endswith(".tmp")]
    removed = []
    for tmp in stale:
        if os.path.lexists(tmp):
            remove_in_run(tmp, folder=run_dir)
            removed.append(tmp)
    return removed


# -- outputs that are not a results folder's own files -----------------------------------------------------
RESULTS_FILES = frozenset({JOURNAL, LOCK_FILE, *OWN_FILES, REFERENCES_FILE, "suite.toml", "worlds", "logs"})
_RESULTS_MARKERS = (JOURNAL, LOCK_FILE, "runs.parquet", "manifest.json")  # what makes a results folder


def check_output(path: Path) -> Path:
    """`path`, when an export or a report may write it: never a results folder's own file or
    folder (journal, tables, config, manifest, schema, lock, references, suite, worlds/, logs/,
    or their temporaries), wherever links lead. Anything else is a `UsageError`, before
    anything is written."""
    target = Path(path).resolve()
    for folder in target.parents:
        if any(os.path.lexists(folder / marker) for marker in _RESULTS_MARKERS):
            first = target.relative_to(folder).parts[0]
            if first in RESULTS_FILES or first.removesuffix(".tmp") in RESULTS_FILES:
                raise UsageError(f"{path} is the results folder {folder}'s own {first}: "
                                 "choose another output (nothing was written)")
    return Path(path)


def output_folder(path: Path) -> Path:
    """The folder an export or a report writes into, made if missing (`check_output` first):
    an existing file, or a path that cannot be a folder, is one line."""
    path = check_output(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{path} is a file, not a folder: choose a folder for the output")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(path, exc) from None
    return path


def output_file(path: Path) -> Path:
    """The file an export writes (atomically, with `atomic_write`): not a results folder's own
    file (`check_output`), not a folder; its folder is made if missing."""
    path = check_output(path)
    if path.is_dir():
        raise UsageError(f"{path} is a folder: give a file name for the output")
    output_folder(path.parent)
    return path


# -- the folder lock ------------------------------------------------------------------------------------
class RunLock:
    """Exclusive ownership of a results folder: `fcntl.flock` on the folder itself.

    `with RunLock(run_dir):` raises `RunLocked` at once when another process holds it. The
    folder is opened without following a link (a results folder is never one) and the lock
    held on that open directory, which nothing can delete while it is held: removing
    `bench.lock` (a courtesy file naming the owner) changes nothing. The lock belongs to the
    open file, so processes forked while it is held (trial workers) keep the folder locked until
    they exit too; the kernel drops it when the last of them dies, even on SIGKILL. Where the
    file system cannot lock a directory (NFS), `bench.lock` is locked instead (docs/storage.md).
    """

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> RunLock:
        if self._fd is not None:
            return self
        try:
            with _folder_fd(self.run_dir) as parent:  # the folder itself, never a link
                fd = _subfolder(parent, _absolute(self.run_dir).name, self.run_dir, create=False)
        except FileNotFoundError:
            raise UsageError(f"results folder not found: {self.run_dir}") from None
        except LinkRefused:
            raise LinkRefused(f"results folder {self.run_dir} is a symbolic link: pass the folder "
                              f"itself ({self.run_dir.resolve()})") from None
        except OSError as exc:
            _raise_write_error(self.run_dir, exc)
        try:
            fd = self._lock(fd)
        except BaseException:
            os.close(fd)
            raise
        with contextlib.suppress(OSError, UsageError):  # the owner's name is a courtesy, not the lock
            note = open_in_run(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            try:
                os.write(note, f"{os.getpid()} {platform.node() or 'unknown'} {now_iso()}\n".encode())
            finally:
                os.close(note)
        self._fd = fd
        _OWNED.add(_absolute(self.run_dir))
        return self

    def _lock(self, dir_fd: int) -> int:
        """Lock the folder (or, on a file system without directory locks, bench.lock): the fd held."""
        try:
            fcntl.flock(dir_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return dir_fd
        except BlockingIOError:
            self._refuse()
        except OSError:  # NFS: flock is a POSIX lock there, which needs a file open for writing
            pass
        file_fd = open_in_run(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(file_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BaseException as exc:
            os.close(file_fd)
            if isinstance(exc, BlockingIOError):
                self._refuse()
            raise
        os.close(dir_fd)
        return file_fd

    def _refuse(self) -> NoReturn:
        owner: list[str] = []
        with contextlib.suppress(OSError, UsageError):
            fd = open_in_run(self.path, os.O_RDONLY)
            try:
                owner = os.read(fd, 200).decode("utf-8", "replace").split()
            finally:
                os.close(fd)
        who = f" (pid {owner[0]} on {owner[1]})" if len(owner) >= 2 else ""
        raise RunLocked(
            f"results folder {self.run_dir} is in use by another bench process{who}; "
            "wait for it to finish or stop it, then try again"
        )

    def release(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        _OWNED.discard(_absolute(self.run_dir))
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


# -- the journal ----------------------------------------------------------------------------------------
class Journal:
    """Append-only trial records, one JSON line each, written with a single `write` call.

    A record is complete on disk before the trial is reported, so `kill -9` of `bench run`
    loses nothing finished; fsync (protection against a machine crash) runs at most every
    `sync_interval_s`, when the executor is idle (`sync_if_due`), and at close. A write that
    fails (a full disk) is cut back off the file, so the journal never holds half a record.
    Open it only with the folder's `RunLock` held.
    """

    def __init__(self, run_dir: Path, sync_interval_s: float = 0.05):
        self.path = Path(run_dir) / JOURNAL
        self._fd = open_in_run(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        _OPEN_JOURNALS.add(self._fd)
        try:
            self._repair_tail()
        except BaseException:
            os.close(self._fd)
            raise
        self.sync_interval_s = sync_interval_s
        self._synced_at = time.monotonic()
        self._dirty = False

    def _repair_tail(self) -> None:
        """A last line cut short by a kill: dropped if it is not a record, else ended."""
        size = os.fstat(self._fd).st_size
        if size == 0:
            return
        with open(self.path, "rb") as fh:
            fh.seek(max(0, size - 1))
            if fh.read(1) == b"\n":
                return
            start = _last_line_start(fh, size)
            fh.seek(start)
            tail = fh.read()
        if _parse_record(tail)[0] is not None:
            self._write(b"\n")
        else:
            os.ftruncate(self._fd, start)
            warnings.warn(
                JournalWarning(f"{self.path}: dropped an incomplete last line ({len(tail)} bytes)"),
                stacklevel=3,
            )

    def _write(self, data: bytes) -> None:
        start = os.fstat(self._fd).st_size
        try:
            view = memoryview(data)
            while view:
                written = os.write(self._fd, view)
                view = view[written:]
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, start)
            _raise_write_error(self.path, exc)

    def append(self, row: dict[str, Any], path: np.ndarray | None, progress: pd.DataFrame | None) -> None:
        if progress is not None and "checks" not in progress.columns:
            progress = progress.assign(checks=np.nan)
        values = None if progress is None else progress[list(PROGRESS_FIELDS)].to_numpy(float)
        self.append_line(encode_record(row, path, values))

    def append_line(self, line: bytes) -> None:
        """Append one record already encoded (by the worker, with `encode_record`)."""
        self._write(line)
        self._dirty = True
        self.sync_if_due()

    def sync_if_due(self) -> None:
        if self._dirty and time.monotonic() - self._synced_at >= self.sync_interval_s:
            self.sync()

    def sync(self) -> None:
        os.fsync(self._fd)
        self._synced_at, self._dirty = time.monotonic(), False

    def close(self) -> None:
        if self._fd >= 0:
            try:
                self.sync()
            finally:
                _OPEN_JOURNALS.discard(self._fd)
                os.close(self._fd)
                self._fd = -1


# Journals open in this process: a forked worker closes them at once, so only the parent writes
# records (a planner cannot append to the journal through an inherited descriptor).
_OPEN_JOURNALS: set[int] = set()


def _close_journals_in_child() -> None:
    for fd in _OPEN_JOURNALS:
        with contextlib.suppress(OSError):
            os.close(fd)
    _OPEN_JOURNALS.clear()


os.register_at_fork(after_in_child=_close_journals_in_child)


def _last_line_start(fh: Any, size: int) -> int:
    """Offset just after the last newline before `size` (0 if none)."""
    pos = size
    while pos > 0:
        step = min(65536, pos)
        fh.seek(pos - step)
        chunk = fh.read(step)
        nl = chunk.rfind(b"\n")
        if nl >= 0:
            return pos - step + nl + 1
        pos -= step
    return 0


# Digits to "d", what continues a number as a float (. e E) to ".", all else to " ": an integer
# of 19 or more digits is then " " followed by 19 "d" (orjson may read it as a float).
_NUMBER_SHAPES = bytes(ord("d") if 48 <= i <= 57 else ord(".") if chr(i) in ".eE" else ord(" ")
                       for i in range(256))
_LONG_INTEGER = b" " + b"d" * 19


def loads_line(line: bytes) -> Any:
    """One journal line as Python values, exactly as `json.loads` reads it; orjson (8x faster
    on a trial record's floats) where it is known to agree: strict JSON without integers of 19
    or more digits (orjson reads those beyond 64 bits as floats). NaN, huge exponents, lone
    surrogates and the like fail in orjson and go to `json`, which decides."""
    shapes = line.translate(_NUMBER_SHAPES)
    if _LONG_INTEGER not in shapes and not shapes.startswith(_LONG_INTEGER[1:]):
        try:
            return orjson.loads(line)
        except orjson.JSONDecodeError:
            pass
    return json.loads(line.decode("utf-8"))


_ESCAPED_SURROGATE = re.compile(rb"\\u[dD][89a-fA-F]")


def load_record(line: bytes) -> Any:
    """A journal line as `loads_line` reads it, with lone surrogates in its row's strings
    replaced by U+FFFD: journals written before `bench.text` may hold them (escaped), and
    Arrow cannot encode them."""
    record = loads_line(line)
    if type(record) is dict and type(record.get("row")) is dict and _ESCAPED_SURROGATE.search(line):
        record["row"] = {valid_unicode(k) if type(k) is str else k: valid_unicode(v) if type(v) is str else v
                         for k, v in record["row"].items()}
    return record


def _parse_record(line: bytes, schema: RowSchema | None = None, declared: bool = False) -> tuple[dict | None, str]:
    """The record on `line`, or None and why it is not one."""
    try:
        record = load_record(line)
    except (UnicodeDecodeError, ValueError) as exc:
        return None, f"not JSON ({type(exc).__name__})"
    problem = _record_problem(record, schema, declared)
    return (None, problem) if problem else (record, "")


def _record_problem(record: Any, schema: RowSchema | None, declared: bool) -> str:
    if type(record) is not dict or type(record.get("row")) is not dict:
        return "not a trial record (no 'row' object)"
    row = record["row"]
    for key, kind in REQUIRED_ROW_KEYS.items():
        value = row.get(key)
        if type(value) is not kind or (kind is str and not value):
            return f"row has no valid {key!r}"
    if schema is not None:
        types = _type_table(schema)
        for name, value in row.items():
            spec = types.get(name)
            if spec is None:
                if declared:
                    return f"row has the undeclared column {name!r}"
                continue
            kind = type(value)
            if kind in spec and not (kind is int and not -_INT_LIMIT < value < _INT_LIMIT):
                continue
            try:  # the slow path: integral floats in int columns, and the error message
                schema.by_name[name].coerce(value)
            except SchemaError as exc:
                return str(exc)
    path = record.get("path")
    if path is not None and not _is_points(path):
        return "path is not a list of x, y, z points"
    progress = record.get("progress")
    if progress is not None:
        if type(progress) is not dict or not all(type(progress.get(f)) is list for f in PROGRESS_REQUIRED):
            return f"progress lacks one of {', '.join(PROGRESS_REQUIRED)}"
        if "checks" in progress and type(progress["checks"]) is not list:
            return "progress checks is not a list"
        columns = [progress[f] for f in PROGRESS_FIELDS if f in progress]
        if len({len(c) for c in columns}) != 1:
            return "progress columns differ in length"
        if not all(set(map(type, c)) <= _NUMBER_OR_NONE for c in columns):  # map: no Python loop
            return "progress holds something other than numbers"
    return ""


_INT_LIMIT = 2**63
_NUMBER = frozenset({int, float})
_NUMBER_OR_NONE = frozenset({int, float, type(None)})
_LIST, _THREE = frozenset({list}), frozenset({3})
_ALLOWED: dict[str, frozenset[type]] = {
    "float64": frozenset({int, float, type(None)}),
    "int64": frozenset({int, type(None)}),
    "string": frozenset({str, type(None)}),
    "bool": frozenset({bool, type(None)}),
}
_TYPE_TABLES: dict[int, tuple[RowSchema, dict[str, frozenset[type]]]] = {}


def _type_table(schema: RowSchema) -> dict[str, frozenset[type]]:
    """Column name -> the JSON value types `Column.coerce` accepts without conversion."""
    cached = _TYPE_TABLES.get(id(schema))
    if cached is None or cached[0] is not schema:
        cached = (schema, {c.name: _ALLOWED[c.dtype] for c in schema.columns})
        _TYPE_TABLES.clear()  # one schema at a time is read; keep the cache from growing
        _TYPE_TABLES[id(schema)] = cached
    return cached[1]


def _is_points(path: Any) -> bool:
    """A list of [x, y, z] numbers (type checks through `map`: no Python loop per point)."""
    if type(path) is not list:
        return False
    return (set(map(type, path)) <= _LIST and set(map(len, path)) <= _THREE
            and set(map(type, itertools.chain.from_iterable(path))) <= _NUMBER)


@dataclass
class _Skipped:
    """Counts and names damaged journal lines, then warns once at the end of a read."""

    path: Path
    lines: list[tuple[int, str]]
    count: int = 0

    def add(self, line_no: int, why: str) -> None:
        self.count += 1
        if len(self.lines) < MAX_LINE_WARNINGS:
            self.lines.append((line_no, why))

    def warn(self) -> None:
        for line_no, why in self.lines:
            warnings.warn(JournalWarning(f"{self.path}:{line_no}: skipped ({why})"), stacklevel=4)
        if self.count > len(self.lines):
            more = self.count - len(self.lines)
            warnings.warn(JournalWarning(f"{self.path}: {more} more damaged line(s) skipped"), stacklevel=4)


Accept = Callable[[dict[str, Any]], bool]  # a row of this campaign?


def iter_journal(
    run_dir: Path, schema: RowSchema | None = None, declared: bool = False,
    accept: Accept | None = None,
) -> Iterator[tuple[int, int, int, dict[str, Any]]]:
    """Every valid record as (line number, byte offset, byte length, record), in file order.

    A torn, foreign or malformed line (not JSON, not a trial record, a required key missing or
    of the wrong type, a value that does not fit `schema`) is skipped with a `JournalWarning`
    naming its line. With `declared`, a row column `schema` does not declare is malformed too;
    with `accept`, a row it refuses (a trial of another campaign, appended by hand) too.
    """
    path = Path(run_dir) / JOURNAL
    if not path.exists():
        return
    skipped = _Skipped(path, [])
    try:
        with open(path, "rb") as fh:
            offset = 0
            for line_no, line in enumerate(fh, start=1):
                length = len(line)
                body = line.strip()
                if body:
                    record, why = _parse_record(body, schema, declared)
                    if record is not None and accept is not None and not accept(record["row"]):
                        record, why = None, "not a trial of this campaign"
                    if record is None:
                        skipped.add(line_no, why if line.endswith(b"\n") else "incomplete last line")
                    else:
                        yield line_no, offset, length, record
                offset += length
    finally:
        skipped.warn()


def read_journal(run_dir: Path) -> list[dict[str, Any]]:
    """Every valid record (see `iter_journal`), in file order."""
    return [record for *_, record in iter_journal(run_dir, *_journal_schema(run_dir))]


def completed_keys(run_dir: Path, retry: Callable[[dict[str, Any]], bool] | None = None,
                   accept: Accept | None = None) -> set[str]:
    """Run keys with a valid record (of the campaign, with `accept`); `retry(row)` True marks a
    record to be run again anyway."""
    keys: set[str] = set()
    for *_, record in iter_journal(run_dir, *_journal_schema(run_dir), accept):
        row = record["row"]
        if retry is not None and retry(row):
            keys.discard(row["run_key"])
        else:
            keys.add(row["run_key"])
    return keys


# -- schema -----------------------------------------------------------------------------------------------
def write_schema(run_dir: Path, schema: RowSchema) -> None:
    """Record the campaign's row schema (`schema.json`), which types every table column."""
    write_json_atomic(Path(run_dir) / SCHEMA_FILE, schema.to_json(), folder=run_dir)


def read_schema(run_dir: Path) -> RowSchema | None:
    """The schema `write_schema` recorded; None (with a warning if damaged) when there is none."""
    path = Path(run_dir) / SCHEMA_FILE
    if not path.exists():
        return None
    try:
        return RowSchema.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError, KeyError, AttributeError) as exc:
        warnings.warn(JournalWarning(f"{path} is unreadable ({exc}); column types are inferred"), stacklevel=2)
        return None


def default_schema() -> RowSchema:
    """The core columns and the built-in metrics' columns (for folders without schema.json)."""
    from bench.metrics import bench_register_metrics

    columns = [c for spec in bench_register_metrics() for c in spec.columns]
    return RowSchema((*CORE_COLUMNS, *[c for c in columns if c.name not in {k.name for k in CORE_COLUMNS}]))


def _journal_schema(run_dir: Path) -> tuple[RowSchema, bool]:
    declared = read_schema(run_dir)
    return (declared, True) if declared is not None else (default_schema(), False)


def _infer_dtype(values: set[type]) -> str:
    kinds = values - {type(None)}
    if not kinds:
        return "float64"
    if kinds == {bool}:
        return "bool"
    if kinds == {int}:
        return "int64"
    if kinds <= {int, float}:
        return "float64"
    return "string"


# -- tables ---------------------------------------------------------------------------------------------
@dataclass(slots=True)
class _Entry:
    """Where a run key's last record is: held for every trial while the tables are written."""

    sort_key: tuple[str, str, int, str]
    offset: int
    length: int


def _index(run_dir: Path, schema: RowSchema, declared: bool,
           accept: Accept | None = None) -> tuple[list[_Entry], RowSchema]:
    """Pass 1: the last valid record of each run key, and the schema the tables get."""
    entries: dict[str, _Entry] = {}
    present: dict[str, None] = {}
    extra_types: dict[str, set[type]] = {}
    for _, offset, length, record in iter_journal(run_dir, schema, declared, accept):
        row = record["row"]
        key = row["run_key"]
        entries.pop(key, None)  # re-insert: dict order stays the order of last records
        # world and planner names repeat on every row: one string each, not one per row
        entries[key] = _Entry((sys.intern(row["world"]), sys.intern(row["planner"]), row["trial"], key),
                              offset, length)
        if not declared:
            for name, value in row.items():
                present.setdefault(name, None)
                if name not in schema.by_name:
                    extra_types.setdefault(name, set()).add(type(value))
    if declared or not present:  # nothing to infer from: every column the schema declares
        final = schema
    else:  # the columns the rows have, typed by the default schema where it declares them
        known = [c for c in schema.columns if c.name in present]
        extra = [Column(n, _infer_dtype(t), "inferred") for n, t in extra_types.items() if n.isidentifier()]
        final = RowSchema((*known, *extra))
    return sorted(entries.values(), key=lambda e: e.sort_key), final


def _arrow_column(col: Column, values: list[Any], inferred: bool) -> Any:
    """One column of a batch as an Arrow array, missing values filled as the schema says.

    The journal check (`_record_problem`) has vetted every value, so the vectorised conversion
    is exact.
    """
    import pyarrow as pa

    types: dict[str, pa.DataType] = {
        "string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()
    }
    if inferred and col.dtype == "string":  # an undeclared column of mixed values
        values = [v if v is None or isinstance(v, str) else json.dumps(v, default=str) for v in values]
    array = pa.array(values, type=types[col.dtype])
    if col.dtype != "float64" and array.null_count:
        array = array.fill_null(col.missing)
    return array


class _TableWriter:
    """One Parquet file written in row groups into an open (atomic) file."""

    def __init__(self, fh: BinaryIO, arrow_schema: Any):
        import pyarrow.parquet as pq

        self.schema = arrow_schema
        self.writer = pq.ParquetWriter(fh, arrow_schema)


def _ident_schema(names: list[str], floats: tuple[str, ...]) -> Any:
    import pyarrow as pa

    types = {"run_key": pa.string(), "planner": pa.string(), "world": pa.string(), "trial": pa.int64(),
             "index": pa.int64()}
    return pa.schema([pa.field(n, types.get(n, pa.float64()), nullable=n in floats) for n in names])


def write_tables(run_dir: Path, out_dir: Path | None = None, schema: RowSchema | None = None,
                 accept: Accept | None = None) -> int:
    """Stream the journal into runs.parquet/runs.csv/paths.parquet/progress.parquet; return the
    number of trials (the last valid record of each run key, sorted by world, planner, trial).

    Column types come from `schema`, else `schema.json`, else the default schema (columns the
    rows have) with other columns inferred. Memory stays bounded: one batch of `BATCH_ROWS`
    trials (and `BATCH_POINTS` path points) at a time, plus a small index of the journal.
    Writing into `run_dir` itself (the default) needs the folder's `RunLock`.
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    out.mkdir(parents=True, exist_ok=True)
    if out == run_dir:
        cleanup_temp_files(run_dir)
    if schema is not None:
        base, declared = schema, True
    else:
        base, declared = _journal_schema(run_dir)
    entries, final = _index(run_dir, base, declared, accept)
    writers: list[_TableWriter] = []
    with contextlib.ExitStack() as files:  # committed in reverse: runs.parquet last, the one readers trust

        def table(name: str) -> BinaryIO:
            return files.enter_context(atomic_write(out / name, folder=out))

        try:
            runs = _TableWriter(table("runs.parquet"), final.arrow())
            writers.append(runs)
            csv = io.TextIOWrapper(table("runs.csv"), encoding="utf-8", newline="", write_through=True)
            progress = _TableWriter(table("progress.parquet"), _ident_schema(PROGRESS_COLUMNS, PROGRESS_FIELDS))
            writers.append(progress)
            paths = _TableWriter(table("paths.parquet"), _ident_schema(PATH_COLUMNS, ("x", "y", "z")))
            writers.append(paths)
            _stream(run_dir / JOURNAL, entries, final, runs, paths, progress, csv)
            if not entries:
                pd.DataFrame(columns=final.names).to_csv(csv, index=False)
            csv.detach()  # the binary file stays open for its commit
            while writers:
                writers.pop().writer.close()  # the footer: a full disk here drops the file too
        except BaseException:
            for writer in writers:
                with contextlib.suppress(Exception):
                    writer.writer.close()
            raise
    return len(entries)


def _stream(journal: Path, entries: list[_Entry], schema: RowSchema, runs: _TableWriter,
            paths: _TableWriter, progress: _TableWriter, csv: Any) -> None:
    """Pass 2: read the chosen records by offset and write them batch by batch."""
    import pyarrow as pa

    batch: list[dict[str, Any]] = []
    inferred = {c.name for c in schema.columns if c.doc == "inferred"}
    path_parts: list[tuple[tuple[str, str, str, int], np.ndarray]] = []
    prog_parts: list[tuple[tuple[str, str, str, int], np.ndarray]] = []
    counts = {"points": 0, "samples": 0, "header": 1}

    def flush_rows() -> None:
        if not batch:
            return
        table = pa.Table.from_arrays(
            [_arrow_column(c, [r.get(c.name) for r in batch], c.name in inferred) for c in schema.columns],
            schema=runs.schema,
        )
        runs.writer.write_table(table)
        table.to_pandas().to_csv(csv, index=False, header=bool(counts["header"]))
        counts["header"] = 0
        batch.clear()

    def flush_long(parts: list, writer: _TableWriter, names: tuple[str, ...], key: str) -> None:
        if not parts:
            return
        sizes = np.array([len(a) for _, a in parts])
        take = pa.array(np.repeat(np.arange(len(parts)), sizes))
        ident_types: tuple[pa.DataType, ...] = (pa.string(), pa.string(), pa.string(), pa.int64())
        arrays = [pa.array([ident[i] for ident, _ in parts], type=t).take(take)
                  for i, t in enumerate(ident_types)]
        values = np.concatenate([a for _, a in parts])
        if names[0] == "index":
            starts = np.repeat(np.cumsum(sizes) - sizes, sizes)
            arrays.append(pa.array(np.arange(len(values)) - starts))
            arrays += [pa.array(values[:, axis]) for axis in range(3)]
        else:
            arrays += [pa.array(values[:, axis]) for axis in range(len(names))]
        writer.writer.write_table(pa.Table.from_arrays(arrays, schema=writer.schema))
        parts.clear()
        counts[key] = 0

    with open(journal, "rb") as fh:
        for entry in entries:
            fh.seek(entry.offset)
            record = load_record(fh.read(entry.length))
            row = record["row"]
            batch.append(row)
            ident = (row["run_key"], row["planner"], row["world"], row["trial"])
            if record.get("path"):
                pts = np.asarray(record["path"], dtype=float).reshape(-1, 3)
                path_parts.append((ident, pts))
                counts["points"] += len(pts)
            prog = record.get("progress")
            if prog and prog["iteration"]:
                empty = [None] * len(prog["iteration"])  # older journals have no checks
                samples = np.array([prog.get(f, empty) for f in PROGRESS_FIELDS], dtype=float).T  # None -> NaN
                prog_parts.append((ident, samples))
                counts["samples"] += len(samples)
            if len(batch) >= BATCH_ROWS:
                flush_rows()
            if counts["points"] >= BATCH_POINTS:
                flush_long(path_parts, paths, ("index", "x", "y", "z"), "points")
            if counts["samples"] >= BATCH_POINTS:
                flush_long(prog_parts, progress, PROGRESS_FIELDS, "samples")
    flush_rows()
    flush_long(path_parts, paths, ("index", "x", "y", "z"), "points")
    flush_long(prog_parts, progress, PROGRESS_FIELDS, "samples")


def finalize(run_dir: Path) -> pd.DataFrame:
    """Write the tables from the journal (`write_tables`) and return runs.parquet as a frame."""
    write_tables(run_dir)
    return pd.read_parquet(Path(run_dir) / "runs.parquet")


GEO_FRAME = "geo_frame"  # lon0, lat0, x_offset, y_offset, lon_west of a geographic world's GeoFrame


def save_world(run_dir: Path, label: str, world: World, summary: dict[str, Any],
               extra: dict[str, np.ndarray] | None = None) -> Path:
    """worlds/<stem>.npz and .json, atomically; the stem is `bench.labels.label_stem(label)`.
    `extra` arrays go into the .npz too (the harness saves the current arrows there)."""
    folder = make_folder(Path(run_dir) / "worlds", folder=run_dir)
    stem = label_stem(label)
    hf = world.heightfield
    npz = folder / f"{stem}.npz"
    arrays: dict[str, Any] = dict(extra or {})  # Any: numpy types **kwds as able to reach allow_pickle
    if world.geo is not None:  # so the report can draw a graticule without the data file
        geo = world.geo
        arrays[GEO_FRAME] = np.array([geo.lon0, geo.lat0, geo.x_offset, geo.y_offset, geo.lon_west],
                                     dtype=float)
    with atomic_write(npz, folder=run_dir) as fh:
        np.savez_compressed(
            fh,
            x=hf.x, y=hf.y, z=hf.z, bounds=world.bounds, start=world.start, goal=world.goal,
            lattice_spacing=world.lattice_spacing, **arrays,
        )
    write_json_atomic(folder / f"{stem}.json", {**summary, "label": label}, folder=run_dir)
    return npz


def world_file(run_dir: Path, label: str) -> Path | None:
    """The saved seabed of world `label`: worlds/<stem>.npz, or a pre-stem `<label>.npz`."""
    folder = Path(run_dir) / "worlds"
    current = folder / f"{label_stem(label)}.npz"
    if current.is_file():
        return current
    legacy_ok = label not in ("", ".", "..") and not any(c in label for c in "/\\\0")
    legacy = folder / f"{label}.npz" if legacy_ok else None
    return legacy if legacy is not None and legacy.is_file() else None


# -- reading tables back ------------------------------------------------------------------------------------
@dataclass
class Tables:
    trials: pd.DataFrame
    paths: pd.DataFrame
    progress: pd.DataFrame


def _problem(path: Path) -> tuple[str, str]:
    """("missing" | "corrupt" | "", detail): whether the Parquet file at `path` can be used."""
    if not path.is_file():
        return "missing", ""
    try:
        import pyarrow.parquet as pq

        pq.ParquetFile(path).schema_arrow  # noqa: B018 - reads and checks the footer
    except Exception as exc:  # pyarrow raises several unrelated types for a damaged file
        return "corrupt", type(exc).__name__
    return "", ""


def load_tables(run_dir: Path) -> Tables:
    """runs, paths and progress of a results folder; rebuilt from the journal when runs.parquet
    is missing or damaged (in place if the folder is free, else in a temporary folder)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise UsageError(f"results folder {run_dir} does not exist")
    main = run_dir / "runs.parquet"
    why, detail = _problem(main)
    if why and (run_dir / JOURNAL).exists():
        warnings.warn(JournalWarning(f"{main} is {why}: the tables are rebuilt from {JOURNAL}"), stacklevel=2)
        return _rebuilt(run_dir)
    if why == "missing":
        raise UsageError(f"{run_dir} is not a results folder: runs.parquet is missing")
    if why:
        raise UsageError(f"{main} cannot be read ({detail}): the file is corrupt")
    return Tables(_read(main), _read_optional(run_dir / "paths.parquet", PATH_COLUMNS),
                  _read_optional(run_dir / "progress.parquet", PROGRESS_COLUMNS))


def _read(path: Path) -> pd.DataFrame:
    try:
        return pd.read_parquet(path)
    except Exception as exc:
        raise UsageError(f"{path} cannot be read ({type(exc).__name__}): the file is corrupt") from exc


def _read_optional(path: Path, columns: list[str]) -> pd.DataFrame:
    return _read(path) if path.is_file() else pd.DataFrame(columns=columns)


def _rebuilt(run_dir: Path) -> Tables:
    lock = RunLock(run_dir)
    try:
        lock.acquire()
    except RunLocked:  # a run is writing this folder: leave its files alone
        with tempfile.TemporaryDirectory(prefix="seabench-tables-") as tmp:
            write_tables(run_dir, Path(tmp))
            return Tables(*(_read(Path(tmp) / n) for n in ("runs.parquet", "paths.parquet", "progress.parquet")))
    try:
        write_tables(run_dir)
    finally:
        lock.release()
    return Tables(*(_read(run_dir / n) for n in ("runs.parquet", "paths.parquet", "progress.parquet")))


def load_trials(run_dir: Path) -> pd.DataFrame:
    """runs.parquet of a results folder (rebuilt from the journal if missing or damaged)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise UsageError(f"results folder not found: {run_dir}")
    if not (run_dir / "runs.parquet").exists() and not (run_dir / JOURNAL).exists():
        raise UsageError(f"{run_dir} holds no trials (no runs.parquet or {JOURNAL})")
    return load_tables(run_dir).trials


# -- provenance -------------------------------------------------------------------------------------------
def manifest(root_seed: int, trial_seeds: list[int], plugins: list[dict[str, str]],
             plugin_files: tuple[str, ...] = ()) -> dict[str, Any]:
    """Provenance of a run: versions of the packages and plugin distributions, plugin files
    (with a hash of their content), the git commit and whether the tree had local changes."""
    versions: dict[str, str | None] = {}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    commit, dirty = _git_state()
    return {
        "packages": versions,
        "plugins": plugins,
        "plugin_files": [file_fingerprint(f) for f in plugin_files],
        "git_commit": commit,
        "git_dirty": dirty,
        "host": platform.node(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "root_seed": root_seed,
        "trial_seeds": trial_seeds,
        "start_time": now_iso(),
        "end_time": None,
    }


def _git_state() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the seabench checkout, or (None, None) outside a git work tree."""
    here = Path(__file__).resolve().parent.parent

    def git(*args: str) -> subprocess.CompletedProcess | None:
        try:
            return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None

    head = git("rev-parse", "HEAD")
    if head is None or head.returncode != 0 or not head.stdout.strip():
        return None, None
    status = git("status", "--porcelain", "--untracked-files=no")
    dirty = None if status is None or status.returncode != 0 else bool(status.stdout.strip())
    return head.stdout.strip(), dirty


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()
