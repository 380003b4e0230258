"""Experiment configuration: a TOML file and/or command-line flags, resolved to one object.

Every setting is declared once, as a field of `Experiment` (`bench.settings`): its file key
(the field's name), type, default, bounds, `bench run` options with their help, and whether a
resume must find it unchanged. The file reader, the checks of `validate`, `with_overrides`, the
options of `bench run` and what `--resume` refuses are made from these declarations; adding a
setting is one declaration here and the code that uses it.

Besides planners, worlds and budgets an experiment chooses the water and the objective
(`[currents]`, `start_time_s`, `[cost]`, `[score_currents]`; docs/currents.md), the flight-limit
mode (`limits = "report" | "enforce"`; docs/flyability.md) and the smoothers crossed with the
planners (`smoothers = [...]`, also per `[[planners]]` entry).
"""

from __future__ import annotations

import difflib
import functools
import json
import math
import os
import sys
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from bench.errors import ConfigError
from bench.input_files import readable_file
from bench.settings import (
    EXECUTION,
    LABEL,
    RESOLVED,
    Setting,
    apply_options,
    option,
    read_settings,
    setting,
    setting_problems,
    typed,
)
from bench.vehicle import Vehicle

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DEFAULT_TRIALS = 6  # as Table 2
DEFAULT_TIME_LIMIT = 5.0  # seconds; keeps `bench run --planners aco,aco_pso,rrtstar` under a minute
DEFAULT_WORLD = "paper"
DEFAULT_GRACE = 10.0  # seconds past the time limit before a trial is killed
EXECUTORS = ("local", "dask")
CLOCKS = ("wall", "cpu")
MAX_TRIALS = 100_000
MAX_NAME_LENGTH = 100  # the run folder is named after it
MAX_TIME_LIMIT = 7 * 86400.0  # seconds: a week per trial; inf or 1e308 are mistakes
MAX_ITERATIONS = 10**12
MAX_CHECKS = 10**15
MAX_GRACE = 3600.0
MAX_JOBS = 1024
MIN_VALIDATION_RESOLUTION = 0.01  # metres between FCL re-checks of a returned path
DEFAULT_REFERENCE = "lattice_optimum"
DEFAULT_PHASE_LIMIT = 600.0  # seconds for a planner's prepare, and for the reference optimum
LIMITS_MODES = ("report", "enforce")  # as bench.flyability.LIMITS_MODES (not imported: lazy CLI)
MAX_START_TIME = 1e12  # seconds of field time
TIME_LIMIT_WORDS = f"> 0 and <= {MAX_TIME_LIMIT:g} seconds"


@dataclass(frozen=True)
class Entry:
    """A planner, world, cost, current field or smoother with its parameters; `label` tells
    apart two configs of one id. A planner entry may name its own `smoothers` (None: the
    experiment's)."""

    id: str
    params: dict[str, Any] = field(default_factory=dict)
    label: str = ""
    smoothers: tuple[Entry, ...] | None = None

    @property
    def name(self) -> str:
        return self.label or self.id

    def params_json(self) -> str:
        return json.dumps(self.params, sort_keys=True, default=str)


NO_SMOOTHING = (Entry("none"),)


# -- the readers, checks and overrides of the structured settings ---------------------------------
def _entries(raw: Any, kind: str) -> tuple[Entry, ...]:
    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list):
        raise ConfigError(f"{kind}s must be a list of names or tables")
    out = []
    keys = {"id", "params", "label"} | ({"smoothers"} if kind == "planner" else set())
    for item in raw:
        if isinstance(item, str):
            out.append(Entry(item))
        elif isinstance(item, dict):
            if item.get("smoothers", "") is None:  # config.json writes "no list of its own" as null
                item = {k: v for k, v in item.items() if k != "smoothers"}
            unknown = set(item) - keys
            if "id" not in item or not isinstance(item["id"], str):
                raise ConfigError(f"every [[{kind}s]] table needs an id = \"name\"")
            if unknown:
                raise ConfigError(f"[[{kind}s]] {item['id']}: unknown key {sorted(unknown)[0]!r}")
            params = item.get("params", {})
            if not isinstance(params, dict):
                raise ConfigError(f"[[{kind}s]] {item['id']}: params must be a table")
            smoothers = _entries(item["smoothers"], "smoother") if "smoothers" in item else None
            out.append(Entry(item["id"], dict(params), str(item.get("label", "")), smoothers))
        else:
            raise ConfigError(f"{kind}s entries must be names or tables, got {item!r}")
    return tuple(out)


