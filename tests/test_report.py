"""The comparison report: numbers checked against independent computations, files, browser."""

from __future__ import annotations

import html.parser
import itertools
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from bench.errors import UsageError
from bench.report import build_report, load_results
from bench.report import stats as rs
from bench.report.curves import bands, representative_paths
from bench.report.synthetic import write_results
from bench.report.tables import pairwise_display, table2, to_latex

ARTIFACTS = Path(__file__).parent / "artifacts"


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_results(tmp_path_factory.mktemp("r") / "20240501-120000-paper")


@pytest.fixture(scope="module")
def report(run: Path) -> Path:
    return build_report([run])


# ---------------------------------------------------------------- statistics


@given(st.integers(0, 60), st.integers(1, 60))
def test_wilson_matches_scipy(k: int, n: int) -> None:
    k = min(k, n)
    ci = sps.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert rs.wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)


def _holm_brute(p: list[float]) -> list[float]:
    m, order = len(p), sorted(range(len(p)), key=lambda i: p[i])
    out = [0.0] * m
    for rank, i in enumerate(order):
        out[i] = min(1.0, max((m - j) * p[order[j]] for j in range(rank + 1)))
    return out


@given(st.lists(st.floats(0, 1), min_size=1, max_size=12))
def test_holm_matches_definition(p: list[float]) -> None:
    assert rs.holm(np.array(p)) == pytest.approx(_holm_brute(p))


cost_lists = st.lists(st.one_of(st.floats(1, 100), st.just(float("nan"))), min_size=1, max_size=9)


@given(cost_lists, cost_lists)
def test_a12_against_pairs(a: list[float], b: list[float]) -> None:
    fa = [np.inf if np.isnan(x) else x for x in a]
    fb = [np.inf if np.isnan(x) else x for x in b]
    wins = sum((x < y) + 0.5 * (x == y) for x in fa for y in fb)
    assert rs.a12(np.array(fa), np.array(fb)) == pytest.approx(wins / (len(a) * len(b)))
    assert rs.a12(np.array(fa), np.array(fb)) + rs.a12(np.array(fb), np.array(fa)) == pytest.approx(
        1
    )


_cents = st.integers(100, 5000).map(lambda v: v / 100)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        # costs on a 0.01 grid: a stand-in of 1e12 keeps their differences exact in floating point
        st.tuples(_cents, _cents, st.booleans(), st.booleans()),
        min_size=6,
        max_size=12,
    )
)
def test_paired_test_treats_failures_as_worst(rows: list[tuple[float, float, bool, bool]]) -> None:
    """The p-value must not depend on the number a failure is replaced by, only on its rank."""
    a = np.array([np.nan if fa else x for x, _, fa, _ in rows])
    b = np.array([np.nan if fb else y for _, y, _, fb in rows])
    p = rs.paired_test(a, b)
    for stand_in in (1e6, 1e12):
        assert rs.paired_test(np.nan_to_num(a, nan=stand_in), np.nan_to_num(b, nan=stand_in)) == p
    assert 0 <= p <= 1


def test_paired_test_without_failures_is_wilcoxon() -> None:
    a = np.array([31.2, 30.1, 33.5, 29.9, 32.2, 31.7, 30.4, 34.0])
    b = np.array([33.0, 31.0, 33.1, 32.5, 35.8, 31.9, 33.3, 36.5])
    assert rs.paired_test(a, b) == pytest.approx(sps.wilcoxon(a - b).pvalue)
    assert rs.paired_test(a, b) == pytest.approx(2 * 3 / 2**8)  # W+ = 2: {}, {1}, {2} of 256


def test_unpaired_test_matches_mann_whitney() -> None:
    a, b = np.array([3.0, 4.0, np.nan, 5.0]), np.array([1.0, 2.0, 2.5])
    expected = sps.mannwhitneyu([3, 4, np.inf, 5], [1, 2, 2.5]).pvalue
    assert rs.unpaired_test(a, b) == pytest.approx(expected)


