"""Run trials on a Dask distributed cluster (`pip install -e '.[dask]'`).

A Dask task carries one `WorkItem` (plain data: the `Trial` and its world's reference optimum),
the phase limits and a `RemoteSpec` (plugin files, the row schema, the metric ids). Each Dask
worker process keeps one `LocalExecutor` of its own: worlds and planners are rebuilt there from
the registry once per worker process, and every trial runs in a process forked from the Dask
worker (a persistent one for planners that can share, a fresh one for OMPL), with the same
phase limits, validation, metrics and records as locally. So a hang, a segfault or an OMPL
planner never takes the Dask worker down, and the results folder does not depend on the executor.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.errors import ConfigError
from bench.executor import Limits, LocalExecutor, OnRecord, OnTick
from bench.status import PlanStatus
from bench.storage import FolderWriteError, write_text_atomic
from bench.worker import TrialContext, TrialRecord, WorkItem, failure_record
from bench.world import build_world

if TYPE_CHECKING:
    from bench.harness import Campaign

INSTALL_HINT = "executor 'dask' needs dask.distributed: pip install -e '.[dask]'"
IN_FLIGHT_PER_JOB = 4  # tasks submitted ahead of the results, per worker


def require_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ConfigError(INSTALL_HINT) from None
    return distributed


@dataclass(frozen=True)
class RemoteSpec:
    """What a Dask worker needs besides the trial to run it like the local executor."""

    plugin_files: tuple[str, ...]
    schema: tuple[tuple[str, str, str], ...]  # (name, dtype, doc) of every column
    metric_ids: tuple[str, ...]
    validation_resolution: float
    memory_limit_mb: float | None


def check_scheduler(address: str | None) -> None:
    """A scheduler address that distributed can parse (a known scheme, a host without spaces, a
    port in 1-65535), checked before any results folder is made; None is a LocalCluster."""
    if address is None:
        return
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    try:
        scheme, location = parse_address(address, strict=True)
        get_backend(scheme)  # a ValueError naming the known schemes
        if scheme in ("tcp", "tls", "ws", "wss"):
            host, port = parse_host_port(location, 8786)
            if not host or any(c.isspace() for c in host) or not 0 < int(port) < 65536:
                raise ValueError(f"host {host!r}, port {port}")
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"scheduler {address!r} is not a Dask address like tcp://HOST:8786 "
                          f"({' '.join(str(exc).split())})") from None


# -- on a Dask worker -----------------------------------------------------------------------------
_POOLS: dict[RemoteSpec, tuple[LocalExecutor, TrialContext, Path]] = {}
_LIMITS: dict[str, Limits] = {}  # per running trial key: its phase limits ...
_FRESH: dict[str, bool] = {}  # ... and whether it needs a fresh process


def _context(spec: RemoteSpec) -> TrialContext:
    from bench import jit
    from bench.plugins import load_registry
    from bench.schema import Column, RowSchema
    from bench.warmup import warm_up_collision

    jit.install()  # JIT work inside a trial is measured and kept out of its budget
    warm_up_collision()  # kernels compiled here are inherited by every trial forked from here
    registry = load_registry(spec.plugin_files)
    metrics = [(m, registry.metrics[m], registry.metrics[m].load()) for m in spec.metric_ids]
    schema = RowSchema(Column(*c) for c in spec.schema)
    ctx = TrialContext(schema, metrics, spec.validation_resolution, registry=registry)

    def resolve(trial: Any) -> tuple[Any, Any]:
        wname, pname = trial.world.name, trial.planner.name
        if wname not in ctx.worlds:
            world = build_world(registry.make_world_factory(trial.world.id, **trial.world.params),
                                trial.vehicle)
            ctx.worlds[wname] = world
        if pname not in ctx.planners:
            planner = registry.make_planner(trial.planner.id, **trial.planner.params)
            type(planner).preload()
            planner.warm_up()
            ctx.planners[pname] = planner
        return ctx.worlds[wname], ctx.planners[pname]

    ctx.resolve = resolve
    return ctx


def _pool(spec: RemoteSpec) -> tuple[LocalExecutor, TrialContext, Path]:
    if spec not in _POOLS:
        ctx = _context(spec)
        logs = Path(tempfile.mkdtemp(prefix="seabench-logs-"))
        pool = LocalExecutor(ctx, 1, lambda item: _LIMITS[item.trial.key],
                             lambda item: _FRESH[item.trial.key], spec.memory_limit_mb, logs)
        _POOLS[spec] = (pool, ctx, logs)
    return _POOLS[spec]


def run_remote(spec: RemoteSpec, item: WorkItem, limits: Limits, fresh: bool) -> tuple[TrialRecord, str]:
    """The Dask task: run one trial in a process forked from this Dask worker; return the record
    and the trial's log text."""
    pool, ctx, logs = _pool(spec)
    key = item.trial.key
    _LIMITS[key], _FRESH[key] = limits, fresh
    if fresh:  # build world and planner here, so the fresh fork inherits them
        try:
            ctx.world_and_planner(item.trial)
        except Exception as exc:
            record = failure_record(item, ctx.schema, PlanStatus.ERROR, f"cannot set up the trial on the Dask worker: {exc}")
            return record, ""
    got: list[TrialRecord] = []
    try:
        pool.run([item], got.append, keep_workers=True)
    finally:
        _LIMITS.pop(key, None)
        _FRESH.pop(key, None)
    log = logs / f"{key}.log"
    text = ""
    if log.exists():
        text = log.read_text(errors="replace")
        log.unlink()
    return got[0], text


