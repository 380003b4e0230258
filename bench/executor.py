"""Run trials in forked worker processes, each with a hard wall-clock limit.

Two kinds of worker, both forked from the parent after `Runner.prepare`, so they inherit the
prepared worlds (FCL models, lattice caches) copy-on-write instead of rebuilding them:

- a *shared* worker is forked once and runs many trials, receiving only a task index through its
  pipe (no pickled worlds); a trial that hangs or crashes costs that worker, which is replaced.
- a *fresh* process is forked per trial for planners that declare `needs_fresh_process` (OMPL:
  its RNG can be seeded once per process). The parent never creates an OMPL object, so each fork
  starts from a "server" that has imported OMPL but never touched its RNG.

Either way a segfault, a hang or memory exhaustion costs one trial, never the campaign.
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import io
import multiprocessing as mp
import os
import resource
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from bench.planner import Planner
from bench.problem import Problem
from bench.result import PlanResult
from bench.status import PlanStatus

OnDone = Callable[["TrialOutcome"], None]
OnTick = Callable[[], None]
_PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class TrialSpec:
    """Everything a remote worker needs to rebuild a trial from scratch (plain, picklable data)."""

    key: str
    world_id: str
    world_params: dict[str, Any]
    planner_id: str
    planner_params: dict[str, Any]
    seed: int
    time_limit: float | None
    max_iterations: int | None
    vehicle: dict[str, float]
    plugin_files: tuple[str, ...] = ()


@dataclass
class TrialTask:
    key: str
    planner: Planner
    make_problem: Callable[[], Problem]
    hard_limit: float  # seconds of wall-clock time before the worker is killed
    log_path: Path | None = None
    info: dict[str, Any] = field(default_factory=dict)
    spec: TrialSpec | None = None  # for executors that cannot share memory with the parent
    force_fresh: bool = False  # fork a process for this trial even if the planner could share

    @property
    def fresh(self) -> bool:
        return self.force_fresh or bool(self.planner.capabilities.needs_fresh_process)


@dataclass
class TrialOutcome:
    task: TrialTask
    result: PlanResult
    cpu_time_s: float = float("nan")
    wall_time_s: float = float("nan")
    prepare_time_s: float | None = None  # set when the worker, not the parent, prepared


# -- inside a worker ------------------------------------------------------------------------------
def become_worker(memory_limit_mb: float | None) -> None:
    """Once per worker process: Ctrl-C is the parent's, die with the parent, cap the memory."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(OSError, AttributeError):  # Linux only; elsewhere orphans time out
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if memory_limit_mb is not None:
        limit = int(memory_limit_mb * 2**20)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    # fresh stream objects: a lock held by a parent thread at fork time must not block us
    sys.stdout = io.TextIOWrapper(os.fdopen(1, "wb", closefd=False), line_buffering=True)
    sys.stderr = io.TextIOWrapper(os.fdopen(2, "wb", closefd=False), line_buffering=True)


def _redirect_output(path: Path | None) -> None:
    """Point fds 1 and 2 (Python, C extensions, faulthandler) at the trial's log file."""
    sys.stdout.flush()
    sys.stderr.flush()
    target = os.devnull if path is None else path
    fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    faulthandler.enable(file=sys.stderr)  # a segfault leaves its Python traceback in the log


def run_trial(task: TrialTask, memory_limit_mb: float | None = None) -> tuple:
    """Plan one trial in this process: ("ok", result, cpu, wall) or ("error", message, cpu, wall)."""
    _redirect_output(task.log_path)
    try:
        problem = task.make_problem()
        ptc = problem.termination()
        c0, t0 = time.process_time(), time.perf_counter()
        result = task.planner.solve(problem, ptc)
        payload: tuple = ("ok", result, time.process_time() - c0, time.perf_counter() - t0)
    except MemoryError as exc:
        limit = f" (memory limit {memory_limit_mb:g} MB)" if memory_limit_mb else ""
        payload = ("oom", f"out of memory{limit}: MemoryError {exc}".rstrip(), float("nan"), float("nan"))
    except BaseException as exc:  # a plugin's failure is a trial's outcome, not ours
        traceback.print_exc()
        payload = ("error", f"{type(exc).__name__}: {exc}", float("nan"), float("nan"))
    sys.stdout.flush()
    sys.stderr.flush()
    return payload


def _send(conn: Connection, payload: tuple) -> None:
    try:
        conn.send(payload)
    except Exception as exc:  # e.g. an unpicklable result
        conn.send(("error", f"result could not be sent back: {exc}", payload[2], payload[3]))


def _fresh_main(conn: Connection, task: TrialTask, memory_limit_mb: float | None) -> None:
    become_worker(memory_limit_mb)
    try:
        _send(conn, run_trial(task, memory_limit_mb))
    finally:
        os._exit(0)  # no interpreter teardown: no "nanobind: leaked" lines, no atexit hooks


def _shared_main(conn: Connection, tasks: Sequence[TrialTask], memory_limit_mb: float | None) -> None:
    become_worker(memory_limit_mb)
    try:
        while True:
            index = conn.recv()
            if index is None:
                break
            payload = run_trial(tasks[index], memory_limit_mb)
            _send(conn, payload)
            if payload[0] == "oom":  # a heap that ran dry may be fragmented or half-updated
                break
            _redirect_output(None)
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
        if self.is_alive():
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)


