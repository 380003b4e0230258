"""Experiment configuration: a TOML file and/or command-line flags, resolved to one object.

Besides planners, worlds and budgets an experiment chooses the water and the objective
(`[currents]`, `start_time_s`, `[cost]`, `[score_currents]`; docs/currents.md), the flight-limit
mode (`limits = "report" | "enforce"`; docs/flyability.md) and the smoothers crossed with the
planners (`smoothers = [...]`, also per `[[planners]]` entry).
"""

from __future__ import annotations

import difflib
import json
import math
import os
import sys
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from bench.errors import ConfigError
from bench.input_files import readable_file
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
MIN_VALIDATION_RESOLUTION = 0.01  # metres between FCL re-checks of a returned path
DEFAULT_REFERENCE = "lattice_optimum"
DEFAULT_PHASE_LIMIT = 600.0  # seconds for a planner's prepare, and for the reference optimum
LIMITS_MODES = ("report", "enforce")  # as bench.flyability.LIMITS_MODES (not imported: lazy CLI)
MAX_START_TIME = 1e12  # seconds of field time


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


@dataclass(frozen=True)
class Experiment:
    name: str = "run"
    planners: tuple[Entry, ...] = ()
    worlds: tuple[Entry, ...] = (Entry(DEFAULT_WORLD),)
    suite: str | None = None  # a suite file or built-in name: its problems replace `worlds`
    trials: int = DEFAULT_TRIALS
    seed: int = 0
    time_limit: float | None = DEFAULT_TIME_LIMIT
    max_iterations: int | None = None
    max_checks: int | None = None  # collision queries per trial (points + segments)
    clock: str = "wall"  # the clock of time_limit: "wall" or "cpu" (CPU s of the trial process)
    cost: Entry = field(default_factory=lambda: Entry("length"))  # what planners optimise
    currents: Entry | None = None  # None: the world's own currents if it has some, else still water
    start_time_s: float = 0.0  # departure time of every trial, in the current field's time
    score_currents: Entry | None = None  # also score every path on this field (plan vs truth)
    limits: str = "report"  # "report": success ignores flyability; "enforce": success needs it
    smoothers: tuple[Entry, ...] = (Entry("none"),)  # crossed with every planner
    reference: str = DEFAULT_REFERENCE  # planner id of the reference optimum, or "none"
    reference_time_limit: float = DEFAULT_PHASE_LIMIT  # hard limit of one reference solve
    prepare_limit: float = DEFAULT_PHASE_LIMIT  # hard limit of one planner's prepare()
    vehicle: Vehicle = field(default_factory=Vehicle)
    jobs: int = 0  # 0: one per core
    grace: float = DEFAULT_GRACE
    validation_resolution: float = 50.0  # metres between FCL checks of every returned path
    metrics: tuple[str, ...] | None = None  # None: every registered metric; "length" always
    executor: str = "local"  # "local" (forked workers) or "dask"
    scheduler: str | None = None  # Dask scheduler address; None starts a LocalCluster
    memory_limit_mb: float | None = None  # address-space limit per worker (RLIMIT_AS); None: off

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
        problems = []
        if not self.planners:
            problems.append("no planners selected (use --planners a,b,c or a [[planners]] table)")
        if not self.worlds:
            problems.append("no worlds selected")
        if self.trials < 1:
            problems.append(f"trials must be >= 1, got {self.trials}")
        elif self.trials > MAX_TRIALS:
            problems.append(f"trials must be <= {MAX_TRIALS}, got {self.trials}")
        if self.time_limit is not None and not (0 < self.time_limit <= MAX_TIME_LIMIT):
            problems.append(
                f"time limit must be > 0 and <= {MAX_TIME_LIMIT:g} seconds, got {self.time_limit}"
            )
        if self.max_iterations is not None and not (1 <= self.max_iterations <= MAX_ITERATIONS):
            problems.append(f"max iterations must be in 1..{MAX_ITERATIONS}, got {self.max_iterations}")
        if self.max_checks is not None and not (1 <= self.max_checks <= MAX_CHECKS):
            problems.append(f"max checks must be in 1..{MAX_CHECKS}, got {self.max_checks}")
        if self.time_limit is None and self.max_iterations is None and self.max_checks is None:
            problems.append("give a time limit, an iteration budget or a check budget")
        if self.clock not in CLOCKS:
            problems.append(f"clock must be one of {', '.join(CLOCKS)}, got {self.clock!r}")
        for key in ("reference_time_limit", "prepare_limit"):
            value = getattr(self, key)
            if not (0 < value <= MAX_TIME_LIMIT):
                problems.append(f"{key} must be > 0 and <= {MAX_TIME_LIMIT:g} seconds, got {value}")
        if not (isinstance(self.reference, str) and self.reference.strip()):
            problems.append(f"reference must be a planner id or 'none', got {self.reference!r}")
        if self.seed < 0:
            problems.append(f"seed must be >= 0, got {self.seed}")
        if not (0 <= self.grace <= MAX_GRACE):
            problems.append(f"grace must be 0 to {MAX_GRACE:g} seconds, got {self.grace}")
        if not (MIN_VALIDATION_RESOLUTION <= self.validation_resolution <= 1e6):
            problems.append(
                f"validation_resolution must be {MIN_VALIDATION_RESOLUTION} to 1e6 metres, "
                f"got {self.validation_resolution}"
            )
        if not (0 <= self.jobs <= 1024):
            problems.append(f"jobs must be 0 to 1024 (0: one per core), got {self.jobs}")
        if len(self.name) > MAX_NAME_LENGTH or not self.name.strip():
            problems.append(f"name must be 1 to {MAX_NAME_LENGTH} characters, got {len(self.name)}")
        problems += _vehicle_problems(self.vehicle)
        problems += self._execution_problems()
        problems += self._water_and_limits_problems()
        lists = [("planner", self.planners), ("world", self.worlds), ("smoother", self.smoothers)]
        lists += [(f"smoother of planner {p.name!r}", p.smoothers) for p in self.planners if p.smoothers is not None]
        for kind, entries in lists:
            names = [e.name for e in entries]
            dupes = sorted({n for n in names if names.count(n) > 1})
            if dupes:
                problems.append(f"{kind} {dupes[0]!r} appears twice: give each config a distinct label")
        if problems:
            raise ConfigError("; ".join(problems))

    def _water_and_limits_problems(self) -> list[str]:
        problems = []
        if self.limits not in LIMITS_MODES:
            problems.append(f"limits must be one of {', '.join(LIMITS_MODES)}, got {self.limits!r}")
        if not (math.isfinite(self.start_time_s) and abs(self.start_time_s) <= MAX_START_TIME):
            problems.append(f"start_time_s must be a finite number of seconds (|t| <= {MAX_START_TIME:g}), "
                            f"got {self.start_time_s}")
        if not self.smoothers:
            problems.append('smoothers must name at least one smoother (use ["none"] for the planner\'s own path)')
        problems += [f"planner {p.name!r}: smoothers must name at least one smoother"
                     for p in self.planners if p.smoothers is not None and not p.smoothers]
        return problems

    def _execution_problems(self) -> list[str]:
        problems = []
        if self.executor not in EXECUTORS:
            problems.append(f"unknown executor {self.executor!r}; use one of: {', '.join(EXECUTORS)}")
        if self.scheduler is not None and self.executor != "dask":
            problems.append("a scheduler address needs the dask executor (--executor dask)")
        if self.scheduler is not None and "://" not in self.scheduler:
            problems.append(f"scheduler must be an address like tcp://HOST:8786, got {self.scheduler!r}")
        mem = self.memory_limit_mb
        if mem is not None and not (mem > 0 and math.isfinite(mem)):
            problems.append(f"memory limit must be > 0 MB, got {mem}")
        return problems


