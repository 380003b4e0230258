"""The campaign: every selected planner, crossed with its smoothers, on every selected world for
N seeded trials, in the experiment's currents and under its cost.

Everything that can be wrong with the configuration is found before the first trial starts
(one line per problem, naming the plugin): names, parameters, worlds, endpoints, and the current
fields, which are built here for every world (a file without u/v, no overlap, NaN in the water),
so forked workers inherit them and their file caches. Then the reference optimum of each world
is solved in an isolated worker under the same cost and currents, and the trials run in workers
that do all the plugin work (prepare, solve, FCL re-check, flyability, smoothing, scoring,
metrics) and hand back finished journal records; this process schedules them, enforces the hard
limits and appends the records to the journal. Trials that differ only in their smoother travel
as one work item: the planner plans once and every smoother post-processes the same path.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import threading
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from bench import storage
from bench.alarms import alarm, seconds_from_env
from bench.currents import CHECK_LIMIT_ENV, CHECK_LIMIT_S, build_field, check_field
from bench.errors import ConfigError, UnknownName, UsageError, in_context
from bench.executor import Limits, LocalExecutor, address_space_mb
from bench.experiment import Entry, Experiment
from bench.identity import file_fingerprint, files_named_in
from bench.metrics import ALWAYS_RECORDED
from bench.planner import Planner, PlannerCapabilities
from bench.problem import Budget
from bench.reference import REFERENCES_FILE
from bench.registry import MetricSpec, Registry
from bench.schema import RowSchema, SchemaError
from bench.settings import compared_settings, execution_keys
from bench.trial import NO_SMOOTHER, Component, Trial, canonical_json
from bench.vehicle import Vehicle
from bench.worker import RECORDING_CRASHED, TrialContext, TrialRecord, WorkItem
from bench.world import ClearProblemWarning, World, build_world

if TYPE_CHECKING:
    from bench.currents import CurrentField
    from bench.vehicle import Vehicle

T = TypeVar("T")

SYNC_INTERVAL_S = 0.5  # the journal is fsynced at most this often (every record is flushed)
WORKER_HEADROOM_MB = 256  # a memory limit must leave a worker this much above what it inherits
CPU_CLOCK_SLACK = 4.0  # a CPU-second limit may take this many wall seconds on a loaded machine
NO_TIME_LIMIT_HARD_S = 600.0  # hard limit of a trial with only an iteration or check budget
RECORD_HARD_S = 180.0  # hard limit of validation and metrics in the worker
BUILD_TIME_LIMIT_S = 600.0  # a world plugin's build(), an import, a constructor


def trial_seeds(root_seed: int, trials: int) -> list[int]:
    """Seed of trial t (1-based) depends only on (root seed, t): shared by all planners (paired)."""
    return [
        int(np.random.SeedSequence(root_seed, spawn_key=(t,)).generate_state(1, np.uint32)[0])
        for t in range(1, trials + 1)
    ]


@dataclass
class PreparedWorld:
    component: Component
    world: World
    build_time_s: float = 0.0
    problem: str = ""  # the suite problem this world is, if any
    currents: Component = field(default_factory=lambda: Component("none"))
    current_field: CurrentField | None = None  # built from `currents` on this world
    score_currents: Component | None = None
    score_field: CurrentField | None = None
    extrapolations: dict[str, list[str]] = field(default_factory=dict)  # warned of, by field role
    clear_problem: str = ""  # the world's default straight line is already free (ClearProblemWarning)
    arrows: dict[str, np.ndarray] = field(default_factory=dict)  # what the report draws of the currents


@dataclass
class PreparedPlanner:
    component: Component
    planner: Planner
    smoothers: tuple[Component, ...] = (NO_SMOOTHER,)


@dataclass
class Campaign:
    """A validated experiment: resolved components, built worlds, the row schema."""

    experiment: Experiment
    registry: Registry
    worlds: list[PreparedWorld]
    planners: list[PreparedPlanner]
    seeds: list[int]
    schema: RowSchema
    metrics: list[tuple[str, MetricSpec, Callable[..., dict[str, Any]]]]
    reference: PreparedPlanner | None = None
    cost: Component = field(default_factory=lambda: Component("length"))
    suite: Any = None  # bench.suites.Suite when the campaign runs a suite
    warm_up: dict[str, Any] = field(default_factory=dict)  # the kernels compiled before trials

    @property
    def budget(self) -> Budget:
        """Each field of the trials' Budget is the experiment setting of that name."""
        return Budget(**{f.name: getattr(self.experiment, f.name) for f in fields(Budget)})

    def trials(self) -> Iterator[Trial]:
        """Every trial of the campaign, in a fixed order, made lazily (bounded memory); the
        trials of one planning run (its smoothers) are adjacent."""
        for pw in self.worlds:
            for pp in self.planners:
                for index in range(1, len(self.seeds) + 1):
                    for smoother in pp.smoothers:
                        yield self._trial(pw, pp, index, smoother)

    def _trial(self, pw: PreparedWorld, pp: PreparedPlanner, index: int, smoother: Component) -> Trial:
        exp = self.experiment
        return Trial(pw.component, pp.component, index, self.seeds[index - 1], self.budget,
                     exp.vehicle, self.cost, pw.problem, pw.currents, exp.start_time_s,
                     pw.score_currents, exp.limits, smoother)

    def owns(self, row: dict[str, Any]) -> bool:
        """The row is a trial of this campaign: its world, planner, smoother and number name one,
        and its run key is that trial's (a record appended from another experiment is not)."""
        if not hasattr(self, "_by_name"):
            self._by_name = (
                {pw.component.name: pw for pw in self.worlds},
                {Trial(Component("w"), pp.component, 1, 0, smoother=s).method: (pp, s)
                 for pp in self.planners for s in pp.smoothers},
            )
        worlds, methods = self._by_name
        world, method = row.get("world"), row.get("planner")
        pw = worlds.get(world) if isinstance(world, str) else None
        pair = methods.get(method) if isinstance(method, str) else None
        index = row.get("trial")
        if pw is None or pair is None or not isinstance(index, int) or not 1 <= index <= len(self.seeds):
            return False
        return self._trial(pw, pair[0], index, pair[1]).key == row.get("run_key")

    def n_trials(self) -> int:
        return len(self.worlds) * sum(len(pp.smoothers) for pp in self.planners) * len(self.seeds)

    def work_items(self, optimum: dict[str, float], skip: set[str]) -> Iterator[WorkItem]:
        """The trials not in `skip`, those of one planning run in one work item (so the planner
        plans once and every smoother records from the same path; a resume re-plans only the
        runs that miss a record, and records only the missing ones)."""
        return group_trials((t for t in self.trials() if t.key not in skip), optimum)

    def reference_trial(self, pw: PreparedWorld) -> Trial:
        """The reference optimum of a world: same vehicle, cost, currents and start time as the
        trials; success as in limits = "report" (its cost is what counts)."""
        assert self.reference is not None
        exp = self.experiment
        return Trial(pw.component, self.reference.component, 0, 0, Budget(), exp.vehicle,
                     self.cost, pw.problem, pw.currents, exp.start_time_s)

    def resolved(self) -> dict[str, Any]:
        """The resolved configuration: what a resume must find unchanged."""
        exp = self.experiment
        return {
            "planners": [pp.component.to_dict() for pp in self.planners],
            "smoothers": {pp.component.name: [c.to_dict() for c in pp.smoothers] for pp in self.planners},
            "worlds": [pw.component.to_dict() for pw in self.worlds],
            "currents": {pw.component.name: pw.currents.to_dict() for pw in self.worlds},
            "score_currents": {pw.component.name: pw.score_currents.to_dict() for pw in self.worlds
                               if pw.score_currents is not None},
            "start_time_s": exp.start_time_s,
            "limits": exp.limits,
            "reference": None if self.reference is None else self.reference.component.to_dict(),
            "cost": self.cost.to_dict(),
            "budget": self.budget.to_dict(),
            "vehicle": self.experiment.vehicle.to_dict(),
            "trial_seeds": self.seeds,
            "columns": [c.name for c in self.schema.columns],
            "suite": None if self.suite is None else {"name": self.suite.full_name,
                                                       "problems": [p.hash for p in self.suite.problems]},
        }

    def inputs(self, suite: bool = True) -> list[dict[str, Any]]:
        """Every input file of the campaign, fingerprinted (absolute path, size, sha256): files
        that a component's parameters name, files a world or field says it read
        (`info["inputs"]`, e.g. an ocean model's grid file) and the suite file (not with
        `suite=False`: a resume reads the run's own copy, compared by its problems' hashes)."""
        named: list[Any] = [self.cost.params, self.experiment.suite if suite else None]
        for pp in [*self.planners, *([self.reference] if self.reference else [])]:
            named += [pp.component.params, *(s.params for s in pp.smoothers)]
        for pw in self.worlds:
            named += [pw.component.params, pw.currents.params, pw.world.info.get("inputs", [])]
            for comp, built in ((pw.score_currents, pw.score_field), (None, pw.current_field)):
                named += [comp.params if comp is not None else {}]
                named += [getattr(built, "info", {}).get("inputs", []) if built is not None else []]
        paths = sorted({path for value in named for path in files_named_in(value)})
        return [file_fingerprint(path) for path in paths]

    def code(self) -> dict[str, dict[str, Any]]:
        """The source of every plugin the campaign runs (`bench.identity.code_files`) and its
        hash, by what it is: a resume refuses a folder whose plugin code changed."""
        from bench.identity import code_files, code_identity

        registry = self.registry
        objects: dict[str, Any] = {}
        for pp in [*self.planners, *([self.reference] if self.reference else [])]:
            objects[f"planner {pp.component.id!r}"] = type(pp.planner)
            for s in pp.smoothers:
                if s.id != "none":
                    objects[f"smoother {s.id!r}"] = registry.smoother_spec(s.id).load()
        for pw in self.worlds:
            objects[f"world {pw.component.id!r}"] = registry.world_spec(pw.component.id).load()
            for comp in (pw.currents, pw.score_currents):
                if comp is not None and comp.id != "none":
                    objects[f"currents {comp.id!r}"] = registry.currents_spec(comp.id).load()
        if self.cost.id in registry.costs:
            objects[f"cost {self.cost.id!r}"] = registry.cost_spec(self.cost.id).load()
        for mid, _spec, fn in self.metrics:
            objects[f"metric {mid!r}"] = fn
        return {what: {"sha256": code_identity(obj), "files": code_files(obj)}
                for what, obj in sorted(objects.items())}

    def context(self, run_dir: Path | None) -> TrialContext:
        worlds = {pw.component.name: pw.world for pw in self.worlds}
        planners = {pp.component.name: pp.planner for pp in self.planners}
        if self.reference is not None:
            planners[self.reference.component.name] = self.reference.planner
        ctx = TrialContext(self.schema, self.metrics, self.experiment.validation_resolution,
                           worlds, planners, registry=self.registry)
        for pw in self.worlds:  # built here, inherited by every forked worker
            for comp, built in ((pw.currents, pw.current_field), (pw.score_currents, pw.score_field)):
                if comp is not None and built is not None:
                    ctx.fields[(pw.component.name, comp.id, comp.params_json)] = built
        return ctx

    def limits(self, item: WorkItem) -> Limits:
        exp = self.experiment
        if item.trial.index == 0:  # the reference optimum
            solve = exp.reference_time_limit
        elif exp.time_limit is None:
            solve = NO_TIME_LIMIT_HARD_S + exp.grace
        else:
            slack = 1.0 if exp.clock == "wall" else CPU_CLOCK_SLACK
            solve = exp.time_limit * slack + exp.grace
        return Limits(exp.prepare_limit, solve, RECORD_HARD_S)