def test_bootstrap_is_seeded_and_close_to_scipy() -> None:
    x = np.random.default_rng(3).normal(30, 2, 10)
    ci = rs.bootstrap_mean_ci(x)
    assert ci == rs.bootstrap_mean_ci(x)
    ref = sps.bootstrap((x,), np.mean, method="percentile", random_state=1).confidence_interval
    assert ci[0] < x.mean() < ci[1]
    assert ci == pytest.approx((ref.low, ref.high), abs=0.25)


# ---------------------------------------------------------------- what the trials can decide


def _signed_rank_brute(d: np.ndarray) -> float:
    """Two-sided signed-rank p over all 2^n sign patterns of the ranks of |d| (average ranks)."""
    ranks = sps.rankdata(np.abs(d))
    observed = ranks[d > 0].sum()
    signs = np.array(list(itertools.product([0, 1], repeat=d.size)), dtype=bool)
    sums = (signs * ranks).sum(axis=1)
    tail = min((sums <= observed + 1e-9).mean(), (sums >= observed - 1e-9).mean())
    return min(1.0, 2 * tail)


def _rank_sum_brute(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided rank-sum p over every split of the pooled values (average ranks)."""
    ranks = sps.rankdata(np.concatenate([a, b]))
    observed = ranks[: a.size].sum()
    sums = np.array([ranks[list(c)].sum() for c in itertools.combinations(range(ranks.size), a.size)])
    tail = min((sums <= observed + 1e-9).mean(), (sums >= observed - 1e-9).mean())
    return min(1.0, 2 * tail)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 4), st.booleans()), min_size=1, max_size=10))
def test_signed_rank_is_the_exact_distribution_given_the_ties(rows: list[tuple[int, bool]]) -> None:
    """Tied magnitudes (a deterministic planner's constant difference) get the exact conditional
    distribution, checked by enumerating every sign pattern; without ties it is scipy's exact."""
    d = np.array([m if up else -m for m, up in rows], dtype=float)
    assert rs.signed_rank_p(d) == pytest.approx(_signed_rank_brute(d), abs=1e-12)
    distinct = np.arange(1.0, d.size + 1) * np.sign(d)
    assert rs.signed_rank_p(distinct) == pytest.approx(sps.wilcoxon(distinct, method="exact").pvalue, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 3), min_size=1, max_size=6), st.lists(st.integers(0, 3), min_size=1, max_size=6))
def test_rank_sum_is_the_exact_distribution_given_the_ties(a: list[int], b: list[int]) -> None:
    fa, fb = np.array(a, dtype=float), np.array(b, dtype=float)
    assert rs.rank_sum_p(fa, fb) == pytest.approx(_rank_sum_brute(fa, fb), abs=1e-12)
    pooled = np.random.default_rng(len(a) * 7 + len(b)).permutation(len(a) + len(b)).astype(float)
    x, y = pooled[: len(a)], pooled[len(a):]
    assert rs.rank_sum_p(x, y) == pytest.approx(sps.mannwhitneyu(x, y, method="exact").pvalue, abs=1e-12)


def test_large_samples_use_the_normal_approximation() -> None:
    d = np.random.default_rng(0).normal(0.3, 1.0, 80)
    assert rs.signed_rank_p(d) == pytest.approx(sps.wilcoxon(d, method="asymptotic").pvalue)
    a, b = np.random.default_rng(1).normal(0, 1, (2, 40))
    assert rs.rank_sum_p(a, b) == pytest.approx(sps.mannwhitneyu(a, b, method="asymptotic").pvalue)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_min_paired_p_is_the_smallest_p_of_any_outcome(n: int) -> None:
    """Every sign pattern over every pattern of tied magnitudes (1 or 2): the smallest p that
    `paired_test` gives is `min_paired_p`, 2 / 2^n."""
    smallest = min(rs.paired_test(np.array(signs) * np.array(sizes), np.zeros(n))
                   for sizes in itertools.product([1.0, 2.0], repeat=n)
                   for signs in itertools.product([-1.0, 1.0], repeat=n))
    assert smallest == pytest.approx(rs.min_paired_p(n), abs=1e-15) == pytest.approx(2 / 2**n)


