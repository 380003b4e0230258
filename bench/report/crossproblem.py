"""Statistics across the problems of a suite: success per stratum, Dolan-More performance
profiles, COCO-style fixed-target runtimes (ECDFs and ERT), average ranks with a Friedman test
and a Nemenyi or Holm post-hoc (docs/reports.md, "Across problems").

Input is a trials table with the declared `runs` columns (`problem, planner, trial, seed,
success, cost, gap_to_optimum, planning_time_s, cpu_time_s, point_checks, segment_checks,
status`). A failed trial is never dropped: its cost and its time to any target are +inf, so it
ranks last (tied with the other failures), never counts as within tau of the best, never reaches
a target, and its budget counts in the ERT.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import pandas as pd
from scipy import stats

from bench.errors import UsageError
from bench.report.stats import trials_needed, wilson_interval

TARGETS = (0.1, 0.05, 0.01, 0.001)  # gaps to the optimum: 10 %, 5 %, 1 %, 0.1 %
REQUIRED = ("problem", "planner", "trial", "success", "cost", "gap_to_optimum",
            "planning_time_s", "cpu_time_s", "point_checks", "segment_checks", "status")
MEASURES = ("cost", "planning_time_s", "cpu_time_s", "checks")
AGGREGATES = ("median", "mean")
# resource -> (trials column of the run's total, progress column of the running count or None)
RESOURCES = {"time": ("planning_time_s", "time_s"), "cpu": ("cpu_time_s", None),
             "effort": ("checks", "checks")}
POSTHOCS = ("nemenyi", "holm")
ALL = "all"


def prepare(trials: pd.DataFrame) -> pd.DataFrame:
    """A checked copy with `checks` (points + segments) and boolean `success`."""
    missing = [c for c in REQUIRED if c not in trials.columns]
    if missing:
        raise UsageError(f"the trials lack column {missing[0]!r}: not a suite run's runs table")
    t = trials.copy()
    t["problem"] = t["problem"].astype(str)
    if (t["problem"] == "").any():
        raise UsageError("some trials have no problem id: cross-problem statistics need a suite run")
    t["success"] = t["success"].fillna(False).astype(bool)
    for col in ("cost", "gap_to_optimum", "planning_time_s", "cpu_time_s"):
        t[col] = pd.to_numeric(t[col], errors="coerce").astype(float)
    t["checks"] = (pd.to_numeric(t["point_checks"], errors="coerce").fillna(0)
                   + pd.to_numeric(t["segment_checks"], errors="coerce").fillna(0)).astype(float)
    return t


def _check_complete(t: pd.DataFrame) -> None:
    """Every planner must have run on every problem: a missing cell is not a failure, it is a
    campaign that did not finish (resume it)."""
    cells = t.groupby(["problem", "planner"]).size().unstack("planner")
    holes = cast("pd.Series", cells.isna().stack())  # one column level stacks to a Series
    holes = holes[holes]
    if len(holes):
        problem, planner = holes.index[0]
        raise UsageError(f"planner {planner!r} has no trial on problem {problem!r} "
                         f"({len(holes)} missing pair(s)); resume the run before comparing")


# -- success per stratum ---------------------------------------------------------------------------
def success_by_stratum(
    trials: pd.DataFrame, strata: Mapping[str, str], confidence: float = 0.95
) -> pd.DataFrame:
    """Success rate per (stratum, planner) with a Wilson interval, plus an `all` row per planner.

    Strata come from the suite (`Suite.strata_of()`); a problem the suite does not know is a
    mistake (the wrong suite), not a stratum of its own.
    """
    t = prepare(trials)
    unknown = sorted(set(t["problem"]) - set(strata))
    if unknown:
        raise UsageError(f"problem {unknown[0]!r} is not in the suite's strata: wrong suite file?")
    t["stratum"] = t["problem"].map(strata)
    order = list(dict.fromkeys(strata.values()))
    rows = []
    for stratum in [*order, ALL]:
        g_s = t if stratum == ALL else t[t["stratum"] == stratum]
        for planner in dict.fromkeys(t["planner"]):
            g = g_s[g_s["planner"] == planner]
            if g.empty:
                continue
            k, n = int(g["success"].sum()), len(g)
            low, high = wilson_interval(k, n, confidence)
            rows.append({"stratum": stratum, "planner": planner, "problems": g["problem"].nunique(),
                         "trials": n, "successes": k, "success_rate": k / n,
                         "ci_low": low, "ci_high": high})
    return pd.DataFrame(rows)


# -- per-problem scores, performance profiles --------------------------------------------------------
def scores(trials: pd.DataFrame, measure: str = "cost", aggregate: str = "median") -> pd.DataFrame:
    """problem x planner matrix of one number per cell: the `aggregate` over trials of `measure`
    with failures as +inf (so the median is +inf once half the trials failed, the mean once any
    did). Rows follow the problems' first appearance."""
    if measure not in MEASURES:
        raise UsageError(f"unknown measure {measure!r}; use one of {', '.join(MEASURES)}")
    if aggregate not in AGGREGATES:
        raise UsageError(f"unknown aggregate {aggregate!r}; use one of {', '.join(AGGREGATES)}")
    t = prepare(trials)
    _check_complete(t)
    values = t[measure].where(t["success"] & t[measure].notna(), np.inf)
    frame = t.assign(_v=values.astype(float))
    fn = np.median if aggregate == "median" else np.mean
    out = frame.groupby(["problem", "planner"], sort=False)["_v"].agg(lambda v: float(fn(v.to_numpy())))
    table = out.unstack("planner")
    return table.reindex(index=list(dict.fromkeys(t["problem"])),
                         columns=list(dict.fromkeys(t["planner"])))