# -- configuration time ----------------------------------------------------------------------------
def _oneline(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if len(text) > 300:
        text = text[:300] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class _Timeout(Exception):
    pass


def guarded(what: str, fn: Callable[..., T], seconds: float = BUILD_TIME_LIMIT_S, hint: str = "") -> T:
    """Run configuration-time plugin code, `fn()`: a failure (even SystemExit) or a hang becomes
    one `ConfigError` line naming the plugin (a hang's line ends with `hint`); Ctrl-C still
    interrupts. (`Callable[...]`: callers bind loop variables as lambda defaults.)"""
    try:
        with alarm(seconds, _Timeout):
            return fn()
    except _Timeout:
        raise ConfigError(f"{what} did not finish within {seconds:g} s" + (f" ({hint})" if hint else "")) from None
    except UnknownName:
        raise  # "unknown planner 'x'; did you mean ...": already says what
    except UsageError as exc:
        raise ConfigError(in_context(what, str(exc))) from None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a plugin's SystemExit must not end bench silently
        raise ConfigError(f"{what} failed: {_oneline(exc)}") from None


def _plain_params(params: dict[str, Any]) -> dict[str, Any]:
    """Resolved parameters as plain JSON values (what config.json and the run key hold)."""
    return json.loads(canonical_json(params))


def _check_capabilities(planner: Planner, name: str) -> None:
    caps = getattr(type(planner), "capabilities", None)
    if not isinstance(caps, PlannerCapabilities) or not all(
        isinstance(getattr(caps, f), bool) for f in PlannerCapabilities.__dataclass_fields__
    ):
        raise ConfigError(
            f"planner {name!r}: capabilities must be a bench.PlannerCapabilities of booleans, "
            f"got {caps!r:.80}"
        )


def _label(entry: Entry, kind: str) -> str:
    """The entry's label, validated (length, characters); "" when it has none."""
    from bench.labels import validate_label

    return validate_label(entry.label, f"{kind} label") if entry.label else ""


def _make_planner(registry: Registry, entry: Entry) -> PreparedPlanner:
    label = _label(entry, "planner")
    what = f"planner {entry.name!r}"
    planner = guarded(what, lambda: registry.make_planner(entry.id, **entry.params))
    _check_capabilities(planner, entry.name)
    guarded(f"{what} preload", type(planner).preload)
    params = guarded(f"{what} parameters", lambda: _plain_params(planner.get_params()))
    return PreparedPlanner(Component(entry.id, params, label), planner)


def _make_world(registry: Registry, entry: Entry, vehicle: Vehicle) -> PreparedWorld:
    """Build a world for the experiment's vehicle (passed to a `build` that takes one: its
    default endpoints then have room for it) and check its start and goal."""
    import time

    label = _label(entry, "world")
    what = f"world {entry.name!r}"
    factory = guarded(what, lambda: registry.make_world_factory(entry.id, **entry.params))
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ClearProblemWarning)
        world = guarded(what, lambda: build_world(factory, vehicle))
    clear = ""
    for w in caught:  # a clear straight line is said only if the campaign plans for length alone
        if issubclass(w.category, ClearProblemWarning):
            clear = str(w.message)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if not isinstance(world, World):
        raise ConfigError(f"{what}: build() returned {type(world).__name__}, not a bench.World")
    guarded(what, lambda: world.check_endpoints(vehicle.safety_radius))
    params = guarded(f"{what} parameters", lambda: _plain_params(factory.get_params()))
    pw = PreparedWorld(Component(entry.id, params, label), world, time.perf_counter() - t0)
    pw.clear_problem = clear
    return pw


