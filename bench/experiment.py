"""Experiment configuration: a TOML file and/or command-line flags, resolved to one object."""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from bench.errors import ConfigError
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
MAX_TRIALS = 100_000
MAX_NAME_LENGTH = 100  # the run folder is named after it


@dataclass(frozen=True)
class Entry:
    """A planner or world with its parameters; `label` tells apart two configs of one id."""

    id: str
    params: dict[str, Any] = field(default_factory=dict)
    label: str = ""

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
    trials: int = DEFAULT_TRIALS
    seed: int = 0
    time_limit: float | None = DEFAULT_TIME_LIMIT
    max_iterations: int | None = None
    vehicle: Vehicle = field(default_factory=Vehicle)
    jobs: int = 0  # 0: one per core
    grace: float = DEFAULT_GRACE
    validation_resolution: float = 50.0  # metres between FCL checks of every returned path
    metrics: tuple[str, ...] | None = None  # None: every registered metric; "length" always
    executor: str = "local"  # "local" (forked workers) or "dask"
    scheduler: str | None = None  # Dask scheduler address; None starts a LocalCluster
    memory_limit_mb: float | None = None  # address-space limit per worker (RLIMIT_AS); None: off

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["jobs"] = self.effective_jobs
        return out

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
        if self.time_limit is not None and not self.time_limit > 0:
            problems.append(f"time limit must be > 0 seconds, got {self.time_limit}")
        if self.max_iterations is not None and self.max_iterations < 1:
            problems.append(f"max iterations must be >= 1, got {self.max_iterations}")
        if self.time_limit is None and self.max_iterations is None:
            problems.append("give a time limit or an iteration budget (or both)")
        if self.seed < 0:
            problems.append(f"seed must be >= 0, got {self.seed}")
        if not (self.grace >= 0 and math.isfinite(self.grace)):
            problems.append(f"grace must be a finite number of seconds >= 0, got {self.grace}")
        if not (self.validation_resolution > 0 and math.isfinite(self.validation_resolution)):
            problems.append(f"validation_resolution must be > 0 metres, got {self.validation_resolution}")
        if self.jobs < 0:
            problems.append(f"jobs must be >= 0 (0: one per core), got {self.jobs}")
        if len(self.name) > MAX_NAME_LENGTH or not self.name.strip():
            problems.append(f"name must be 1 to {MAX_NAME_LENGTH} characters, got {len(self.name)}")
        problems += _vehicle_problems(self.vehicle)
        problems += self._execution_problems()
        for kind, entries in (("planner", self.planners), ("world", self.worlds)):
            names = [e.name for e in entries]
            dupes = sorted({n for n in names if names.count(n) > 1})
            if dupes:
                problems.append(f"{kind} {dupes[0]!r} appears twice: give each config a distinct label")
        if problems:
            raise ConfigError("; ".join(problems))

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
    checks = (
        ("safety_radius", 0.0, math.inf, "metres"),
        ("max_pitch_deg", 0.0, 90.0, "degrees"),
        ("max_yaw_deg", 0.0, 90.0, "degrees"),
        ("speed", 0.0, math.inf, "m/s"),
    )
    problems = []
    for name, low, high, unit in checks:
        value = getattr(vehicle, name)
        if not (low < value <= high and math.isfinite(value)):
            bound = f"in (0, {high:g}]" if math.isfinite(high) else "> 0"
            problems.append(f"[vehicle] {name} must be {bound} {unit}, got {value}")
    return problems


def parse_value(text: str) -> Any:
    """A command-line value: TOML literal if it is one (numbers, booleans, arrays), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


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
    for item in raw:
        if isinstance(item, str):
            out.append(Entry(item))
        elif isinstance(item, dict):
            unknown = set(item) - {"id", "params", "label"}
            if "id" not in item or not isinstance(item["id"], str):
                raise ConfigError(f"every [[{kind}s]] table needs an id = \"name\"")
            if unknown:
                raise ConfigError(f"[[{kind}s]] {item['id']}: unknown key {sorted(unknown)[0]!r}")
            params = item.get("params", {})
            if not isinstance(params, dict):
                raise ConfigError(f"[[{kind}s]] {item['id']}: params must be a table")
            out.append(Entry(item["id"], dict(params), str(item.get("label", ""))))
        else:
            raise ConfigError(f"{kind}s entries must be names or tables, got {item!r}")
    return tuple(out)


_TOP_KEYS = {
    "name", "planners", "worlds", "trials", "seed", "time_limit", "max_iterations", "vehicle",
    "jobs", "grace", "validation_resolution", "metrics", "executor", "scheduler", "memory_limit_mb",
}


def load_experiment(path: str | os.PathLike) -> Experiment:
    file = Path(path)
    try:
        data = tomllib.loads(file.read_text())
    except FileNotFoundError:
        raise ConfigError(f"experiment file not found: {file}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{file}: not valid TOML: {exc}") from None
    return experiment_from_dict(data, default_name=file.stem)


def experiment_from_dict(data: dict[str, Any], default_name: str = "run") -> Experiment:
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"unknown experiment key {sorted(unknown)[0]!r}; known: {', '.join(sorted(_TOP_KEYS))}")
    kwargs: dict[str, Any] = {"name": str(data.get("name", default_name))}
    if "planners" in data:
        kwargs["planners"] = _entries(data["planners"], "planner")
    if "worlds" in data:
        kwargs["worlds"] = _entries(data["worlds"], "world")
    for key, kind in (("trials", int), ("seed", int), ("jobs", int), ("max_iterations", int)):
        if key in data:
            kwargs[key] = _typed(data[key], kind, key)
    for key in ("time_limit", "grace", "validation_resolution"):
        if key in data:
            kwargs[key] = _typed(data[key], float, key)
    for key in ("time_limit", "max_iterations"):  # "none" in TOML, null in a saved config.json
        if key in data and data[key] in (None, "none"):  # absent: the default, not "no limit"
            kwargs[key] = None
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
        known = Vehicle.__dataclass_fields__
        unknown_v = sorted(set(data["vehicle"]) - set(known))
        if unknown_v:
            raise ConfigError(f"[vehicle]: unknown key {unknown_v[0]!r}; known: {', '.join(known)}")
        kwargs["vehicle"] = Vehicle(
            **{k: _typed(v, float, f"[vehicle] {k}") for k, v in data["vehicle"].items()}
        )
    if data.get("metrics") is not None:
        metrics = data["metrics"]
        if isinstance(metrics, str):
            metrics = [metrics]
        if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
            raise ConfigError(f"metrics must be a list of metric ids, got {metrics!r}")
        kwargs["metrics"] = tuple(metrics)
    return Experiment(**kwargs)


def _typed(value: Any, kind: type, key: str) -> Any:
    if key in ("time_limit", "max_iterations") and value in (None, "none"):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if kind is int and int(value) != value:
        raise ConfigError(f"{key} must be an integer, got {value!r}")
    return kind(value)


def with_overrides(
    exp: Experiment,
    *,
    planners: str | None = None,
    world: str | None = None,
    world_params: dict[str, Any] | None = None,
    planner_params: dict[str, Any] | None = None,
    **scalars: Any,
) -> Experiment:
    """Apply command-line flags on top of a file's experiment (flags win)."""
    changes: dict[str, Any] = {k: v for k, v in scalars.items() if v is not None}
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
    return exp
