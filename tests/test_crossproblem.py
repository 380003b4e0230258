"""Cross-problem statistics: checked against scipy and scikit-posthocs called directly on the same
data, against hand-computed small cases (performance profile, ERT, ECDF), and with hypothesis for
the properties that must hold whatever the trials (failures are never dropped)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
import scikit_posthocs as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from bench.errors import UsageError
from bench.report.crossproblem import (
    critical_difference,
    ert,
    hitting_times,
    min_friedman_p,
    min_posthoc_p,
    performance_profile,
    performance_ratios,
    profile_at,
    rank_test,
    runtime_ecdf,
    scores,
    success_by_stratum,
)
from bench.report.crossview import friedman_text, pairs_display, posthoc_text
from bench.report.synthetic import suite_trials


def _trials(rows: list[tuple]) -> pd.DataFrame:
    """(problem, planner, trial, cost or None, time, checks, optimum) -> declared runs columns."""
    out = []
    for problem, planner, trial, cost, time, checks, optimum in rows:
        ok = cost is not None
        out.append({"problem": problem, "planner": planner, "trial": trial, "seed": trial,
                    "success": ok, "status": "exact" if ok else "failed",
                    "cost": cost if ok else np.nan,
                    "gap_to_optimum": cost / optimum - 1 if ok else np.nan,
                    "planning_time_s": time, "cpu_time_s": time,
                    "point_checks": checks, "segment_checks": 0})
    return pd.DataFrame(out)


@pytest.fixture(scope="module")
def synthetic():
    problems = [(f"p{i:02d}", ("easy", "medium", "hard")[i % 3], 10000.0 + 500 * i)
                for i in range(15)]
    return suite_trials(problems, trials=4, seed=3), {p: s for p, s, _ in problems}


# -- ranks, Friedman, post-hoc against the libraries ---------------------------------------------------
def _pivot(trials: pd.DataFrame) -> pd.DataFrame:
    """The test's own block matrix: median cost per problem and planner, failures as +inf."""
    t = trials.assign(v=np.where(trials["success"], trials["cost"], np.inf))
    return t.pivot_table(index="problem", columns="planner", values="v", aggfunc="median",
                         sort=False)


@pytest.mark.parametrize("posthoc", ["nemenyi", "holm"])
def test_rank_test_matches_scipy_and_scikit_posthocs(synthetic, posthoc):
    trials, _ = synthetic
    test = rank_test(scores(trials), posthoc)
    block = _pivot(trials)
    chi2, p = stats.friedmanchisquare(*[block[c].to_numpy() for c in block.columns])
    assert test.statistic == pytest.approx(chi2) and test.pvalue == pytest.approx(p)
    ranks = block.rank(axis=1)  # pandas' average ranks: ties (failures) share theirs
    assert dict(test.mean_ranks) == pytest.approx(dict(ranks.mean()))
    if posthoc == "nemenyi":
        expected = sp.posthoc_nemenyi_friedman(block)
    else:
        expected = sp.posthoc_siegel_friedman(block, p_adjust="holm")
    got = test.pvalues.loc[expected.index, expected.columns]
    np.testing.assert_allclose(got.to_numpy(), expected.to_numpy(), rtol=1e-12)


def test_friedman_and_nemenyi_by_hand_formulas(synthetic):
    trials, _ = synthetic
    table = scores(trials)
    test = rank_test(table, "nemenyi")
    n, k = table.shape
    r = stats.rankdata(table.to_numpy(), axis=1)
    mean = r.mean(axis=0)
    # Friedman with the tie correction (Conover): scipy's definition
    ties = sum(((np.unique(row, return_counts=True)[1] ** 3) - np.unique(row, return_counts=True)[1]).sum()
               for row in r)
    chi2 = 12 * n / (k * (k + 1)) * ((mean - (k + 1) / 2) ** 2).sum() / (1 - ties / (n * k * (k * k - 1)))
    assert test.statistic == pytest.approx(chi2)
    f = (n - 1) * chi2 / (n * (k - 1) - chi2)
    assert test.iman_davenport == pytest.approx(f)
    # Nemenyi: |Ri - Rj| / sqrt(k(k+1)/(6n)) * sqrt(2) is a studentized range with k groups
    names = list(table.columns)
    i, j = 0, 1
    q = abs(mean[i] - mean[j]) / math.sqrt(k * (k + 1) / (6 * n)) * math.sqrt(2)
    assert test.pvalues.loc[names[i], names[j]] == pytest.approx(
        stats.studentized_range.sf(q, k, np.inf), rel=1e-6)