def group_trials(trials: Iterable[Trial], optimum: dict[str, float]) -> Iterator[WorkItem]:
    """Adjacent trials with the same `plan_key` (they differ only in their smoother) as one
    work item each."""
    group: list[Trial] = []
    for trial in trials:
        if group and trial.plan_key != group[0].plan_key:
            yield WorkItem(group[0], optimum[group[0].world.name], tuple(group[1:]))
            group = []
        group.append(trial)
    if group:
        yield WorkItem(group[0], optimum[group[0].world.name], tuple(group[1:]))


def _make_smoothers(registry: Registry, entries: tuple[Entry, ...], where: str) -> tuple[Component, ...]:
    out = []
    for entry in entries:
        label = _label(entry, "smoother")
        what = f"{where}smoother {entry.name!r}"
        smoother = guarded(what, lambda e=entry: registry.make_smoother(e.id, **e.params))
        params = guarded(f"{what} parameters", lambda s=smoother: _plain_params(s.get_params()))
        out.append(Component(entry.id, params, label))
    return tuple(out)


def _make_cost(registry: Registry, entry: Entry) -> Component:
    label = _label(entry, "cost")
    cost = guarded(f"cost {entry.name!r}", lambda: registry.make_cost(entry.id, **entry.params))
    return Component(entry.id, guarded(f"cost {entry.name!r} parameters",
                                       lambda: _plain_params(cost.get_params())), label)


def _factory_id(registry: Registry, factory: Any) -> str:
    """The registered id of a current factory that a world made itself (ocean_model's `file`)."""
    spec = getattr(factory, "spec", None)
    if spec is not None:
        return spec.id
    for cid, cspec in registry.currents.items():
        with contextlib.suppress(Exception):
            if cspec.load() is type(factory):
                return cid
    raise ConfigError(f"the world's own currents ({type(factory).__name__}) are not a registered current plugin")


