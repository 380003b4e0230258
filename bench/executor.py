"""Run trials in forked worker processes, each with a hard wall-clock limit.

A fresh fork per trial gives every trial a process of its own: OMPL's RNG (seedable once per
process) starts clean, a segfault or a hang costs one trial, and the parent's prepared worlds
(FCL models, lattice caches) are shared copy-on-write instead of rebuilt.
"""

from __future__ import annotations

import faulthandler
import io
import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from bench.planner import Planner
from bench.problem import Problem
from bench.result import PlanResult
from bench.status import PlanStatus


@dataclass
class TrialTask:
    key: str
    planner: Planner
    make_problem: Callable[[], Problem]
    hard_limit: float  # seconds of wall-clock time before the worker is killed
    log_path: Path | None = None
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class TrialOutcome:
    task: TrialTask
    result: PlanResult
    cpu_time_s: float = float("nan")
    wall_time_s: float = float("nan")


def _worker(conn: Connection, task: TrialTask) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if task.log_path is not None:
        fd = os.open(task.log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
    # fresh stream objects: a lock held by a parent thread at fork time must not block us
    sys.stdout = io.TextIOWrapper(os.fdopen(1, "wb", closefd=False), line_buffering=True)
    sys.stderr = io.TextIOWrapper(os.fdopen(2, "wb", closefd=False), line_buffering=True)
    if faulthandler.is_enabled():  # crash tracebacks go to the trial's log, not the terminal
        faulthandler.enable(file=sys.stderr)
    try:
        problem = task.make_problem()
        ptc = problem.termination()
        c0, t0 = time.process_time(), time.perf_counter()
        result = task.planner.solve(problem, ptc)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        payload: tuple = ("ok", result, cpu, wall)
    except BaseException as exc:  # a plugin's failure is a trial's outcome, not ours
        traceback.print_exc()
        payload = ("error", f"{type(exc).__name__}: {exc}", float("nan"), float("nan"))
    try:
        conn.send(payload)
    except Exception as exc:  # e.g. an unpicklable result
        conn.send(("error", f"result could not be sent back: {exc}", payload[2], payload[3]))
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)  # no interpreter teardown: no "nanobind: leaked" lines, no atexit hooks


@dataclass
class _Running:
    task: TrialTask
    process: Any
    conn: Connection
    deadline: float


class ForkExecutor:
    """Runs up to `jobs` trials at once; `on_done` is called in the parent as each one ends."""

    def __init__(self, jobs: int):
        self.jobs = max(1, int(jobs))
        self._ctx = mp.get_context("fork")
        self._running: list[_Running] = []

    def run(self, tasks: Iterable[TrialTask], on_done: Callable[[TrialOutcome], None]) -> None:
        pending = deque(tasks)
        try:
            while pending or self._running:
                while pending and len(self._running) < self.jobs:
                    self._start(pending.popleft())
                self._collect(on_done)
        finally:
            self.shutdown()

    def _start(self, task: TrialTask) -> None:
        reader, writer = self._ctx.Pipe(duplex=False)
        process = self._ctx.Process(target=_worker, args=(writer, task), daemon=True)
        process.start()
        writer.close()
        self._running.append(_Running(task, process, reader, time.monotonic() + task.hard_limit))

    def _collect(self, on_done: Callable[[TrialOutcome], None]) -> None:
        waitables = [r.conn for r in self._running] + [r.process.sentinel for r in self._running]
        next_deadline = min(r.deadline for r in self._running)
        wait(waitables, timeout=max(0.0, min(0.25, next_deadline - time.monotonic())))
        still = []
        for run in self._running:
            outcome = self._poll(run)
            if outcome is None:
                still.append(run)
            else:
                on_done(outcome)
        self._running = still

    def _poll(self, run: _Running) -> TrialOutcome | None:
        if run.conn.poll():
            try:
                kind, value, cpu, wall = run.conn.recv()
            except (EOFError, OSError):
                return self._dead(run)
            run.process.join(timeout=5)
            if run.process.is_alive():
                run.process.kill()
            run.conn.close()
            if kind == "ok":
                return TrialOutcome(run.task, value, cpu, wall)
            return TrialOutcome(run.task, PlanResult.failure(PlanStatus.ERROR, value), cpu, wall)
        if not run.process.is_alive():
            return self._dead(run)
        if time.monotonic() > run.deadline:
            run.process.kill()
            run.process.join()
            run.conn.close()
            msg = f"killed after the hard limit of {run.task.hard_limit:g} s (planner did not stop)"
            return TrialOutcome(run.task, PlanResult.failure(PlanStatus.TIMEOUT, msg))
        return None

    def _dead(self, run: _Running) -> TrialOutcome:
        run.process.join()
        run.conn.close()
        code = run.process.exitcode
        if code is not None and code < 0:
            name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else str(-code)
            msg = f"worker process died from signal {name}"
        else:
            msg = f"worker process exited with code {code} without a result"
        return TrialOutcome(run.task, PlanResult.failure(PlanStatus.CRASH, msg))

    def shutdown(self) -> None:
        for run in self._running:
            if run.process.is_alive():
                run.process.kill()
            run.process.join()
            run.conn.close()
        self._running = []
