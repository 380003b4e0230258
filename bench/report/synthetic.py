"""Write a results folder of synthetic trials in the documented format (docs/results-format.md).

For tests and for trying `bench report` / `bench export` without running any planner. The numbers
are made up but shaped like the paper's experiment (Table 2: lengths of 29-44 km, ACO noisier than
ACO-PSO, a lattice optimum below both) so that every part of the report has something to show.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.interpolate import RegularGridInterpolator

from bench.labels import label_stem

# planner id -> (lateral wiggle in m, failure probability, progress kind, params)
PLANNERS: dict[str, tuple[float, float, str, dict]] = {
    "lattice_optimum": (0.0, 0.0, "none", {"wy": 1, "wz": 2}),
    "aco": (600.0, 0.15, "iterations", {"n_ants": 30, "n_iterations": 100}),
    "aco_pso": (250.0, 0.0, "iterations", {"n_ants": 30, "n_iterations": 100, "c1": 2.0}),
    "rrtstar": (400.0, 0.15, "time", {"range": 2000.0}),
}


def trial_seed(root_seed: int, trial: int) -> int:
    return int(np.random.SeedSequence([root_seed, trial]).generate_state(1, np.uint64)[0] >> 1)


def run_key(world: str, world_params: str, planner: str, params: str, seed: int) -> str:
    return hashlib.sha1(f"{world}|{world_params}|{planner}|{params}|{seed}".encode()).hexdigest()[:16]


def seabed(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A 30 x 20 km seabed of Gaussian hills, 1 km cells, depth 1.5-3 km."""
    x = np.linspace(0.0, 30000.0, 31)
    y = np.linspace(0.0, 20000.0, 21)
    gx, gy = np.meshgrid(x, y)
    z = np.full(gx.shape, -3000.0)
    for _ in range(6):
        cx, cy = rng.uniform(3000, 27000), rng.uniform(3000, 17000)
        z += rng.uniform(400, 1300) * np.exp(-((gx - cx) ** 2 + (gy - cy) ** 2) / 2 / 3000.0**2)
    return {"x": x, "y": y, "z": z, "bounds": np.array([[0.0, 0.0, -3000.0], [30000.0, 20000.0, 0.0]]),
            "start": np.array([1000.0, 2000.0, -1200.0]), "goal": np.array([28000.0, 17000.0, -1000.0]),
            "lattice_spacing": np.array([1000.0, 1000.0, 100.0])}


def _path(world: dict, wiggle: float, rng: np.random.Generator) -> np.ndarray:
    """Waypoints from start to goal, lateral zig-zag of about `wiggle`, 300 m above the seabed."""
    n = 29
    t = np.linspace(0.0, 1.0, n)[:, None]
    p = world["start"] + t * (world["goal"] - world["start"])
    d = world["goal"][:2] - world["start"][:2]
    normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    offset = wiggle * rng.normal(0, 1, n) * np.sin(np.pi * t[:, 0])
    p[:, :2] += offset[:, None] * normal
    p[:, 0] = np.clip(p[:, 0], 0, 30000)
    p[:, 1] = np.clip(p[:, 1], 0, 20000)
    floor = RegularGridInterpolator((world["y"], world["x"]), world["z"])(p[:, [1, 0]])
    p[1:-1, 2] = np.maximum(p[1:-1, 2], floor[1:-1] + 300.0)
    return p


def _progress(kind: str, final_m: float, solved: bool, rng: np.random.Generator) -> pd.DataFrame:
    if kind == "iterations":
        it = np.arange(1.0, 101.0)
        decay = final_m * (1 + 0.35 * np.exp(-it / rng.uniform(8, 20)))
        best = np.minimum.accumulate(decay * (1 + 0.01 * rng.random(it.size)))
        best[-1] = final_m
        best = np.minimum.accumulate(best) if solved else np.full(it.size, np.inf)
        return pd.DataFrame({"iteration": it, "time_s": it * 0.021, "best_cost": best})
    if kind == "time":
        t = np.round(np.arange(0.1, 5.01, 0.1), 3)
        first = rng.uniform(0.3, 1.2)
        best = final_m * (1 + 0.2 * np.exp(-(t - first)))
        best[t < first] = np.inf
        best[-1] = final_m
        return pd.DataFrame({"iteration": np.nan, "time_s": t, "best_cost": best})
    return pd.DataFrame(columns=["iteration", "time_s", "best_cost"])