def test_critical_difference_matches_demsar_table():
    # Demsar (2006), Table 5(a): q_0.05 = 2.343 (k=3), 2.569 (k=4), 2.728 (k=5)
    for k, q in ((3, 2.343), (4, 2.569), (5, 2.728)):
        assert critical_difference(k, 24) == pytest.approx(q * math.sqrt(k * (k + 1) / 144), abs=2e-3)


def test_failures_rank_last_and_tied():
    rows = [("a", "p", 1, 100.0, 1, 1, 100.0), ("a", "q", 1, None, 1, 1, 100.0),
            ("a", "r", 1, None, 1, 1, 100.0), ("b", "p", 1, None, 1, 1, 100.0),
            ("b", "q", 1, 101.0, 1, 1, 100.0), ("b", "r", 1, 102.0, 1, 1, 100.0)]
    test = rank_test(scores(_trials(rows)))
    assert test.ranks.loc["a"].tolist() == [1.0, 2.5, 2.5]
    assert test.ranks.loc["b"].tolist() == [3.0, 1.0, 2.0]


# -- what the problems can decide -----------------------------------------------------------------------
def _weak_orders(k: int) -> list[tuple[float, ...]]:
    """Every ranking of k planners on one problem, ties (shared failures) included."""
    return sorted({tuple(stats.rankdata(v)) for v in itertools.product(range(k), repeat=k)})


@pytest.mark.parametrize(("n", "k"), [(2, 3), (3, 3)])
def test_min_friedman_p_is_the_smallest_of_any_outcome(n, k):
    """Every table of rankings (ties included) through scipy's Friedman test: none goes below
    `min_friedman_p`, which the concordant table reaches: chi2 = n (k - 1)."""
    smallest = 1.0
    for table in itertools.product(_weak_orders(k), repeat=n):
        v = np.array(table)
        if (v == v[:, :1]).all():
            continue  # every problem a full tie: scipy refuses, rank_test reports p = 1
        smallest = min(smallest, stats.friedmanchisquare(*v.T).pvalue)
    assert smallest == pytest.approx(min_friedman_p(n, k), rel=1e-9)
    assert min_friedman_p(n, k) == pytest.approx(stats.chi2.sf(n * (k - 1), k - 1))


def _siegel_holm(ranks: np.ndarray) -> float:
    """The smallest Holm-adjusted p of Friedman z-tests (Garcia and Herrera 2008), by hand."""
    n, k = ranks.shape
    mean = ranks.mean(axis=0)
    z = np.abs(mean[:, None] - mean[None, :])[np.triu_indices(k, 1)] / math.sqrt(k * (k + 1) / (6 * n))
    p = np.sort(2 * stats.norm.sf(z))
    return float(min(1.0, len(p) * p[0]))


@pytest.mark.parametrize("posthoc", ["nemenyi", "holm"])
def test_min_posthoc_p_is_the_smallest_of_any_outcome(posthoc):
    """Every table of rankings of 3 planners on 2 problems: scikit-posthocs' Nemenyi, and the
    Holm z-tests by hand (scikit-posthocs' own are checked against those above), never go below
    `min_posthoc_p`."""
    n, k = 2, 3
    smallest = 1.0
    for table in itertools.product(_weak_orders(k), repeat=n):
        v = np.array(table)
        if posthoc == "holm":
            smallest = min(smallest, _siegel_holm(v))
            continue
        p = sp.posthoc_nemenyi_friedman(pd.DataFrame(v)).to_numpy(float)
        smallest = min(smallest, p[~np.eye(k, dtype=bool)].min())
    assert smallest == pytest.approx(min_posthoc_p(n, k, posthoc), rel=1e-9)


def test_two_problems_are_too_few_to_decide_and_the_report_says_so():
    """3 planners ranked alike on 2 problems: Friedman p = e^-2 = 0.135 at best, 3 problems
    needed (e^-3 = 0.0498); the post-hoc cannot part any pair either. Tables, text, CLI."""
    rows = [(p, planner, 1, cost, 1.0, 10, 100.0) for p in ("a", "b")
            for planner, cost in (("x", 100.0), ("y", 110.0), ("z", 120.0))]
    trials = _trials(rows)
    test = rank_test(scores(trials))
    assert test.pvalue == pytest.approx(math.exp(-2)) == pytest.approx(test.pvalue_min)
    assert not test.decidable and test.problems_needed == 3
    needed = next(n for n in range(2, 30) if min_posthoc_p(n, 3) < 0.05)
    assert not test.posthoc_decidable and test.posthoc_problems_needed == needed
    verdicts = set(pairs_display(test)["Verdict"])
    assert verdicts == {f"too few problems to decide (need at least {needed})"}
    assert "too few problems to decide (need at least 3)" in friedman_text(test)
    assert f"too few problems to decide (need at least {needed})" in posthoc_text(test)
    from rich.console import Console

    from bench import cli

    console = Console(width=200, record=True)
    original, cli.out = cli.out, console
    try:
        cli.print_suite_tables(trials.assign(world="w", error=""))
    finally:
        cli.out = original
    assert "too few problems to decide (need at least 3)" in " ".join(console.export_text().split())


