"""Run trials on a Dask distributed cluster (`pip install -e '.[dask]'`).

A Dask task is self-contained (`TrialSpec`: world and planner ids and parameters, seed, budget,
vehicle, plugin files): each Dask worker process builds worlds and prepares planners once per key
and caches them. The trial itself runs in a process forked from the Dask worker with the same
hard wall-clock limit as locally, so a hang, a segfault or an OMPL planner (fresh RNG per
process) never takes the Dask worker down. Results come back to the client, which validates,
computes metrics and journals exactly as for local runs.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bench.errors import ConfigError
from bench.executor import LocalExecutor, OnDone, OnTick, TrialOutcome, TrialSpec, TrialTask
from bench.problem import Budget, Problem
from bench.result import PlanResult
from bench.status import PlanStatus
from bench.vehicle import Vehicle

INSTALL_HINT = "executor 'dask' needs dask.distributed: pip install -e '.[dask]'"


def require_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ConfigError(INSTALL_HINT) from None
    return distributed


# -- on a Dask worker -----------------------------------------------------------------------------
_CACHE: dict[tuple, Any] = {}  # per Dask worker process: registries, worlds, prepared planners


def _cached(key: tuple, make: Any) -> Any:
    if key not in _CACHE:
        _CACHE[key] = make()
    return _CACHE[key]


def _blob(params: dict[str, Any]) -> str:
    return json.dumps(params, sort_keys=True, default=str)


def _prepared(spec: TrialSpec) -> tuple[Any, Any, float]:
    """(world, planner, seconds spent building and preparing them, once per worker process)."""
    from bench.plugins import load_registry

    registry = _cached(("registry", spec.plugin_files), lambda: load_registry(spec.plugin_files))
    wkey = ("world", spec.plugin_files, spec.world_id, _blob(spec.world_params))

    def build_world() -> tuple[Any, float]:
        t0 = time.perf_counter()
        world = registry.make_world_factory(spec.world_id, **spec.world_params).build()
        return world, time.perf_counter() - t0

    world, build_s = _cached(wkey, build_world)
    vehicle = Vehicle(**spec.vehicle)

    def prepare() -> tuple[Any, float]:
        planner = registry.make_planner(spec.planner_id, **spec.planner_params)
        t0 = time.perf_counter()
        if not planner.capabilities.needs_fresh_process:  # never touch OMPL in this process
            planner.prepare(_problem(world, spec, vehicle))
        return planner, time.perf_counter() - t0

    pkey = (*wkey, spec.planner_id, _blob(spec.planner_params), _blob(spec.vehicle))
    planner, prep_s = _cached(pkey, prepare)
    return world, planner, build_s + prep_s


def _problem(world: Any, spec: TrialSpec, vehicle: Vehicle) -> Problem:
    return Problem.for_trial(world, spec.seed, vehicle, Budget(spec.time_limit, spec.max_iterations))


def run_remote(spec: TrialSpec, hard_limit: float, memory_limit_mb: float | None) -> dict[str, Any]:
    """The Dask task: plan one trial in a process forked from this worker; return plain data."""
    world, planner, prepare_s = _prepared(spec)
    vehicle = Vehicle(**spec.vehicle)
    with tempfile.TemporaryDirectory(prefix="seabench-") as tmp:
        log = Path(tmp) / "trial.log"
        # a fresh fork even for planners that could share: the Dask worker is the server
        task = TrialTask(
            spec.key, planner, lambda: _problem(world, spec, vehicle), hard_limit, log,
            force_fresh=True,
        )
        got: list[TrialOutcome] = []
        LocalExecutor(1, memory_limit_mb).run([task], got.append)
        log_text = log.read_text(errors="replace") if log.exists() else ""
    outcome = got[0]
    return {
        "result": outcome.result,
        "cpu_time_s": outcome.cpu_time_s,
        "wall_time_s": outcome.wall_time_s,
        "prepare_time_s": prepare_s,
        "log": log_text,
    }


# -- on the client --------------------------------------------------------------------------------
class DaskExecutor:
    """Submits every trial to a Dask cluster; `scheduler=None` starts a LocalCluster of `jobs`."""

    def __init__(self, scheduler: str | None, jobs: int, memory_limit_mb: float | None = None):
        self.scheduler = scheduler
        self.jobs = max(1, int(jobs))
        self.memory_limit_mb = memory_limit_mb

    def _connect(self) -> tuple[Any, Any]:
        distributed = require_distributed()
        if self.scheduler:
            try:
                return distributed.Client(self.scheduler, timeout="20s"), None
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"cannot reach the Dask scheduler {self.scheduler}: {exc}") from None
        cluster = distributed.LocalCluster(
            n_workers=self.jobs, threads_per_worker=1, processes=True, memory_limit=0,
            dashboard_address=None,
        )
        return distributed.Client(cluster), cluster

    def run(self, tasks: Sequence[TrialTask], on_done: OnDone, on_tick: OnTick | None = None) -> None:
        if not tasks:
            return
        if any(t.spec is None for t in tasks):
            raise ValueError("the Dask executor needs tasks with a TrialSpec")
        distributed = require_distributed()
        client, cluster = self._connect()
        futures: dict[Any, TrialTask] = {}
        try:
            for task in tasks:
                future = client.submit(
                    run_remote, task.spec, task.hard_limit, self.memory_limit_mb,
                    key=f"trial-{task.key}-{id(self):x}", pure=False, retries=0,
                )
                futures[future] = task
            for future in distributed.as_completed(list(futures)):
                on_done(self._outcome(futures[future], future))
                if on_tick is not None:
                    on_tick()
        finally:
            with contextlib.suppress(Exception):
                client.cancel(list(futures), force=True)
            with contextlib.suppress(Exception):
                client.close()
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close()

    @staticmethod
    def _outcome(task: TrialTask, future: Any) -> TrialOutcome:
        try:
            data = future.result()
        except Exception as exc:  # the worker itself died, or the environment there is broken
            status = PlanStatus.CRASH if type(exc).__name__ == "KilledWorker" else PlanStatus.ERROR
            msg = f"dask task failed: {type(exc).__name__}: {exc}"
            return TrialOutcome(task, PlanResult.failure(status, msg))
        if data["log"] and task.log_path is not None:
            task.log_path.write_text(data["log"])
        return TrialOutcome(
            task, data["result"], data["cpu_time_s"], data["wall_time_s"], data["prepare_time_s"]
        )
