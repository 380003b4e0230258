"""Load one or several results folders (docs/results-format.md) into one set of tidy tables."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from bench import storage
from bench.errors import UsageError
from bench.geo import GeoFrame

TRIAL_COLUMNS = ("run_key", "planner", "planner_id", "world", "trial", "seed", "status", "success")
PATH_COLUMNS = ("run_key", "index", "x", "y", "z")
PROGRESS_COLUMNS = ("run_key", "iteration", "time_s", "best_cost")
WORLD_ARRAYS = ("x", "y", "z", "bounds", "start", "goal")
ARROW_ARRAYS = ("arrow_x", "arrow_y", "arrow_u", "arrow_v", "arrow_depth_m", "arrow_time_s")
def geo_frame_from(values: np.ndarray) -> GeoFrame:
    """The frame saved with a world: lon0, lat0, x and y offsets, and its longitude convention
    (a folder saved before conventions has four values: -180..180)."""
    return GeoFrame(*(float(v) for v in np.asarray(values, dtype=float).reshape(-1)[:5]))


@dataclass
class Seabed:
    """A world's seabed and endpoints, as saved in `worlds/<world>.npz`, and its current arrows
    when the run had currents (the harness saves them there: the report needs no model file)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray  # (ny, nx)
    bounds: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    surface_z: float | None = None  # the sea surface (None: the top of the bounds)
    # gx, gy, u, v at the planning depth, that depth (m) and t (s)
    arrows: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float] | None = None
    arrows3d: np.ndarray | None = None  # (M, 6) x, y, z, u, v, w on a few depth layers
    geo: GeoFrame | None = None  # lon/lat of a world from geographic data (its graticule)

    @property
    def surface(self) -> float:
        return float(self.bounds[1, 2]) if self.surface_z is None else float(self.surface_z)


@dataclass
class Source:
    """One results folder that went into the report, with its provenance."""

    path: Path
    config: dict[str, Any]
    manifest: dict[str, Any]


@dataclass
class Results:
    """Trials, paths and progress of one or more runs, with labels made unique across runs."""

    trials: pd.DataFrame
    paths: pd.DataFrame
    progress: pd.DataFrame
    worlds: dict[str, Seabed]
    sources: list[Source]
    notes: list[str] = field(default_factory=list)

    @property
    def world_labels(self) -> list[str]:
        return list(dict.fromkeys(self.trials["world"]))

    def planners_on(self, world: str) -> list[str]:
        return list(dict.fromkeys(self.trials.loc[self.trials["world"] == world, "planner"]))


def read_config(results_dir: Path) -> dict[str, Any]:
    """A results folder's config.json ({} when there is none)."""
    return _read_json(Path(results_dir) / "config.json")


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"{path} is not valid JSON ({exc}); re-run `bench run`") from exc


def _check_columns(frame: pd.DataFrame, path: Path, required: tuple[str, ...]) -> pd.DataFrame:
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise UsageError(f"{path} lacks columns {', '.join(missing)}: not a seabench results file")
    return frame


def _read_seabed(path: Path) -> Seabed:
    try:
        with np.load(path) as npz:
            arrays: dict[str, Any] = {k: np.asarray(npz[k], dtype=float) for k in WORLD_ARRAYS}
            if "surface_z" in npz.files:
                arrays["surface_z"] = float(npz["surface_z"])
            if all(k in npz.files for k in ARROW_ARRAYS):
                gx, gy, u, v, depth_m, t = (np.asarray(npz[k], dtype=float) for k in ARROW_ARRAYS)
                arrays["arrows"] = (gx, gy, u, v, float(depth_m), float(t))
            if "arrows3d" in npz.files:
                arrays["arrows3d"] = np.asarray(npz["arrows3d"], dtype=float).reshape(-1, 6)
            if storage.GEO_FRAME in npz.files:
                arrays["geo"] = geo_frame_from(npz[storage.GEO_FRAME])
    except Exception as exc:
        raise UsageError(f"{path} cannot be read as a seabench world ({exc})") from exc
    return Seabed(**arrays)