def _build_currents(registry: Registry, entry: Entry | None, pw: PreparedWorld, start_time_s: float,
                    what: str, vehicle: Vehicle, speed: float) -> tuple[Component, CurrentField]:
    """The currents component of a world and its field, built here: `entry` None means the
    world's own currents if it has some (ocean_model), else still water. What the field will
    extrapolate for this vehicle's missions (below its levels, after its records) is warned
    about here, once, one line each (`CurrentField.extrapolations`)."""
    wname = pw.component.name
    if entry is None:
        factory = pw.world.currents
        if factory is None:
            from bench.currents import still_water

            return Component("none"), still_water()
        cid = _factory_id(registry, factory)
        label = ""
    else:
        label = _label(entry, what)
        factory = guarded(f"{what} {entry.name!r}", lambda: registry.make_currents(entry.id, **entry.params))
        cid = entry.id
    name = label or cid
    params = guarded(f"{what} {name!r} parameters", lambda: _plain_params(factory.get_params()))
    built = guarded(f"{what} {name!r} on world {wname!r}", lambda: build_field(factory, pw.world))
    with np.errstate(invalid="ignore"):  # the field's contract on a sample, under the alarm
        guarded(f"{what} {name!r} on world {wname!r}", lambda: check_field(built, pw.world, start_time_s),
                seconds_from_env(CHECK_LIMIT_ENV, CHECK_LIMIT_S),
                f"checking its velocity() on sample points; ${CHECK_LIMIT_ENV} sets the limit")
    lines = guarded(f"{what} {name!r} on world {wname!r}",
                    lambda: [str(line) for line in built.extrapolations(pw.world, vehicle, start_time_s, speed)],
                    seconds_from_env(CHECK_LIMIT_ENV, CHECK_LIMIT_S),
                    f"listing what missions meet beyond its data; ${CHECK_LIMIT_ENV} sets the limit")
    from bench.currents import ExtrapolationWarning

    for line in lines:
        warnings.warn(ExtrapolationWarning(line), stacklevel=2)
    pw.extrapolations[what] = list(lines)  # for the manifest
    return Component(cid, params, label), built


def _mission_speed(registry: Registry, cost: Component, vehicle: Vehicle) -> float:
    """The slowest through-water speed the cost flies at (energy at optimal speeds: min_speed)."""
    with contextlib.suppress(Exception):
        if registry.make_cost(cost.id, **cost.params).speed_policy == "optimal":
            return float(vehicle.min_speed)
    return float(vehicle.speed)


def _select_metrics(exp: Experiment, registry: Registry) -> list[tuple[str, MetricSpec, Callable]]:
    chosen = exp.metrics
    out = []
    for mid, spec in registry.metrics.items():
        if chosen is None or mid in chosen or mid in ALWAYS_RECORDED:
            fn = guarded(f"metric {mid!r}", spec.load)
            out.append((mid, spec, fn))
    return out


def prepare_campaign(exp: Experiment, registry: Registry, on_phase: OnPhase | None = None) -> Campaign:
    """Resolve names and parameters, build every world, check start and goal, compile every
    kernel: all before trials. `on_phase(text)` hears what takes time (for the CLI)."""
    exp.validate()
    say = on_phase or (lambda text: None)
    warm = WarmUp(say)
    problems: list[str] = []
    planners: list[PreparedPlanner] = []
    for entry in exp.planners:
        try:
            pp = _make_planner(registry, entry)
            where = f"planner {entry.name!r}: " if entry.smoothers is not None else ""
            pp.smoothers = _make_smoothers(registry, exp.smoothers_for(entry), where)
            planners.append(pp)
        except UsageError as exc:
            problems.append(str(exc))
    problems += _method_label_problems(planners)
    warm.step("collision checker", "bench.warmup.warm_up_collision", _warm_up_collision)  # worlds use it
    worlds: list[PreparedWorld] = []
    suite = None
    if exp.suite is not None:
        say(f"building the worlds of suite {exp.suite!r}")
        try:
            suite, worlds = _suite_worlds(exp, exp.suite, registry)
        except UsageError as exc:
            problems.append(str(exc))
    for entry in exp.worlds if exp.suite is None else ():
        say(f"building world {entry.name!r}")
        try:
            worlds.append(_make_world(registry, entry, exp.vehicle))
        except UsageError as exc:
            problems.append(str(exc))
    unknown_metrics = [m for m in (exp.metrics or ()) if m not in registry.metrics]
    problems += [f"unknown metric {m!r}; known: {', '.join(sorted(registry.metrics))}" for m in unknown_metrics]
    cost = Component("length")
    try:
        cost = _make_cost(registry, exp.cost)
    except UsageError as exc:
        problems.append(str(exc))
    if exp.suite is not None and (exp.currents is not None or exp.score_currents is not None):
        problems.append("a suite fixes the currents of each problem: drop [currents] / --currents")
    speed = _mission_speed(registry, cost, exp.vehicle)
    for pw in worlds if not problems else ():  # fields need good worlds; one line per problem
        if exp.currents is not None or pw.world.currents is not None:
            say(f"building the currents of world {pw.component.name!r}")
        try:
            pw.currents, pw.current_field = _build_currents(
                registry, exp.currents, pw, exp.start_time_s, "currents", exp.vehicle, speed)
            if exp.score_currents is not None:
                pw.score_currents, pw.score_field = _build_currents(
                    registry, exp.score_currents, pw, exp.start_time_s, "score_currents", exp.vehicle, speed)
            pw.arrows = guarded(f"currents {pw.currents.name!r} on world {pw.component.name!r}",
                                lambda pw=pw: _current_arrows(pw, exp.start_time_s),
                                seconds_from_env(CHECK_LIMIT_ENV, CHECK_LIMIT_S),
                                f"drawing its arrows; ${CHECK_LIMIT_ENV} sets the limit")
        except UsageError as exc:
            problems.append(str(exc))
    for pw in worlds if not problems else ():  # in currents or for time, a free line still has a plan
        if pw.clear_problem and cost.id == "length" and pw.currents.id == "none":
            warnings.warn(ClearProblemWarning(pw.clear_problem), stacklevel=2)
    reference = None
    if exp.reference != "none":
        try:
            reference = _make_planner(registry, Entry(exp.reference, {}, "reference"))
        except UsageError as exc:
            problems.append(f"reference: {exc}")
    problems += _size_problems(exp, worlds)
    problems = list(dict.fromkeys(problems))  # e.g. a bad $BENCH_CURRENT_CHECK_TIMEOUT_S: once
    if problems:
        raise ConfigError(problems[0] if len(problems) == 1 else "\n".join(problems))
    metrics = _select_metrics(exp, registry)
    try:
        schema = RowSchema.with_metrics([c for _, spec, _ in metrics for c in spec.columns])
    except (SchemaError, TypeError, AttributeError) as exc:
        raise ConfigError(f"the metrics' column declarations clash: {exc}") from None
    campaign = Campaign(exp, registry, worlds, planners, trial_seeds(exp.seed, exp.trials), schema,
                        metrics, reference, cost, suite)
    _warm_up_components(campaign, warm)
    campaign.warm_up = warm.record()
    return campaign


