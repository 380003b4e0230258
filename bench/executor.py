"""Run trials in forked worker processes, each phase under a hard wall-clock limit.

Two kinds of worker, both forked from the parent after the campaign is set up, so they inherit
the built worlds (FCL models, caches) copy-on-write instead of rebuilding them:

- a *shared* worker is forked once and runs many trials, receiving each `WorkItem` through its
  pipe; it prepares each (world, planner) pair once and keeps it. A trial that hangs or crashes
  costs that worker, which is replaced.
- a *fresh* process is forked per trial for planners that declare `needs_fresh_process` (OMPL:
  its RNG can be seeded once per process). The parent never creates an OMPL object, so each fork
  starts from a "server" that has imported OMPL but never touched its RNG.

A worker reports the phase it is in (prepare, solve, record), and each phase has its own hard
limit; a worker past it is killed with its whole process group (a planner's own children
included). Phase reports go through a pipe of their own that the parent reads when it wakes,
not one that wakes it: it sleeps until a record arrives or a deadline could be due, so a fast
campaign costs it one wake-up per trial. A segfault, a hang or memory exhaustion costs one trial, never the campaign. When a
planner's `prepare` fails or hangs, the remaining trials of that (world, planner) pair are
recorded with the same reason without running again.
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import gc
import io
import math
import multiprocessing as mp
import os
import resource
import signal
import struct
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path

from bench import jit, storage
from bench.status import PlanStatus
from bench.worker import TrialContext, TrialRecord, WorkItem, failure_record, run_item

OnRecord = Callable[[TrialRecord], None]
OnTick = Callable[[], None]
_PR_SET_PDEATHSIG = 1
_PR_SET_CHILD_SUBREAPER = 36
LOG_CAP_BYTES = 1_000_000  # a trial's log is cut to this after the trial (with a note)
LOG_FILE_LIMIT_BYTES = 64 * 2**20  # RLIMIT_FSIZE of a worker: a flood fails writes, not the disk
IDLE_WAKE_S = 1.0  # the parent wakes at least this often (journal fsync, phase reports)
PHASES = ("prepare", "solve", "record", "compile")  # compile: numba JIT work (bench.jit)
COMPILE_HARD_S = 900.0  # JIT work in a worker: it pauses the phase's own limit, up to this
_PHASE_MESSAGE = struct.Struct("<Bd")  # phase index, time.monotonic() when it began
_PHASE_READ = _PHASE_MESSAGE.size * 455  # whole messages per read (each write is atomic)


@dataclass(frozen=True)
class Limits:
    """Hard wall-clock limits of one trial's phases, in seconds."""

    prepare_s: float
    solve_s: float
    record_s: float
    compile_s: float = COMPILE_HARD_S


# -- inside a worker ------------------------------------------------------------------------------
def become_worker(memory_limit_mb: float | None) -> None:
    """Once per worker process: its own process group, the parent's signals back to default,
    death with the parent, capped memory and file sizes."""
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)  # the parent kills the whole group: a planner's children die with it
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C belongs to the parent
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGALRM):
        signal.signal(sig, signal.SIG_DFL)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a log flood fails its writes instead
    with contextlib.suppress(OSError, AttributeError):  # Linux only; elsewhere orphans time out
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        libc.prctl(_PR_SET_CHILD_SUBREAPER, 1)  # orphans of a planner's processes come to us
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_FSIZE, (LOG_FILE_LIMIT_BYTES, LOG_FILE_LIMIT_BYTES))
    if memory_limit_mb is not None:
        limit = int(memory_limit_mb * 2**20)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    # fresh stream objects: a lock held by a parent thread at fork time must not block us
    # ... that never fail on a plugin's text (a lone surrogate in a message or a traceback)
    sys.stdout = io.TextIOWrapper(os.fdopen(1, "wb", closefd=False), errors="backslashreplace",
                                  line_buffering=True)
    sys.stderr = io.TextIOWrapper(os.fdopen(2, "wb", closefd=False), errors="backslashreplace",
                                  line_buffering=True)


