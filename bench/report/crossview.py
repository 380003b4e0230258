"""The cross-problem view of a suite run: its tables, its figures (PNG + SVG, matplotlib) and a
plotly-free HTML fragment and Markdown twin for `bench report` to lead with.

    view = cross_problem_view(trials, suite.strata_of(), progress=None)
    files = write_cross_problem(view, out_dir)   # tables/*.csv, figures/*.png|svg
    html, md = view_fragments(view, files, out_dir)
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.report import tables  # noqa: E402
from bench.report.crossproblem import (  # noqa: E402
    TARGETS,
    RankTest,
    ert,
    hitting_times,
    performance_profile,
    performance_ratios,
    rank_test,
    ranking_problem,
    runtime_ecdf,
    scores,
    success_by_stratum,
)
from bench.report.curves import colours  # noqa: E402
from bench.report.figures import save_figure  # noqa: E402
from bench.storage import make_folder, write_text_atomic  # noqa: E402

FORMATS = ("png", "svg")
RESOURCE_LABELS = {"time": "planning wall time (s)", "effort": "collision checks (points + segments)"}


@dataclass
class CrossProblemView:
    planners: list[str]
    n_problems: int
    targets: tuple[float, ...]
    success: pd.DataFrame  # success_by_stratum
    cost_scores: pd.DataFrame  # problem x planner, median cost, failures inf
    cost_ratios: pd.DataFrame
    cost_profile: pd.DataFrame
    hits: dict[str, pd.DataFrame]  # resource -> hitting_times
    ert: dict[str, pd.DataFrame]
    ecdf: dict[str, pd.DataFrame]
    ranks: RankTest | None  # None when the run cannot be ranked: `unranked` says why
    unranked: str = ""


def cross_problem_view(
    trials: pd.DataFrame,
    strata: Mapping[str, str],
    progress: pd.DataFrame | None = None,
    targets: tuple[float, ...] = TARGETS,
    posthoc: str = "nemenyi",
    aggregate: str = "median",
) -> CrossProblemView:
    """Every cross-problem table of one suite run (see `bench.report.crossproblem`)."""
    table = scores(trials, "cost", aggregate)
    ratios = performance_ratios(table)
    hits = {r: hitting_times(trials, targets, r, progress) for r in RESOURCE_LABELS}
    return CrossProblemView(
        planners=list(table.columns),
        n_problems=len(table),
        targets=tuple(targets),
        success=success_by_stratum(trials, strata),
        cost_scores=table,
        cost_ratios=ratios,
        cost_profile=performance_profile(ratios),
        hits=hits,
        ert={r: ert(h) for r, h in hits.items()},
        ecdf={r: runtime_ecdf(h) for r, h in hits.items()},
        ranks=None if ranking_problem(table) else rank_test(table, posthoc),
        unranked=ranking_problem(table),
    )


# -- figures ----------------------------------------------------------------------------------------
def profile_figure(profile: pd.DataFrame, colour: dict[str, str]) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    finite = profile["tau"][np.isfinite(profile["tau"])]
    right = max(float(finite.max()) * 1.05, 1.05) if len(finite) else 1.05
    for planner, g in profile.groupby("planner", sort=False):
        x = np.append(g["tau"].to_numpy(float), right)
        y = np.append(g["fraction"].to_numpy(float), g["fraction"].iloc[-1])
        ax.step(x, y, where="post", color=colour[str(planner)], label=planner)
    if right > 2.0:  # Dolan and More's log2 axis once the ratios span a factor of two
        ax.set_xscale("log", base=2)
    ax.set_xlim(1.0, right)
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("tau: cost within a factor tau of the best planner on the problem")
    ax.set_ylabel("share of problems")
    ax.set_title("Performance profile (Dolan-More) of median path cost")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def ecdf_figure(ecdf: pd.DataFrame, colour: dict[str, str], xlabel: str,
                targets: tuple[float, ...]) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for planner, g in ecdf.groupby("planner", sort=False):
        if len(g):
            ax.step(g["x"], g["fraction"], where="post", color=colour[str(planner)], label=planner)
    xs = ecdf["x"].to_numpy(float)
    if xs.size and xs.min() > 0 and xs.max() / xs.min() > 20:
        ax.set_xscale("log")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("share of (problem, target, trial) reached")
    gaps = ", ".join(f"{100 * t:g} %" for t in targets)
    ax.set_title(f"Fixed-target ECDF, gap targets {gaps}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def cd_figure(test: RankTest) -> plt.Figure:
    """Critical-difference diagram (scikit-posthocs): planners joined by a bar do not differ at
    alpha under the chosen post-hoc test."""
    import scikit_posthocs as sp

    k = len(test.mean_ranks)
    fig, ax = plt.subplots(figsize=(6.4, 0.5 + 0.35 * k))
    sp.critical_difference_diagram(test.mean_ranks, test.pvalues, ax=ax, alpha=test.alpha,
                                   label_fmt_left="{label} ({rank:.2f})",
                                   label_fmt_right="({rank:.2f}) {label}")
    title = "Nemenyi" if test.posthoc == "nemenyi" else "Holm"
    title = f"Average rank over {test.n_problems} problems ({title}, alpha {test.alpha:g})"
    if not test.posthoc_decidable:  # every pair is joined, and no outcome could part them
        title += f"\n{tables.too_few(test.posthoc_problems_needed, 'problems')}"
    ax.set_title(title, fontsize=9)
    return fig


def success_figure(success: pd.DataFrame, colour: dict[str, str]) -> plt.Figure:
    strata = list(dict.fromkeys(success["stratum"]))
    planners = list(dict.fromkeys(success["planner"]))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    width = 0.8 / max(len(planners), 1)
    for i, planner in enumerate(planners):
        g = success[success["planner"] == planner].set_index("stratum").reindex(strata)
        x = np.arange(len(strata)) + (i - (len(planners) - 1) / 2) * width
        rate = g["success_rate"].to_numpy(float)
        err = np.clip(np.vstack([rate - g["ci_low"].to_numpy(float),
                                 g["ci_high"].to_numpy(float) - rate]), 0.0, None)  # float noise
        ax.bar(x, rate, width, color=colour[planner], label=planner, yerr=err, capsize=2,
               error_kw={"linewidth": 0.8})
    ax.set_xticks(np.arange(len(strata)), strata)
    ax.set_ylim(0.0, 1.05)
    ax.set_ylabel("success rate (95 % Wilson interval)")
    ax.set_title("Success per stratum")
    ax.legend(fontsize=8)
    return fig


def view_figures(view: CrossProblemView) -> dict[str, plt.Figure]:
    colour = colours(view.planners)
    figs = {"success_strata": success_figure(view.success, colour),
            "performance_profile": profile_figure(view.cost_profile, colour)}
    for resource, label in RESOURCE_LABELS.items():
        figs[f"ecdf_{resource}"] = ecdf_figure(view.ecdf[resource], colour, label, view.targets)
    if view.ranks is not None:
        figs["critical_difference"] = cd_figure(view.ranks)
    return figs


# -- tables and files -------------------------------------------------------------------------------
def _pct(x: float) -> str:
    return tables._num(100.0 * x, 0, " %")


def success_display(success: pd.DataFrame) -> pd.DataFrame:
    s = success
    return pd.DataFrame({
        "Stratum": s["stratum"], "Planner": s["planner"], "Problems": s["problems"],
        "Success": [f"{k}/{n}" for k, n in zip(s["successes"], s["trials"], strict=True)],
        "Rate": [_pct(v) for v in s["success_rate"]],
        "95% CI (Wilson)": [f"[{lo:.2f}, {hi:.2f}]" for lo, hi in zip(s["ci_low"], s["ci_high"], strict=True)],
    }).set_index(["Stratum", "Planner"])


def ranks_display(test: RankTest) -> pd.DataFrame:
    return pd.DataFrame({
        "Planner": list(test.mean_ranks.index),
        "Average rank": [tables._num(v) for v in test.mean_ranks],
    }).set_index("Planner")


def pairs_display(test: RankTest) -> pd.DataFrame:
    pairs = test.pairs()
    if pairs.empty:
        return pairs
    return pd.DataFrame({
        "A": pairs["planner_a"], "B": pairs["planner_b"],
        "Rank A": [tables._num(v) for v in pairs["rank_a"]],
        "Rank B": [tables._num(v) for v in pairs["rank_b"]],
        "p": [tables._pvalue(p) for p in pairs["p_value"]],
        "Smallest possible p": [tables._pvalue(p) for p in pairs["p_min"]],
        "Verdict": np.where(pairs["significant"], "A ranks better",
                            np.where(pairs["decidable"], "no significant difference",
                                     [tables.too_few(n, "problems") for n in pairs["problems_needed"]])),
    }).set_index(["A", "B"])


def friedman_text(test: RankTest) -> str:
    """Friedman's and Iman-Davenport's result, or why there is none; with the smallest p the
    problems allow when that cannot reach alpha."""
    if not np.isfinite(test.statistic):
        return "; ".join(test.notes)
    text = (f"Friedman chi2 = {test.statistic:.2f}, p = {tables._pvalue(test.pvalue)}; "
            f"Iman-Davenport F = {test.iman_davenport:.2f}, p = {tables._pvalue(test.iman_davenport_pvalue)}")
    if not test.decidable:
        text += (f"; Friedman: {tables.too_few(test.problems_needed or 0, 'problems')}, its smallest "
                 f"possible p with {test.n_problems} problems and {len(test.mean_ranks)} planners is "
                 f"{tables._pvalue(test.pvalue_min)}")
    return text


def posthoc_text(test: RankTest) -> str:
    name = "Nemenyi" if test.posthoc == "nemenyi" else "Holm-corrected Friedman z-tests"
    text = f"Post-hoc: {name}"
    if not test.posthoc_decidable:
        text += (f", {tables.too_few(test.posthoc_problems_needed, 'problems')}: with "
                 f"{test.n_problems} no pair can reach p below {test.alpha:g} (the smallest possible "
                 f"p is {tables._pvalue(test.posthoc_min)})")
    return text


def ert_summary(view: CrossProblemView, resource: str) -> pd.DataFrame:
    """Per planner and target: problems where some run reached it, and the median ERT over
    problems (inf when it was reached on fewer than half)."""
    e = view.ert[resource]
    rows = []
    for (planner, target), g in e.groupby(["planner", "target"], sort=False):
        values = g["ert"].to_numpy(float)
        rows.append({"planner": planner, "target": target,
                     "problems_reached": int(np.isfinite(values).sum()), "problems": len(values),
                     "median_ert": float(np.median(values))})
    return pd.DataFrame(rows)


def ert_display(summary: pd.DataFrame, unit: str) -> pd.DataFrame:
    fmt = (lambda v: tables._num(v, 3)) if unit == "s" else (lambda v: tables._num(v, 0))
    return pd.DataFrame({
        "Planner": summary["planner"],
        "Target gap": [f"{100 * t:g} %" for t in summary["target"]],
        "Problems reached": [f"{a}/{b}" for a, b in zip(summary["problems_reached"], summary["problems"], strict=True)],
        f"Median ERT ({unit})": [fmt(v) if np.isfinite(v) else "never" for v in summary["median_ert"]],
    }).set_index(["Planner", "Target gap"])


def write_cross_problem(view: CrossProblemView, out_dir: Path) -> dict[str, Path]:
    """CSV tables under tables/, PNG + SVG figures under figures/; returns the PNG paths by name."""
    out_dir = Path(out_dir)
    tdir = make_folder(out_dir / "tables", folder=out_dir)
    fdir = make_folder(out_dir / "figures", folder=out_dir)
    csvs = {"success_by_stratum": (view.success, False), "median_cost_by_problem": (view.cost_scores, True),
            "performance_ratios": (view.cost_ratios, True), "performance_profile": (view.cost_profile, False)}
    if view.ranks is not None:  # ranking needs two planners
        csvs["ranks_by_problem"] = (view.ranks.ranks, True)
        csvs[f"posthoc_{view.ranks.posthoc}"] = (view.ranks.pairs(), False)
    for resource in RESOURCE_LABELS:
        csvs[f"ert_{resource}"] = (view.ert[resource], False)
        csvs[f"ecdf_{resource}"] = (view.ecdf[resource], False)
    for name, (frame, index) in csvs.items():  # atomically, no link followed (storage.atomic_write)
        write_text_atomic(tdir / f"{name}.csv", frame.to_csv(index=index), folder=out_dir)
    plt.rcParams["svg.hashsalt"] = "seabench"  # stable SVG ids between builds
    pngs = {}
    for name, fig in view_figures(view).items():
        for fmt in FORMATS:
            save_figure(fig, fdir / f"{name}.{fmt}", out_dir)
        pngs[name] = fdir / f"{name}.png"
        plt.close(fig)
    return pngs


def _inline_svg(path: Path) -> str:
    text = path.read_text(encoding="utf-8")
    start = text.find("<svg")
    return text[start:] if start >= 0 else ""


def view_fragments(view: CrossProblemView, pngs: dict[str, Path], out_dir: Path) -> tuple[str, str]:
    """(HTML, Markdown) of the cross-problem section; figures are inlined SVG in the HTML (the
    page stays self-contained) and linked PNG in the Markdown."""
    test = view.ranks
    parts_html: list[str] = []
    parts_md: list[str] = []

    def heading(text: str, level: int = 2) -> None:
        parts_html.append(f"<h{level}>{html.escape(text)}</h{level}>")
        parts_md.append(f"{'#' * level} {text}\n")

    def para(text: str) -> None:
        parts_html.append(f"<p>{html.escape(text)}</p>")
        parts_md.append(text + "\n")

    def table(frame: pd.DataFrame, ident: str, caption: str) -> None:
        parts_html.append(f"<figure><figcaption>{html.escape(caption)}</figcaption>"
                          f"{tables.to_html(frame, ident)}</figure>")
        parts_md.append(f"**{caption}**\n\n{tables.to_markdown(frame)}")

    def figure(name: str, alt: str) -> None:
        svg = pngs[name].with_suffix(".svg")
        parts_html.append(f'<div class="figure" id="fig-{name}">{_inline_svg(svg)}</div>')
        parts_md.append(f"![{alt}]({pngs[name].relative_to(out_dir).as_posix()})\n")

    heading("Across problems")
    para(f"{len(view.planners)} planners on {view.n_problems} problems. Failed trials count "
         "everywhere: as +inf cost (last in ranks, tied), never within tau of the best, never "
         "reaching a target, and with their whole budget in the ERT.")
    table(success_display(view.success), "cross-success", "Success per stratum (95 % Wilson interval)")
    figure("success_strata", "success per stratum")
    figure("performance_profile", "performance profile")
    if test is None:
        para(f"Average ranks: none, {view.unranked}.")
    else:
        para(f"Average ranks of median path cost over {test.n_problems} problems (1 = best). "
             f"{friedman_text(test)}. {posthoc_text(test)}; "
             f"critical difference (Nemenyi, alpha {test.alpha:g}) = {test.critical_difference:.2f}.")
        table(ranks_display(test), "cross-ranks", "Average rank")
        table(pairs_display(test), "cross-pairs", f"Post-hoc comparisons ({test.posthoc})")
        figure("critical_difference", "critical-difference diagram")
    for resource, unit in (("time", "s"), ("effort", "checks")):
        table(ert_display(ert_summary(view, resource), unit), f"cross-ert-{resource}",
              f"Expected running time to each gap target ({RESOURCE_LABELS[resource]})")
        figure(f"ecdf_{resource}", f"fixed-target ECDF of {resource}")
    return "\n".join(parts_html), "\n".join(parts_md)