def test_min_unpaired_p_is_the_smallest_p_of_any_outcome() -> None:
    for n_a, n_b in ((2, 2), (3, 3), (2, 4), (4, 3)):
        pooled = [float(v) for v in range(n_a + n_b)]
        smallest = min(rs.unpaired_test(np.array([pooled[i] for i in chosen]),
                                        np.array([pooled[i] for i in range(n_a + n_b) if i not in chosen]))
                       for chosen in itertools.combinations(range(n_a + n_b), n_a))
        assert smallest == pytest.approx(rs.min_unpaired_p(n_a, n_b)) == pytest.approx(2 / math.comb(n_a + n_b, n_a))


def _ordered_trials(n: int, planners: int, shift: float = 1.0, noise: float = 0.0,
                    seed: int = 0) -> pd.DataFrame:
    """n paired trials (shared seeds) of planners p0 < p1 < ... by `shift` km, plus noise."""
    rng = np.random.default_rng(seed)
    rows = [{"world": "w", "planner": f"p{k}", "seed": s, "success": True,
             "length_km": 30.0 + shift * k + noise * rng.normal() + 1e-3 * s}
            for k in range(planners) for s in range(n)]
    return pd.DataFrame(rows)


def _exact_smallest_p(n: int) -> float:
    """The smallest two-sided p of the exact signed-rank distribution, by enumeration: the
    extreme rank sum over all 2^n sign patterns, independent of `bench.report.stats`."""
    sums = np.array([sum(r for r, s in zip(range(1, n + 1), signs, strict=True) if s)
                     for signs in itertools.product([0, 1], repeat=n)])
    return 2 * float((sums >= sums.max()).mean())


def test_six_paired_trials_of_three_planners_are_too_few_to_decide() -> None:
    """The issue's case: the most extreme outcome of 6 paired trials (p0 < p1 < p2 in every one)
    gives Holm p = 3 x 2/64 = 0.094 for the best pair; no outcome can reach 0.05, so the report
    says so, with N found by enumerating the exact distribution."""
    needed = next(n for n in range(1, 20) if 3 * _exact_smallest_p(n) < 0.05)
    assert needed == 7
    pairs = rs.compare(_ordered_trials(6, 3))
    assert pairs["p_value"].tolist() == pytest.approx([2 / 64] * 3)
    assert pairs["p_holm"].min() == pytest.approx(0.09375) == pytest.approx(pairs["p_holm_min"].min())
    assert (~pairs["decidable"]).all() and (pairs["trials_needed"] == needed).all()
    shown = pairwise_display(pairs)
    assert set(shown["Shorter"]) == {f"too few trials to decide (need at least {needed})"}
    assert set(shown["Smallest possible p (Holm)"]) == {"0.094"}
    # with N paired trials the same outcome is significant, and the better planner is named
    decided = pairwise_display(rs.compare(_ordered_trials(needed, 3)))
    assert list(decided["Shorter"]) == ["p0", "p0", "p1"]
    assert (pairs["test"] == "wilcoxon").all()


def test_enough_trials_with_a_real_difference_are_significant() -> None:
    """12 noisy paired trials where p1 is 1 km longer on average: decidable and significant;
    p0 against p2, the same planner twice in distribution, is not (and says so plainly)."""
    trials = _ordered_trials(12, 2, shift=1.0, noise=0.3, seed=4)
    p0 = trials[trials["planner"] == "p0"]
    twin = p0.assign(planner="p2", length_km=p0["length_km"] + np.random.default_rng(5).normal(0, 0.3, len(p0)))
    pairs = rs.compare(pd.concat([trials, twin], ignore_index=True)).set_index(["planner_a", "planner_b"])
    assert pairs["decidable"].all() and pairs["p_holm_min"].tolist() == pytest.approx([3 * 2 / 2**12] * 3)
    assert pairs.loc[("p0", "p1"), "p_holm"] < 0.05
    verdicts = pairwise_display(pairs.reset_index()).reset_index().set_index(["A", "B"])["Shorter"]
    assert verdicts[("p0", "p1")] == "p0"
    assert verdicts[("p0", "p2")] == "no significant difference"


