"""Statistics a reviewer expects: Wilson intervals, seeded bootstrap, rank tests, Holm, A12.

Failed trials are never dropped: in comparisons a failure ranks worse than every success and ties
with other failures (the convention of `failure = +inf cost`), and the counts are reported.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

ALPHA = 0.05  # significance level of every test the report states
BOOTSTRAP_SEED = 20200101  # fixed so that a report is reproducible byte for byte
A12_THRESHOLDS = ((0.71, "large"), (0.64, "medium"), (0.56, "small"))  # Vargha & Delaney 2000


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Score interval for a proportion: sensible at 0/n and n/n, unlike the normal one."""
    if n == 0:
        return (float("nan"), float("nan"))
    z = stats.norm.ppf(0.5 + confidence / 2)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_mean_ci(
    values: np.ndarray, confidence: float = 0.95, n_resamples: int = 5000, seed: int = BOOTSTRAP_SEED
) -> tuple[float, float]:
    """Percentile bootstrap of the mean (seeded); NaN below two values, exact for constant data."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2:
        return (float("nan"), float("nan"))
    if np.ptp(x) == 0:
        return (float(x[0]), float(x[0]))
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n_resamples, x.size))].mean(axis=1)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(means, [alpha, 1 - alpha])
    return (float(low), float(high))


def a12(a: np.ndarray, b: np.ndarray) -> float:
    """Vargha-Delaney A12 for costs: P(a < b) + P(a = b)/2, so > 0.5 means `a` is better."""
    a = np.asarray(a, dtype=float)[:, None]
    b = np.asarray(b, dtype=float)[None, :]
    if a.size == 0 or b.size == 0:
        return float("nan")
    return float(((a < b).sum() + 0.5 * (a == b).sum()) / (a.size * b.size))


def a12_magnitude(value: float) -> str:
    if not np.isfinite(value):
        return ""
    distance = max(value, 1 - value)
    return next((name for t, name in A12_THRESHOLDS if distance >= t), "negligible")


def holm(pvalues: np.ndarray) -> np.ndarray:
    """Holm-Bonferroni step-down adjustment (NaN entries are left out and stay NaN)."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full_like(p, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    if ok.size == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    m = order.size
    adjusted = np.maximum.accumulate((m - np.arange(m)) * p[order])
    out[order] = np.minimum(adjusted, 1.0)
    return out


COST_DECIMALS = 6


def _as_costs(values: np.ndarray) -> np.ndarray:
    """Failures (NaN) become +inf: worse than any success, tied with each other."""
    x = np.asarray(values, dtype=float).copy()
    x[~np.isfinite(x)] = np.inf
    return x


EXACT_MAX_PAIRS = 50  # signed-rank: exact distribution up to this many non-zero differences
EXACT_MAX_TRIALS = 60  # rank-sum: exact distribution up to this many trials of both planners


def _doubled_ranks(values: np.ndarray) -> np.ndarray:
    """Twice the average ranks: integers even with ties, so sums can index a distribution."""
    return np.rint(2 * stats.rankdata(values)).astype(np.int64)


def _two_sided(counts: np.ndarray, observed: int, total: float) -> float:
    """2 x the smaller tail of a count distribution at `observed`, at most 1."""
    lower, upper = counts[: observed + 1].sum(), counts[observed:].sum()
    return float(min(1.0, 2.0 * min(lower, upper) / total))