def _component(raw: Any, kind: str) -> Entry:
    """`cost = "time"` or `[cost] id = "energy", params = {...}` (also `{id, params, label}`)."""
    if isinstance(raw, str):
        return Entry(raw)
    entries = _entries([raw], kind) if isinstance(raw, dict) else None
    if not entries:
        raise ConfigError(f"{kind} must be a name or a table with an id, got {raw!r}")
    return entries[0]


def _chosen_component(raw: Any, kind: str) -> Entry | None:
    """A component that may be absent (currents): null in a config.json."""
    return None if raw is None else _component(raw, kind)


def _smoothers(raw: Any) -> tuple[Entry, ...]:
    return NO_SMOOTHING if raw is None else _entries(raw, "smoother")


def _suite(raw: Any) -> str | None:
    if raw is not None and (not isinstance(raw, str) or not raw.strip()):
        raise ConfigError(f"suite must be a suite file or name, got {raw!r}")
    return raw


def _vehicle(raw: Any) -> Vehicle:
    if not isinstance(raw, dict):
        raise ConfigError("[vehicle] must be a table")
    return vehicle_from(raw, "[vehicle]")


def _metrics(raw: Any) -> tuple[str, ...] | None:
    if raw is None:
        return None
    metrics = [raw] if isinstance(raw, str) else raw
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise ConfigError(f"metrics must be a list of metric ids, got {metrics!r}")
    return tuple(metrics)


def _duplicates(kind: str, entries: tuple[Entry, ...]) -> list[str]:
    names = [e.name for e in entries]
    dupes = sorted({n for n in names if names.count(n) > 1})
    return [f"{kind} {dupes[0]!r} appears twice: give each config a distinct label"] if dupes else []


def _planner_problems(planners: tuple[Entry, ...]) -> list[str]:
    problems = [] if planners else ["no planners selected (use --planners a,b,c or a [[planners]] table)"]
    own = [p for p in planners if p.smoothers is not None]
    problems += [f"planner {p.name!r}: smoothers must name at least one smoother" for p in own if not p.smoothers]
    problems += _duplicates("planner", planners)
    return problems + [d for p in own for d in _duplicates(f"smoother of planner {p.name!r}", p.smoothers or ())]


def _world_problems(worlds: tuple[Entry, ...]) -> list[str]:
    return ([] if worlds else ["no worlds selected"]) + _duplicates("world", worlds)


def _smoother_problems(smoothers: tuple[Entry, ...]) -> list[str]:
    empty = 'smoothers must name at least one smoother (use ["none"] for the planner\'s own path)'
    return ([] if smoothers else [empty]) + _duplicates("smoother", smoothers)


def _name_problems(name: str) -> list[str]:
    if len(name) > MAX_NAME_LENGTH or not name.strip():
        return [f"name must be 1 to {MAX_NAME_LENGTH} characters, got {len(name)}"]
    return []


def _reference_problems(reference: Any) -> list[str]:
    if isinstance(reference, str) and reference.strip():
        return []
    return [f"reference must be a planner id or 'none', got {reference!r}"]


def _executor_problems(executor: str) -> list[str]:
    return [] if executor in EXECUTORS else [f"unknown executor {executor!r}; use one of: {', '.join(EXECUTORS)}"]


def _scheduler_problems(scheduler: str) -> list[str]:
    return [] if "://" in scheduler else [f"scheduler must be an address like tcp://HOST:8786, got {scheduler!r}"]


def _vehicle_problems(vehicle: Vehicle) -> list[str]:
    from bench.vehicle import vehicle_problems

    return vehicle_problems(vehicle)


def _own_params(entry: Entry, params: dict[str, Any]) -> Entry:
    """`entry` with the OWNER.KEY=VALUE parameters whose owner is its id or label."""
    mine = {k.partition(".")[2]: v for k, v in params.items() if k.partition(".")[0] in (entry.id, entry.name)}
    return replace(entry, params={**entry.params, **mine})