def performance_ratios(table: pd.DataFrame) -> pd.DataFrame:
    """Dolan-More ratio r = score / best score on the problem; +inf for a failure and for every
    planner on a problem nobody solved; 1 for a zero score that equals a zero best."""
    s = table.to_numpy(float)
    best = s.min(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = s / best
    r = np.where(s == best, 1.0, r)  # 0/0 and inf/inf are not ratios: equal to the best is 1...
    r = np.where(np.isinf(best), np.inf, r)  # ...unless nobody solved the problem
    r = np.where(np.isinf(s), np.inf, r)
    return pd.DataFrame(r, index=table.index, columns=table.columns)


def performance_profile(ratios: pd.DataFrame) -> pd.DataFrame:
    """rho_s(tau) = share of problems with r <= tau, at every breakpoint (long table: planner,
    tau, fraction); tau starts at 1. A curve ends below 1 by the share of problems a planner
    never solved."""
    r = ratios.to_numpy(float)
    taus = np.unique(np.concatenate([[1.0], r[np.isfinite(r)]]))
    rows = []
    for j, planner in enumerate(ratios.columns):
        col = r[:, j]
        for tau in taus:
            rows.append({"planner": planner, "tau": float(tau), "fraction": float(np.mean(col <= tau))})
    return pd.DataFrame(rows)


def profile_at(ratios: pd.DataFrame, taus: np.ndarray | list[float]) -> pd.DataFrame:
    """rho_s(tau) at chosen taus: index tau, one column per planner."""
    r = ratios.to_numpy(float)
    taus = np.asarray(taus, dtype=float)
    data = (r[None, :, :] <= taus[:, None, None]).mean(axis=1)
    return pd.DataFrame(data, index=pd.Index(taus, name="tau"), columns=ratios.columns)


# -- fixed-target runtimes (COCO) ---------------------------------------------------------------------
def _optimum(t: pd.DataFrame) -> pd.Series:
    """Per problem, the reference optimum's cost: `optimum_cost` if recorded, else cost / (1 + gap)
    of a successful trial."""
    if "optimum_cost" in t.columns:
        opt = pd.to_numeric(t["optimum_cost"], errors="coerce").groupby(t["problem"]).max()
        if opt.notna().all():
            return opt
    ok = t["success"] & t["gap_to_optimum"].notna() & t["cost"].notna()
    derived = (t.loc[ok, "cost"] / (1.0 + t.loc[ok, "gap_to_optimum"])).groupby(t.loc[ok, "problem"]).median()
    return derived.reindex(t["problem"].unique())


def hitting_times(
    trials: pd.DataFrame,
    targets: tuple[float, ...] = TARGETS,
    resource: str = "time",
    progress: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """One row per (trial, target): whether the run reached gap <= target, the resource it had
    used when it did (`runtime`), and what it used in all (`spent`).

    Without progress samples the runtime of a run that ends within the target is its whole use:
    an upper bound of the first hitting time. With `progress` (columns `problem, planner, trial,
    best_cost` and the resource's running count: `time_s` for time, `checks` for effort) the first
    sample within the target gives it, as COCO does. Only successful runs reach targets.
    """
    if resource not in RESOURCES:
        raise UsageError(f"unknown resource {resource!r}; use one of {', '.join(RESOURCES)}")
    targets = tuple(float(x) for x in targets)
    if not targets or any(not (x >= 0 or math.isinf(x)) for x in targets):
        raise UsageError(f"targets are gaps >= 0 (0.01 = 1 %), got {targets}")
    t = prepare(trials)
    total_col, progress_col = RESOURCES[resource]
    spent = t[total_col].fillna(0.0).to_numpy(float)  # unmeasured use (a crash) counts 0
    bad = t["success"] & t["gap_to_optimum"].isna()
    if bad.any():
        raise UsageError(f"problem {t.loc[bad, 'problem'].iloc[0]!r} has successful trials without a "
                         "gap to the optimum: its reference optimum is missing")
    first = _first_hits(t, targets, progress, progress_col)
    rows = []
    gaps = t["gap_to_optimum"].to_numpy(float)
    ok = t["success"].to_numpy(bool)
    for target in targets:
        reached = ok & (gaps <= target + 1e-12)
        runtime = np.where(reached, spent, np.nan)
        if first is not None:
            hit = first[target]
            runtime = np.where(reached & np.isfinite(hit), np.minimum(hit, spent), runtime)
        rows.append(pd.DataFrame({
            "problem": t["problem"].to_numpy(), "planner": t["planner"].to_numpy(),
            "trial": t["trial"].to_numpy(), "target": target, "reached": reached,
            "runtime": runtime, "spent": spent,
        }))
    return pd.concat(rows, ignore_index=True)


def _first_hits(t: pd.DataFrame, targets: tuple[float, ...], progress: pd.DataFrame | None,
                column: str | None) -> dict[float, np.ndarray] | None:
    """Per target, each trial's first progress count with best cost within the target (inf: none)."""
    if progress is None or column is None or column not in progress.columns or progress.empty:
        return None
    need = {"problem", "planner", "trial", "best_cost"} - set(progress.columns)
    if need:
        raise UsageError(f"progress samples lack column {sorted(need)[0]!r}")
    opt = _optimum(t)
    p = progress[["problem", "planner", "trial", column, "best_cost"]].dropna(subset=[column])
    p = p.assign(gap=p["best_cost"].astype(float) / p["problem"].map(opt).astype(float) - 1.0)
    keys = pd.MultiIndex.from_frame(t[["problem", "planner", "trial"]])
    out = {}
    for target in targets:
        within = p[p["gap"] <= target + 1e-12]
        first = within.groupby(["problem", "planner", "trial"])[column].min()
        out[target] = first.reindex(keys).fillna(np.inf).to_numpy(float)
    return out


def ert(hits: pd.DataFrame) -> pd.DataFrame:
    """COCO's expected running time per (problem, planner, target): the resource used by all runs
    (up to the hit for successful ones, their whole budget for the others) over the number of
    successful runs; +inf when no run reached the target."""
    rows = []
    for (problem, planner, target), g in hits.groupby(["problem", "planner", "target"], sort=False):
        reached = g["reached"].to_numpy(bool)
        used = np.where(reached, g["runtime"].to_numpy(float), g["spent"].to_numpy(float)).sum()
        k = int(reached.sum())
        rows.append({"problem": problem, "planner": planner, "target": target, "runs": len(g),
                     "successes": k, "ert": used / k if k else math.inf})
    return pd.DataFrame(rows)


def runtime_ecdf(hits: pd.DataFrame, grid: np.ndarray | None = None) -> pd.DataFrame:
    """Fixed-target ECDF per planner, aggregated over problems, targets and trials: the share of
    (problem, target, trial) triples reached within x. Unreached triples stay in the denominator,
    so a curve tops out at the share reached (COCO's bootstrapped restarts are not simulated).
    Long table: planner, x, fraction; x is every runtime seen unless a grid is given."""
    runtimes = hits["runtime"].to_numpy(float)
    if grid is None:
        grid = np.unique(runtimes[np.isfinite(runtimes)])
    grid = np.asarray(grid, dtype=float)
    rows = []
    for planner, g in hits.groupby("planner", sort=False):
        rt = np.where(g["reached"].to_numpy(bool), g["runtime"].to_numpy(float), np.inf)
        rt = np.sort(rt)
        fraction = np.searchsorted(rt, grid, side="right") / len(rt)
        rows.append(pd.DataFrame({"planner": planner, "x": grid, "fraction": fraction}))
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=["planner", "x", "fraction"])


# -- ranks, Friedman, post-hoc ----------------------------------------------------------------------
@dataclass
class RankTest:
    """Average ranks over problems (1 = best), Friedman's test and a post-hoc p-value matrix."""

    ranks: pd.DataFrame  # problem x planner, average ranks within each problem
    mean_ranks: pd.Series  # planner -> average rank, best first
    statistic: float  # Friedman chi-square
    pvalue: float
    iman_davenport: float  # Iman-Davenport F, the less conservative form Demsar (2006) recommends
    iman_davenport_pvalue: float
    posthoc: str  # "nemenyi" or "holm"
    pvalues: pd.DataFrame  # planner x planner
    critical_difference: float  # Nemenyi CD at alpha (drawn on the diagram)
    alpha: float
    n_problems: int
    notes: list[str] = field(default_factory=list)
    # what n problems can decide at all (`min_friedman_p`, `min_posthoc_p`): the smallest p of
    # each test, and the number of problems at which it first falls below alpha
    pvalue_min: float = math.nan  # Friedman (NaN with two planners: no Friedman test)
    problems_needed: int | None = None
    posthoc_min: float = math.nan  # any pair of the post-hoc test
    posthoc_problems_needed: int = 0

    @property
    def decidable(self) -> bool:
        """Whether Friedman's test could reject at alpha with these problems."""
        return bool(self.pvalue_min < self.alpha)

    @property
    def posthoc_decidable(self) -> bool:
        return bool(self.posthoc_min < self.alpha)

    def pairs(self) -> pd.DataFrame:
        """Every pair once: ranks, rank difference, p-value, significant at alpha, the smallest
        p any outcome could give the pair and whether that is below alpha."""
        names = list(self.mean_ranks.index)
        rows = []
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                p = float(self.pvalues.loc[a, b])
                rows.append({"planner_a": a, "planner_b": b, "rank_a": float(self.mean_ranks[a]),
                             "rank_b": float(self.mean_ranks[b]),
                             "rank_difference": float(self.mean_ranks[b] - self.mean_ranks[a]),
                             "p_value": p, "significant": bool(p < self.alpha),
                             "p_min": self.posthoc_min, "decidable": self.posthoc_decidable,
                             "problems_needed": self.posthoc_problems_needed})
        return pd.DataFrame(rows)


def critical_difference(k: int, n: int, alpha: float = 0.05) -> float:
    """Nemenyi's CD = q_alpha sqrt(k (k + 1) / (6 n)), q_alpha the studentized range quantile
    over sqrt(2) (Demsar 2006)."""
    q = stats.studentized_range.ppf(1.0 - alpha, k, np.inf) / math.sqrt(2.0)
    return float(q * math.sqrt(k * (k + 1) / (6.0 * n)))


def _concordant(n: int, k: int) -> np.ndarray:
    """n problems that all rank k planners alike: the most extreme outcome of any rank test."""
    return np.tile(np.arange(k, dtype=float), (n, 1))


def _posthoc(frame: pd.DataFrame, posthoc: str) -> pd.DataFrame:
    import scikit_posthocs as sp

    if posthoc == "nemenyi":
        return sp.posthoc_nemenyi_friedman(frame)
    return sp.posthoc_siegel_friedman(frame, p_adjust="holm")


@functools.lru_cache(maxsize=512)
def min_friedman_p(n: int, k: int) -> float:
    """The smallest p `scipy.stats.friedmanchisquare` gives over n problems and k >= 3 planners:
    every problem ranking them alike (chi2 = n (k - 1); ties only lower it)."""
    return float(stats.friedmanchisquare(*_concordant(n, k).T).pvalue)


@functools.lru_cache(maxsize=512)  # each is a scikit-posthocs call on a made-up table
def min_posthoc_p(n: int, k: int, posthoc: str = "nemenyi") -> float:
    """The smallest p the post-hoc test gives any pair over n problems: a planner always first
    against one always last (the largest rank difference, k - 1); Holm's p is adjusted over all
    pairs, as `rank_test` reports it."""
    values = _posthoc(pd.DataFrame(_concordant(n, k)), posthoc).to_numpy(float)
    return float(values[~np.eye(k, dtype=bool)].min())


def ranking_problem(table: pd.DataFrame) -> str:
    """Why a `scores` table cannot be ranked ("" if it can): a single-planner suite run is a
    result, so its report says this instead of failing."""
    n, k = table.shape
    if k < 2 or n < 2:
        return (f"ranking needs at least 2 planners and 2 problems; this run has {k} "
                f"planner{'s' if k != 1 else ''} and {n} problem{'s' if n != 1 else ''}")
    return ""


def rank_test(table: pd.DataFrame, posthoc: str = "nemenyi", alpha: float = 0.05) -> RankTest:
    """Friedman's test over problems (blocks) and planners (groups) on a `scores` table, with the
    Nemenyi all-pairs test (`scikit_posthocs.posthoc_nemenyi_friedman`) or Holm-corrected
    Friedman z-tests (`posthoc_siegel_friedman(p_adjust="holm")`, Demsar 2006 / Garcia and
    Herrera 2008). Failures are +inf in `table`: tied for last."""
    if posthoc not in POSTHOCS:
        raise UsageError(f"unknown post-hoc {posthoc!r}; use one of {', '.join(POSTHOCS)}")
    n, k = table.shape
    if ranking_problem(table):
        raise UsageError(ranking_problem(table))
    values = table.to_numpy(float)
    ranks = pd.DataFrame(stats.rankdata(values, axis=1), index=table.index, columns=table.columns)
    mean_ranks = ranks.mean(axis=0).sort_values(kind="stable")
    notes: list[str] = []
    if k >= 3 and np.all(ranks.to_numpy() == ranks.to_numpy()[:, :1]):
        chi2, p, f, f_p = 0.0, 1.0, 0.0, 1.0  # every problem a full tie: no evidence at all
        notes.append("every problem ties all planners (e.g. all failed): nothing to rank")
    elif k >= 3:
        statistic, pvalue = stats.friedmanchisquare(*values.T)
        chi2, p = float(statistic), float(pvalue)
        denom = n * (k - 1) - chi2
        f = (n - 1) * chi2 / denom if denom > 0 else math.inf
        f_p = float(stats.f.sf(f, k - 1, (k - 1) * (n - 1))) if math.isfinite(f) else 0.0
    else:
        chi2 = p = f = f_p = math.nan
        notes.append("Friedman's test needs three planners; with two, read the pairwise test")
    frame = pd.DataFrame(values, index=table.index, columns=table.columns)
    pvalues = _posthoc(frame, posthoc).loc[mean_ranks.index, mean_ranks.index].astype(float)
    test = RankTest(ranks, mean_ranks, chi2, p, float(f), f_p, posthoc, pvalues,
                    critical_difference(k, n, alpha), alpha, n, notes)
    if k >= 3:
        test.pvalue_min = min_friedman_p(n, k)
        test.problems_needed = trials_needed(lambda m: min_friedman_p(m, k), 1, alpha)
    test.posthoc_min = min_posthoc_p(n, k, posthoc)
    test.posthoc_problems_needed = trials_needed(lambda m: min_posthoc_p(m, k, posthoc), 1, alpha)
    return test