def _trial_row(world: dict, planner: str, trial: int, seed: int, rng: np.random.Generator,
               path: np.ndarray | None, status: str) -> dict:
    seg = np.diff(path, axis=0) if path is not None else np.zeros((0, 3))
    length = float(np.linalg.norm(seg, axis=1).sum()) if path is not None else float("nan")
    pitch = np.degrees(np.arctan2(np.abs(seg[:, 2]), np.linalg.norm(seg[:, :2], axis=1)))
    straight = float(np.linalg.norm(world["goal"] - world["start"]))
    wall = {"lattice_optimum": 0.05, "aco": 2.1, "aco_pso": 2.4, "rrtstar": 5.0}[planner]
    wall = float("nan") if status == "timeout" else wall * rng.uniform(0.9, 1.2)
    return {
        "status": status, "success": status == "exact", "collision_free": path is not None,
        "length_m": length, "length_km": length / 1000.0,
        "cpu_time_s": wall * 0.98, "planning_time_s": wall, "prepare_time_s": 1.3,
        "n_waypoints": 0 if path is None else len(path),
        "min_clearance_m": float("nan") if path is None else float(rng.uniform(150, 250)),
        "max_pitch_deg": float(pitch.max()) if pitch.size else float("nan"),
        "max_yaw_change_deg": float("nan") if path is None else float(rng.uniform(5, 20)),
        "pitch_within_limit": bool(pitch.size and pitch.max() <= 22),
        "yaw_within_limit": path is not None, "total_turn_deg": float(rng.uniform(50, 300)),
        "straight_line_ratio": length / straight,
        "iterations": 100.0 if planner.startswith("aco") else float("nan"),
        "error": "killed after the 7.5 s hard limit" if status == "timeout" else "",
    }


def write_results(out: Path, planners: list[str] | None = None, trials: int = 8,
                  root_seed: int = 7, world_label: str = "paper", timestamp: str = "20240501-120000"
                  ) -> Path:
    """Write `out` as a complete results folder; return it."""
    planners = planners or list(PLANNERS)
    out = Path(out)
    (out / "worlds").mkdir(parents=True, exist_ok=True)
    world = seabed(np.random.default_rng(1))
    world_params = json.dumps({"seed": 1})
    rows, path_rows, progress_rows, records = [], [], [], []
    seeds = [trial_seed(root_seed, t) for t in range(1, trials + 1)]
    for planner in planners:
        wiggle, p_fail, kind, params = PLANNERS[planner]
        pjson = json.dumps(params, sort_keys=True)
        for trial, seed in enumerate(seeds, start=1):
            rng = np.random.default_rng([seed, len(planner)])
            failed = rng.random() < p_fail or (p_fail > 0 and trial == 2)
            status = "exact"
            if failed:
                status = "timeout" if kind == "time" else "failed"
            path = None if failed else _path(world, wiggle, rng)
            key = run_key("paper", world_params, planner, pjson, seed)
            row: dict[str, Any] = {"run_key": key, "planner": planner, "planner_id": planner,
                   "planner_params": pjson, "world": world_label, "world_id": "paper",
                   "world_params": world_params, "trial": trial, "seed": seed}
            row.update(_trial_row(world, planner, trial, seed, rng, path, status))
            rows.append(row)
            ident: dict[str, Any] = {"run_key": key, "planner": planner, "world": world_label, "trial": trial}
            records.append({"path": None if path is None else path.tolist(), "progress": None})
            if path is not None:
                path_rows.append(pd.DataFrame({**ident, "index": np.arange(len(path)),
                                               "x": path[:, 0], "y": path[:, 1], "z": path[:, 2]}))
            if status != "timeout":
                prog = _progress(kind, row["length_m"], not failed, rng)
                progress_rows.append(prog.assign(**ident))
                records[-1]["progress"] = {c: prog[c].tolist() for c in ("iteration", "time_s", "best_cost")}
    frame = pd.DataFrame(rows)
    # as the harness: the reference optimum is the lattice optimum's (deterministic) length
    ref = frame.loc[(frame["planner"] == "lattice_optimum") & frame["success"], "length_m"]
    optimum = float(ref.min()) if len(ref) else np.nan
    frame["cost_name"] = "length"
    frame["cost"] = frame["length_m"]
    frame["optimum_cost"] = optimum
    frame["gap_to_optimum"] = np.where(frame["success"], frame["cost"] / optimum - 1.0, np.nan)
    frame.to_parquet(out / "runs.parquet", index=False)
    frame.to_csv(out / "runs.csv", index=False)
    with open(out / "trials.jsonl", "w") as fh:  # the journal the tables were made from
        for stored, rec in zip(frame.to_dict(orient="records"), records, strict=True):
            fh.write(json.dumps({"row": stored, **rec}, default=float) + "\n")
    pd.concat(path_rows, ignore_index=True).to_parquet(out / "paths.parquet", index=False)
    cols = ["run_key", "planner", "world", "trial", "iteration", "time_s", "best_cost"]
    progress = pd.concat(progress_rows, ignore_index=True) if progress_rows else pd.DataFrame(columns=cols)
    progress[cols].to_parquet(out / "progress.parquet", index=False)
    stem = label_stem(world_label)  # a label is never a path (bench.labels)
    arrays: dict[str, Any] = world  # Any: numpy types **kwds as able to reach allow_pickle
    np.savez(out / "worlds" / f"{stem}.npz", **arrays)
    summary = {"extent_m": [30000.0, 20000.0, 3000.0], "straight_line_m":
               float(np.linalg.norm(world["goal"] - world["start"]))}
    (out / "worlds" / f"{stem}.json").write_text(json.dumps(summary))
    config = {"name": out.name, "trials": trials, "seed": root_seed,
              "budget": {"time_limit": 5.0, "max_iterations": 100},
              "planners": [{"id": p, "params": PLANNERS[p][3]} for p in planners],
              "worlds": [{"id": "paper", "params": {"seed": 1}}],
              "vehicle": {"safety_radius": 100.0, "max_pitch_deg": 22.0, "max_yaw_deg": 22.0}}
    (out / "config.json").write_text(json.dumps(config, indent=2))
    manifest = {"seabench": "0.1.0", "python": "3.11", "host": "synthetic-host",
                "cpu": "synthetic CPU, 2 cores", "git_commit": "0" * 40,
                "start_time": "2024-05-01T12:00:00+00:00", "end_time": "2024-05-01T12:03:00+00:00",
                "root_seed": root_seed, "trial_seeds": seeds, "synthetic": True,
                "timestamp": timestamp}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return out


