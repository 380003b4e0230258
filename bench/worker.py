"""One trial, start to finish, inside a worker process: everything that runs plugin code.

The worker builds the trial's current field and cost from its components (once per process),
prepares the planner on the world (once per worker process and pair), solves, checks the returned
result against the contract, re-checks the path with FCL, flies it through the flyability check,
scores its travel time and energy, runs the metrics, builds the row against the declared schema
and encodes the journal record. A work item may carry several trials that differ only in their
smoother: the planner plans once and each smoother post-processes the same path (a paired
comparison), one row and one journal record each. The parent process only schedules, enforces
the hard time limits and appends the encoded records to the journal, so a plugin that raises,
returns garbage or hangs costs one trial, never the campaign, and the parent is never the
bottleneck of a fast campaign.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.alarms import alarm
from bench.jit import JitSpan
from bench.reference import gap_to_optimum
from bench.result import PROGRESS_CHECKS, PROGRESS_COLUMNS, PlanResult
from bench.schema import RowSchema, SchemaError
from bench.status import PlanStatus
from bench.storage import encode_record, is_unwritable, write_error
from bench.terrain import read_only
from bench.text import MAX_TEXT_BYTES, clean_line, clean_text, fits
from bench.trial import Component, Trial

if TYPE_CHECKING:
    from bench.collision import PathInspection
    from bench.currents import CurrentField
    from bench.flyability import FlyabilityReport
    from bench.planner import Planner
    from bench.registry import MetricSpec, Registry
    from bench.termination import TerminationCondition
    from bench.world import World

MAX_WAYPOINTS = 250_000  # a longer path is an invalid result: it would flood the journal
RECORD_TIME_LIMIT_S = 120.0  # validation and metrics of one path, in the worker
NUMERIC_STATS = ("compile_time_s", "iterations", "best_iteration", "simplify_time_s")
RECORDING_CRASHED = "recording this row"  # how a row whose own process crashed begins: resumes redo it


@dataclass(frozen=True)
class WorkItem:
    """What the parent sends a worker: the trial, and the reference optimum of its world.

    `also` holds further trials that differ from `trial` only in their smoother (the same
    `plan_key`): they are recorded from the same planning run."""

    trial: Trial
    optimum_cost: float = math.nan
    also: tuple[Trial, ...] = ()

    @property
    def trials(self) -> tuple[Trial, ...]:
        return (self.trial, *self.also)


@dataclass
class TrialRecord:
    """Finished trials of one work item: their typed rows and the journal lines (one per row,
    each holding row, path and progress). `row` is the first row."""

    row: dict[str, Any]
    line: bytes
    prepare_failed: bool = False  # the planner's `prepare` failed: later trials need not try
    retire_worker: bool = False  # the worker ran out of memory: its heap is not to be trusted
    rows: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.rows:
            self.rows = [self.row]


class PlannerFailed(Exception):
    """A plugin call failed in a way that ends the trial with `status` (message is the reason)."""

    def __init__(self, status: PlanStatus, message: str):
        super().__init__(message)
        self.status = status


@dataclass
class Prepared:
    """A planner prepared on one world inside this process."""

    planner: Planner
    prepare_time_s: float  # its own preparation, without shared world caches
    uses: set[str]  # shared world caches its preparation used
    error: PlannerFailed | None = None
    checks: int = 0  # collision queries of its own preparation, without shared world caches
    jit_s: float = 0.0  # numba JIT seconds inside `prepare` (in compile_time_s, as prepare_time_s)


@dataclass
class TrialContext:
    """What a worker needs to run trials: worlds and planners by label, metrics, schema.

    `worlds` and `planners` are resolved lazily through `resolve` when a worker (e.g. on Dask)
    builds them itself; locally they come built from the parent through fork.
    """

    schema: RowSchema
    metrics: list[tuple[str, MetricSpec, Callable[..., dict[str, Any]]]]
    validation_resolution: float
    worlds: dict[str, World] = field(default_factory=dict)
    planners: dict[str, Planner] = field(default_factory=dict)
    resolve: Callable[[Trial], tuple[World, Planner]] | None = None
    prepared: dict[tuple[str, str], Prepared] = field(default_factory=dict)
    registry: Registry | None = None  # builds currents, costs and smoothers from components
    fields: dict[tuple[str, str, str], CurrentField] = field(default_factory=dict)
    costs: dict[tuple[str, str], Any] = field(default_factory=dict)
    smoothers: dict[tuple[str, str], Any] = field(default_factory=dict)
    code_hashes: dict[tuple[str, str], str] = field(default_factory=dict)

    def world_and_planner(self, trial: Trial) -> tuple[World, Planner]:
        if self.resolve is not None:
            return self.resolve(trial)
        return self.worlds[trial.world.name], self.planners[trial.planner.name]

    def _registry(self) -> Registry:
        if self.registry is None:
            from bench.plugins import load_registry

            self.registry = load_registry()
        return self.registry

    def current_field(self, component: Component, world_label: str, world: World) -> CurrentField:
        """The field of a currents component on a world, built once per process (the parent
        builds the campaign's before forking, so workers inherit them and their file caches)."""
        key = (world_label, component.id, component.params_json)
        if key not in self.fields:
            if component.id == "none":
                from bench.currents import still_water

                self.fields[key] = still_water()
            else:
                from bench.currents import build_field

                factory = self._registry().make_currents(component.id, **component.params)
                self.fields[key] = build_field(factory, world)
        return self.fields[key]

    def cost_model(self, component: Component) -> Any:
        """The (unbound) cost model of a cost component, built once per process."""
        key = (component.id, component.params_json)
        if key not in self.costs:
            if component.id == "length" and not component.params:
                from bench.cost import PathLength

                self.costs[key] = PathLength()
            else:
                self.costs[key] = self._registry().make_cost(component.id, **component.params)
        return self.costs[key]

    def code_hash(self, trial: Trial, planner: Planner) -> str:
        """The planner's and the smoother's code identity (`bench.identity.code_identity`)."""
        key = (trial.planner.id, trial.smoother.id)
        if key not in self.code_hashes:
            from bench.identity import code_identity, digest

            parts = [code_identity(type(planner))]
            if trial.smoother.id != "none":
                parts.append(code_identity(type(self.smoother(trial.smoother))))
            self.code_hashes[key] = parts[0] if len(parts) == 1 else digest(parts)
        return self.code_hashes[key]

    def smoother(self, component: Component) -> Any:
        key = (component.id, component.params_json)
        if key not in self.smoothers:
            self.smoothers[key] = self._registry().make_smoother(component.id, **component.params)
        return self.smoothers[key]

    def problem(self, trial: Trial, world: World) -> Any:
        """The trial's problem: its currents and cost built from its components."""
        field_ = self.current_field(trial.currents, trial.world.name, world)
        return trial.make_problem(world, field_, self.cost_model(trial.cost))


# -- running one trial -----------------------------------------------------------------------------
def run_item(item: WorkItem, ctx: TrialContext, phase: Callable[[str], None]) -> TrialRecord:
    """Run one work item (a planning run, recorded once per trial it carries); `phase("solve")`
    / `phase("record")` tell the parent which hard limit applies now. Never raises for a
    plugin's fault: that becomes the trial's status."""
    trial = item.trial
    try:
        world, template = ctx.world_and_planner(trial)
        ctx.problem(trial, world)  # builds the currents field and the cost once per process
    except Exception as exc:  # a remote worker that cannot rebuild the trial
        return failure_record(item, ctx.schema, PlanStatus.ERROR, f"cannot set up the trial: {_oneline(exc)}")
    prepared = _prepare(ctx, trial, world, template)
    if prepared.error is not None:
        failed = failure_record(item, ctx.schema, prepared.error.status, str(prepared.error))
        failed.prepare_failed = True
        return failed
    phase("solve")
    planner = prepared.planner
    problem = ctx.problem(trial, world)
    ptc = problem.termination()
    params_before = _params_json(planner)
    world.ledger.uses = set()
    error = ""
    out_of_memory = False
    jit_span = JitSpan().start()
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        raw: Any = planner.solve(problem, ptc)
    except MemoryError as exc:
        out_of_memory = True
        raw = PlanResult.failure(PlanStatus.ERROR, f"out of memory: MemoryError {exc}".rstrip())
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a plugin's failure (SystemExit too) is a trial's outcome
        if is_unwritable(exc):  # a full or read-only disk is the campaign's, not the planner's
            raise
        import traceback

        with contextlib.suppress(OSError):  # a log full of a flood must not hide the failure
            traceback.print_exc()  # into the trial's log
        raw = PlanResult.failure(PlanStatus.ERROR, f"planner raised {_oneline(exc)}")
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    jit_span.stop()  # JIT work inside solve: reported, but not planning (bench.jit)
    cpu, wall = max(cpu - jit_span.cpu_s, 0.0), max(wall - jit_span.wall_s, 0.0)
    solve_uses = world.ledger.uses
    phase("record")
    result, invalid, progress = sanitize(raw, problem)
    if invalid:
        error = invalid
    if _params_json(planner) != params_before:
        result = PlanResult.failure(PlanStatus.INVALID_RESULT, "the planner changed its own parameters in solve")
        error = result.message
        ctx.prepared.pop((trial.world.name, trial.planner.name), None)  # do not reuse it
    effort = problem.effort.to_dict()  # the planner's own effort; the harness's checks follow
    planning = dict(
        lattice_planner=bool(planner.capabilities.lattice),
        planning_time_s=wall,
        cpu_time_s=cpu,
        prepare_time_s=prepared.prepare_time_s,
        world_prepare_time_s=world.ledger.charge(prepared.uses | solve_uses),
        prepare_checks=prepared.checks + world.ledger.charge_checks(prepared.uses | solve_uses),
        compile_time_s=_compile_time(result, jit_span.wall_s + prepared.jit_s),
        iterations=_iterations(planner, ptc, result),
        point_checks=effort["point_checks"],
        segment_checks=effort["segment_checks"],
        swept_length_m=effort["swept_length_m"],
        cost_evals=effort["cost_evals"],
        cached_checks=effort["cached_checks"],
        cached_cost_evals=effort["cached_cost_evals"],
    )
    planning["total_time_s"] = planning["planning_time_s"] + planning["prepare_time_s"] + planning["world_prepare_time_s"]
    with alarm(RECORD_TIME_LIMIT_S):
        planned = _planned_path(ctx, problem, result)
    rows, lines = [], []
    for each in item.trials:
        phase("record")  # each recorded trial has the record phase's limit of its own

        def record(trial: Trial = each) -> tuple[dict[str, Any], bytes]:
            row_planning = {**planning, "code_hash": ctx.code_hash(trial, planner)}
            return _record_row(ctx, problem, result, planned, trial, item, row_planning, error, progress)

        if len(item.trials) == 1:
            row, line = record()
        else:  # a smoother or metric that crashes or hangs costs its own row, not its siblings'
            row, line = _isolated_row(record, each, item, ctx.schema)
        rows.append(row)
        lines.append(line)
    return TrialRecord(rows[0], b"".join(lines), retire_worker=out_of_memory, rows=rows)


def _record_row(ctx: TrialContext, problem: Any, result: PlanResult, planned: PlannedPath,
                trial: Trial, item: WorkItem, planning: dict[str, Any], error: str,
                progress: np.ndarray | None) -> tuple[dict[str, Any], bytes]:
    """One trial's typed row and journal line: smoothing, the harness's checks, the metrics."""
    with alarm(RECORD_TIME_LIMIT_S):
        row, notes, path = _measure(ctx, problem, result, planned, trial)
    row.update(_identity(trial))
    row.update(planning)
    row["optimum_cost"] = item.optimum_cost
    row["gap_to_optimum"] = gap_to_optimum(row["cost"], item.optimum_cost, row["success"])
    message = row.pop("_message")
    row["error"] = "; ".join(m for m in (error or message, *notes) if m)
    row = {name: _kept_in_log(name, value) for name, value in row.items()}
    try:
        row = ctx.schema.coerce(row)
    except SchemaError as exc:  # a bug of ours or a broken metric declaration: keep the trial
        row = _failure_row(trial, item.optimum_cost, ctx.schema, PlanStatus.ERROR,
                           f"row does not fit the schema: {exc}")
        path = None
    return row, encode_record(row, path, progress)


def _isolated_row(record: Callable[[], tuple[dict[str, Any], bytes]], trial: Trial, item: WorkItem,
                  schema: RowSchema) -> tuple[dict[str, Any], bytes]:
    """`record()` in a forked child: a segfault, `os._exit` or a hang there (a smoother's, a
    metric's) is this row's crash or timeout; the planner's row and the other smoothers' rows
    keep their results. A crashed row is run again by a resume."""
    import os
    import pickle
    import select

    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover (the child)
        os.close(read_end)
        try:
            data = pickle.dumps(("ok", record()))
        except BaseException as exc:
            data = pickle.dumps(("unwritable", write_error("while recording a trial", exc))
                                if is_unwritable(exc) else ("raised", _oneline(exc)))
        with contextlib.suppress(OSError), os.fdopen(write_end, "wb") as out:
            out.write(data)
        os._exit(0)
    os.close(write_end)
    chunks, deadline = [], time.monotonic() + RECORD_TIME_LIMIT_S + 5.0
    with os.fdopen(read_end, "rb", buffering=0) as source:
        while (left := deadline - time.monotonic()) > 0 and select.select([source], [], [], left)[0]:
            chunk = source.read(1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    finished = time.monotonic() < deadline
    if not finished:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    what = f"{RECORDING_CRASHED} (smoother {trial.smoother.name!r}, metrics)"
    if not finished:
        return _failure_line(trial, item, schema, PlanStatus.TIMEOUT,
                             f"{what} did not finish in {RECORD_TIME_LIMIT_S:g} s")
    try:
        kind, value = pickle.loads(b"".join(chunks))
    except Exception:
        name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else str(-code)
        death = f"died from signal {name}" if code < 0 else f"exited with code {code}"
        return _failure_line(trial, item, schema, PlanStatus.CRASH, f"{what}: its process {death}")
    if kind == "unwritable":  # a full or read-only disk: the campaign stops, a resume reruns it
        raise value
    if kind == "raised":
        return _failure_line(trial, item, schema, PlanStatus.ERROR, f"{what} failed: {value}")
    return value


def _failure_line(trial: Trial, item: WorkItem, schema: RowSchema, status: PlanStatus,
                  message: str) -> tuple[dict[str, Any], bytes]:
    row = _failure_row(trial, item.optimum_cost, schema, status, message)
    return row, encode_record(row, None, None)


def _prepare(ctx: TrialContext, trial: Trial, world: World, template: Planner) -> Prepared:
    """Prepare a private copy of the planner on this world, once per process and pair."""
    key = (trial.world.name, trial.planner.name)
    if key in ctx.prepared:
        return ctx.prepared[key]
    try:
        planner = template.clone()
        planner.spec = getattr(template, "spec", None)
    except Exception as exc:
        failed = PlannerFailed(PlanStatus.ERROR, f"the planner cannot be copied: {_oneline(exc)}")
        return Prepared(template, math.nan, set(), failed)
    problem = ctx.problem(trial, world)
    world.ledger.uses = set()
    before = dict(world.ledger.build_s)
    jit_span = JitSpan().start()
    t0 = time.perf_counter()
    error = None
    try:
        planner.prepare(problem)
    except MemoryError as exc:
        error = PlannerFailed(PlanStatus.ERROR, f"prepare ran out of memory: MemoryError {exc}".rstrip())
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        if is_unwritable(exc):  # a full or read-only disk is the campaign's, not the planner's
            raise
        import traceback

        traceback.print_exc()
        error = PlannerFailed(PlanStatus.ERROR, f"prepare raised {_oneline(exc)}")
    elapsed = time.perf_counter() - t0
    jit_span.stop()
    built_now = {k: v for k, v in world.ledger.build_s.items() if before.get(k) != v}
    own = max(elapsed - sum(built_now.values()) - jit_span.wall_s, 0.0)
    prepared = Prepared(planner, own, set(world.ledger.uses), error, problem.effort.checks,
                        jit_span.wall_s)
    ctx.prepared[key] = prepared
    return prepared


@dataclass
class PlannedPath:
    """The planner's path as the harness found it, shared by every smoother's row."""

    path: np.ndarray | None
    collision_free: bool
    inspection: PathInspection | None  # the FCL audit behind collision_free (clearance too)
    notes: list[str]
    flyability: FlyabilityReport
    cost: float
    travel_time_s: float
    energy_j: float


def _path_cost(problem: Any, path: np.ndarray | None) -> float:
    """The path's cost under the trial's cost and currents; NaN without a path, inf when the
    currents make it impossible."""
    if path is None:
        return math.nan
    return float(problem.cost.path_cost(path))


def _why_unflyable(problem: Any, path: np.ndarray) -> str:
    """Its first segment that cannot be flown, met at the time the vehicle gets there: land or
    no data of the current field, or currents stronger than the vehicle."""
    from bench.cost import transit_times
    from bench.currents import no_data_along

    field, t = problem.currents, float(problem.start_time_s)
    for n, (a, b) in enumerate(zip(path[:-1], path[1:], strict=True)):
        dt = float(transit_times(a[None], b[None], t, field, problem.vehicle.speed)[0])
        if not math.isfinite(dt):
            segment = f"segment {n + 1} of {len(path) - 1}"
            why = no_data_along(field, a[None], b[None], t)[0]
            if why:
                return f"{segment} meets no current data ({why})"
            return (f"{segment} crosses currents stronger than the vehicle (across or against it, "
                    "above its speed through the water)")
        t += dt
    return "it crosses currents stronger than the vehicle"


def _score(problem: Any, path: np.ndarray | None, currents: Any) -> tuple[float, float]:
    """(travel time s, energy J) of flying `path` in `currents` from the trial's start time."""
    from bench.cost import score_path

    speed = getattr(problem.cost, "speed_policy", "nominal")
    s = score_path(path, currents, problem.vehicle, problem.start_time_s, speed=speed)
    return s.travel_time_s, s.energy_j


def _validate(checker: Any, path: np.ndarray | None, resolution: float,
              notes: list[str]) -> tuple[bool, PathInspection | None]:
    """The harness's FCL verdict on `path` (False without one) and clearance, from one audit of
    the path (the checker of record), with a note when it collides."""
    if path is None:
        return False, None
    try:
        inspection = checker.inspect_path(path, resolution)
    except TimeoutError:
        notes.append("path validation did not finish in time")
        return False, None
    bad = inspection.first_bad_segment
    if not inspection.collision_free and bad is not None:
        notes.append(f"path collides (segment {bad})")
    return bool(inspection.collision_free), inspection


def _flyability(problem: Any, path: np.ndarray | None, resolution: float, free: bool,
                notes: list[str]) -> FlyabilityReport:
    from bench.flyability import check_flyability

    try:
        return check_flyability(path, problem, resolution, known_free=free)
    except Exception as exc:  # a path the check cannot fly (or no time left) must not lose the trial
        notes.append(f"flyability check failed: {_oneline(exc)}")
        return check_flyability(None, problem)


def _planned_path(ctx: TrialContext, problem: Any, result: PlanResult) -> PlannedPath:
    """FCL re-check, flyability, cost and score of the planner's own path (once per planning run)."""
    from bench.effort import EffortCounter

    checker = problem.world.checker(problem.vehicle.safety_radius)
    checker.effort = EffortCounter()  # the harness's queries are not the planner's effort
    notes: list[str] = []
    path = result.path
    free, inspection = _validate(checker, path, ctx.validation_resolution, notes)
    report = _flyability(problem, path, ctx.validation_resolution, free, notes)
    time_s, energy = _score(problem, path, problem.currents)
    return PlannedPath(path, free, inspection, notes, report, _path_cost(problem, path), time_s, energy)


def _smoothed(ctx: TrialContext, problem: Any, planned: PlannedPath, trial: Trial
              ) -> tuple[np.ndarray | None, dict[str, Any]]:
    """The path this trial records (its smoother applied to the planned path) and the smoothing
    columns."""
    from bench.smoothing import SmoothingOutcome, apply_smoother

    path = planned.path
    outcome = SmoothingOutcome(path, 0.0, False, "")
    if path is not None and trial.smoother.id != "none":
        try:
            outcome = apply_smoother(ctx.smoother(trial.smoother), path, problem, ctx.validation_resolution)
        except Exception as exc:  # the smoother guard itself failed (e.g. out of time)
            outcome = SmoothingOutcome(path, 0.0, True, f"smoothing failed: {_oneline(exc)}")
    if outcome.path is not path:  # the smoother's own array: a read-only copy, as the planner's
        outcome = replace(outcome, path=read_only(np.array(outcome.path, dtype=float)))
    columns = {
        **outcome.row(),
        "smoother": trial.smoother.name,
        "smoother_params": trial.smoother.params_json,
        "raw_length_m": _length(planned.path),
    }
    return outcome.path, columns


def _length(path: np.ndarray | None) -> float:
    if path is None:
        return math.nan
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _measure(ctx: TrialContext, problem: Any, result: PlanResult, planned: PlannedPath,
             trial: Trial) -> tuple[dict[str, Any], list[str], np.ndarray | None]:
    """One trial's row (without identity and planning columns), notes and recorded path: the
    smoother, the harness's own verdicts on the recorded path (FCL, flyability, cost, travel
    time, energy), the status and success, and every metric."""
    from bench.effort import EffortCounter
    from bench.flyability import trial_success
    from bench.metrics import MetricContext

    row = ctx.schema.empty_row()
    path, smoothing = _smoothed(ctx, problem, planned, trial)
    notes = list(planned.notes)
    row.update(smoothing)
    if path is planned.path or (
        path is not None and planned.path is not None and np.array_equal(path, planned.path)
    ):
        free, inspection, report = planned.collision_free, planned.inspection, planned.flyability
        cost, time_s, energy = planned.cost, planned.travel_time_s, planned.energy_j
    else:
        checker = problem.world.checker(problem.vehicle.safety_radius)
        checker.effort = EffortCounter()
        free, inspection = _validate(checker, path, ctx.validation_resolution, notes)
        report = _flyability(problem, path, ctx.validation_resolution, free, notes)
        cost = _path_cost(problem, path)
        time_s, energy = _score(problem, path, problem.currents)
    status, message = result.status, result.message
    flown = math.isfinite(cost) and (math.isfinite(time_s) or trial.currents.id == "none")
    if path is not None and not flown and status in (PlanStatus.EXACT, PlanStatus.APPROXIMATE):
        status = PlanStatus.INFEASIBLE  # whatever the cost: a length is no use if it cannot be flown
        what = trial.cost.name if not math.isfinite(cost) else "travel time"
        message = f"the path cannot be flown (no finite {what}): {_why_unflyable(problem, path)}"
    row.update(report.row())
    if trial.limits == "enforce" and status is PlanStatus.EXACT and free and not report.flyable:
        notes.append(f"not flyable ({report.first_violation}): no success with limits = enforce")
    raw = planned.flyability.row("raw_")
    row.update({c: raw[c] for c in ("raw_flyable", "raw_within_limits", "raw_first_violation")})
    row.update(
        status=status.value,
        collision_free=free,
        success=trial_success(status is PlanStatus.EXACT, free, report, trial.limits),
        cost=cost if math.isfinite(cost) else math.nan,
        travel_time_s=time_s,
        energy_j=energy,
        raw_travel_time_s=planned.travel_time_s,
        _message=message,
    )
    if trial.score_currents is not None:
        field_ = ctx.current_field(trial.score_currents, trial.world.name, problem.world)
        score_time, score_energy = _score(problem, path, field_)
        row.update(score_travel_time_s=score_time, score_energy_j=score_energy,
                   score_reached=bool(math.isfinite(score_time)))
    recorded = result if path is result.path else PlanResult(result.status, path, result.cost,
                                                             result.progress, result.stats, result.message)
    mctx = MetricContext(problem, recorded, free, inspection)
    for mid, spec, fn in ctx.metrics:
        try:
            values = fn(mctx)
            if not isinstance(values, dict):
                raise SchemaError(f"returned {type(values).__name__}, not a dict")
            declared = {c.name: c for c in spec.columns}
            unknown = sorted(set(values) - set(declared))
            if unknown:
                raise SchemaError(f"returned undeclared column {unknown[0]!r}")
            row.update({name: declared[name].coerce(_kept_in_log(f"metric {mid!r} column {name!r}", v))
                        for name, v in values.items()})
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a broken metric plugin (SystemExit too) must not lose the trial
            if is_unwritable(exc):
                raise
            notes.append(f"metric {mid!r} failed: {_oneline(exc)}")
            row.update({c.name: c.missing for c in spec.columns})
    return row, notes, path


# -- the result contract ---------------------------------------------------------------------------
def sanitize(result: Any, problem: Any) -> tuple[PlanResult, str, np.ndarray | None]:
    """The planner's result if it keeps the contract, else an `invalid_result` saying why.

    Returns (result, reason, progress as an (n, 4) array); the reason is empty when the result
    was fine.
    """

    def invalid(why: str, path: np.ndarray | None = None) -> tuple[PlanResult, str, None]:
        return PlanResult(PlanStatus.INVALID_RESULT, path, message=why), why, None

    if not isinstance(result, PlanResult):
        return invalid(f"planner returned {type(result).__name__}, not a PlanResult")
    try:
        status = PlanStatus(result.status)
    except (ValueError, TypeError):
        return invalid(f"planner returned an unknown status {result.status!r:.60}")
    if not isinstance(result.message, str):
        return invalid(f"message must be a string, got {type(result.message).__name__}")
    if not isinstance(result.stats, dict):
        return invalid(f"stats must be a dict, got {type(result.stats).__name__}")
    for key in NUMERIC_STATS:  # the stats the harness or the report reads
        value = result.stats.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            return invalid(f"stats[{key!r}] must be a number, got {value!r:.40}")
    if result.cost is not None and (isinstance(result.cost, bool) or not isinstance(result.cost, (int, float))):
        return invalid(f"cost must be a number or None, got {result.cost!r:.40}")
    progress, why = _progress_array(result.progress)
    if why:
        return invalid(why)
    path = result.path
    if path is not None:
        try:  # a read-only copy: the path checked is the path metrics see and the path stored
            path = read_only(np.array(path, dtype=float))
        except (TypeError, ValueError):
            return invalid("path is not an array of numbers")
        if path.ndim != 2 or path.shape[1] != 3 or len(path) < 2:
            return invalid(f"path has shape {path.shape}, not (N >= 2, 3)")
        if len(path) > MAX_WAYPOINTS:
            return invalid(f"path has {len(path)} waypoints; the limit is {MAX_WAYPOINTS}")
        if not np.all(np.isfinite(path)):
            return invalid("path has NaN or infinite waypoints")
        if np.linalg.norm(path[0] - problem.start) > problem.goal_tolerance:
            return invalid("path does not start at the start", path)
        if status is PlanStatus.EXACT and np.linalg.norm(path[-1] - problem.goal) > problem.goal_tolerance:
            return invalid("planner claims an exact solution but the path does not end at the goal", path)
    elif status in (PlanStatus.EXACT, PlanStatus.APPROXIMATE):
        return invalid(f"planner claims {status.value} but returned no path")
    return PlanResult(status, path, result.cost, result.progress, result.stats, result.message), "", progress


def _progress_array(progress: Any) -> tuple[np.ndarray | None, str]:
    """Progress as an (n, 4) float array of PROGRESS_COLUMNS and checks (NaN when the planner did
    not record them), or the reason it is malformed."""
    if progress is None:
        return None, ""
    columns = getattr(progress, "columns", None)
    if columns is None or list(columns) not in (PROGRESS_COLUMNS, [*PROGRESS_COLUMNS, PROGRESS_CHECKS]):
        return None, f"progress must be a DataFrame with columns {PROGRESS_COLUMNS} (and optionally {PROGRESS_CHECKS!r})"
    try:
        values = progress.to_numpy(dtype=float)
    except (TypeError, ValueError):
        return None, "progress holds values that are not numbers"
    if values.shape[1] == len(PROGRESS_COLUMNS):
        values = np.column_stack([values, np.full(len(values), np.nan)])
    if len(values) > MAX_WAYPOINTS:
        return None, f"progress has {len(values)} rows; the limit is {MAX_WAYPOINTS}"
    return values, ""


def _compile_time(result: PlanResult, measured_s: float) -> float:
    """JIT seconds of this trial: numba's, as measured (`bench.jit`), or, when there was none,
    what the planner says it compiled itself (another JIT, e.g. XLA); 0 when nothing was."""
    if measured_s > 0.0:
        return measured_s
    reported = _stat(result, "compile_time_s")
    return reported if math.isfinite(reported) and reported > 0.0 else 0.0


def _stat(result: PlanResult, name: str) -> float:
    value = result.stats.get(name) if isinstance(result.stats, dict) else None
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


def _iterations(planner: Planner, ptc: TerminationCondition, result: PlanResult) -> float:
    """The iterations the planner counted with `ptc.iteration()`; a planner that counted none but
    reports `stats["iterations"]` (plugin API 1.x, before `ptc.iteration()`) gives that number."""
    if not planner.capabilities.counts_iterations:
        return math.nan
    reported = _stat(result, "iterations")
    return reported if ptc.iterations == 0 and math.isfinite(reported) else float(ptc.iterations)


# -- rows and records ------------------------------------------------------------------------------
def _identity(trial: Trial) -> dict[str, Any]:
    return {
        "run_key": trial.key,
        "problem": trial.problem,
        "planner": trial.method,
        "planner_id": trial.planner.id,
        "planner_params": trial.planner.params_json,
        "world": trial.world.name,
        "world_id": trial.world.id,
        "world_params": trial.world.params_json,
        "trial": trial.index,
        "seed": trial.seed,
        "clock": trial.budget.clock,
        "cost_name": trial.cost.id,
        "currents": trial.currents.name,
        "score_currents": "" if trial.score_currents is None else trial.score_currents.name,
        "limits": trial.limits,
        "smoother": trial.smoother.name,
        "smoother_params": trial.smoother.params_json,
    }


def _failure_row(trial: Trial, optimum_cost: float, schema: RowSchema, status: PlanStatus,
                 message: str) -> dict[str, Any]:
    row = schema.empty_row()
    row.update(_identity(trial))
    row.update(status=status.value, error=message, optimum_cost=optimum_cost)
    for name in ("first_violation", "raw_first_violation"):
        if name in row:
            row[name] = "no_path"
    return schema.coerce(row)


def failure_record(item: WorkItem, schema: RowSchema, status: PlanStatus, message: str) -> TrialRecord:
    """The record of a work item that produced no result (timeout, crash, setup failure), one
    row for each of its trials; the parent builds these itself, so they need no plugin code."""
    rows = [_failure_row(t, item.optimum_cost, schema, status, message) for t in item.trials]
    return TrialRecord(rows[0], b"".join(encode_record(r, None, None) for r in rows), rows=rows)


def _params_json(planner: Planner) -> str:
    try:
        return planner.params_json()
    except Exception as exc:  # an unprintable parameter: compare what can be compared
        return f"<unserialisable: {type(exc).__name__}>"


def _kept_in_log(name: str, value: Any) -> Any:
    """`value`, cut to `MAX_TEXT_BYTES` with a note when it is a longer string: the whole text
    goes to the trial's log (which the executor cuts to 1 MB), so the row and the journal stay
    small whatever a planner or metric returns."""
    if not isinstance(value, str) or fits(value):
        return value
    from bench.executor import LOG_CAP_BYTES

    with contextlib.suppress(OSError):  # the log may be full (a flood): the row matters more
        print(f"--- {name}: the whole text ({len(value):,} characters; cut in the row) ---",
              file=sys.stderr, flush=True)
        print(clean_text(value, LOG_CAP_BYTES), file=sys.stderr, flush=True)
    return clean_text(value, MAX_TEXT_BYTES, "the whole text is in the trial's log")


def _oneline(exc: BaseException) -> str:
    """An exception as one short line (its text is a plugin's: it may be huge, hostile or
    even fail to print)."""
    try:
        text = " ".join(str(exc)[:2000].split())
    except Exception:
        text = "<its text cannot be printed>"
    if len(text) > 500:
        text = text[:500] + "..."
    text = clean_line(text)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