OnPhase = Callable[[str], None]


def _warm_up_collision() -> None:
    from bench.warmup import warm_up_collision

    warm_up_collision()


class WarmUp:
    """The compile phase: each component's `warm_up` in this process, before any trial, so that
    forked workers inherit compiled kernels (bench.jit). A warm-up that fails is a warning, not
    a refusal: the kernels then compile inside the first trial, measured and kept out of its
    budget."""

    def __init__(self, say: OnPhase):
        from bench import jit

        self.say = say
        self.clock = jit.install()
        self.seconds: dict[str, float] = {}
        self.compiled: dict[str, int] = {}

    def step(self, what: str, where: str, fn: Callable[..., Any]) -> None:
        import time
        import warnings

        from bench.jit import JitSpan

        told: list[str] = []

        def compiling(kernel: str) -> None:
            if not told:
                told.append(kernel)
                self.say(f"compiling numba kernels for {what} (first run only: later runs load "
                         f"them from numba's cache)")

        self.clock.on_compile = compiling
        span = JitSpan().start()
        t0 = time.perf_counter()
        try:
            guarded(f"{what} warm_up", fn)
        except UsageError as exc:
            warnings.warn(f"{exc}; its kernels compile inside its first trial instead ({where})",
                          stacklevel=2)
        finally:
            self.clock.on_compile = None
        span.stop()
        self.seconds[what] = time.perf_counter() - t0
        self.compiled[what] = span.compiles

    def record(self) -> dict[str, Any]:
        """For the manifest: seconds per component and the kernels that were compiled (not
        loaded from the cache)."""
        import os

        return {
            "total_s": sum(self.seconds.values()),
            "seconds": self.seconds,
            "compiled_kernels": self.compiled,
            "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR") or "(beside the sources, __pycache__)",
        }


def _warm_up_components(campaign: Campaign, warm: WarmUp) -> None:
    """Every planner, smoother, cost and current field of the campaign, and the reference."""
    seen: set[str] = set()

    def once(what: str, component: Component, fn: Callable[..., Any]) -> None:
        key = canonical_json([what.split()[0], component.id, component.params])
        if key not in seen:
            seen.add(key)
            warm.step(what, f"{what.split()[0]} {component.id!r}", fn)

    registry = campaign.registry
    for pp in campaign.planners:
        once(f"planner {pp.component.name!r}", pp.component, pp.planner.warm_up)
        for smoother in pp.smoothers:
            if smoother != NO_SMOOTHER:
                once(f"smoother {smoother.name!r}", smoother,
                     lambda c=smoother: registry.make_smoother(c.id, **c.params).warm_up())
    if campaign.reference is not None:
        ref = campaign.reference
        once(f"reference {ref.component.id!r}", ref.component, ref.planner.warm_up)
    if campaign.cost != Component("length"):
        once(f"cost {campaign.cost.name!r}", campaign.cost,
             lambda: registry.make_cost(campaign.cost.id, **campaign.cost.params).warm_up())
    for pw in campaign.worlds:
        for comp, built in ((pw.currents, pw.current_field), (pw.score_currents, pw.score_field)):
            if comp is not None and built is not None and comp.id != "none":
                warm.step(f"currents {comp.name!r} on world {pw.component.name!r}",
                          f"currents {comp.id!r}", built.warm_up)


def _method_label_problems(planners: list[PreparedPlanner]) -> list[str]:
    """Each planner + smoother pair is one row label ("aco_pso+turns"): they must be distinct."""
    seen: dict[str, str] = {}
    for pp in planners:
        for smoother in pp.smoothers:
            method = Trial(Component("w"), pp.component, 1, 0, smoother=smoother).method
            if method in seen:
                return [f"planner {pp.component.name!r} with smoother {smoother.name!r} is labelled "
                        f"{method!r}, as is {seen[method]}: give one of them another label"]
            seen[method] = f"planner {pp.component.name!r} with smoother {smoother.name!r}"
    return []


def _size_problems(exp: Experiment, worlds: list[PreparedWorld]) -> list[str]:
    """Labels that would share a file, and checks that would not fit in memory: before any
    folder exists."""
    from bench.labels import FileNames
    from bench.resources import check_sampling

    problems = []
    try:
        FileNames(pw.component.name for pw in worlds)
    except UsageError as exc:
        problems.append(str(exc))
    for pw in worlds[:1] if exp.suite else worlds:
        diagonal = float(np.linalg.norm(pw.world.bounds[1] - pw.world.bounds[0]))
        try:
            check_sampling(diagonal, exp.validation_resolution,
                           f"validating a path across world {pw.component.name!r}",
                           "use a larger validation_resolution")
        except UsageError as exc:
            problems.append(str(exc))
    return problems


def _suite_worlds(exp: Experiment, suite_name: str, registry: Registry) -> tuple[Any, list[PreparedWorld]]:
    """A suite's problems as worlds (one terrain built once for all its problems); the suite
    fixes each problem's vehicle and cost, so the experiment must not ask for others."""
    import time

    from bench.suites import problem_world, resolve_suite

    suite = resolve_suite(suite_name)
    unsupported = sorted({p.currents.id for p in suite.problems} - {"none"})
    if unsupported:
        raise ConfigError(f"suite {suite.full_name}: currents {unsupported[0]!r} are not supported yet")
    cache: dict[str, World] = {}
    worlds = []
    for problem in suite.problems:
        if problem.vehicle != exp.vehicle:
            raise ConfigError(f"suite {suite.full_name} fixes the vehicle of problem {problem.id} "
                              f"({problem.vehicle}); drop [vehicle] / --vehicle, or make a suite with yours")
        if problem.cost.id != exp.cost.id or problem.cost.params != exp.cost.params:
            raise ConfigError(f"suite {suite.full_name}: problem {problem.id} is defined for cost "
                              f"{problem.cost.id!r}, the experiment asks for {exp.cost.id!r}")
        t0 = time.perf_counter()
        world = guarded(f"suite problem {problem.id!r}", lambda p=problem: problem_world(p, registry, cache))
        worlds.append(PreparedWorld(problem.world_component(), world, time.perf_counter() - t0, problem.id))
    return suite, worlds