def _vehicle_problems(vehicle: Vehicle) -> list[str]:
    from bench.vehicle import vehicle_problems

    return vehicle_problems(vehicle)


def vehicle_from(values: dict[str, Any], where: str, base: Vehicle | None = None) -> Vehicle:
    """A `Vehicle` from `base` (default: the default vehicle) with `values` set, every key checked."""
    known = Vehicle.__dataclass_fields__
    unknown = sorted(set(values) - set(known))
    if unknown:
        hint = difflib.get_close_matches(unknown[0], list(known), n=1)
        more = f"; did you mean {hint[0]!r}?" if hint else f"; known: {', '.join(known)}"
        raise ConfigError(f"{where}: unknown vehicle key {unknown[0]!r}{more}")
    typed = {k: _typed(v, float, f"{where} {k}") for k, v in values.items()}
    return replace(base or Vehicle(), **typed)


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


def _drop_unset_smoothers(value: Any) -> Any:
    """asdict() output without the `smoothers: None` of entries that have no list of their own."""
    if isinstance(value, dict):
        return {k: _drop_unset_smoothers(v) for k, v in value.items()
                if not (k == "smoothers" and v is None and "id" in value)}
    if isinstance(value, (list, tuple)):
        return [_drop_unset_smoothers(v) for v in value]
    return value