def _redirect_output(path: Path | None) -> None:
    """Point fds 1 and 2 (Python, C extensions, faulthandler) at the trial's log file, opened
    without following a link (`storage.open_in_run`); a log that cannot be made is a
    `storage.FolderWriteError`."""
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
        sys.stderr.flush()
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    fd = os.open(os.devnull, flags) if path is None else storage.open_in_run(path, flags, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    faulthandler.enable(file=sys.stderr)  # a segfault leaves its Python traceback in the log


def _close_log(path: Path | None) -> None:
    """Flush the trial's log; drop it when empty, cut it to LOG_CAP_BYTES when huge (through
    the descriptor it was written by, never by its name again)."""
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
        sys.stderr.flush()
    if path is None:
        return
    with contextlib.suppress(OSError, storage.FolderWriteError):
        size = os.fstat(1).st_size
        if size == 0:
            storage.remove_in_run(path)
        elif size > LOG_CAP_BYTES:
            os.ftruncate(1, LOG_CAP_BYTES)
            os.pwrite(1, f"\n[log cut at {LOG_CAP_BYTES} of {size} bytes]\n".encode(), LOG_CAP_BYTES)


def _log_path(log_dir: Path | None, item: WorkItem) -> Path | None:
    return None if log_dir is None else log_dir / f"{item.trial.key}.log"


def _children() -> list[int]:
    """This process's children (with the subreaper flag, its orphaned descendants too), read
    from /proc/self/task/*/children: a few small files, however busy the host."""
    pids: list[int] = []
    with contextlib.suppress(OSError):
        for task in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError, ValueError), open(f"/proc/self/task/{task}/children") as fh:
                pids += [int(p) for p in fh.read().split()]
    return pids


def _kill_strays() -> None:
    """Kill and reap whatever a planner left running: the worker is a child subreaper, so its
    planners' descendants, orphaned or not, are its children (`_children`), until none is left.
    Costs microseconds when nothing was forked."""
    for _ in range(16):  # a killed child's own children are ours next: a few rounds at most
        strays = _children()
        if not strays:
            return
        for pid in strays:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)
        for pid in strays:
            with contextlib.suppress(ChildProcessError, OSError):
                os.waitpid(pid, 0)


def _run_and_send(conn: Connection, phase_fd: int, item: WorkItem, ctx: TrialContext,
                  log_dir: Path | None) -> bool:
    """Run one item here and send its record; False when this process should not go on.

    A log that cannot be made, or a trial that met a full or read-only disk, is the results
    folder's failure, not the trial's: ("unwritable", error) is sent instead of a record, and
    the campaign stops (a resume runs the trial again)."""
    log = _log_path(log_dir, item)
    try:
        _redirect_output(log)
    except (OSError, storage.FolderWriteError) as exc:
        conn.send(("unwritable", storage.write_error(log or Path(os.devnull), exc)))
        return False

    current_name, current_began = "prepare", time.monotonic()  # the phase and when it began

    def report(name: str, began: float) -> None:
        os.write(phase_fd, _PHASE_MESSAGE.pack(PHASES.index(name), began))

    def phase(name: str) -> None:
        nonlocal current_name, current_began
        current_name, current_began = name, time.monotonic()
        report(name, current_began)

    def jit_ended(wall_s: float) -> None:  # the phase resumes, its limit moved by the JIT time
        nonlocal current_began
        current_began += wall_s
        report(current_name, current_began)

    keep_going = True
    jit.CLOCK.on_enter = lambda: report("compile", time.monotonic())
    jit.CLOCK.on_exit = jit_ended
    try:
        record = run_item(item, ctx, phase)
    except BaseException as exc:
        if storage.is_unwritable(exc):  # e.g. the log (or the planner's own file) on a full disk
            conn.send(("unwritable", storage.write_error(f"in a worker running trial {item.trial.key}", exc)))
            return False
        if isinstance(exc, MemoryError):
            record = failure_record(item, ctx.schema, PlanStatus.CRASH, f"out of memory: {exc}".strip())
            keep_going = False  # a heap that ran dry may be fragmented or half-updated
        elif isinstance(exc, OSError):
            record = failure_record(item, ctx.schema, PlanStatus.ERROR, f"harness error in the worker: {exc}")
        else:  # a plugin that raised SystemExit, or a bug of ours
            record = failure_record(item, ctx.schema, PlanStatus.ERROR,
                                    f"harness error in the worker: {type(exc).__name__}: {exc}")
            keep_going = not isinstance(exc, (SystemExit, KeyboardInterrupt))
    finally:
        jit.CLOCK.on_enter = jit.CLOCK.on_exit = None
    _close_log(log)
    _redirect_output(None)
    record.retire_worker = record.retire_worker or not keep_going  # the parent must not reuse us
    conn.send(("done", record))
    return not record.retire_worker