def _check_owners(params: dict[str, Any], names: set[str], flag: str, what: str) -> None:
    for key in sorted(params):
        owner, dot, _ = key.partition(".")
        if not dot or owner not in names:
            raise ConfigError(f"{flag} {key!r} must be {what}.KEY=VALUE for a selected {what.lower()}")


def _names(text: str, flag: str, example: str) -> list[str]:
    """The names of a comma-separated option (`--planners a,b`): at least one."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise ConfigError(f"{flag} needs at least one name, e.g. {flag} {example}")
    return names


def _override_planners(exp: Experiment, given: dict[str, Any], _: Setting) -> Experiment:
    """`--planners a,b` (a file's entry of the same id keeps its parameters), then
    `--planner-param PLANNER.KEY=VALUE` on the selected planners."""
    if given.get("planners") is not None:
        ids = _names(given["planners"], "--planners", "aco,aco_pso")
        known = {e.id: e for e in exp.planners}
        exp = replace(exp, planners=tuple(known.get(i, Entry(i)) for i in ids))
    params = given.get("planner_params")
    if params:
        _check_owners(params, {n for e in exp.planners for n in (e.id, e.name)}, "--planner-param", "PLANNER")
        exp = replace(exp, planners=tuple(_own_params(e, params) for e in exp.planners))
    return exp


def _override_worlds(exp: Experiment, given: dict[str, Any], _: Setting) -> Experiment:
    if given.get("world") is not None:
        exp = replace(exp, worlds=(Entry(given["world"]),))
    if given.get("world_params"):
        exp = replace(exp, worlds=tuple(replace(w, params={**w.params, **given["world_params"]}) for w in exp.worlds))
    return exp


def _override_suite(exp: Experiment, given: dict[str, Any], _: Setting) -> Experiment:
    if given.get("suite") is None:
        return exp
    if given.get("world") is not None or given.get("world_params"):
        raise ConfigError("--suite replaces the worlds: drop --world / --world-param")
    return replace(exp, suite=given["suite"], worlds=(Entry(DEFAULT_WORLD),))


def _override_vehicle(exp: Experiment, given: dict[str, Any], _: Setting) -> Experiment:
    if not given.get("vehicle"):
        return exp
    return replace(exp, vehicle=vehicle_from(given["vehicle"], "--vehicle", exp.vehicle))


def _override_component(exp: Experiment, given: dict[str, Any], s: Setting) -> Experiment:
    """`--X NAME` and `--X-param KEY=VALUE` on top of the file's entry: a new name replaces the
    entry (the file's parameters are kept when the name is the same), parameters are added."""
    name_option, params_option = s.options
    current = getattr(exp, s.name)
    name, params = given.get(name_option.keyword), given.get(params_option.keyword)
    entry = current
    if name is not None:
        entry = current if current is not None and name in (current.id, current.name) else Entry(name)
    if params:
        if entry is None:
            raise ConfigError(f"{params_option.names[0]} needs {name_option.names[0]} NAME "
                              f"(or [{s.name}] in the experiment file)")
        entry = replace(entry, params={**entry.params, **params})
    return replace(exp, **{s.name: entry})


def _override_smoothers(exp: Experiment, given: dict[str, Any], _: Setting) -> Experiment:
    """`--smoothers a,b` (a file's entry of the same name keeps its parameters), then
    `--smoother-param SMOOTHER.KEY=VALUE` on every selected smoother of that id or label."""
    if given.get("smoothers") is not None:
        ids = _names(given["smoothers"], "--smoothers", "none,turns")
        by_name = {e.name: e for e in exp.smoothers}
        exp = replace(exp, smoothers=tuple(by_name.get(i, Entry(i)) for i in ids))
    params = given.get("smoother_params")
    if not params:
        return exp
    lists = [exp.smoothers, *(p.smoothers for p in exp.planners if p.smoothers is not None)]
    _check_owners(params, {n for entries in lists for e in entries for n in (e.id, e.name)},
                  "--smoother-param", "SMOOTHER")

    def own(entries: tuple[Entry, ...]) -> tuple[Entry, ...]:
        return tuple(_own_params(e, params) for e in entries)

    planners = tuple(p if p.smoothers is None else replace(p, smoothers=own(p.smoothers)) for p in exp.planners)
    return replace(exp, smoothers=own(exp.smoothers), planners=planners)


# -- the settings ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    """Every setting of an experiment, each declared once (`bench.settings.setting`); the
    declaration order is that of `bench run --help` and of the problems `validate` names."""

    planners: tuple[Entry, ...] = setting(
        option("--planners", "-p", kind=str, help="Comma-separated planner ids, e.g. aco,aco_pso,rrtstar."),
        option("--planner-param", keyword="planner_params", assignments=True,
               help="Planner parameter PLANNER.KEY=VALUE (repeatable)."),
        default=(), role=RESOLVED, parse=functools.partial(_entries, kind="planner"),
        check=_planner_problems, override=_override_planners)
    worlds: tuple[Entry, ...] = setting(
        option("--world", "-w", keyword="world", kind=str, help="World id (default: paper)."),
        option("--world-param", keyword="world_params", assignments=True,
               help="World parameter KEY=VALUE (repeatable)."),
        default=(Entry(DEFAULT_WORLD),), role=RESOLVED, parse=functools.partial(_entries, kind="world"),
        check=_world_problems, override=_override_worlds)
    suite: str | None = setting(  # a suite file or built-in name: its problems replace `worlds`
        option("--suite", help="Run every problem of a suite (a file or a built-in name, e.g. auv-small)."),
        default=None, role=RESOLVED, parse=_suite, override=_override_suite)
    trials: int = setting(
        option("--trials", "-n", help="Trials per planner and world (default 6)."),
        default=DEFAULT_TRIALS, bounds=(1, MAX_TRIALS), must=(">= 1", f"<= {MAX_TRIALS}"))
    time_limit: float | None = setting(
        option("--time-limit", "-t", help="Seconds per trial (default 5)."),
        default=DEFAULT_TIME_LIMIT, label="time limit", bounds=(0, MAX_TIME_LIMIT), open_low=True,
        must=TIME_LIMIT_WORDS)
    max_iterations: int | None = setting(
        option("--max-iterations", help="Iteration budget per trial (reproducible)."),
        default=None, label="max iterations", bounds=(1, MAX_ITERATIONS), must=f"in 1..{MAX_ITERATIONS}")
    max_checks: int | None = setting(  # collision queries per trial (points + segments)
        option("--max-checks", help="Collision-query budget per trial (points + segments)."),
        default=None, label="max checks", bounds=(1, MAX_CHECKS), must=f"in 1..{MAX_CHECKS}")
    clock: str = setting(  # the clock of time_limit: "wall" or "cpu" (CPU s of the trial process)
        option("--clock", help="Clock of the time limit: wall (default) or cpu (CPU seconds of the trial: "
                               "load-independent)."),
        default="wall", choices=CLOCKS)
    reference_time_limit: float = setting(  # hard limit of one reference solve
        default=DEFAULT_PHASE_LIMIT, bounds=(0, MAX_TIME_LIMIT), open_low=True, must=TIME_LIMIT_WORDS)
    prepare_limit: float = setting(  # hard limit of one planner's prepare()
        default=DEFAULT_PHASE_LIMIT, bounds=(0, MAX_TIME_LIMIT), open_low=True, must=TIME_LIMIT_WORDS)
    reference: str = setting(  # planner id of the reference optimum, or "none"
        default=DEFAULT_REFERENCE, check=_reference_problems)
    seed: int = setting(
        option("--seed", help="Root seed; trial seeds derive from it (default 0)."),
        default=0, bounds=(0, None), must=">= 0")
    grace: float = setting(  # seconds past the time limit before a trial is killed
        default=DEFAULT_GRACE, bounds=(0, MAX_GRACE), must=f"0 to {MAX_GRACE:g} seconds")
    validation_resolution: float = setting(  # metres between FCL checks of every returned path
        default=50.0, bounds=(MIN_VALIDATION_RESOLUTION, 1e6), must=f"{MIN_VALIDATION_RESOLUTION} to 1e6 metres")
    jobs: int = setting(  # 0: one per core
        option("--jobs", "-j", help="Parallel worker processes (default: one per core)."),
        default=0, role=EXECUTION, bounds=(0, MAX_JOBS), must=f"0 to {MAX_JOBS} (0: one per core)")
    name: str = setting(
        option("--name", help="Name of the results folder."),
        default="run", role=LABEL, parse=str, check=_name_problems)
    vehicle: Vehicle = setting(
        option("--vehicle", assignments=True, help="Vehicle setting KEY=VALUE (repeatable), e.g. safety_radius=50."),
        factory=Vehicle, parse=_vehicle, check=_vehicle_problems, override=_override_vehicle)
    executor: str = setting(  # "local" (forked workers) or "dask"
        option("--executor", help="local (forked workers, default) or dask."),
        default="local", role=EXECUTION, check=_executor_problems)
    scheduler: str | None = setting(  # Dask scheduler address; None starts a LocalCluster
        option("--scheduler", help="Dask scheduler address, e.g. tcp://HOST:8786 (default: a LocalCluster)."),
        default=None, role=EXECUTION, check=_scheduler_problems)
    memory_limit_mb: float | None = setting(  # address-space limit per worker (RLIMIT_AS); None: off
        option("--memory-limit", help="Address-space limit per worker in MB (default: off)."),
        default=None, role=EXECUTION, label="memory limit", bounds=(0, math.inf), open_low=True,
        open_high=True, must="> 0 MB")

    cost: Entry = setting(  # what planners optimise
        option("--cost", kind=str, help="What planners optimise: length (default), time or energy."),
        option("--cost-param", keyword="cost_params", assignments=True,
               help="Cost parameter KEY=VALUE (repeatable), e.g. speed=optimal."),
        factory=lambda: Entry("length"), role=RESOLVED, parse=functools.partial(_component, kind="cost"),
        override=_override_component)
    currents: Entry | None = setting(  # None: the world's own currents if it has some, else still water
        option("--currents", kind=str, help="Current field, e.g. uniform, eddy, file (default: the world's own, "
                                            "else none; none forces still water)."),
        option("--current-param", keyword="current_params", assignments=True,
               help="Current parameter KEY=VALUE (repeatable), e.g. u=0.5."),
        default=None, role=RESOLVED, parse=functools.partial(_chosen_component, kind="currents"),
        override=_override_component)
    score_currents: Entry | None = setting(  # also score every path on this field (plan vs truth)
        option("--score-currents", kind=str,
               help="Also score every path on this current field (e.g. the next forecast)."),
        option("--score-current-param", keyword="score_current_params", assignments=True,
               help="Parameter KEY=VALUE of --score-currents (repeatable)."),
        default=None, role=RESOLVED, parse=functools.partial(_chosen_component, kind="score_currents"),
        override=_override_component)
    limits: str = setting(  # "report": success ignores flyability; "enforce": success needs it
        option("--limits", help="report (default: success ignores the flight limits) or enforce (success "
                                "needs a flyable path)."),
        default="report", choices=LIMITS_MODES)
    start_time_s: float = setting(  # departure time of every trial, in the current field's time
        default=0.0, bounds=(-MAX_START_TIME, MAX_START_TIME),
        must=f"a finite number of seconds (|t| <= {MAX_START_TIME:g})")
    smoothers: tuple[Entry, ...] = setting(  # crossed with every planner
        option("--smoothers", kind=str, help="Comma-separated smoothers crossed with every planner, e.g. "
                                             "none,turns (default: none)."),
        option("--smoother-param", keyword="smoother_params", assignments=True,
               help="Smoother parameter SMOOTHER.KEY=VALUE (repeatable)."),
        default=NO_SMOOTHING, role=RESOLVED, parse=_smoothers, check=_smoother_problems,
        override=_override_smoothers)
    metrics: tuple[str, ...] | None = setting(  # None: every registered metric; "length" always
        default=None, parse=_metrics)

    def to_dict(self) -> dict[str, Any]:
        out = _drop_unset_smoothers(asdict(self))
        out["jobs"] = self.effective_jobs
        return out

    def smoothers_for(self, planner: Entry) -> tuple[Entry, ...]:
        """The smoothers crossed with `planner`: its own list, else the experiment's."""
        return planner.smoothers if planner.smoothers is not None else self.smoothers

    @property
    def effective_jobs(self) -> int:
        return self.jobs if self.jobs > 0 else (os.cpu_count() or 1)

    def validate(self) -> None:
        """Every problem of the experiment in one line: each setting's own (its declaration),
        then those of settings together."""
        problems = setting_problems(self)
        if self.time_limit is None and self.max_iterations is None and self.max_checks is None:
            problems.append("give a time limit, an iteration budget or a check budget")
        if self.scheduler is not None and self.executor != "dask":
            problems.append("a scheduler address needs the dask executor (--executor dask)")
        if problems:
            raise ConfigError("; ".join(problems))


def vehicle_from(values: dict[str, Any], where: str, base: Vehicle | None = None) -> Vehicle:
    """A `Vehicle` from `base` (default: the default vehicle) with `values` set, every key checked."""
    known = Vehicle.__dataclass_fields__
    unknown = sorted(set(values) - set(known))
    if unknown:
        hint = difflib.get_close_matches(unknown[0], list(known), n=1)
        more = f"; did you mean {hint[0]!r}?" if hint else f"; known: {', '.join(known)}"
        raise ConfigError(f"{where}: unknown vehicle key {unknown[0]!r}{more}")
    typed_values = {k: typed(v, float, f"{where} {k}") for k, v in values.items()}
    return replace(base or Vehicle(), **typed_values)


def parse_value(text: str) -> Any:
    """A command-line value: TOML literal if it is one (numbers, booleans, arrays), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        raise ConfigError(f"value nested too deeply: {text[:40]}...") from None


def parse_assignments(items: list[str], what: str) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{what} must look like KEY=VALUE, got {item!r}")
        out[key.strip()] = parse_value(value.strip())
    return out



def _drop_unset_smoothers(value: Any) -> Any:
    """asdict() output without the `smoothers: None` of entries that have no list of their own."""
    if isinstance(value, dict):
        return {k: _drop_unset_smoothers(v) for k, v in value.items()
                if not (k == "smoothers" and v is None and "id" in value)}
    if isinstance(value, (list, tuple)):
        return [_drop_unset_smoothers(v) for v in value]
    return value


def load_experiment(path: str | os.PathLike) -> Experiment:
    file = readable_file(path, "experiment file", ConfigError)
    try:
        data = tomllib.loads(file.read_text())
    except OSError as exc:
        raise ConfigError(f"experiment file {file}: {exc.strerror or type(exc).__name__}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{file}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ConfigError(f"{file}: arrays or tables nested too deeply to be an experiment") from None
    depth = nesting_depth(data)
    if depth > MAX_NESTING:
        raise ConfigError(f"{file}: values nested {depth} deep; an experiment needs at most {MAX_NESTING}")
    return experiment_from_dict(data, default_name=file.stem)


MAX_NESTING = 32  # arrays and tables inside each other: an experiment needs about 5


def nesting_depth(value: Any) -> int:
    """How deeply lists and dicts nest in `value` (a scalar is 0), without recursion."""
    deepest, todo = 0, [(value, 0)]
    while todo:
        item, depth = todo.pop()
        if isinstance(item, dict):
            item = list(item.values())
        if isinstance(item, (list, tuple)):
            deepest = max(deepest, depth + 1)
            todo.extend((child, depth + 1) for child in item)
    return deepest


def experiment_from_dict(data: dict[str, Any], default_name: str = "run") -> Experiment:
    """An experiment from a TOML file's table or a config.json (each key read by its setting)."""
    values = read_settings(Experiment, data)
    values.setdefault("name", default_name)
    default_worlds = [_drop_unset_smoothers(asdict(Entry(DEFAULT_WORLD)))]
    if values.get("suite") is not None and "worlds" in data and data["worlds"] != default_worlds:
        raise ConfigError("give either a suite or worlds, not both: a suite's problems are its worlds")
    return Experiment(**values)


def with_overrides(exp: Experiment, **given: Any) -> Experiment:
    """Command-line flags on top of a file's experiment (flags win), by the keyword of each
    setting's option (`Experiment`'s declarations; e.g. `planners`, `world_params`, `trials`);
    None is "not given"."""
    return apply_options(exp, given)