def component_text(entry: dict[str, Any]) -> str:
    """A configured component as a reader names it: label, its id when the label differs, and
    its resolved parameters, e.g. `uniform (u=0.3, v=0, w=0)`."""
    name = str(entry.get("label") or entry.get("id") or "")
    ident = str(entry.get("id") or name)
    params = entry.get("params") or {}
    shown = [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
             for k, v in sorted(params.items()) if v is not None]
    inside = ", ".join(([ident] if ident != name else []) + shown)
    return f"{name} ({inside})" if inside else name


FIELD_TEXTS = {"current_field": "currents", "score_field": "score_currents"}  # new column: trials column


def with_field_texts(trials: pd.DataFrame, config: dict[str, Any]) -> pd.DataFrame:
    """`current_field` and `score_field`: the current field each trial planned in and the second
    field its path was scored in ([score_currents]), with their parameters from the run's
    resolved configuration (keyed by world label); the runs table's name where the configuration
    does not say; empty without one."""
    resolved = (config.get("resolved") or {}) if config else {}
    out = trials
    for column, source in FIELD_TEXTS.items():
        if source not in trials.columns:
            continue
        named = trials[source].fillna("").astype(str)
        entries = resolved.get(source) or {}
        texts = {w: component_text(e) for w, e in entries.items() if isinstance(e, dict)}
        full = trials["world"].astype(str).map(texts)
        out = out.assign(**{column: full.where(named != "", "").fillna(named)})
    return out


def load_one(results_dir: Path) -> Results:
    """Read one results folder; user mistakes become one-line `UsageError`s."""
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        raise UsageError(f"results folder {results_dir} does not exist")
    tables = storage.load_tables(results_dir)  # rebuilt from the journal if runs.parquet is bad
    trials = _check_columns(tables.trials, results_dir / "runs.parquet", TRIAL_COLUMNS)
    if trials.empty:
        raise UsageError(f"{results_dir} holds no trials: the run recorded nothing to report")
    paths = _check_columns(tables.paths, results_dir / "paths.parquet", PATH_COLUMNS)
    progress = _check_columns(tables.progress, results_dir / "progress.parquet", PROGRESS_COLUMNS)
    if "checks" not in progress.columns:  # runs from before progress recorded effort
        progress = progress.assign(checks=np.nan)
    worlds = {}
    for label in dict.fromkeys(trials["world"]):
        npz = storage.world_file(results_dir, str(label))
        if npz is not None:
            worlds[label] = _read_seabed(npz)
    source = Source(results_dir, read_config(results_dir),
                    _read_json(results_dir / "manifest.json"))
    trials = with_field_texts(trials.copy(), source.config)
    trials["source"] = results_dir.name
    return Results(trials, paths, progress, worlds, [source])


def _relabel(trials: pd.DataFrame, label: str, ident: str, params: str) -> dict[tuple, str]:
    """Map (source, old label) to a label unique per (id, params) across all sources."""
    if params not in trials.columns:
        trials[params] = "{}"
    configs = trials[["source", label, ident, params]].drop_duplicates()
    by_config = configs.groupby([ident, params], sort=False)[label].agg(lambda s: list(dict.fromkeys(s)))
    per_id = by_config.groupby(level=0).size()
    used: dict[str, tuple] = {}
    mapping: dict[tuple, str] = {}
    counters: dict[str, int] = {}
    for key, labels in by_config.items():
        cid, cparams = cast("tuple[str, str]", key)  # grouped by (id, params)
        preferred = cid if per_id[cid] == 1 else labels[0]
        new = preferred
        while new in used and used[new] != (cid, cparams):
            counters[cid] = counters.get(cid, 1) + 1
            new = f"{cid}-{counters[cid]}"
        used[new] = (cid, cparams)
        rows = configs[(configs[ident] == cid) & (configs[params] == cparams)]
        for src, old in zip(rows["source"], rows[label], strict=True):
            mapping[(src, old)] = new
    return mapping


