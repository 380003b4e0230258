"""Export a suite run in IOHprofiler's data format, so IOHanalyzer (and iohinspector) read it.

The format is the one IOHexperimenter's `Analyzer` logger writes since version 0.3 (reproduced
from ioh 0.4.2's output): per algorithm a folder holding, per function, a JSON meta-data file
`IOHprofiler_f<ID>_<NAME>.json` and a raw-data file `data_f<ID>_<NAME>/IOHprofiler_f<ID>_DIM<D>.dat`
with one block per run: a header line `evaluations raw_y`, then `<evaluations> <y>` lines. The
mapping (docs/reports.md, "IOHprofiler export"):

- algorithm = planner (its parameters as `info`); function = suite problem (`function_id` its
  1-based position in the suite, `function_name` its id); dimension = 3 (the vehicle's state
  space, the same for every problem, so IOHanalyzer can aggregate over problems); instance = 1
  (a problem has one instance; trials are runs, told apart by the seed in the run's order);
- evaluations = the trial's collision checks (points + segments, counted by the checker), or
  another counter; IOH counts from 1, so a run that made no check shows 1;
- y = the gap to the lattice optimum (cost / optimum - 1, minimised; 0 is the optimum, an
  off-lattice planner can go below 0) or the cost itself. A run without a solution has
  y = `NO_SOLUTION` (worse than any gap or cost), so it is kept and never reaches a target.

Each block starts at evaluation 1 with `NO_SOLUTION` (no path yet: IOH readers find runs by
evaluation 1), holds the improvements from an optional trajectory, and ends with the run's last
evaluation and its final value, as the format requires for correct ERTs.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from bench.errors import UsageError
from bench.labels import label_stem
from bench.report.crossproblem import prepare
from bench.storage import check_output, output_folder, write_error

IOH_VERSION = "0.4.2"  # the IOHexperimenter output this layout reproduces
DIMENSION = 3
INSTANCE = 1
NO_SOLUTION = 1.0e9
COUNTERS = ("checks", "point_checks", "segment_checks", "cost_evals", "iterations")
VALUES = ("gap", "cost")
HEADER = "evaluations raw_y"


def _y(value: float) -> str:
    return f"{value:.10f}"  # as ioh writes raw_y


def _run_values(t: pd.DataFrame, counter: str, value: str) -> tuple[np.ndarray, np.ndarray]:
    """Final evaluations (>= 1) and final y of each trial; y = NO_SOLUTION for failures."""
    if counter == "checks":
        evals = t["checks"]
    elif counter in t.columns:
        evals = pd.to_numeric(t[counter], errors="coerce").fillna(0)
    else:
        raise UsageError(f"the trials have no {counter!r} column to count evaluations with")
    evals = np.maximum(np.round(evals.to_numpy(float)), 1).astype(np.int64)
    column = "gap_to_optimum" if value == "gap" else "cost"
    y = t[column].to_numpy(float)
    ok = t["success"].to_numpy(bool)
    missing = ok & ~np.isfinite(y)
    if missing.any():
        problem = t.loc[missing, "problem"].iloc[0]
        raise UsageError(f"problem {problem!r}: a successful trial has no {column}; "
                         + ("export with value='cost'" if value == "gap" else "the run is incomplete"))
    return evals, np.where(ok, y, NO_SOLUTION)


def _block(final_evals: int, final_y: float, improvements: list[tuple[int, float]]) -> list[str]:
    """One run: evaluation 1 without a solution, strictly better values in between, the end."""
    lines = [HEADER, f"1 {_y(NO_SOLUTION)}"]
    best = NO_SOLUTION
    last = 1
    for ev, y in sorted(improvements):
        if last < ev < final_evals and y < best:
            lines.append(f"{ev} {_y(y)}")
            best, last = y, ev
    if final_evals > 1:
        lines.append(f"{final_evals} {_y(min(final_y, best))}")
    elif final_y < best:
        lines[-1] = f"1 {_y(final_y)}"
    return lines


def export_ioh(
    trials: pd.DataFrame,
    out_dir: str | Path,
    *,
    suite: str = "seabench",
    problems: list[str] | None = None,
    counter: str = "checks",
    value: str = "gap",
    trajectories: pd.DataFrame | None = None,
    archive: bool = False,
) -> Path:
    """Write one IOHprofiler folder per planner under `out_dir` (replaced if it exists); with
    `archive`, also `out_dir.zip` for IOHanalyzer's upload. Returns `out_dir` (or the zip).

    `problems` fixes the function ids (the suite's order; default: order of appearance).
    `trajectories` (columns problem, planner, trial, evaluations, y in the export's units) adds
    the improvements made during a run.
    """
    if counter not in COUNTERS:
        raise UsageError(f"unknown evaluation counter {counter!r}; use one of {', '.join(COUNTERS)}")
    if value not in VALUES:
        raise UsageError(f"unknown value {value!r}; use one of {', '.join(VALUES)}")
    t = prepare(trials).sort_values(["planner", "problem", "trial"], kind="stable")
    order = problems or list(dict.fromkeys(prepare(trials)["problem"]))
    unknown = sorted(set(t["problem"]) - set(order))
    if unknown:
        raise UsageError(f"problem {unknown[0]!r} is not in the given problem list")
    function_id = {p: i for i, p in enumerate(order, start=1)}
    evals, ys = _run_values(t, counter, value)
    t = t.assign(ioh_evals=evals, ioh_y=ys)
    steps: dict[tuple, list[tuple[int, float]]] = {}
    if trajectories is not None and not trajectories.empty:
        for (p, pl, tr), g in trajectories.groupby(["problem", "planner", "trial"]):
            steps[(p, pl, tr)] = list(zip(g["evaluations"].astype(int), g["y"].astype(float), strict=True))
    out = check_output(Path(out_dir))
    earlier = out.exists() or out.is_symlink()
    if earlier and (out.is_symlink() or not out.is_dir() or not _is_earlier_export(out)):
        raise UsageError(f"{out} exists and is not an earlier IOHprofiler export: choose a new "
                         "or empty folder (nothing was changed)")
    if archive:
        check_output(out.with_name(out.name + ".zip"))
    output_folder(out.parent)
    try:  # written aside, then renamed into place: a kill leaves the old export or the new one
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
        try:
            os.chmod(staging, 0o755)
            _write_folders(t, staging, function_id, steps, suite)
            zipped = _archive(staging, out) if archive else None
            _replace_folder(staging, out)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    except OSError as exc:
        raise write_error(out, exc) from exc
    return zipped if zipped is not None else out


def _write_folders(t: pd.DataFrame, out: Path, function_id: dict[str, int],
                   steps: dict[tuple, list[tuple[int, float]]], suite: str) -> None:
    """Per planner a folder of meta-data files and raw-data folders, under the fresh `out`."""
    for planner, gp in t.groupby("planner", sort=False):
        folder = out / label_stem(str(planner))  # safe: a label may be '..'
        info = str(gp["planner_params"].iloc[0]) if "planner_params" in gp.columns else ""
        for problem, g in gp.groupby("problem", sort=False):
            fid, name = function_id[str(problem)], label_stem(str(problem))
            dat_rel = f"data_f{fid}_{name}/IOHprofiler_f{fid}_DIM{DIMENSION}.dat"
            lines: list[str] = []
            runs = []
            columns = (g["ioh_evals"].tolist(), g["ioh_y"].tolist(), g["trial"].tolist())
            for evals, y, trial in zip(*columns, strict=True):
                block = _block(int(evals), float(y), steps.get((problem, planner, trial), []))
                lines += block
                best_ev, best_y = _best(block)
                runs.append({"instance": INSTANCE, "evals": int(evals),
                             "best": {"evals": best_ev, "y": best_y, "x": []}})
            (folder / dat_rel).parent.mkdir(parents=True, exist_ok=True)
            (folder / dat_rel).write_text("\n".join(lines) + "\n")
            meta = {
                "version": IOH_VERSION, "suite": suite, "function_id": fid,
                "function_name": str(problem), "maximization": False,
                "algorithm": {"name": str(planner), "info": info},
                "attributes": HEADER.split(),
                "scenarios": [{"dimension": DIMENSION, "path": dat_rel, "runs": runs}],
            }
            (folder / f"IOHprofiler_f{fid}_{name}.json").write_text(json.dumps(meta, indent=1) + "\n")


def _archive(staging: Path, out: Path) -> Path:
    """`out.zip` of the export (the folder's content, as IOHanalyzer's upload wants), atomically."""
    made = Path(shutil.make_archive(str(staging), "zip", root_dir=staging))
    zipped = out.with_name(out.name + ".zip")
    os.replace(made, zipped)
    return zipped


def _replace_folder(staging: Path, out: Path) -> None:
    """Put the finished export at `out`; an earlier export there is moved aside first and then
    deleted, never overwritten file by file (a kill leaves the old or the new one whole)."""
    if not out.exists():
        os.rename(staging, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
    os.rename(out, old / out.name)
    os.rename(staging, out)
    shutil.rmtree(old, ignore_errors=True)


def _is_earlier_export(folder: Path) -> bool:
    """Empty, or only what `export_ioh` writes: per planner a folder of `IOHprofiler_f*.json`
    files and `data_f*` folders. Anything else in it is the user's, and is not deleted."""
    for planner in folder.iterdir():
        if planner.is_symlink() or not planner.is_dir():
            return False
        for entry in planner.iterdir():
            meta = entry.is_file() and entry.name.startswith("IOHprofiler_f") and entry.suffix == ".json"
            data = entry.is_dir() and not entry.is_symlink() and entry.name.startswith("data_f")
            if not (meta or data):
                return False
    return True


def _best(block: list[str]) -> tuple[int, float]:
    """(evaluations, y) of the first line holding the block's best value."""
    best_ev, best_y = 1, math.inf
    for line in block[1:]:
        ev, y = line.split()
        if float(y) < best_y:
            best_ev, best_y = int(ev), float(y)
    return best_ev, best_y


def trajectories_from_progress(trials: pd.DataFrame, progress: pd.DataFrame, value: str) -> pd.DataFrame:
    """The improvements recorded during the runs (progress samples with a collision-check count),
    in the export's units: evaluations = checks so far, y = gap (or cost) of the best path so far."""
    from bench.report.crossproblem import _optimum

    need = {"run_key", "checks", "best_cost"}
    if progress.empty or need - set(progress.columns):
        return pd.DataFrame(columns=["problem", "planner", "trial", "evaluations", "y"])
    t = prepare(trials)
    p = progress[["run_key", "checks", "best_cost"]].dropna()
    p = p.merge(t[["run_key", "problem", "planner", "trial"]], on="run_key")
    y = p["best_cost"].astype(float)
    if value == "gap":
        y = y / p["problem"].map(_optimum(t)).astype(float) - 1.0
    out = pd.DataFrame({"problem": p["problem"], "planner": p["planner"], "trial": p["trial"],
                        "evaluations": np.maximum(np.round(p["checks"].astype(float)), 1).astype(np.int64),
                        "y": y})
    return out[np.isfinite(out["y"])]


def export_run_ioh(results_dir: str | Path, out_dir: str | Path, *, counter: str = "checks",
                   value: str = "gap", archive: bool = False) -> Path:
    """`bench export --format ioh`: a suite run's folder as IOHprofiler data, with the suite's
    problem order as function ids and the progress samples as each run's improvements."""
    from bench.report.data import load_results
    from bench.suites import load_suite

    results_dir = Path(results_dir)
    suite_file = results_dir / "suite.toml"
    if not suite_file.is_file():
        raise UsageError(f"{results_dir} is not a suite run (no suite.toml): the IOHprofiler export "
                         "maps suite problems to functions; run with --suite")
    suite = load_suite(suite_file)
    results = load_results([results_dir])
    trajectories = (trajectories_from_progress(results.trials, results.progress, value)
                    if counter == "checks" else None)
    return export_ioh(results.trials, out_dir, suite=suite.full_name,
                      problems=[p.id for p in suite.problems], counter=counter, value=value,
                      trajectories=trajectories, archive=archive)
