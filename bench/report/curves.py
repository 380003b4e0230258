"""Data behind the figures: progress curves over trials and the paths worth drawing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from bench.report.data import Results

GRID_POINTS = 200


@dataclass
class Band:
    """Median and inter-quartile band of best cost (km) over trials, on a common grid."""

    planner: str
    grid: np.ndarray
    median: np.ndarray  # NaN until half of the trials have a solution
    q25: np.ndarray
    q75: np.ndarray
    n_trials: int


def labelled_progress(results: Results, world: str) -> pd.DataFrame:
    """Progress rows with the report's (possibly relabelled) planner names, joined by run_key."""
    keys = results.trials.loc[results.trials["world"] == world, ["run_key", "planner"]]
    cols = [c for c in ("run_key", "iteration", "time_s", "best_cost", "checks")
            if c in results.progress.columns]
    return results.progress[cols].merge(keys, on="run_key", how="inner")


def _grid(values: np.ndarray, log: bool) -> np.ndarray:
    values = np.unique(values[np.isfinite(values)])
    if values.size <= GRID_POINTS:
        return values
    if log and values[0] > 0:
        return np.geomspace(values[0], values[-1], GRID_POINTS)
    return np.linspace(values[0], values[-1], GRID_POINTS)


AXES = ("iteration", "time_s", "checks")  # checks: the trial's collision queries so far (effort)


def bands(results: Results, world: str, axis: str) -> list[Band]:
    """Per planner that records `axis` (one of `AXES`): best-so-far quantiles.

    Every trial of the planner counts, a trial with no solution (or no samples) yet as +inf, so
    the median appears only once half the trials have a solution and failures are not hidden.
    """
    progress = labelled_progress(results, world)
    if axis not in progress.columns:  # e.g. checks in a run from before they were recorded
        return []
    progress = progress.dropna(subset=[axis])
    out = []
    for planner, g in progress.groupby("planner", sort=False):
        keys = results.trials.loc[(results.trials["world"] == world)
                                  & (results.trials["planner"] == planner), "run_key"]
        grid = _grid(g[axis].to_numpy(float), log=axis != "iteration")
        if grid.size == 0:
            continue
        best = np.full((len(keys), grid.size), np.inf)
        by_key = dict(tuple(g.groupby("run_key")))
        for row, key in enumerate(keys):
            if key in by_key:
                best[row] = _best_so_far(by_key[key], axis, grid)
        q = np.quantile(best, [0.25, 0.5, 0.75], axis=0, method="inverted_cdf") / 1000.0
        q[~np.isfinite(q)] = np.nan
        out.append(Band(str(planner), grid, q[1], q[0], q[2], len(keys)))
    return out


def _best_so_far(samples: pd.DataFrame, axis: str, grid: np.ndarray) -> np.ndarray:
    s = samples.sort_values(axis)
    cost = s["best_cost"].to_numpy(float, copy=True)
    cost[np.isnan(cost)] = np.inf
    running = np.minimum.accumulate(cost)
    idx = np.searchsorted(s[axis].to_numpy(float), grid, side="right") - 1
    return np.where(idx >= 0, running[np.clip(idx, 0, None)], np.inf)


def representative_paths(results: Results, world: str) -> dict[str, dict[str, np.ndarray]]:
    """Each planner's shortest and median successful path ({'best': (N,3), 'median': (N,3)})."""
    t = results.trials
    ok = t[(t["world"] == world) & t["success"] & t["length_km"].notna()]
    paths = results.paths
    out: dict[str, dict[str, np.ndarray]] = {}
    for planner, g in ok.groupby("planner", sort=False):
        g = g.sort_values(["length_km", "trial"], kind="stable")
        picks = {"best": g["run_key"].iloc[0], "median": g["run_key"].iloc[(len(g) - 1) // 2]}
        found = {}
        for name, key in picks.items():
            rows = paths[paths["run_key"] == key].sort_values("index")
            if len(rows):
                found[name] = rows[["x", "y", "z"]].to_numpy(float)
        if found:
            out[str(planner)] = found
    return out


def colours(planners: list[str]) -> dict[str, str]:
    """One stable colour per planner across every figure (tab10, then tab20)."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    cmap = colormaps["tab10" if len(planners) <= 10 else "tab20"]
    return {p: to_hex(cmap(i % cmap.N)) for i, p in enumerate(planners)}