# -- on the client --------------------------------------------------------------------------------
class DaskExecutor:
    """Submits every trial to a Dask cluster; `scheduler=None` starts a LocalCluster of `jobs`."""

    def __init__(self, campaign: Campaign, scheduler: str | None, jobs: int,
                 memory_limit_mb: float | None = None, plugin_files: tuple[str, ...] = (),
                 log_dir: Path | None = None):
        self.campaign = campaign
        self.scheduler = scheduler
        self.jobs = max(1, int(jobs))
        self.log_dir = log_dir
        self.spec = RemoteSpec(
            tuple(plugin_files),
            tuple((c.name, c.dtype, c.doc) for c in campaign.schema.columns),
            tuple(mid for mid, _, _ in campaign.metrics),
            campaign.experiment.validation_resolution,
            memory_limit_mb,
        )
        self._client: Any = None
        self._cluster: Any = None

    def _connect(self) -> None:
        if self._client is not None:
            return
        distributed = require_distributed()
        if self.scheduler:
            try:
                self._client = distributed.Client(self.scheduler, timeout="20s")
                return
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f"cannot reach the Dask scheduler {self.scheduler}: {exc}") from None
        self._cluster = distributed.LocalCluster(
            n_workers=self.jobs, threads_per_worker=1, processes=True, memory_limit=0,
            dashboard_address=None,
        )
        self._client = distributed.Client(self._cluster)

    def _fresh(self, item: WorkItem) -> bool:
        c = self.campaign
        if c.reference is not None and item.trial.planner.name == c.reference.component.name:
            return True
        planners = {pp.component.name: pp.planner for pp in c.planners}
        return bool(planners[item.trial.planner.name].capabilities.needs_fresh_process)

    def run(self, items: Iterable[WorkItem], on_record: OnRecord, on_tick: OnTick | None = None,
            keep_workers: bool = False) -> None:
        distributed = require_distributed()
        self._connect()
        client = self._client
        pending = iter(items)
        futures: dict[Any, WorkItem] = {}
        queue = distributed.as_completed()

        def submit() -> bool:
            item = next(pending, None)
            if item is None:
                return False
            future = client.submit(
                run_remote, self.spec, item, self.campaign.limits(item), self._fresh(item),
                key=f"trial-{item.trial.key}-{id(self):x}-{len(futures)}", pure=False, retries=0,
            )
            futures[future] = item
            queue.add(future)
            return True

        try:
            for _ in range(self.jobs * IN_FLIGHT_PER_JOB):
                if not submit():
                    break
            for future in queue:
                item = futures.pop(future)
                on_record(self._record(item, future))
                submit()
                if on_tick is not None:
                    on_tick()
        finally:
            with contextlib.suppress(Exception):
                client.cancel(list(futures), force=True)
            if not keep_workers:
                self.close()

    def _record(self, item: WorkItem, future: Any) -> TrialRecord:
        try:
            record, log = future.result()
        except FolderWriteError:  # the worker's disk is full or read-only: stop, resume reruns it
            raise
        except Exception as exc:  # the Dask worker itself died, or its environment is broken
            status = PlanStatus.CRASH if type(exc).__name__ == "KilledWorker" else PlanStatus.ERROR
            return failure_record(item, self.campaign.schema, status,
                                  f"dask task failed: {type(exc).__name__}: {exc}")
        if log and self.log_dir is not None:
            write_text_atomic(self.log_dir / f"{item.trial.key}.log", log)
        return record

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if self._client is not None:
                self._client.close()
        with contextlib.suppress(Exception):
            if self._cluster is not None:
                self._cluster.close()
        self._client = self._cluster = None