@dataclass
class _Proc:
    process: _Child
    conn: Connection
    shared: bool
    task: TrialTask | None = None
    deadline: float = float("inf")


class LocalExecutor:
    """Runs up to `jobs` trials at once in forked workers; `on_done` is called as each one ends.

    Trials of planners that can share a worker reuse up to `jobs` persistent workers; the others
    get one fresh fork each. Results do not depend on `jobs` or on which worker ran a trial.
    """

    def __init__(self, jobs: int, memory_limit_mb: float | None = None):
        self.jobs = max(1, int(jobs))
        self.memory_limit_mb = memory_limit_mb
        self._tasks: Sequence[TrialTask] = ()
        self._busy: list[_Proc] = []
        self._idle: list[_Proc] = []

    def run(self, tasks: Sequence[TrialTask], on_done: OnDone, on_tick: OnTick | None = None) -> None:
        self._tasks = list(tasks)  # shared workers inherit this list and receive indices into it
        pending = deque(range(len(self._tasks)))
        try:
            while pending or self._busy:
                while pending and len(self._busy) < self.jobs:
                    self._start(pending.popleft())
                self._collect(on_done)
                if on_tick is not None:
                    on_tick()
        finally:
            self.shutdown()

    def _start(self, index: int) -> None:
        task = self._tasks[index]
        if task.fresh:
            proc = self._fork(_fresh_main, (task, self.memory_limit_mb), shared=False)
        else:
            proc = self._idle.pop() if self._idle else self._fork(
                _shared_main, (self._tasks, self.memory_limit_mb), shared=True
            )
            proc.conn.send(index)
        proc.task, proc.deadline = task, time.monotonic() + task.hard_limit
        self._busy.append(proc)

    def _fork(self, target: Callable[..., None], args: tuple, shared: bool) -> _Proc:
        parent_end, child_end = mp.Pipe(duplex=shared)
        process = _Child(target, (child_end, *args))
        child_end.close()
        return _Proc(process, parent_end, shared)

    def _collect(self, on_done: OnDone) -> None:
        waitables = [p.conn for p in self._busy] + [p.process.sentinel for p in self._busy]
        next_deadline = min(p.deadline for p in self._busy)
        wait(waitables, timeout=max(0.0, min(0.25, next_deadline - time.monotonic())))
        still = []
        for proc in self._busy:
            outcome = self._poll(proc)
            if outcome is None:
                still.append(proc)
            else:
                on_done(outcome)
        self._busy = still

    def _poll(self, proc: _Proc) -> TrialOutcome | None:
        task = proc.task
        assert task is not None
        if proc.conn.poll():
            try:
                kind, value, cpu, wall = proc.conn.recv()
            except (EOFError, OSError):
                return self._dead(proc)
            self._release(proc, keep=proc.shared and kind != "oom")
            if kind == "ok":
                return TrialOutcome(task, value, cpu, wall)
            return TrialOutcome(task, PlanResult.failure(PlanStatus.ERROR, value), cpu, wall)
        if not proc.process.is_alive():
            return self._dead(proc)
        if time.monotonic() > proc.deadline:
            self._kill(proc)
            msg = f"killed after the hard limit of {task.hard_limit:g} s (planner did not stop)"
            return TrialOutcome(task, PlanResult.failure(PlanStatus.TIMEOUT, msg))
        return None

    def _release(self, proc: _Proc, keep: bool) -> None:
        proc.task = None
        if keep:
            self._idle.append(proc)
            return
        proc.process.join(timeout=5)
        if proc.process.is_alive():
            self._kill(proc)
        proc.conn.close()

    def _dead(self, proc: _Proc) -> TrialOutcome:
        assert proc.task is not None
        proc.process.join()
        proc.conn.close()
        msg = death_message(proc.process.exitcode, self.memory_limit_mb)
        return TrialOutcome(proc.task, PlanResult.failure(PlanStatus.CRASH, msg))

    @staticmethod
    def _kill(proc: _Proc) -> None:
        proc.process.kill()
        proc.process.join()
        proc.conn.close()

    def shutdown(self) -> None:
        """Kill whatever still runs (Ctrl-C, an error in `on_done`); stop the idle workers."""
        for proc in self._busy:
            self._kill(proc)
        for proc in self._idle:
            with contextlib.suppress(OSError):
                proc.conn.send(None)
        for proc in self._idle:
            proc.process.join(timeout=1)
            if proc.process.is_alive():
                proc.process.kill()
                proc.process.join()
            proc.conn.close()
        self._busy, self._idle = [], []


def death_message(code: int | None, memory_limit_mb: float | None = None) -> str:
    if code is not None and code < 0:
        name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else str(-code)
        hint = " (out of memory?)" if name in ("SIGKILL", "SIGABRT") else ""
        if hint and memory_limit_mb:
            hint = f" (out of memory? memory limit {memory_limit_mb:g} MB)"
        return f"worker process died from signal {name}{hint}"
    return f"worker process exited with code {code} without a result"


ForkExecutor = LocalExecutor  # the name before shared workers existed


def address_space_mb() -> float:
    """Virtual memory this process maps now: a worker's RLIMIT_AS must leave room above it."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[0])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0
