"""OMPL benchmark logs and Planner Arena databases from a results folder.

The log grammar is the one `ompl_benchmark_statistics` parses (`ompl/_benchmark_statistics.py`):
one log per experiment, so one log per world. `solved` is seabench's `success` (exact and
collision-free), so Planner Arena's success rates equal the report's. A planner's name is its
label on one line (control characters escaped), an experiment's name one token (whitespace runs
become `_`); two labels that would share a name (`a b` and `a_b`, or an old folder's `a b` and
`a<NBSP>b`) get their hash appended (`bench.labels.distinct_names`), since Planner Arena merges
the runs of one name.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import shutil
import tempfile
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bench.errors import UsageError
from bench.labels import FileNames, distinct_names, label_stem
from bench.report.data import Results, Source, load_results
from bench.report.stats import shows_currents, shows_scores
from bench.status import PlanStatus
from bench.storage import atomic_write, check_output, output_file, output_folder, write_text_atomic
from bench.text import clean_line

STATUSES = [s.value for s in PlanStatus]
FORMATS = ("ompl-log", "ompl-db")

# (OMPL property name, SQL type, trials column or a function of the row); written sorted by name.
RUN_PROPERTIES: list[tuple[str, str, Any]] = [
    ("approximate solution", "BOOLEAN", lambda r: r["status"] == "approximate"),
    ("correct solution", "BOOLEAN", "collision_free"),
    ("cpu time", "REAL", "cpu_time_s"),
    ("gap to optimum", "REAL", "gap_to_optimum"),
    ("iterations", "INTEGER", "iterations"),
    ("max pitch", "REAL", "max_pitch_deg"),
    ("max yaw change", "REAL", "max_yaw_change_deg"),
    ("pitch within limit", "BOOLEAN", "pitch_within_limit"),
    ("prepare time", "REAL", "prepare_time_s"),
    ("seed", "INTEGER", "seed"),
    ("solution clearance", "REAL", "min_clearance_m"),
    ("solution length", "REAL", "length_m"),
    ("solution segments", "INTEGER", lambda r: r["n_waypoints"] - 1 if r["n_waypoints"] else None),
    ("solved", "BOOLEAN", "success"),
    ("status", "ENUM", lambda r: STATUSES.index(str(r["status"]))),
    ("straight line ratio", "REAL", "straight_line_ratio"),
    ("time", "REAL", "planning_time_s"),
    ("total turn", "REAL", "total_turn_deg"),
    ("trial", "INTEGER", "trial"),
    ("yaw within limit", "BOOLEAN", "yaw_within_limit"),
]
# in currents or under a time or energy cost (`stats.shows_currents`): the planned path's cost,
# travel time and energy; with --score-currents (`stats.shows_scores`) the same path in the
# second field. Per trial, as in runs.parquet; the report's means are over successful trials
# (and, scored, those that still reach the goal there).
OCEAN_PROPERTIES: list[tuple[str, str, Any]] = [
    ("cost", "REAL", "cost"), ("energy", "REAL", "energy_j"), ("travel time", "REAL", "travel_time_s")]
SCORE_PROPERTIES: list[tuple[str, str, Any]] = [
    ("score energy", "REAL", "score_energy_j"), ("score reached", "BOOLEAN", "score_reached"),
    ("score travel time", "REAL", "score_travel_time_s")]
PROGRESS_PROPERTIES = [("best cost", "REAL", "best_cost"), ("iterations", "INTEGER", "iteration"),
                       ("time", "REAL", "time_s")]


INT64_MAX = 2**63 - 1


def run_properties(trials: pd.DataFrame) -> list[tuple[str, str, Any]]:
    """The run properties, sorted by name; seeds beyond SQLite's int64 are stored as text, not
    rounded to REAL."""
    properties = list(RUN_PROPERTIES)
    properties += OCEAN_PROPERTIES if shows_currents(trials) else []
    properties += SCORE_PROPERTIES if shows_scores(trials) else []
    properties.sort(key=lambda p: p[0])
    seeds = pd.to_numeric(trials["seed"], errors="coerce")
    if seeds.notna().all() and all(int(v) <= INT64_MAX for v in trials["seed"]):
        return properties
    return [(n, "VARCHAR(24)" if n == "seed" else t, s) for n, t, s in properties]


def _value(value: Any, sql_type: str) -> str:
    """A log token: missing or non-finite values become `nan`, which the parser stores as NULL."""
    if sql_type.startswith("VARCHAR"):
        return re.sub(r"[;\s]+", "_", str(value)) or "nan"
    if value is None or (isinstance(value, float | np.floating) and not math.isfinite(value)):
        return "nan"
    if sql_type == "BOOLEAN":
        return str(int(bool(value)))
    if sql_type in ("INTEGER", "ENUM"):
        return str(int(value))
    return repr(float(value))


def _run_line(row: pd.Series, properties: list[tuple[str, str, Any]]) -> str:
    cells = []
    for _, sql_type, source in properties:
        raw = source(row) if callable(source) else row.get(source)
        if isinstance(raw, float) and math.isnan(raw) and sql_type == "BOOLEAN":
            raw = None
        cells.append(_value(raw, sql_type))
    return "".join(f"{c}; " for c in cells)


def _progress_line(samples: pd.DataFrame) -> str:
    """`value,value,value,;` per sample; one sample per time (the database's key is (run, time))."""
    s = samples.sort_values("time_s", kind="stable").drop_duplicates("time_s", keep="last")
    s = s[np.isfinite(s["time_s"].to_numpy(float))]
    out = []
    for row in s.itertuples(index=False):
        vals = [_value(getattr(row, col), sql) for _, sql, col in PROGRESS_PROPERTIES]
        out.append("".join(f"{v}," for v in vals) + ";")
    return "".join(out)


def _token(text: str) -> str:
    """The parser keeps only the last space-separated token of some header lines."""
    return re.sub(r"\s+", "_", clean_line(str(text)).strip()) or "unknown"


def _planner_name(label: str) -> str:
    """The parser reads a planner's name as its whole line: the label, on one line."""
    return clean_line(label) or "unknown"


def _find(d: dict[str, Any], *keys: str) -> Any:
    """First value found under any of `keys`, at the top level or one level down."""
    for key in keys:
        if key in d:
            return d[key]
    for value in d.values():
        if isinstance(value, dict):
            hit = next((value[k] for k in keys if k in value), None)
            if hit is not None:
                return hit
    return None


def _number(value: Any, default: float) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


def _total_seconds(manifest: dict[str, Any], trials: pd.DataFrame) -> float:
    start, end = _find(manifest, "start_time", "start"), _find(manifest, "end_time", "end")
    try:
        return (datetime.fromisoformat(str(end)) - datetime.fromisoformat(str(start))).total_seconds()
    except ValueError:
        return float(trials["planning_time_s"].sum(skipna=True))


def _header(world: str, trials: pd.DataFrame, source: Source, setup: str, experiment: str) -> list[str]:
    manifest, config = source.manifest, source.config
    version = _find(manifest, "seabench", "seabench_version", "version") or "0.0.0"
    if isinstance(version, dict):
        version = version.get("seabench", "0.0.0")
    limit = _number(_find(config, "time_limit", "time_limit_s"), float("nan"))
    memory = _number(_find(config, "memory_limit", "memory_limit_mb"), 0.0)
    seed = _find(manifest, "root_seed", "seed")
    seed = _find(config, "seed") if seed is None else seed
    date = _find(manifest, "start_time", "start") or ""
    first = trials.iloc[0]
    props = {"world_id": first.get("world_id", world), "world_params": first.get("world_params", "{}"),
             "results_folder": source.path.name}
    for name, column in (("currents", "current_field"), ("score_currents", "score_field")):
        fields = [f for f in dict.fromkeys(trials.get(column, pd.Series(dtype=str)).fillna("").astype(str)) if f]
        if fields:  # " = " separates name and value in the log
            props[name] = " / ".join(fields).replace(" = ", "=")
    lines = [f"seabench version {_token(version)}", f"Experiment {experiment}",
             f"{len(props)} experiment properties"]
    lines += [f"{k} TEXT = {clean_line(str(v))}" for k, v in props.items()]
    lines += [f"Running on {_token(_find(manifest, 'host', 'hostname') or 'unknown')}",
              f"Starting at {date}", "<<<|", setup.rstrip("\n"), "|>>>",
              "<<<|", str(_find(manifest, "cpu", "cpuinfo") or "unknown"), "|>>>",
              f"{int(_number(seed, 0))} is the random seed", f"{limit!r} seconds per run",
              f"{memory!r} MB per run",
              f"{int(trials.groupby('planner').size().max())} runs per planner",
              f"{_total_seconds(manifest, trials)!r} seconds spent to collect the data",
              "1 enum types", "status|" + "|".join(STATUSES)]
    return lines


def _planner_block(name: str, runs: pd.DataFrame, progress: pd.DataFrame,
                   properties: list[tuple[str, str, Any]]) -> list[str]:
    params = json.loads(runs["planner_params"].iloc[0] or "{}") if "planner_params" in runs else {}
    settings = [f"{k} = {json.dumps(v)}" for k, v in sorted(params.items())]
    lines = [name, f"{len(settings)} common properties", *settings,
             f"{len(properties)} properties for each run"]
    lines += [f"{name} {sql}" for name, sql, _ in properties]
    lines.append(f"{len(runs)} runs")
    lines += [_run_line(row, properties) for _, row in runs.iterrows()]
    mine = progress[progress["run_key"].isin(runs["run_key"])]
    if mine.empty:
        return [*lines, "."]
    lines.append(f"{len(PROGRESS_PROPERTIES)} progress properties for each run")
    lines += [f"{name} {sql}" for name, sql, _ in PROGRESS_PROPERTIES]
    lines.append(f"{len(runs)} runs")
    by_key = dict(tuple(mine.groupby("run_key")))
    lines += [_progress_line(by_key[k]) if k in by_key else "" for k in runs["run_key"]]
    return [*lines, "."]


def ompl_logs(results: Results) -> dict[str, str]:
    """One OMPL benchmark log (text) per world label."""
    logs = {}
    # distinct labels stay distinct names: Planner Arena groups runs by planner name
    experiments = distinct_names(map(str, results.world_labels), _token)
    planner_names = distinct_names(map(str, results.trials["planner"]), _planner_name)
    for world in results.world_labels:
        trials = results.trials[results.trials["world"] == world].sort_values(["planner", "trial"])
        source = next(s for s in results.sources if s.path.name in set(trials["source"])) \
            if len(results.sources) > 1 else results.sources[0]
        setup = json.dumps(source.config, indent=2, sort_keys=True) if source.config else world
        lines = _header(world, trials, source, setup, experiments[str(world)])
        planners = list(dict.fromkeys(trials["planner"]))
        lines.append(f"{len(planners)} planners")
        properties = run_properties(trials)
        for planner in planners:
            lines += _planner_block(planner_names[str(planner)], trials[trials["planner"] == planner],
                                    results.progress, properties)
        logs[world] = "\n".join(lines) + "\n"
    return logs


def _write_db(logs: dict[str, str], out: Path) -> None:
    """The Planner Arena database, made in a temporary folder (the parser appends to an existing
    database) and then written over `out` atomically: an old database stays whole until then."""
    from ompl._benchmark_statistics import computeViews, readBenchmarkLog

    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for i, (world, text) in enumerate(logs.items()):
            path = Path(tmp) / f"{i:03d}_{label_stem(world)}.log"
            path.write_text(text)
            files.append(str(path))
        db = Path(tmp) / "benchmark.db"
        with contextlib.redirect_stdout(io.StringIO()):  # the parser prints progress lines
            readBenchmarkLog(str(db), files, False)
            computeViews(str(db), False)
        with open(db, "rb") as source, atomic_write(out) as target:
            shutil.copyfileobj(source, target)


def export_ompl(results_dir: Path, fmt: str, out: Path) -> Path:
    """fmt 'ompl-log' writes OMPL's benchmark log; 'ompl-db' writes the Planner Arena SQLite db.

    A log holds one experiment, so results with several worlds give a folder `out` of
    `<world>.log` files (pass them all to `ompl_benchmark_statistics`). Every file is written
    atomically (`storage.atomic_write`), and never over a results folder's own files
    (`storage.check_output`).
    """
    if fmt not in FORMATS:
        raise UsageError(f"unknown export format {fmt!r}; use one of {', '.join(FORMATS)}")
    out = check_output(Path(out))
    logs = ompl_logs(load_results([Path(results_dir)]))
    if fmt == "ompl-db":
        _write_db(logs, output_file(out))
    elif len(logs) == 1:
        write_text_atomic(output_file(out), next(iter(logs.values())))
    else:
        output_folder(out)
        names = FileNames(logs)  # safe, unique file names: a label is never a path
        for world, text in logs.items():
            write_text_atomic(check_output(out / f"{names[world]}.log"), text, folder=out)
    return out