def test_unpaired_and_equal_pairs_say_what_they_can_decide() -> None:
    """Different seeds (Mann-Whitney, 3 trials each): 2 / C(6, 3) = 0.1 cannot reach 0.05, N = 4
    per planner (2 / C(8, 4) = 0.029); two planners equal in every paired trial differ in nothing."""
    a = pd.DataFrame({"world": "w", "planner": "a", "seed": [1, 2, 3], "success": True, "length_km": [1.0, 2, 3]})
    b = pd.DataFrame({"world": "w", "planner": "b", "seed": [4, 5, 6], "success": True, "length_km": [4.0, 5, 6]})
    row = rs.compare(pd.concat([a, b])).iloc[0]
    assert row["test"] == "mann-whitney" and row["p_value"] == pytest.approx(0.1)
    assert not row["decidable"] and row["trials_needed"] == 4
    assert pairwise_display(rs.compare(pd.concat([a, b])))["Shorter"].iloc[0] == "too few trials to decide (need at least 4)"
    same = pd.concat([a, a.assign(planner="c")])
    assert pairwise_display(rs.compare(same))["Shorter"].iloc[0] == "no difference (equal in every trial)"


# ---------------------------------------------------------------- tables and comparisons


def test_table2_holds_each_trial(run: Path) -> None:
    trials = pd.read_parquet(run / "runs.parquet")
    t2 = table2(load_results([run]).trials, "paper")
    assert list(t2.columns[:3]) == ["1 time", "2 times", "3 times"]
    for row in trials.itertuples():
        cell = t2.loc[row.planner, "1 time" if row.trial == 1 else f"{row.trial} times"]
        assert (cell == pytest.approx(row.length_km)) if row.success else np.isnan(cell)
    ok = trials[trials["success"]]
    assert t2["Average"].to_dict() == pytest.approx(
        ok.groupby("planner")["length_km"].mean().to_dict()
    )
    n_aco = int(trials.loc[trials["planner"] == "aco", "success"].sum())
    assert t2.loc["aco", "Successes"] == f"{n_aco}/8"


def test_summary_counts_failures_and_gap(run: Path) -> None:
    trials = load_results([run]).trials
    s = rs.summarise(trials).set_index("planner")
    raw = pd.read_parquet(run / "runs.parquet")
    failed = raw[~raw["success"]].groupby("planner").size()
    assert (s["trials"] - s["successes"]).loc[failed.index].tolist() == failed.tolist()
    assert "timeout 2" in s.loc["rrtstar", "failures"]
    opt = raw.query("planner == 'lattice_optimum' and success")["length_km"].min()
    mean_pso = raw.query("planner == 'aco_pso' and success")["length_km"].mean()
    assert s.loc["aco_pso", "gap_to_optimum_pct"] == pytest.approx(100 * (mean_pso / opt - 1))
    assert s.loc["lattice_optimum", "gap_to_optimum_pct"] == pytest.approx(0)


def test_pairs_share_seeds_and_keep_failures(run: Path) -> None:
    pairs = rs.compare(load_results([run]).trials).set_index(["planner_a", "planner_b"])
    assert set(pairs["test"]) == {"wilcoxon"}
    row = pairs.loc[("aco", "rrtstar")]
    assert (row["failed_a"], row["failed_b"], row["n_a"]) == (3, 2, 8)
    t = load_results([run]).trials.set_index(["planner", "trial"])["success"]
    assert row["both_failed"] == int((~t["aco"] & ~t["rrtstar"]).sum()) > 0
    assert (pairs["p_holm"] >= pairs["p_value"]).all()