def combine(parts: list[Results]) -> Results:
    """Merge runs; a trial repeated in several folders (same run_key) is kept once."""
    if len(parts) == 1:
        return parts[0]
    names = [p.sources[0].path.name for p in parts]
    for i, part in enumerate(parts):  # folder names can repeat across parents
        if names.count(names[i]) > 1:
            part.trials["source"] = f"{names[i]}#{i}"
    trials = pd.concat([p.trials for p in parts], ignore_index=True)
    if "world_id" not in trials.columns:
        trials["world_id"] = trials["world"]
    notes: list[str] = []
    key = trials["source"].astype(str)
    for label, ident, params in (("planner", "planner_id", "planner_params"),
                                 ("world", "world_id", "world_params")):
        mapping = _relabel(trials, label, ident, params)
        new = [mapping[(s, o)] for s, o in zip(key, trials[label], strict=True)]
        renamed = {(s, o): n for (s, o), n in mapping.items() if o != n}
        for (s, o), n in renamed.items():
            notes.append(f"{label} {o!r} of {s} is shown as {n!r} (another run used that label)")
        trials[label] = new
    dupes = trials.duplicated("run_key", keep="first")
    if dupes.any():
        notes.append(f"{int(dupes.sum())} trial(s) appear in more than one folder; kept once")
        trials = trials[~dupes].reset_index(drop=True)
    worlds: dict[str, Seabed] = {}
    for part in parts:
        src = part.trials["source"].iloc[0]
        for old, seabed in part.worlds.items():
            worlds.setdefault(_lookup(trials, src, old), seabed)
    keys = set(trials["run_key"])
    paths = pd.concat([p.paths for p in parts], ignore_index=True)
    progress = pd.concat([p.progress for p in parts], ignore_index=True)
    paths = paths[paths["run_key"].isin(keys)].drop_duplicates(["run_key", "index"])
    progress = progress[progress["run_key"].isin(keys)].drop_duplicates()
    sources = [s for p in parts for s in p.sources]
    return Results(trials, paths, progress, worlds, sources, notes)


def _lookup(trials: pd.DataFrame, source: str, old_world: str) -> str:
    """The new label of a world that a folder called `old_world` (before relabelling)."""
    rows = trials[trials["source"] == source]
    hits = rows.loc[rows["_world_orig"] == old_world, "world"] if "_world_orig" in rows else None
    return old_world if hits is None or hits.empty else str(hits.iloc[0])


def load_results(results_dirs: list[Path]) -> Results:
    """Read and merge results folders, then number trials per planner and world from 1."""
    if not results_dirs:
        raise UsageError("no results folder given: pass at least one RESULTS_DIR")
    parts = [load_one(Path(d)) for d in results_dirs]
    for part in parts:
        part.trials["_world_orig"] = part.trials["world"]
    results = combine(parts)
    results.trials = _normalise(results.trials)
    return results


def _normalise(trials: pd.DataFrame) -> pd.DataFrame:
    """Types the report relies on, and a per-(world, planner) trial number across folders."""
    trials = trials.copy()
    trials["success"] = trials["success"].fillna(False).astype(bool)
    for col in ("length_m", "length_km", "planning_time_s", "cpu_time_s", "gap_to_optimum",
                "iterations", "prepare_time_s"):
        if col not in trials.columns:
            trials[col] = np.nan
        trials[col] = pd.to_numeric(trials[col], errors="coerce")
    missing_km = trials["length_km"].isna() & trials["length_m"].notna()
    trials.loc[missing_km, "length_km"] = trials.loc[missing_km, "length_m"] / 1000.0
    trials["source_trial"] = trials["trial"].astype(int)
    order = {s: i for i, s in enumerate(dict.fromkeys(trials["source"]))}
    trials["_src"] = trials["source"].map(order)
    trials = trials.sort_values(["world", "planner", "_src", "source_trial"], kind="stable")
    trials["trial"] = trials.groupby(["world", "planner"]).cumcount() + 1
    return trials.drop(columns=["_src"]).reset_index(drop=True)