def test_enough_problems_with_a_real_difference_are_significant(synthetic):
    """15 problems of the synthetic suite: Friedman and the post-hoc can decide, and do."""
    trials, _ = synthetic
    test = rank_test(scores(trials))
    assert test.decidable and test.posthoc_decidable and test.pvalue < 0.05
    shown = pairs_display(test)
    assert "A ranks better" in set(shown["Verdict"])
    assert not any(v.startswith("too few") for v in shown["Verdict"])
    assert "too few" not in friedman_text(test) + posthoc_text(test)


# -- performance profiles, by hand ---------------------------------------------------------------------
def test_performance_profile_hand_computed():
    # three problems; on c nobody succeeds
    rows = [("a", "p", 1, 100.0, 1, 1, 100.0), ("a", "q", 1, 150.0, 1, 1, 100.0),
            ("b", "p", 1, None, 1, 1, 100.0), ("b", "q", 1, 200.0, 1, 1, 100.0),
            ("c", "p", 1, None, 1, 1, 100.0), ("c", "q", 1, None, 1, 1, 100.0)]
    ratios = performance_ratios(scores(_trials(rows)))
    assert ratios.loc["a"].tolist() == [1.0, 1.5]
    assert ratios.loc["b"].tolist() == [math.inf, 1.0]
    assert ratios.loc["c"].tolist() == [math.inf, math.inf]
    at = profile_at(ratios, [1.0, 1.4, 1.5, 1e9])
    assert at["p"].tolist() == pytest.approx([1 / 3, 1 / 3, 1 / 3, 1 / 3])
    assert at["q"].tolist() == pytest.approx([1 / 3, 1 / 3, 2 / 3, 2 / 3])
    profile = performance_profile(ratios)
    assert sorted(profile["tau"].unique()) == [1.0, 1.5]


def test_median_over_trials_fails_a_problem_once_half_the_trials_failed():
    rows = [("a", "p", 1, 100.0, 1, 1, 100.0), ("a", "p", 2, None, 1, 1, 100.0),
            ("a", "p", 3, None, 1, 1, 100.0), ("a", "q", 1, 120.0, 1, 1, 100.0),
            ("a", "q", 2, 110.0, 1, 1, 100.0), ("a", "q", 3, None, 1, 1, 100.0)]
    table = scores(_trials(rows))
    assert table.loc["a", "p"] == math.inf and table.loc["a", "q"] == 120.0
    assert scores(_trials(rows), aggregate="mean").loc["a", "q"] == math.inf


# -- fixed-target runtimes, by hand --------------------------------------------------------------------
def test_ert_counts_the_budgets_of_unsuccessful_runs():
    # optimum 100: gaps 0.5 %, 3 %, failure; times 10, 20, 100 s
    rows = [("a", "p", 1, 100.5, 10.0, 1000, 100.0), ("a", "p", 2, 103.0, 20.0, 3000, 100.0),
            ("a", "p", 3, None, 100.0, 9000, 100.0)]
    hits = hitting_times(_trials(rows), targets=(0.05, 0.01, 0.001), resource="time")
    e = ert(hits).set_index("target")["ert"]
    assert e[0.05] == pytest.approx((10 + 20 + 100) / 2)
    assert e[0.01] == pytest.approx((10 + 20 + 100) / 1)  # run 2 misses 1 %: its 20 s count
    assert e[0.001] == math.inf
    effort = ert(hitting_times(_trials(rows), targets=(0.05,), resource="effort"))
    assert effort["ert"].iloc[0] == pytest.approx((1000 + 3000 + 9000) / 2)


def test_ecdf_hand_computed_and_unreached_runs_stay_in_the_denominator():
    rows = [("a", "p", 1, 100.5, 10.0, 1, 100.0), ("a", "p", 2, 103.0, 20.0, 1, 100.0),
            ("a", "p", 3, None, 100.0, 1, 100.0)]
    hits = hitting_times(_trials(rows), targets=(0.05, 0.01), resource="time")
    curve = runtime_ecdf(hits, grid=np.array([5.0, 10.0, 20.0, 1000.0]))
    # six (target, trial) pairs: reached are (5 %: 10 s, 20 s) and (1 %: 10 s)
    assert curve["fraction"].tolist() == pytest.approx([0, 2 / 6, 3 / 6, 3 / 6])