def test_runs_combine_with_seed_pairing_and_relabelling(tmp_path: Path) -> None:
    a = write_results(tmp_path / "a", planners=["aco", "lattice_optimum"], trials=6)
    b = write_results(tmp_path / "b", planners=["rrtstar"], trials=6)  # same root seed
    c = write_results(tmp_path / "c", planners=["aco"], trials=6, root_seed=99)
    trials = pd.read_parquet(c / "runs.parquet")
    trials["planner_params"] = '{"n_ants": 10}'  # a second aco configuration under the same label
    trials.to_parquet(c / "runs.parquet")
    results = load_results([a, b, c])
    assert sorted(results.trials["planner"].unique()) == [
        "aco",
        "aco-2",
        "lattice_optimum",
        "rrtstar",
    ]
    assert any("aco-2" in note for note in results.notes)
    pairs = rs.compare(results.trials).set_index(["planner_a", "planner_b"])
    assert pairs.loc[("aco", "rrtstar"), "test"] == "wilcoxon"  # seeds shared across folders
    assert pairs.loc[("aco", "aco-2"), "test"] == "mann-whitney"  # different root seed
    out = build_report([a, b, c], tmp_path / "combined")
    assert out == tmp_path / "combined" / "report.html"
    assert all(p in out.read_text() for p in ("aco-2", "rrtstar", "lattice_optimum"))


def test_repeated_folder_is_counted_once(run: Path) -> None:
    results = load_results([run, run])
    assert len(results.trials) == len(pd.read_parquet(run / "runs.parquet"))
    assert any("kept once" in n for n in results.notes)


def test_latex_is_booktabs_and_escaped() -> None:
    frame = pd.DataFrame({"len_km": [1.234]}, index=pd.Index(["aco_pso"], name="Planner"))
    tex = to_latex(frame, "A & B", "tab:x")
    assert all(k in tex for k in (r"\toprule", r"\midrule", r"\bottomrule", r"aco\_pso", r"A \& B"))
    assert "1.23" in tex


# ---------------------------------------------------------------- figures' data