_TOP_KEYS = {
    "name", "planners", "worlds", "suite", "trials", "seed", "time_limit", "max_iterations", "max_checks",
    "clock", "cost", "reference", "reference_time_limit", "prepare_limit", "vehicle", "jobs",
    "grace", "validation_resolution", "metrics", "executor", "scheduler", "memory_limit_mb",
    "currents", "start_time_s", "score_currents", "limits", "smoothers",
}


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
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"unknown experiment key {sorted(unknown)[0]!r}; known: {', '.join(sorted(_TOP_KEYS))}")
    kwargs: dict[str, Any] = {"name": str(data.get("name", default_name))}
    if "planners" in data:
        kwargs["planners"] = _entries(data["planners"], "planner")
    if "worlds" in data:
        kwargs["worlds"] = _entries(data["worlds"], "world")
    if data.get("suite") is not None:
        if not isinstance(data["suite"], str) or not data["suite"].strip():
            raise ConfigError(f"suite must be a suite file or name, got {data['suite']!r}")
        if "worlds" in data and data["worlds"] != [_drop_unset_smoothers(asdict(Entry(DEFAULT_WORLD)))]:
            raise ConfigError("give either a suite or worlds, not both: a suite's problems are its worlds")
        kwargs["suite"] = data["suite"]
    for key, kind in (("trials", int), ("seed", int), ("jobs", int), ("max_iterations", int),
                      ("max_checks", int)):
        if key in data:
            kwargs[key] = _typed(data[key], kind, key)
    for key in ("time_limit", "grace", "validation_resolution", "reference_time_limit", "prepare_limit",
                "start_time_s"):
        if key in data:
            kwargs[key] = _typed(data[key], float, key)
    for key in ("time_limit", "max_iterations", "max_checks"):  # "none" in TOML, null in JSON
        if key in data and data[key] in (None, "none"):  # absent: the default, not "no limit"
            kwargs[key] = None
    for key in ("clock", "reference", "limits"):
        if key in data:
            if not isinstance(data[key], str):
                raise ConfigError(f"{key} must be a string, got {data[key]!r}")
            kwargs[key] = data[key]
    if "cost" in data:
        kwargs["cost"] = _component(data["cost"], "cost")
    for key in ("currents", "score_currents"):  # absent or null: not chosen
        if data.get(key) is not None:
            kwargs[key] = _component(data[key], key)
    if data.get("smoothers") is not None:
        kwargs["smoothers"] = _entries(data["smoothers"], "smoother")
    if data.get("memory_limit_mb") not in (None, "none"):
        kwargs["memory_limit_mb"] = _typed(data["memory_limit_mb"], float, "memory_limit_mb")
    for key in ("executor", "scheduler"):
        if data.get(key) is not None:
            if not isinstance(data[key], str):
                raise ConfigError(f"{key} must be a string, got {data[key]!r}")
            kwargs[key] = data[key]
    if "vehicle" in data:
        if not isinstance(data["vehicle"], dict):
            raise ConfigError("[vehicle] must be a table")
        kwargs["vehicle"] = vehicle_from(data["vehicle"], "[vehicle]")
    if data.get("metrics") is not None:
        metrics = data["metrics"]
        if isinstance(metrics, str):
            metrics = [metrics]
        if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
            raise ConfigError(f"metrics must be a list of metric ids, got {metrics!r}")
        kwargs["metrics"] = tuple(metrics)
    return Experiment(**kwargs)


def _component(raw: Any, kind: str) -> Entry:
    """`cost = "time"` or `[cost] id = "energy", params = {...}` (also `{id, params, label}`)."""
    if isinstance(raw, str):
        return Entry(raw)
    entries = _entries([raw], kind) if isinstance(raw, dict) else None
    if not entries:
        raise ConfigError(f"{kind} must be a name or a table with an id, got {raw!r}")
    return entries[0]


def _typed(value: Any, kind: type, key: str) -> Any:
    if key in ("time_limit", "max_iterations", "max_checks") and value in (None, "none"):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if kind is int and int(value) != value:
        raise ConfigError(f"{key} must be an integer, got {value!r}")
    return kind(value)


def _override_component(current: Entry | None, name: str | None, params: dict[str, Any] | None,
                        flag: str, param_flag: str, key: str) -> Entry | None:
    """`--X NAME` and `--X-param KEY=VALUE` on top of the file's entry: a new name replaces the
    entry (the file's parameters are kept when the name is the same), parameters are added."""
    entry = current
    if name is not None:
        entry = current if current is not None and name in (current.id, current.name) else Entry(name)
    if params:
        if entry is None:
            raise ConfigError(f"--{param_flag} needs --{flag} NAME (or [{key}] in the experiment file)")
        entry = replace(entry, params={**entry.params, **params})
    return entry