def _fresh_main(conn: Connection, phase_fd: int, item: WorkItem, ctx: TrialContext,
                memory_limit_mb: float | None, log_dir: Path | None) -> None:
    become_worker(memory_limit_mb)
    try:
        _run_and_send(conn, phase_fd, item, ctx, log_dir)
        _kill_strays()
    finally:
        os._exit(0)  # no interpreter teardown: no "nanobind: leaked" lines, no atexit hooks


def _shared_main(conn: Connection, phase_fd: int, ctx: TrialContext, memory_limit_mb: float | None,
                 log_dir: Path | None) -> None:
    become_worker(memory_limit_mb)
    try:
        while True:
            item = conn.recv()
            if item is None:
                break
            going = _run_and_send(conn, phase_fd, item, ctx, log_dir)
            _kill_strays()
            if not going:
                break
    except (EOFError, OSError):  # the parent is gone
        pass
    finally:
        os._exit(0)


# -- in the parent --------------------------------------------------------------------------------
class _Child:
    """A forked child with a waitable sentinel. Plain `os.fork`, not `multiprocessing.Process`,
    because a Dask worker is a daemonic process, which `multiprocessing` forbids to have children."""

    def __init__(self, target: Callable[..., None], args: tuple):
        read_end, write_end = os.pipe()  # EOF on read_end: the child is gone (pidfd fallback)
        pid = os.fork()
        if pid == 0:  # pragma: no cover (the child)
            os.close(read_end)
            try:
                target(*args)
            finally:
                os._exit(0)
        os.close(write_end)
        self.pid = pid
        with contextlib.suppress(OSError):
            os.setpgid(pid, pid)  # also here: no race with the child's own call
        self.exitcode: int | None = None
        try:
            self.sentinel = os.pidfd_open(pid)
            os.close(read_end)
        except (AttributeError, OSError):
            self.sentinel = read_end

    def _reap(self, block: bool) -> None:
        if self.exitcode is not None:
            return
        pid, status = os.waitpid(self.pid, 0 if block else os.WNOHANG)
        if pid:
            self.exitcode = os.waitstatus_to_exitcode(status)
            os.close(self.sentinel)

    def is_alive(self) -> bool:
        self._reap(block=False)
        return self.exitcode is None

    def join(self, timeout: float | None = None) -> None:
        if self.exitcode is None and timeout is not None:
            wait([self.sentinel], timeout)
            self._reap(block=False)
        else:
            self._reap(block=True)

    def kill(self) -> None:
        """SIGKILL the child's whole process group (its planner's children too)."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGKILL)
        if self.is_alive():
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)


@dataclass
class _Proc:
    process: _Child
    conn: Connection  # work items in, the record out
    phases: int  # read end of the worker's phase reports (non-blocking)
    shared: bool
    item: WorkItem | None = None
    limits: Limits | None = None  # of `item`
    phase: str = "prepare"
    deadline: float = float("inf")  # the hard limit of `phase`
    recheck: float = float("inf")  # no later phase can be past its limit before this

    def close(self) -> None:
        self.conn.close()
        with contextlib.suppress(OSError):
            os.close(self.phases)


def pair_of(item: WorkItem) -> tuple[str, str]:
    return item.trial.world.name, item.trial.planner.name


class LocalExecutor:
    """Runs up to `jobs` trials at once in forked workers; `on_record` is called as each ends.

    Trials of planners that can share a worker reuse up to `jobs` persistent workers; the others
    get one fresh fork each. Results do not depend on `jobs` or on which worker ran a trial.
    """

    def __init__(
        self,
        ctx: TrialContext,
        jobs: int,
        limits: Callable[[WorkItem], Limits],
        fresh: Callable[[WorkItem], bool],
        memory_limit_mb: float | None = None,
        log_dir: Path | None = None,
    ):
        self.ctx = ctx
        self.jobs = max(1, int(jobs))
        self.limits = limits
        self.fresh = fresh
        self.memory_limit_mb = memory_limit_mb
        self.log_dir = log_dir
        self.broken: dict[tuple[str, str], tuple[PlanStatus, str]] = {}
        self._busy: list[_Proc] = []
        self._idle: list[_Proc] = []

    def run(self, items: Iterable[WorkItem], on_record: OnRecord, on_tick: OnTick | None = None,
            keep_workers: bool = False) -> None:
        gc.collect()
        gc.freeze()  # forked workers never scan (or copy) the parent's objects in their GC
        pending: Iterator[WorkItem] = iter(items)
        waiting: deque[WorkItem] = deque()
        exhausted = False
        try:
            while True:
                while len(self._busy) < self.jobs:
                    if not waiting and not exhausted:
                        nxt = next(pending, None)
                        if nxt is None:
                            exhausted = True
                        else:
                            waiting.append(nxt)
                    if not waiting:
                        break
                    item = waiting.popleft()
                    if pair_of(item) in self.broken:
                        status, why = self.broken[pair_of(item)]
                        on_record(failure_record(item, self.ctx.schema, status, why))
                        continue
                    self._start(item)
                if not self._busy:
                    break
                self._collect(on_record)
                if on_tick is not None:
                    on_tick()
        finally:
            if keep_workers:
                self._stop_busy()
            else:
                self.shutdown()
            gc.unfreeze()  # frozen objects would outlive the interpreter (nanobind "leaked" lines)

    def _start(self, item: WorkItem) -> None:
        if self.fresh(item):
            proc = self._fork(_fresh_main, (item, self.ctx, self.memory_limit_mb, self.log_dir), shared=False)
        else:
            proc = self._idle.pop() if self._idle else self._fork(
                _shared_main, (self.ctx, self.memory_limit_mb, self.log_dir), shared=True
            )
            proc.conn.send(item)
        proc.item, proc.limits = item, self.limits(item)
        self._enter(proc, "prepare", time.monotonic())
        self._busy.append(proc)

    def _fork(self, target: Callable[..., None], args: tuple, shared: bool) -> _Proc:
        parent_end, child_end = mp.Pipe(duplex=True)
        phases_in, phases_out = os.pipe()
        try:
            process = _Child(target, (child_end, phases_out, *args))
        except BaseException:
            os.close(phases_in)
            raise
        finally:
            child_end.close()
            os.close(phases_out)
        os.set_blocking(phases_in, False)
        return _Proc(process, parent_end, phases_in, shared)

    @staticmethod
    def _enter(proc: _Proc, phase: str, began: float) -> None:
        assert proc.limits is not None
        proc.phase = phase
        proc.deadline = began + getattr(proc.limits, f"{phase}_s")
        LocalExecutor._looked(proc)

    @staticmethod
    def _looked(proc: _Proc) -> None:
        """The parent knows `proc`'s phase as of now: a phase that begins later ends no sooner
        than now + its limit, so the next look is due by then."""
        limits = proc.limits
        assert limits is not None
        later = {"prepare": (limits.solve_s, limits.record_s), "solve": (limits.record_s,),
                 "record": (limits.record_s,),  # JIT work ends by resuming the phase it paused
                 "compile": (limits.prepare_s, limits.solve_s, limits.record_s)}[proc.phase]
        proc.recheck = time.monotonic() + min(later)

    def _read_phase(self, proc: _Proc) -> None:
        """Take in the worker's phase reports since the last look (the latest counts)."""
        data = _drain(proc.phases)
        index, began = (_PHASE_MESSAGE.unpack_from(data, len(data) - _PHASE_MESSAGE.size)
                        if len(data) >= _PHASE_MESSAGE.size else (-1, 0.0))
        if 0 <= index < len(PHASES) and math.isfinite(began):
            self._enter(proc, PHASES[index], began)
        else:  # nothing new, or garbage a plugin wrote into the pipe: the phase stays as it was
            self._looked(proc)

    def _collect(self, on_record: OnRecord) -> None:
        waitables = [p.conn for p in self._busy] + [p.process.sentinel for p in self._busy]
        wake = min(min(p.deadline, p.recheck) for p in self._busy)
        wait(waitables, timeout=max(0.0, min(IDLE_WAKE_S, wake - time.monotonic())))
        still = []
        for proc in self._busy:
            record = self._poll(proc)
            if record is None:
                still.append(proc)
            else:
                on_record(record)
        self._busy = still

    def _poll(self, proc: _Proc) -> TrialRecord | None:
        item = proc.item
        assert item is not None
        self._read_phase(proc)
        while proc.conn.poll():
            try:
                kind, value = proc.conn.recv()
                if kind not in ("done", "unwritable") or (kind == "done" and not isinstance(value, TrialRecord)):
                    raise ValueError(f"unknown message {kind!r:.40}")
            except (EOFError, OSError):
                return self._dead(proc)
            except Exception as exc:  # a plugin wrote into the worker's link to us
                return self._dead(proc, f"its messages to the harness were garbled ({_short(exc)})")
            if kind == "unwritable":  # a storage.FolderWriteError: the campaign stops, resume reruns
                self._release(proc, keep=False)
                raise value
            self._release(proc, keep=proc.shared and not value.retire_worker)
            if value.prepare_failed:
                self.broken[pair_of(item)] = (
                    PlanStatus(value.row["status"]),
                    f"not run: {value.row['error']} (in an earlier trial of this planner on this world)",
                )
            return value
        if not proc.process.is_alive():
            return self._dead(proc)
        if time.monotonic() > proc.deadline:
            self._read_phase(proc)  # a phase that began just now has a deadline of its own
        if time.monotonic() > proc.deadline:
            self._kill(proc)
            limit = getattr(proc.limits, f"{proc.phase}_s")
            what = {"prepare": "prepare", "solve": "solve", "record": "validation and metrics",
                    "compile": "numba compilation"}[proc.phase]
            msg = f"killed after the hard limit of {limit:g} s in {what} (it did not stop)"
            if proc.phase == "prepare":
                self.broken[pair_of(item)] = (PlanStatus.TIMEOUT, f"not run: {msg} (in an earlier trial)")
            return failure_record(item, self.ctx.schema, PlanStatus.TIMEOUT, msg)
        return None

    def _release(self, proc: _Proc, keep: bool) -> None:
        proc.item = None
        if keep and proc.process.is_alive():
            _drain(proc.phases)  # the finished item's reports (all sent before its record): dropped
            self._idle.append(proc)
            return
        proc.process.join(timeout=5)
        if proc.process.is_alive():
            proc.process.kill()
            proc.process.join()
        proc.close()

    def _dead(self, proc: _Proc, why: str | None = None) -> TrialRecord:
        item = proc.item
        assert item is not None
        proc.process.kill()  # the group: a dead worker's children must not live on
        proc.process.join()
        proc.close()
        msg = why or death_message(proc.process.exitcode, self.memory_limit_mb)
        if proc.phase == "prepare":
            self.broken[pair_of(item)] = (PlanStatus.CRASH, f"not run: {msg} in prepare (in an earlier trial)")
        return failure_record(item, self.ctx.schema, PlanStatus.CRASH, msg)

    @staticmethod
    def _kill(proc: _Proc) -> None:
        proc.process.kill()
        proc.process.join()
        proc.close()

    def _stop_busy(self) -> None:
        for proc in self._busy:
            self._kill(proc)
        self._busy = []

    def shutdown(self) -> None:
        """Kill whatever still runs (Ctrl-C, an error in `on_record`); stop the idle workers."""
        self._stop_busy()
        for proc in self._idle:
            with contextlib.suppress(OSError):
                proc.conn.send(None)
        for proc in self._idle:
            proc.process.join(timeout=1)
            if proc.process.is_alive():
                proc.process.kill()
                proc.process.join()
            proc.close()
        self._idle = []


