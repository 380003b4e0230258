"""Table 2 of the paper and the per-planner summary, as pandas DataFrames."""

from __future__ import annotations

import numpy as np
import pandas as pd


def trial_label(t: int) -> str:
    return "1 time" if t == 1 else f"{t} times"


def table2(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per (world, planner), one column per trial, lengths in km, NaN for a failed trial.

    `Average` is over successful trials only; the summary's success rate says how many there were.
    """
    ok = trials.assign(length_km=trials["length_km"].where(trials["success"]))
    wide = ok.pivot_table(
        index=["world", "planner"], columns="trial", values="length_km", aggfunc="first", dropna=False
    )
    wide = wide.reindex(columns=sorted(trials["trial"].unique()))
    wide.columns = [trial_label(int(t)) for t in wide.columns]
    wide["Average"] = wide.mean(axis=1, skipna=True)
    return wide


def summary(trials: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (world, planner), g in trials.groupby(["world", "planner"], sort=False):
        lengths = g.loc[g["success"], "length_km"].astype(float)
        gap = g.loc[g["success"], "gap_to_optimum"].astype(float) if "gap_to_optimum" in g else pd.Series(dtype=float)
        rows.append(
            {
                "world": world,
                "planner": planner,
                "trials": len(g),
                "success_rate": float(g["success"].mean()),
                "mean_km": lengths.mean(),
                "std_km": lengths.std(ddof=1) if len(lengths) > 1 else np.nan,
                "best_km": lengths.min(),
                "median_km": lengths.median(),
                "median_time_s": g["planning_time_s"].median(),
                "mean_gap_to_optimum": gap.mean() if gap.notna().any() else np.nan,
            }
        )
    return pd.DataFrame(rows).set_index(["world", "planner"])