def test_convergence_band_is_the_median_over_trials(run: Path) -> None:
    results = load_results([run])
    band = next(b for b in bands(results, "paper", "iteration") if b.planner == "aco")
    prog = pd.read_parquet(run / "progress.parquet").query("planner == 'aco' and iteration == 50")
    costs = prog["best_cost"].to_numpy()  # failed trials are inf
    i = int(np.flatnonzero(band.grid == 50)[0])
    expected = np.sort(costs)[(len(costs) - 1) // 2] / 1000  # lower median, failures included
    assert band.median[i] == pytest.approx(expected)
    assert np.isnan(band.q75[i])  # 3 of 8 trials never solved: the upper quartile is unsolved
    rrt = next(b for b in bands(results, "paper", "time_s") if b.planner == "rrtstar")
    assert np.isnan(rrt.median[0]) and np.isfinite(rrt.median[-1])


def test_best_path_is_the_shortest_trial(run: Path) -> None:
    results = load_results([run])
    paths = representative_paths(results, "paper")
    t = results.trials.query("planner == 'aco_pso' and success")
    best = paths["aco_pso"]["best"]
    length = np.linalg.norm(np.diff(best, axis=0), axis=1).sum() / 1000
    assert length == pytest.approx(t["length_km"].min())
    assert set(paths) == {"aco", "aco_pso", "lattice_optimum", "rrtstar"}


# ---------------------------------------------------------------- files


def test_report_files(report: Path) -> None:
    out = report.parent
    assert report.name == "report.html"
    for stem in ("table2_paper", "summary", "pairwise"):
        assert (out / "tables" / f"{stem}.csv").stat().st_size > 0
        assert (out / "tables" / f"{stem}.tex").read_text().count(r"\toprule") == 1
    for name in ("length", "time", "scatter", "convergence", "anytime", "seabed"):
        for ext in ("png", "svg"):
            assert (out / "figures" / f"{name}_paper.{ext}").stat().st_size > 1000
    md = (out / "report.md").read_text()
    assert "| aco_pso |" in md and "](figures/seabed_paper.png)" in md
    page = report.read_text()
    assert page.count("plotly.js v") == 1  # one inline copy of the library
    assert not re.search(r"<script[^>]+src=", page)  # nothing fetched: works offline
    assert page.count('class="plotly-graph-div"') == 6


def test_bad_folders_are_usage_errors(tmp_path: Path, run: Path) -> None:
    with pytest.raises(UsageError, match="does not exist"):
        build_report([tmp_path / "missing"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(UsageError, match="not a results folder"):
        build_report([tmp_path / "empty"])
    broken = shutil.copytree(run, tmp_path / "broken", ignore=shutil.ignore_patterns("report*", "trials.jsonl"))
    (broken / "runs.parquet").write_bytes(b"not parquet")  # and no journal to rebuild it from
    with pytest.raises(UsageError, match="corrupt"):
        build_report([broken])
    pd.read_parquet(run / "runs.parquet").iloc[:0].to_parquet(broken / "runs.parquet")
    with pytest.raises(UsageError, match="no trials"):
        build_report([broken])
    with pytest.raises(UsageError, match="at least one"):
        build_report([])


# ---------------------------------------------------------------- in a browser

ERROR_PROBE = (
    "<script>window.__errors=[];window.addEventListener('error',e=>"
    "window.__errors.push(String(e.message)));const ce=console.error;console.error="
    "(...a)=>{window.__errors.push(a.join(' '));ce(...a)};window.addEventListener('load',"
    "()=>setTimeout(()=>{document.body.setAttribute('data-errors',"
    "JSON.stringify(window.__errors))},3000));</script>"
)


class _Plots(html.parser.HTMLParser):
    """Counts, per plotly div, the rendered <svg class="main-svg"> and <canvas> inside it."""

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str | None] = []
        self.found: dict[str, dict[str, int]] = {}
        self.errors: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "body":
            self.errors = a.get("data-errors")
        owner = next((s for s in reversed(self.stack) if s), None)
        if tag == "div" and "plotly-graph-div" in (a.get("class") or ""):
            owner = a.get("id")
            self.found[owner] = {"svg": 0, "canvas": 0}
        elif owner and tag in ("svg", "canvas"):
            self.found[owner][tag] += 1
        if tag not in ("br", "img", "meta", "input", "path", "rect", "line", "circle"):
            self.stack.append(
                owner
                if tag == "div" and owner and "plotly-graph-div" in (a.get("class") or "")
                else None
            )

    def handle_endtag(self, tag: str) -> None:
        if self.stack and tag not in ("br", "img", "meta", "input"):
            self.stack.pop()


def _chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess[str]:
    cmd = [
        shutil.which("chromium") or "chromium",
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-quic",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=8000",
        *args,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(
    shutil.which("chromium") is None,
    reason="needs Debian's chromium (apt-get install -y chromium) to render the page",
)
def test_report_renders_in_chromium(report: Path, tmp_path: Path) -> None:
    probed = report.with_name("report_probe.html")
    probed.write_text(report.read_text().replace("<head>", "<head>" + ERROR_PROBE, 1))
    dom = _chromium(["--dump-dom", probed.as_uri()], tmp_path / "p1")
    parser = _Plots()
    parser.feed(dom.stdout)
    assert parser.errors == "[]", parser.errors
    assert "Uncaught" not in dom.stderr, dom.stderr[-2000:]
    assert len(parser.found) == 6
    for div, counts in parser.found.items():
        assert counts["svg"] >= 1, f"{div} has no rendered SVG"
    seabed = next(c for d, c in parser.found.items() if d.startswith("fig-seabed"))
    assert seabed["canvas"] >= 1  # the WebGL scene was created
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report.png"
    _chromium([f"--screenshot={shot}", "--window-size=1300,2400", report.as_uri()], tmp_path / "p2")
    assert shot.stat().st_size > 20_000
    probed.unlink()


def test_differences_equal_but_for_rounding_tie() -> None:
    """Two deterministic planners 1.1 km apart on every seed: the differences of their rounded
    costs are one value (not 1.1 and 1.1000000000000014), so their ranks tie as they should."""
    a = np.array([30.1, 31.1, 29.0, 40.3, 35.2])
    b = a - 1.1
    b[2] = a[2] + 1.1  # one trial the other way round
    d = rs.paired_differences(a, b)
    assert np.unique(np.abs(d)).size == 1
    assert rs.paired_test(a, b) == pytest.approx(_signed_rank_brute(np.array([1.0, 1, -1, 1, 1])))


def test_floating_point_noise_is_a_tie() -> None:
    """Two planners that find the same path (lengths equal but for rounding) are not ranked."""
    seeds = np.arange(8)
    length = 22.691661 + 0.001 * seeds
    trials = pd.DataFrame({
        "world": "w", "seed": np.tile(seeds, 2), "success": True,
        "planner": ["a"] * 8 + ["b"] * 8,
        "length_km": np.concatenate([length, length * (1 - 1e-15)]),
    })
    row = rs.compare(trials).iloc[0]
    assert row["a12"] == 0.5 and row["p_value"] == 1.0


# ---------------------------------------------------------------- maps of geographic worlds


def _degrees(label: str) -> float:
    """5°E -> 5, 12.5°S -> -12.5, 180° -> 180."""
    number = float(label.rstrip("ENSW").rstrip("\u00b0"))
    return -number if label.endswith(("S", "W")) else number


def _check_graticule(fig, geo) -> tuple[list[float], list[float]]:
    """Every graticule line is a meridian or a parallel of `geo` (its points' lon or lat are
    constant, read back through the projection), and every label on the top (longitude) and
    right (latitude) edge names the line that leaves the map there. Returns the labelled values."""
    ax = fig.axes[0]
    lines = [line for line in ax.get_lines() if line.get_gid() == "graticule"]
    assert len(lines) >= 4
    constant = {"lon": [], "lat": []}
    for line in lines:
        lon, lat = geo.to_lonlat(np.asarray(line.get_xdata()) * 1e3, np.asarray(line.get_ydata()) * 1e3)
        lon = (lon - geo.lon0 + 180.0) % 360.0 - 180.0 + geo.lon0
        kind = "lon" if np.ptp(lon) < 1e-6 else "lat"
        assert np.ptp(lat if kind == "lat" else lon) < 1e-6
        constant[kind].append(float((lon if kind == "lon" else lat)[0]))
    top, right = (child for child in ax.child_axes if hasattr(child, "_functions"))
    x1, y1 = ax.get_xlim()[1], ax.get_ylim()[1]
    labelled = {"lon": [], "lat": []}
    for axis, kind in ((top, "lon"), (right, "lat")):
        ticks = axis.get_xticks() if kind == "lon" else axis.get_yticks()
        labels = axis.get_xticklabels() if kind == "lon" else axis.get_yticklabels()
        for tick, text in zip(ticks, labels, strict=True):
            value = _degrees(text.get_text())
            x, y = (tick, y1) if kind == "lon" else (x1, tick)
            lon, lat = geo.to_lonlat(x * 1e3, y * 1e3)
            where = float(lon) if kind == "lon" else float(lat)
            # placed by interpolating along the line: within 1e-4 degrees (about 10 m)
            assert (where - value + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-4)
            assert any((value - c + 180.0) % 360.0 - 180.0 == pytest.approx(0, abs=1e-9) for c in constant[kind])
            labelled[kind].append(value)
    assert labelled["lon"] and labelled["lat"]
    return labelled["lon"], labelled["lat"]


def test_plan_view_of_a_real_geographic_grid_has_a_lonlat_graticule() -> None:
    """guinea_bay.nc (lon 0-5 E, lat 0-5 N): meridians 1-4 E and parallels 1-4 N, read back."""
    from bench.report.ocean import plan_view
    from tests.conftest import shared_file
    from worlds.grid import GridWorld

    world = GridWorld(path=str(shared_file("guinea_bay.nc"))).build()
    fig = plan_view(world, {"straight": np.stack([world.start, world.goal])})
    lons, lats = _check_graticule(fig, world.geo)
    assert lons == pytest.approx([1, 2, 3, 4]) and lats == pytest.approx([1, 2, 3, 4])
    assert fig.axes[0].child_axes[0].get_xticklabels()[0].get_text() == "1\u00b0E"


def test_graticule_across_the_antimeridian_and_south_west() -> None:
    import matplotlib.pyplot as plt

    from bench.geo import frame_for
    from bench.report.ocean import graticule

    for lon, lat, want in (([175.0, 185.0], [15.0, 25.0], "180\u00b0"), ([-70.5, -70.0], [-33.2, -33.0], "70.2\u00b0W")):
        geo = frame_for(np.array(lon), np.array(lat))
        x, y = geo.to_world(np.array([lon[0], lon[1], lon[0], lon[1]]), np.array([lat[0], lat[0], lat[1], lat[1]]))
        fig, ax = plt.subplots()
        ax.set_xlim(x.min() / 1e3, x.max() / 1e3)
        ax.set_ylim(y.min() / 1e3, y.max() / 1e3)
        graticule(ax, geo, (x.min(), x.max(), y.min(), y.max()))
        lons, lats = _check_graticule(fig, geo)
        texts = [t.get_text() for t in ax.child_axes[0].get_xticklabels()]
        assert want in texts and all(t.endswith(("E", "W", "\u00b0")) for t in texts)
        assert all(min(lat) <= v <= max(lat) for v in lats)
        plt.close(fig)


def test_current_map_has_an_arrow_key_and_a_graticule(tmp_path: Path) -> None:
    """A ROMS model world (geographic): the plan view's quiverkey shows a round speed no faster
    than the fastest arrow, drawn to the arrows' own scale; the graticule is there too."""
    from matplotlib.quiver import Quiver, QuiverKey

    from bench.report.ocean import arrow_grid, plan_view, planning_depth
    from tests.test_currents import write_roms
    from worlds.ocean_model import OceanModelWorld

    path = tmp_path / "roms.nc"
    write_roms(path, 2)
    world = OceanModelWorld(path=str(path)).build()
    field = world.currents.build(world)
    fig = plan_view(world, {}, field, "time")
    ax = fig.axes[0]
    (key,) = [a for a in ax.artists if isinstance(a, QuiverKey)]
    (quiver,) = [c for c in ax.collections if isinstance(c, Quiver)]
    _, _, u, v = arrow_grid(world, field, planning_depth(world, {}))
    fastest = float(np.nanmax(np.hypot(u, v)))
    assert key.Q is quiver and 0 < key.U <= fastest and key.U in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
    assert key.text.get_text() == f"{key.U:g} m/s"
    _check_graticule(fig, world.geo)


def test_report_of_a_geographic_world_draws_the_graticule(tmp_path: Path) -> None:
    """A results folder whose saved world carries its geographic frame (saved beside the
    seabed): the report's plan view has the graticule, its SVG the graticule lines."""
    from bench import storage
    from bench.report.figures import world_figures, write_figures
    from tests.conftest import shared_file
    from worlds.grid import GridWorld

    world = GridWorld(path=str(shared_file("guinea_bay.nc"))).build()
    run = write_results(tmp_path / "20240501-120000-grid", planners=["lattice_optimum"], trials=2)
    storage.save_world(run, "paper", world, {})
    results = load_results([run])
    assert results.worlds["paper"].geo.__getstate__() == world.geo.__getstate__()
    plan = world_figures(results, "paper")["plan"]
    _check_graticule(plan, world.geo)
    write_figures(results, "paper", run / "figures", "paper")  # what build_report writes
    assert 'id="graticule' in (run / "figures" / "plan_paper.svg").read_text()
    # a world without a frame has no graticule
    plain = write_results(tmp_path / "plain", planners=["lattice_optimum"], trials=2)
    assert load_results([plain]).worlds["paper"].geo is None
    lines = world_figures(load_results([plain]), "paper")["plan"].axes[0].get_lines()
    assert not [line for line in lines if line.get_gid() == "graticule"]


def test_a_run_on_a_real_geographic_grid_reports_its_graticule(tmp_path: Path) -> None:
    from bench.experiment import Entry, Experiment
    from bench.harness import run_experiment
    from bench.plugins import load_registry
    from bench.report.figures import world_figures
    from tests.conftest import shared_file

    grid = Entry("grid", {"path": str(shared_file("guinea_bay.nc"))})
    exp = Experiment(planners=(Entry("lattice_optimum"),), worlds=(grid,), trials=1, jobs=1,
                     time_limit=5.0, reference="none")
    run_dir, _ = run_experiment(exp, load_registry(), tmp_path)
    results = load_results([run_dir])
    seabed = results.worlds["grid"]
    assert seabed.geo is not None
    lons, lats = _check_graticule(world_figures(results, "grid")["plan"], seabed.geo)
    assert lons == pytest.approx([1, 2, 3, 4]) and lats == pytest.approx([1, 2, 3, 4])