# planner id -> (mean gap, gap spread, failure probability on easy / medium / hard, seconds, checks)
SUITE_PLANNERS: dict[str, tuple[float, float, tuple[float, float, float], float, float]] = {
    "lattice_optimum": (0.0, 0.0, (0.0, 0.0, 0.0), 0.02, 300.0),
    "aco": (0.03, 0.02, (0.0, 0.1, 0.3), 0.5, 40_000.0),
    "aco_pso": (0.02, 0.015, (0.0, 0.05, 0.2), 0.6, 50_000.0),
    "rrtstar": (-0.01, 0.03, (0.05, 0.15, 0.4), 2.0, 120_000.0),
}


def suite_trials(
    problems: list[tuple[str, str, float]], trials: int = 5, seed: int = 0
) -> pd.DataFrame:
    """Made-up trials of a suite run in the declared `runs` columns, for the cross-problem view:
    `problems` lists (problem id, stratum, optimum cost in m); harder strata fail more often."""
    rng = np.random.default_rng(seed)
    level = {"easy": 0, "medium": 1, "hard": 2}
    rows = []
    for problem, stratum, optimum in problems:
        for planner, (gap, spread, fail, secs, checks) in SUITE_PLANNERS.items():
            for t in range(1, trials + 1):
                ok = rng.uniform() >= fail[level.get(stratum, 1)]
                g = max(gap + spread * rng.standard_normal(), -0.05) if ok else np.nan
                points = int(checks * rng.uniform(0.5, 1.5))
                rows.append({
                    "problem": problem, "planner": planner, "trial": t, "seed": trial_seed(seed, t),
                    "success": bool(ok), "status": "exact" if ok else "failed",
                    "cost": optimum * (1 + g) if ok else np.nan, "gap_to_optimum": g,
                    "optimum_cost": optimum,
                    "planning_time_s": secs * rng.uniform(0.7, 1.3),
                    "cpu_time_s": secs * rng.uniform(0.7, 1.3),
                    "point_checks": points, "segment_checks": points // 4,
                })
    return pd.DataFrame(rows)