# -- running ---------------------------------------------------------------------------------------
class Runner:
    """Executes a prepared campaign into a results folder."""

    def __init__(
        self,
        campaign: Campaign,
        run_dir: Path,
        on_trial: Callable[[dict[str, Any]], None] | None = None,
        manifest_extra: dict[str, Any] | None = None,
        plugin_files: tuple[str, ...] = (),
        on_phase: OnPhase | None = None,
    ):
        self.c = campaign
        self.inputs = campaign.inputs()  # hashed once: the manifest and config.json both hold them
        suite = campaign.experiment.suite
        self._suite_file = str(Path(suite).resolve()) if suite and files_named_in(suite) else None
        self.say = on_phase or (lambda text: None)
        self.before_trials: Callable[[], None] = lambda: None  # the references are known
        self.run_dir = run_dir
        self.on_trial = on_trial or (lambda row: None)
        self.manifest_extra = manifest_extra or {}
        self.plugin_files = plugin_files
        self.remote = campaign.experiment.executor == "dask"
        self._guard = _InterruptGuard()
        self.fresh = {pp.component.name: pp.planner.capabilities.needs_fresh_process
                      for pp in campaign.planners}
        if campaign.reference is not None:
            self.fresh[campaign.reference.component.name] = True  # isolated, whatever it declares

    def _executor(self) -> Any:
        exp = self.c.experiment
        logs = storage.make_folder(self.run_dir / "logs")  # a real folder, not a link
        if self.remote:
            from bench.dask_executor import DaskExecutor

            return DaskExecutor(self.c, exp.scheduler, exp.effective_jobs, exp.memory_limit_mb,
                                self.plugin_files, logs)
        return LocalExecutor(self.c.context(self.run_dir), exp.effective_jobs, self.c.limits,
                             lambda item: self.fresh[item.trial.planner.name],
                             exp.memory_limit_mb, logs)

    def write_setup(self) -> dict[str, Any]:
        """config.json, schema.json, manifest.json, the worlds and the suite. A resume keeps the
        code hashes the folder began with (config.json) and the manifest of every earlier
        session: its own is appended under `resumes`."""
        exp = self.c.experiment
        saved = storage.read_json(self.run_dir / "config.json") or {}
        code = self.c.code()
        config = {**exp.to_dict(), "resolved": self.c.resolved(),
                  "inputs": _input_digests([f for f in self.inputs if f["path"] != self._suite_file]),
                  "code": saved.get("code", code)}
        storage.write_json_atomic(self.run_dir / "config.json", config)
        storage.write_schema(self.run_dir, self.c.schema)
        man = storage.manifest(exp.seed, self.c.seeds, self.manifest_extra.get("plugins", []),
                               self.plugin_files)
        man["trials_total"] = self.c.n_trials()
        man["clock"] = exp.clock
        man["warm_up"] = self.c.warm_up
        man["inputs"] = self.inputs
        man["code"] = code
        man["currents"] = {
            pw.component.name: {
                role: {"currents": comp.to_dict(), "policies": getattr(built, "info", {}).get("policies"),
                       "extrapolations": pw.extrapolations.get(role, [])}
                for role, comp, built in (("currents", pw.currents, pw.current_field),
                                          ("score_currents", pw.score_currents, pw.score_field))
                if comp is not None and comp.id != "none"
            }
            for pw in self.c.worlds
        }
        earlier = storage.read_json(self.run_dir / "manifest.json")
        if isinstance(earlier, dict):  # a resume: this session joins the folder's history
            earlier["resumes"] = [*earlier.get("resumes", []), man]
            man = earlier
        storage.write_json_atomic(self.run_dir / "manifest.json", man)
        for pw in self.c.worlds:
            storage.save_world(self.run_dir, pw.component.name, pw.world,
                               pw.world.summary(exp.vehicle.safety_radius), pw.arrows)
        if self.c.suite is not None:
            from bench.suites import save_suite

            save_suite(self.c.suite, self.run_dir / "suite.toml")
        return man

    def references(self, executor: Any) -> dict[str, float]:
        """The reference optimum of every world: from references.json when still valid, else
        solved now (one isolated worker each, under the reference time limit)."""
        if self.c.reference is None:
            return {pw.component.name: math.nan for pw in self.c.worlds}
        path = self.run_dir / REFERENCES_FILE
        cached = storage.read_json(path) or {}
        items = [WorkItem(self.c.reference_trial(pw)) for pw in self.c.worlds]
        todo = [i for i in items if cached.get(i.trial.world.name, {}).get("key") != i.trial.key]
        if todo:
            names = ", ".join(repr(i.trial.world.name) for i in todo)
            self.say(f"solving the reference optimum ({self.c.reference.component.id}) on "
                     f"{'world' if len(todo) == 1 else f'{len(todo)} worlds'} {names}")

            def keep(record: TrialRecord) -> None:
                row = record.row  # a reference item carries one trial
                cached[row["world"]] = {
                    "key": row["run_key"], "planner": row["planner_id"], "status": row["status"],
                    "optimum_cost": row["cost"] if row["success"] else None,
                    "cost_name": row["cost_name"], "error": row["error"],
                    "planning_time_s": row["planning_time_s"], "total_time_s": row["total_time_s"],
                }

            executor.run(todo, keep, keep_workers=True)
            storage.write_json_atomic(path, cached)
        out = {}
        for item in items:
            value = cached.get(item.trial.world.name, {}).get("optimum_cost")
            out[item.trial.world.name] = math.nan if value is None else float(value)
        return out

    def run(self, skip: set[str]) -> tuple[int, int]:
        """Run every trial not in `skip`; returns (trials run now, trials already done)."""
        man = self.write_setup()
        journal = storage.Journal(self.run_dir, SYNC_INTERVAL_S)
        executor = self._executor()
        ran = [0]

        def record(rec: TrialRecord) -> None:
            with self._guard.critical():
                journal.append_line(rec.line)  # a full disk: storage.DiskFullError, nothing torn
                for row in rec.rows:  # the trials of one planning run, in one append
                    ran[0] += 1
                    self.on_trial(row)

        try:
            with self._guard.installed():
                optimum = self.references(executor)
                self.before_trials()
                executor.run(self.c.work_items(optimum, skip), record, journal.sync_if_due)
        finally:
            journal.close()
            (man["resumes"][-1] if man.get("resumes") else man)["end_time"] = storage.now_iso()
            storage.write_json_atomic(self.run_dir / "manifest.json", man)
            self._drop_empty_logs()
        return ran[0], len(skip)

    def _drop_empty_logs(self) -> None:
        """Logs of trials killed before they wrote anything (their worker could not clean up)."""
        logs = self.run_dir / "logs"
        if logs.is_symlink():  # never looked through (make_folder refused it when the run began)
            return
        for log in logs.glob("*.log"):
            with contextlib.suppress(OSError, UsageError):
                if log.lstat().st_size == 0:
                    storage.remove_in_run(log)