def signed_rank_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of non-zero differences `d`.

    Up to EXACT_MAX_PAIRS differences the exact distribution of the positive rank sum given the
    ranks of |d| (average ranks for ties: the conditional, permutation distribution of
    `exactRankTests::wilcox.exact`), so the p is never below what the sample can show: at least
    2 / 2^n. The normal approximation (R's `wilcox.test` with ties) is anti-conservative exactly
    where this benchmark needs care, deterministic planners whose differences tie, and is used
    only above that size.
    """
    d = np.asarray(d, dtype=float)
    n = d.size
    if n == 0:
        return 1.0
    if n > EXACT_MAX_PAIRS:
        # scipy-stubs 1.17 take method="asymptotic" only with keepdims=True; scipy takes it always
        return float(stats.wilcoxon(d, alternative="two-sided", method="asymptotic").pvalue)  # type: ignore[call-overload]
    ranks = _doubled_ranks(np.abs(d))
    counts = np.zeros(int(ranks.sum()) + 1)
    counts[0] = 1.0  # sign patterns by positive rank sum; at most 2^50, exact in float64
    for r in ranks:
        shifted = counts[:-r].copy()
        counts[r:] += shifted
    return _two_sided(counts, int(ranks[d > 0].sum()), 2.0 ** n)


def rank_sum_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Mann-Whitney (Wilcoxon rank-sum) p of samples `a` and `b` (+inf allowed).

    Up to EXACT_MAX_TRIALS values in all, the exact distribution of a's rank sum over every
    split of the pooled values (average ranks for ties: the conditional distribution), so the
    p is at least 2 / C(n_a + n_b, n_a); above that, scipy's normal approximation with tie and
    continuity corrections.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size == 0 or b.size == 0:
        return float("nan")
    if a.size + b.size > EXACT_MAX_TRIALS:
        return float(stats.mannwhitneyu(a, b, alternative="two-sided", method="asymptotic").pvalue)
    ranks = _doubled_ranks(np.concatenate([a, b]))
    total = int(ranks.sum())
    counts = np.zeros((a.size + 1, total + 1))  # counts[j, s]: subsets of j values, rank sum s
    counts[0, 0] = 1.0
    for r in ranks:
        shifted = counts[:-1, :-r].copy()
        counts[1:, r:] += shifted
    return _two_sided(counts[a.size], int(ranks[: a.size].sum()), float(counts[a.size].sum()))


def paired_differences(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b per pair with failures ranked worst (+inf) and pairs of equal cost (both failed,
    or the same cost) left out: the differences the signed-rank test sees."""
    a, b = _as_costs(a), _as_costs(b)
    finite = np.concatenate([a[np.isfinite(a)], b[np.isfinite(b)]])
    # a stand-in for +inf whose differences outrank every finite difference (same ranks as inf)
    big = finite.max() + np.ptp(finite) + 1.0 if finite.size else 1.0
    d = np.where(np.isinf(a), big, a) - np.where(np.isinf(b), big, b)
    d = np.round(d, COST_DECIMALS)  # differences equal but for rounding tie, as costs do
    return d[d != 0]


def paired_test(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value; pairs of equal cost (both failed) are dropped."""
    return signed_rank_p(paired_differences(a, b))


def unpaired_test(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Mann-Whitney U p-value on costs with failures as +inf."""
    a, b = _as_costs(a), _as_costs(b)
    if a.size == 0 or b.size == 0:
        return float("nan")
    if np.all(np.concatenate([a, b]) == a[0]):
        return 1.0
    return rank_sum_p(a, b)


# -- what the trials can decide ----------------------------------------------------------------
MAX_TRIALS_NEEDED = 100_000  # a search bound, never reached for a family of a few hundred pairs


@functools.lru_cache(maxsize=1024)
def min_paired_p(n: int) -> float:
    """The smallest p `paired_test` can return from n non-zero differences: every difference of
    one sign (2 / 2^n with the exact distribution, whatever the ties)."""
    return signed_rank_p(np.ones(n)) if n > 0 else 1.0


@functools.lru_cache(maxsize=1024)
def min_unpaired_p(n_a: int, n_b: int) -> float:
    """The smallest p `unpaired_test` can return for samples of n_a and n_b: complete separation
    (2 / C(n_a + n_b, n_a) with the exact distribution)."""
    if n_a == 0 or n_b == 0:
        return float("nan")
    return rank_sum_p(np.zeros(n_a), np.ones(n_b))


def holm_floor(min_p: np.ndarray) -> np.ndarray:
    """The smallest Holm-adjusted p each test of a family can reach, from each test's smallest
    attainable p: at least m x the family's smallest (Holm's first step multiplies the smallest p
    by m) and at least its own. Exact when the tests share one sample size (all at their extreme
    at once). NaN entries are not in the family."""
    p = np.asarray(min_p, dtype=float)
    ok = np.isfinite(p)
    out = np.full_like(p, np.nan)
    if ok.any():
        out[ok] = np.minimum(1.0, np.maximum(ok.sum() * p[ok].min(), p[ok]))
    return out


def trials_needed(min_p: Callable[[int], float], family: int, alpha: float = 0.05) -> int:
    """The smallest n at which m x min_p(n) < alpha: below it no test of a Holm family of m can
    be significant, whatever the data."""
    n = 1
    while family * min_p(n) >= alpha:
        n += 1
        if n > MAX_TRIALS_NEEDED:
            raise ValueError(f"no sample size up to {MAX_TRIALS_NEEDED} reaches alpha {alpha}")
    return n


# the smallest p of each pairwise test at n trials (paired: non-zero differences; unpaired: n per
# planner), for the number of trials a Holm family needs
MIN_P: dict[str, Callable[[int], float]] = {"wilcoxon": min_paired_p,
                                            "mann-whitney": lambda n: min_unpaired_p(n, n)}


def summarise(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per (world, planner): success with Wilson CI, length statistics, time, gap."""
    rows = []
    for (world, planner), g in trials.groupby(["world", "planner"], sort=False):
        ok = g["success"].to_numpy(bool)
        km = g.loc[ok, "length_km"].to_numpy(float)
        low, high = wilson_interval(int(ok.sum()), len(g))
        ci_low, ci_high = bootstrap_mean_ci(km)
        failures = g.loc[~ok, "status"].astype(str).value_counts()
        rows.append({
            "world": world, "planner": planner, "trials": len(g), "successes": int(ok.sum()),
            "success_rate": ok.mean(), "success_ci_low": low, "success_ci_high": high,
            "failures": ", ".join(f"{s} {n}" for s, n in failures.items()),
            "mean_km": _stat(np.mean, km), "std_km": _stat(lambda v: np.std(v, ddof=1), km, 2),
            "median_km": _stat(np.median, km), "best_km": _stat(np.min, km),
            "worst_km": _stat(np.max, km), "mean_ci_low_km": ci_low, "mean_ci_high_km": ci_high,
            "median_time_s": _stat(np.median, g["planning_time_s"].dropna().to_numpy(float)),
            "median_cpu_time_s": _stat(np.median, g["cpu_time_s"].dropna().to_numpy(float)),
            **_flyable(g), **_ocean(g, ok), **_scored(g, ok),
        })
    summary = pd.DataFrame(rows)
    summary["gap_to_optimum_pct"] = _gaps(trials, summary)
    return summary


def flyable_successes(trials: pd.DataFrame) -> pd.Series:
    """Trials whose path reaches the goal exactly, is collision-free and passes the flyability
    check: the successes of `limits = "enforce"`, whatever mode the trials ran in."""
    if "flyable" not in trials.columns:
        return pd.Series(False, index=trials.index)
    exact = trials["status"].astype(str) == "exact"
    free = trials["collision_free"].fillna(False).astype(bool)
    return exact & free & trials["flyable"].fillna(False).astype(bool)


def _flyable(g: pd.DataFrame) -> dict[str, float]:
    """Flyable successes over all trials of the group (NaN for runs made before the check)."""
    if "flyable" not in g.columns:
        return {"flyable": np.nan, "flyable_rate": np.nan}
    k = int(flyable_successes(g).sum())
    return {"flyable": k, "flyable_rate": k / len(g) if len(g) else np.nan}


def _ocean(g: pd.DataFrame, ok: np.ndarray) -> dict[str, float]:
    """Mean travel time (h) and energy (kJ) of the successful trials' paths (NaN without them)."""
    out = {}
    for column, key, unit in (("travel_time_s", "mean_travel_time_h", 3600.0),
                              ("energy_j", "mean_energy_kj", 1000.0)):
        values = g.loc[ok, column].to_numpy(float) if column in g.columns else np.zeros(0)
        values = values[np.isfinite(values)]
        out[key] = float(values.mean()) / unit if values.size else np.nan
    return out


SCORE_COLUMNS = ("score_travel_time_s", "score_energy_j", "score_reached")


def score_fields(g: pd.DataFrame) -> list[str]:
    """The second current fields (`--score-currents`) the trials' paths were scored in, with
    their parameters where the run's configuration gives them (`data.with_field_texts`)."""
    if not all(c in g.columns for c in SCORE_COLUMNS):
        return []
    column = "score_field" if "score_field" in g.columns else "score_currents"
    if column not in g.columns:
        return []
    return [f for f in dict.fromkeys(g[column].fillna("").astype(str)) if f]


def shows_scores(trials: pd.DataFrame) -> bool:
    """Whether the trials' paths were also scored in a second current field."""
    return bool(score_fields(trials))


def _scored(g: pd.DataFrame, ok: np.ndarray) -> dict[str, Any]:
    """The successful trials' paths flown in the second field: how many still reach the goal
    there, and the mean travel time (h) and energy (kJ) of those. Trials scored in different
    fields (runs combined) are not pooled: NaN, and `score_fields` says how many there were."""
    fields = score_fields(g)
    if not fields:
        return {}
    reached = ok & g["score_reached"].fillna(False).astype(bool).to_numpy()
    time_s = g["score_travel_time_s"].to_numpy(float)
    energy = g["score_energy_j"].to_numpy(float)
    one = len(fields) == 1

    def mean(values: np.ndarray, unit: float) -> float:
        kept = values[reached & np.isfinite(values)]
        return float(kept.mean()) / unit if one and kept.size else np.nan

    return {
        "score_field": " / ".join(fields), "score_fields": len(fields),
        "score_reached": int(reached.sum()) if one else np.nan,
        "mean_score_travel_time_h": mean(time_s, 3600.0), "mean_score_energy_kj": mean(energy, 1000.0),
    }


def shows_currents(trials: pd.DataFrame) -> bool:
    """Whether tables should show travel time and energy: the trials ran in currents, under a
    cost other than length or were scored in a second field, and recorded them."""
    if "travel_time_s" not in trials.columns or not np.isfinite(trials["travel_time_s"].to_numpy(float)).any():
        return False
    currents = set(trials["currents"].astype(str)) - {"none", ""} if "currents" in trials else set()
    costs = set(trials["cost_name"].astype(str)) - {"length", ""} if "cost_name" in trials else set()
    return bool(currents or costs or shows_scores(trials))


def _stat(fn, values: np.ndarray, minimum: int = 1) -> float:
    return float(fn(values)) if values.size >= minimum else float("nan")


def _gaps(trials: pd.DataFrame, summary: pd.DataFrame) -> np.ndarray:
    """Mean of the harness's per-trial `gap_to_optimum` over successful trials, in percent.

    The column is the one definition of the gap (bench.reference): cost over the reference
    lattice optimum of the same world, minus one; negative for a planner that beats the lattice.
    """
    if "gap_to_optimum" not in trials.columns:
        return np.full(len(summary), np.nan)
    ok = trials[trials["success"]]
    mean = ok.groupby(["world", "planner"], sort=False)["gap_to_optimum"].mean()
    return np.array([100.0 * mean.get((w, p), np.nan) for w, p in
                     zip(summary["world"], summary["planner"], strict=True)], dtype=float)


def _shares_seeds(ga: pd.DataFrame, gb: pd.DataFrame) -> bool:
    sa, sb = ga["seed"], gb["seed"]
    return sa.is_unique and sb.is_unique and set(sa) == set(sb) and len(sa) >= 2


def compare(
    trials: pd.DataFrame, metric: str = "length_km", world_col: str = "world"
) -> pd.DataFrame:
    """All planner pairs per world: Wilcoxon when seeds match one to one, Mann-Whitney otherwise.

    The cost of a failed trial is +inf for `metric`; Holm's correction runs over the pairs of one
    world (one family per world and metric). Beside each p: `informative` (the non-zero paired
    differences the signed-rank test sees, or both sample sizes), `p_min` (the smallest p the test
    can give with them), `p_holm_min` (the smallest Holm p the pair can reach in its family),
    `decidable` (that is below ALPHA) and `trials_needed` (the trials per planner, or non-zero
    paired differences, at which the family can first reach significance).
    """
    rows = []
    for world, gw in trials.groupby(world_col, sort=False):
        planners = list(dict.fromkeys(gw["planner"]))
        for i, pa in enumerate(planners):
            for pb in planners[i + 1:]:
                rows.append(_compare_pair(world, gw[gw["planner"] == pa],
                                          gw[gw["planner"] == pb], metric))
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    by_world = out.groupby("world", sort=False)
    out["p_holm"] = by_world["p_value"].transform(lambda p: holm(p.to_numpy()))
    out["p_holm_min"] = by_world["p_min"].transform(lambda p: holm_floor(p.to_numpy()))
    family = by_world["p_value"].transform(lambda p: int(np.isfinite(p.to_numpy()).sum()))
    out["decidable"] = out["p_holm_min"] < ALPHA
    out["trials_needed"] = [trials_needed(MIN_P[test], int(m), ALPHA)
                            for test, m in zip(out["test"], family, strict=True)]
    return out



def _costs(g: pd.DataFrame, metric: str) -> np.ndarray:
    # equal to a millionth of the unit (1 mm of a km length) is a tie: two planners that find the
    # same path must not be ranked by floating-point noise
    values = np.round(g[metric].to_numpy(float), COST_DECIMALS)
    values[~g["success"].to_numpy(bool)] = np.nan
    return values


def _compare_pair(world: Hashable, ga: pd.DataFrame, gb: pd.DataFrame, metric: str) -> dict:
    paired = _shares_seeds(ga, gb)
    if paired:
        gb = gb.set_index("seed").loc[ga["seed"]].reset_index()
    a, b = _costs(ga, metric), _costs(gb, metric)
    fa, fb = ~np.isfinite(a), ~np.isfinite(b)
    effect = a12(_as_costs(a), _as_costs(b))
    informative = paired_differences(a, b).size if paired else len(a) + len(b)
    return {
        "world": world, "planner_a": ga["planner"].iloc[0], "planner_b": gb["planner"].iloc[0],
        "metric": metric, "test": "wilcoxon" if paired else "mann-whitney",
        "n_a": len(a), "n_b": len(b), "failed_a": int(fa.sum()), "failed_b": int(fb.sum()),
        "both_failed": int((fa & fb).sum()) if paired else 0,
        "median_a": _stat(np.median, a[~fa]), "median_b": _stat(np.median, b[~fb]),
        "p_value": paired_test(a, b) if paired else unpaired_test(a, b),
        "informative": informative,
        "p_min": min_paired_p(informative) if paired else min_unpaired_p(len(a), len(b)),
        "a12": effect, "cliffs_delta": 2 * effect - 1, "effect": a12_magnitude(effect),
    }