def test_progress_samples_give_the_first_hitting_time():
    rows = [("a", "p", 1, 101.0, 10.0, 1, 100.0)]
    progress = pd.DataFrame({"problem": "a", "planner": "p", "trial": 1,
                             "time_s": [1.0, 4.0, 9.0], "best_cost": [130.0, 104.0, 101.0]})
    hits = hitting_times(_trials(rows), targets=(0.1, 0.05, 0.02), resource="time",
                         progress=progress).set_index("target")
    assert hits.loc[0.1, "runtime"] == 4.0 and hits.loc[0.05, "runtime"] == 4.0
    assert hits.loc[0.02, "runtime"] == 9.0


# -- properties whatever the trials ----------------------------------------------------------------------
@st.composite
def random_trials(draw):
    n_problems = draw(st.integers(2, 5))
    planners = ["p", "q", "r"][: draw(st.integers(2, 3))]
    n_trials = draw(st.integers(1, 3))
    rows = []
    for i in range(n_problems):
        for planner in planners:
            for t in range(1, n_trials + 1):
                ok = draw(st.booleans())
                cost = draw(st.floats(100.0, 200.0)) if ok else None
                rows.append((f"x{i}", planner, t, cost, draw(st.floats(0.01, 10.0)),
                             draw(st.integers(0, 10_000)), 100.0))
    return _trials(rows)


@settings(max_examples=40, deadline=None)
@given(random_trials())
def test_failures_are_never_dropped(trials):
    strata = {p: "easy" for p in trials["problem"].unique()}
    success = success_by_stratum(trials, strata).set_index(["stratum", "planner"])
    for planner, g in trials.groupby("planner"):
        assert success.loc[("all", planner), "trials"] == len(g)
        assert success.loc[("all", planner), "successes"] == int(g["success"].sum())
    table = scores(trials)
    ratios = performance_ratios(table)
    solved = np.isfinite(table.to_numpy())
    assert np.array_equal(np.isfinite(ratios.to_numpy()), solved)
    at_inf = profile_at(ratios, [1e300]).iloc[0].to_numpy()
    np.testing.assert_allclose(at_inf, solved.mean(axis=0))
    assert (ratios.to_numpy()[solved] >= 1.0).all()
    k = table.shape[1]
    ranks = rank_test(table).ranks.to_numpy()
    np.testing.assert_allclose(ranks.sum(axis=1), k * (k + 1) / 2)
    for row, rank in zip(table.to_numpy(), ranks, strict=True):
        failed = ~np.isfinite(row)
        if failed.any():  # failures share the last places
            assert np.allclose(rank[failed], k - (failed.sum() - 1) / 2)
    hits = hitting_times(trials, targets=(0.5, 0.1))
    assert len(hits) == 2 * len(trials)
    assert not hits.loc[~np.repeat(trials["success"].to_numpy()[None], 2, 0).ravel(), "reached"].any()
    e = ert(hits)
    assert ((e["successes"] == 0) == np.isinf(e["ert"])).all()


# -- mistakes ---------------------------------------------------------------------------------------
def test_mistakes_are_usage_errors(synthetic):
    trials, strata = synthetic
    with pytest.raises(UsageError, match="lack column"):
        scores(trials.drop(columns=["segment_checks"]))
    with pytest.raises(UsageError, match="suite run"):
        scores(trials.assign(problem=""))
    with pytest.raises(UsageError, match="no trial on problem"):
        scores(trials[~((trials["problem"] == "p00") & (trials["planner"] == "aco"))])
    with pytest.raises(UsageError, match="wrong suite"):
        success_by_stratum(trials, {"p00": "easy"})
    with pytest.raises(UsageError, match="unknown resource"):
        hitting_times(trials, resource="energy")
    with pytest.raises(UsageError, match="post-hoc"):
        rank_test(scores(trials), "tukey")


def test_view_writes_tables_figures_and_a_plotly_free_fragment(synthetic, tmp_path):
    from bench.report.crossview import cross_problem_view, view_fragments, write_cross_problem

    trials, strata = synthetic
    view = cross_problem_view(trials, strata)
    pngs = write_cross_problem(view, tmp_path)
    for name in ("success_strata", "performance_profile", "ecdf_time", "ecdf_effort",
                 "critical_difference"):
        assert pngs[name].is_file() and pngs[name].with_suffix(".svg").is_file()
    assert (tmp_path / "tables" / "posthoc_nemenyi.csv").is_file()
    html, md = view_fragments(view, pngs, tmp_path)
    assert html.count("<svg") == 5 and "plotly" not in html.lower()
    assert "Friedman" in md and "figures/critical_difference.png" in md