def _current_arrows(pw: PreparedWorld, start_time_s: float) -> dict[str, np.ndarray]:
    """What the report draws of a world's currents, saved beside its seabed (so the report needs
    no model file): an arrow grid at the planning depth for the plan view, and a few depth layers
    of arrows for the 3D view. Nothing in still water."""
    from bench.report.ocean import arrow_grid, arrow_layers, planning_depth

    built = pw.current_field
    if built is None or not built.max_speed > 0:
        return {}
    depth = planning_depth(pw.world, {})
    gx, gy, u, v = arrow_grid(pw.world, built, depth, start_time_s)
    layers = arrow_layers(pw.world, built, start_time_s)
    return {
        "surface_z": np.asarray(pw.world.surface_z, float), "arrow_depth_m": np.asarray(depth, float),
        "arrow_time_s": np.asarray(start_time_s, float), "arrow_x": gx, "arrow_y": gy,
        "arrow_u": u, "arrow_v": v, "arrows3d": layers,
    }


class _InterruptGuard:
    """Ctrl-C, SIGTERM and SIGHUP raise KeyboardInterrupt at once, except while a trial is being
    recorded: then it is raised when the record is complete, so the journal never holds half a
    trial."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self) -> None:
        self._critical = False
        self._pending = False
        self.received: int | None = None

    def _handler(self, signum: int, frame: Any) -> None:
        self.received = signum
        if self._critical:
            self._pending = True
        else:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = {s: signal.signal(s, self._handler) for s in self.SIGNALS}
        try:
            yield
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        self._critical = True
        try:
            yield
        finally:
            self._critical = False
        if self._pending:
            self._pending = False
            raise KeyboardInterrupt


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM, SIGHUP) during a campaign: finished trials are saved in `run_dir`."""

    def __init__(self, run_dir: Path, done: int, total: int, signum: int | None = None):
        why = signal.Signals(signum).name if signum else "interrupted"
        super().__init__(f"{why}: {done} of {total} trials finished and saved in {run_dir}")
        self.run_dir, self.done, self.total, self.signum = run_dir, done, total, signum


class CampaignStopped(UsageError):
    """The campaign could not go on (the results folder cannot be written: full, read-only, a
    link in it): what finished is saved, resume runs the rest."""

    def __init__(self, run_dir: Path, why: str, done: int, total: int):
        super().__init__(f"{why}; {done} of {total} trials are saved in {run_dir}: once that is "
                         f"fixed, bench run --resume {run_dir} runs the rest")
        self.run_dir = run_dir


EXECUTION_KEYS = execution_keys(Experiment)  # the settings that do not change results


def check_execution(exp: Experiment) -> None:
    """Problems with where and how trials would run, found before any trial starts."""
    if exp.executor == "dask":
        from bench.dask_executor import check_scheduler, require_distributed

        require_distributed()
        check_scheduler(exp.scheduler)
    if exp.memory_limit_mb is not None and exp.executor == "local":
        need = address_space_mb() + WORKER_HEADROOM_MB
        if exp.memory_limit_mb < need:
            raise ConfigError(
                f"memory limit {exp.memory_limit_mb:g} MB is below what a worker starts with "
                f"({need - WORKER_HEADROOM_MB:.0f} MB of address space inherited from bench, plus "
                f"{WORKER_HEADROOM_MB} MB to plan in): give at least {need:.0f} MB"
            )


def _difference(saved: Any, now: Any, where: str = "") -> str | None:
    """The first place where two JSON-like values differ, as a readable path."""
    if isinstance(saved, dict) and isinstance(now, dict):
        for key in sorted(set(saved) | set(now), key=str):
            diff = _difference(saved.get(key), now.get(key), f"{where}.{key}" if where else str(key))
            if diff:
                return diff
        return None
    if isinstance(saved, list) and isinstance(now, list) and len(saved) == len(now):
        for i, (a, b) in enumerate(zip(saved, now, strict=True)):
            diff = _difference(a, b, f"{where}[{i}]")
            if diff:
                return diff
        return None
    if saved != now:
        return f"{where or 'the configuration'}: {json.dumps(saved, default=str):.80} in config.json, {json.dumps(now, default=str):.80} now"
    return None


def _input_digests(inputs: list[dict[str, Any]]) -> dict[str, str | None]:
    return {f["path"]: f["sha256"] for f in inputs}