def _smoother_list(text: str, known: tuple[Entry, ...]) -> tuple[Entry, ...]:
    ids = [p.strip() for p in text.split(",") if p.strip()]
    if not ids:
        raise ConfigError("--smoothers needs at least one name, e.g. --smoothers none,turns")
    by_name = {e.name: e for e in known}
    return tuple(by_name.get(i, Entry(i)) for i in ids)


def _with_smoother_params(exp: Experiment, params: dict[str, Any]) -> Experiment:
    """`--smoother-param SMOOTHER.KEY=VALUE` on every selected smoother of that id or label."""
    lists = [exp.smoothers, *(p.smoothers for p in exp.planners if p.smoothers is not None)]
    names = {n for entries in lists for e in entries for n in (e.id, e.name)}
    for key in sorted(params):
        owner, dot, _ = key.partition(".")
        if not dot or owner not in names:
            raise ConfigError(f"--smoother-param {key!r} must be SMOOTHER.KEY=VALUE for a selected smoother")

    def own(entries: tuple[Entry, ...]) -> tuple[Entry, ...]:
        return tuple(replace(e, params={**e.params, **{k.partition(".")[2]: v for k, v in params.items()
                                                        if k.partition(".")[0] in (e.id, e.name)}})
                     for e in entries)

    planners = tuple(p if p.smoothers is None else replace(p, smoothers=own(p.smoothers)) for p in exp.planners)
    return replace(exp, smoothers=own(exp.smoothers), planners=planners)


def with_overrides(
    exp: Experiment,
    *,
    planners: str | None = None,
    world: str | None = None,
    world_params: dict[str, Any] | None = None,
    planner_params: dict[str, Any] | None = None,
    vehicle: dict[str, Any] | None = None,
    cost: str | None = None,
    cost_params: dict[str, Any] | None = None,
    currents: str | None = None,
    current_params: dict[str, Any] | None = None,
    score_currents: str | None = None,
    score_current_params: dict[str, Any] | None = None,
    smoothers: str | None = None,
    smoother_params: dict[str, Any] | None = None,
    suite: str | None = None,
    **scalars: Any,
) -> Experiment:
    """Apply command-line flags on top of a file's experiment (flags win)."""
    changes: dict[str, Any] = {k: v for k, v in scalars.items() if v is not None}
    changes["cost"] = _override_component(exp.cost, cost, cost_params, "cost", "cost-param", "cost")
    changes["currents"] = _override_component(exp.currents, currents, current_params, "currents",
                                              "current-param", "currents")
    changes["score_currents"] = _override_component(exp.score_currents, score_currents, score_current_params,
                                                    "score-currents", "score-current-param", "score_currents")
    if smoothers is not None:
        changes["smoothers"] = _smoother_list(smoothers, exp.smoothers)
    if suite is not None:
        if world is not None or world_params:
            raise ConfigError("--suite replaces the worlds: drop --world / --world-param")
        changes["suite"] = suite
        changes["worlds"] = (Entry(DEFAULT_WORLD),)
    if vehicle:
        changes["vehicle"] = vehicle_from(vehicle, "--vehicle", exp.vehicle)
    if planners is not None:
        ids = [p.strip() for p in planners.split(",") if p.strip()]
        if not ids:
            raise ConfigError("--planners needs at least one name, e.g. --planners aco,aco_pso")
        known = {e.id: e for e in exp.planners}
        changes["planners"] = tuple(known.get(i, Entry(i)) for i in ids)
    if world is not None:
        changes["worlds"] = (Entry(world),)
    exp = replace(exp, **changes)
    if world_params:
        exp = replace(exp, worlds=tuple(replace(w, params={**w.params, **world_params}) for w in exp.worlds))
    if planner_params:
        names = {e.id for e in exp.planners} | {e.name for e in exp.planners}
        for key in sorted(planner_params):
            owner, dot, _ = key.partition(".")
            if not dot or owner not in names:
                raise ConfigError(f"--planner-param {key!r} must be PLANNER.KEY=VALUE for a selected planner")

        def own(entry: Entry) -> dict[str, Any]:
            return {k.partition(".")[2]: v for k, v in planner_params.items() if k.partition(".")[0] in (entry.id, entry.name)}

        exp = replace(exp, planners=tuple(replace(e, params={**e.params, **own(e)}) for e in exp.planners))
    if smoother_params:
        exp = _with_smoother_params(exp, smoother_params)
    return exp