def _short(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())[:120]


def _drain(fd: int) -> bytes:
    """Everything waiting on a non-blocking pipe (whole phase messages: each write is atomic)."""
    data = b""
    with contextlib.suppress(OSError):  # BlockingIOError: nothing (more) to read
        while chunk := os.read(fd, _PHASE_READ):
            data += chunk
    return data


def death_message(code: int | None, memory_limit_mb: float | None = None) -> str:
    if code is not None and code < 0:
        name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else str(-code)
        hint = " (out of memory?)" if name in ("SIGKILL", "SIGABRT") else ""
        if hint and memory_limit_mb:
            hint = f" (out of memory? memory limit {memory_limit_mb:g} MB)"
        return f"worker process died from signal {name}{hint}"
    return f"worker process exited with code {code} without a result"


def address_space_mb() -> float:
    """Virtual memory this process maps now: a worker's RLIMIT_AS must leave room above it."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[0])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


def run_items(ctx: TrialContext, items: list[WorkItem], limits: Limits, fresh: bool = True,
              memory_limit_mb: float | None = None) -> list[TrialRecord]:
    """Run a few items to completion (conformance checks, references): records in item order."""
    got: list[TrialRecord] = []
    executor = LocalExecutor(ctx, 1, lambda _: limits, lambda _: fresh, memory_limit_mb)
    executor.run(items, got.append)  # one job: records come back in item order
    return got