def check_resumable(campaign: Campaign, run_dir: Path, allow_code_change: bool = False) -> None:
    """A results folder holds one experiment: resuming it with other settings, with an input
    file that changed, after a plugin changed its defaults or, unless `allow_code_change`, its
    code, is refused with the difference named."""
    config = storage.read_json(run_dir / "config.json")
    if not config:
        return
    saved_code = config.get("code")
    if isinstance(saved_code, dict) and not allow_code_change:
        now_code = campaign.code()
        for what in sorted(set(saved_code) & set(now_code)):
            if saved_code[what].get("sha256") != now_code[what]["sha256"]:
                files = ", ".join(Path(f).name for f in now_code[what]["files"]) or "no source file"
                raise ConfigError(
                    f"cannot resume {run_dir}: the code of {what} changed since the run started "
                    f"({files}); start a new run, or pass --allow-code-change to add rows of the "
                    "new code (each row keeps its code_hash)")
    saved_inputs = config.get("inputs")
    if isinstance(saved_inputs, dict):  # folders written before inputs were recorded have none
        now_inputs = _input_digests(campaign.inputs(suite=False))
        for path in sorted(set(saved_inputs) | set(now_inputs)):
            then, now = saved_inputs.get(path, "absent"), now_inputs.get(path, "absent")
            if then != now:
                state = "is gone" if now in ("absent", None) else "changed"
                raise ConfigError(
                    f"cannot resume {run_dir}: input file {path} {state} since the run started "
                    f"(sha256 {str(then)[:12]} then, {str(now)[:12]} now); start a new run")
    saved = config.get("resolved")
    if saved is None:
        raise ConfigError(f"cannot resume {run_dir}: its config.json predates resolved configurations")
    now = json.loads(canonical_json(campaign.resolved()))
    diff = _difference(saved, now)
    settings = json.loads(canonical_json(campaign.experiment.to_dict()))
    for s in compared_settings(type(campaign.experiment)):  # grace, validation_resolution, ...
        if diff is None and s.name in config:  # a folder of an older version may lack a setting
            diff = _difference(config[s.name], settings[s.name], s.name)
    if diff:
        raise ConfigError(f"cannot resume {run_dir}: the experiment changed ({diff}); start a new run")


def completed_keys(run_dir: Path, campaign: Campaign | None = None) -> set[str]:
    """Run keys of the valid records in the journal (damaged lines are re-run, with a warning;
    with `campaign`, records of other campaigns are ignored, with a warning), but for rows whose
    own recording process crashed or hung (a smoother's, a metric's): a resume runs those again."""
    accept = campaign.owns if campaign is not None else None
    return storage.completed_keys(run_dir, retry=_run_again, accept=accept)


def _run_again(row: dict[str, Any]) -> bool:
    return row.get("status") in ("crash", "timeout") and str(row.get("error", "")).startswith(RECORDING_CRASHED)


@dataclass
class RunOutcome:
    run_dir: Path
    ran: int
    skipped: int


def run_experiment(
    exp: Experiment,
    registry: Registry,
    results_root: Path = Path("results"),
    resume: Path | None = None,
    on_trial: Callable[[dict[str, Any]], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    plugins: list[dict[str, str]] | None = None,
    plugin_files: tuple[str, ...] = (),
) -> tuple[Path, Any]:
    """Run (or resume) a campaign; Ctrl-C raises `CampaignInterrupted` once everything is saved.

    Returns (results folder, the trials table). `plugin_files` are the plugin .py files that
    remote workers (Dask) must load to rebuild trials.
    """
    outcome = run_campaign(exp, registry, results_root, resume, on_trial, on_start, plugins, plugin_files)
    return outcome.run_dir, storage.load_trials(outcome.run_dir)


def run_campaign(
    exp: Experiment,
    registry: Registry,
    results_root: Path = Path("results"),
    resume: Path | None = None,
    on_trial: Callable[[dict[str, Any]], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    plugins: list[dict[str, str]] | None = None,
    plugin_files: tuple[str, ...] = (),
    on_phase: OnPhase | None = None,
    allow_code_change: bool = False,
) -> RunOutcome:
    if resume is not None:
        if not (resume / storage.JOURNAL).exists():
            raise UsageError(f"nothing to resume in {resume} (no {storage.JOURNAL})")
        lock = storage.RunLock(resume).acquire()  # first: one process per results folder
        try:
            if exp.suite is not None and (resume / "suite.toml").is_file():
                from dataclasses import replace

                exp = replace(exp, suite=str(resume / "suite.toml"))  # the run's own copy
            campaign = prepare_campaign(exp, registry, on_phase)
            check_execution(exp)
            check_resumable(campaign, resume, allow_code_change)
            storage.cleanup_temp_files(resume)
            run_dir, skip = resume, completed_keys(resume, campaign)
        except BaseException:
            lock.release()
            raise
    else:
        campaign = prepare_campaign(exp, registry, on_phase)
        check_execution(exp)
        run_dir, skip = storage.new_run_dir(results_root, exp.name), set()
        lock = storage.RunLock(run_dir).acquire()
    try:
        return _run_locked(campaign, run_dir, skip, on_trial, on_start, plugins, plugin_files, on_phase)
    finally:
        lock.release()


def _run_locked(campaign: Campaign, run_dir: Path, skip: set[str], on_trial: Any, on_start: Any,
                plugins: Any, plugin_files: tuple[str, ...], on_phase: OnPhase | None) -> RunOutcome:
    files = tuple(str(Path(f).resolve()) for f in plugin_files)
    runner = Runner(campaign, run_dir, on_trial, {"plugins": plugins or []}, files, on_phase)
    total = campaign.n_trials()
    todo = total - len(skip & {t.key for t in campaign.trials()}) if skip else total
    if on_start is not None:
        runner.before_trials = lambda: on_start(todo)
    done = [0]

    def counted(row: dict[str, Any]) -> None:
        done[0] += 1
        (on_trial or (lambda r: None))(row)

    runner.on_trial = counted
    tables = lambda: storage.write_tables(run_dir, schema=campaign.schema, accept=campaign.owns)  # noqa: E731
    try:
        ran, skipped = runner.run(skip)
    except KeyboardInterrupt:
        tables()
        raise CampaignInterrupted(run_dir, done[0] + len(skip), total, runner._guard.received) from None
    except storage.FolderWriteError as exc:  # full, read-only, a link: resume runs the rest
        with contextlib.suppress(OSError, UsageError):
            tables()
        raise CampaignStopped(run_dir, str(exc), done[0] + len(skip), total) from None
    tables()
    return RunOutcome(run_dir, ran, skipped)
