"""`build_report`: tables, figures, an offline HTML page and a Markdown twin from results folders."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path
from typing import Any

import pandas as pd
import plotly.offline

from bench.labels import FileNames, label_stem, md_text
from bench.report import figures, interactive, tables
from bench.report.data import Results, load_results
from bench.report.stats import compare, shows_currents, shows_scores, summarise
from bench.storage import check_output, output_folder, write_text_atomic

METHODS = (
    "A trial succeeds when its status is `exact` and the harness's independent FCL check found the "
    "path collision-free; lengths and their statistics use successful trials only, and every "
    "table shows how many trials failed and why. Success rates carry a 95% Wilson score interval; "
    "the mean length carries a 95% percentile bootstrap interval (5000 resamples, fixed seed). "
    "Pairwise tests compare path lengths of two planners on one world: Wilcoxon signed-rank, "
    "paired on the trial seed, when both planners ran the same seeds, otherwise Mann-Whitney U; "
    "both two-sided, from the exact distribution of the rank statistic given the ties (up to 50 "
    "paired differences, 60 trials in all; the normal approximation above). A failed trial counts "
    "as a length worse than any success (tied with other "
    "failures), so failures weigh against a planner instead of being dropped. p-values are "
    "Holm-corrected over the pairs of each world. Few trials bound how small a p can be: with n "
    "paired trials that differ the signed-rank p is at least 2 / 2^n, and Holm multiplies the "
    "smallest p of a world by its number of pairs m (6 trials, 3 planners: 3 x 2/64 = 0.094). "
    "Where no outcome could reach 0.05 the table says 'too few trials to decide (need at least "
    "N)', N the smallest n at which m x 2 / 2^n falls below 0.05, not 'no significant "
    "difference'. A12 (Vargha-Delaney) is the probability that A's path is shorter than B's "
    "(ties count half): 0.5 is no effect, and 0.56 / 0.64 / 0.71 mark "
    "small / medium / large effects; Cliff's delta = 2 A12 - 1. The gap to the lattice optimum is "
    "the mean over successful trials of each trial's `gap_to_optimum` = cost / optimum - 1, where "
    "the optimum is the harness's reference solve of `lattice_optimum` on the same world, vehicle "
    "and cost (the paper's lattice and window), in the same currents, so a planner that leaves "
    "the lattice can show a negative gap. With limits = report (the default, the paper's Table 2) "
    "a success need not be flyable; with limits = enforce it must also pass the flyability check "
    "(the path flown with minimum-radius turns within the vehicle's climb, dive, turn, altitude "
    "and depth limits, collision-checked). The Flyable column counts the exact, collision-free "
    "paths that pass it, in either mode. A planner label `planner+smoother` is that planner's path after the smoother; "
    "its trials share the planner's planning runs (the same seeds and raw paths). "
    "Progress curves count every trial of a planner, an unsolved one as +inf, so the median "
    "appears once half of the trials have a solution. With a second current field "
    "(--score-currents), each path is also flown there from the same start time at the same "
    "speed policy: 'in score field' columns give how many successful trials still reach the goal "
    "there and their mean travel time and energy, next to the planned ones."
)


def slug(name: str) -> str:
    """The file stem of a world label (`bench.labels.label_stem`: safe, unique, no dots)."""
    return label_stem(name)


def _provenance(results: Results) -> pd.DataFrame:
    """One row per results folder: the manifest's scalar facts and the run's budget."""
    rows = []
    for src in results.sources:
        row: dict[str, Any] = {"folder": str(src.path)}
        for key, value in src.manifest.items():
            if isinstance(value, (str, int, float, bool)) or value is None:
                row[key] = value
            elif isinstance(value, list):
                row[key] = f"{len(value)} values"
            else:
                row[key] = json.dumps(value, sort_keys=True)[:200]
        for key in ("trials", "seed", "budget", "budgets", "vehicle"):
            if key in src.config:
                row[f"config.{key}"] = json.dumps(src.config[key], sort_keys=True)
        rows.append(row)
    frame = pd.DataFrame(rows).fillna("")
    return frame.astype(str).set_index("folder")


class _Page:
    """Collects HTML and Markdown side by side so that both say the same thing."""

    def __init__(self) -> None:
        self.html: list[str] = []
        self.md: list[str] = []

    def heading(self, level: int, text: str, anchor: str = "") -> None:
        ident = f' id="{html.escape(anchor)}"' if anchor else ""
        self.html.append(f"<h{level}{ident}>{html.escape(text)}</h{level}>")
        self.md.append(f"{'#' * level} {md_text(text)}\n")

    def para(self, text: str) -> None:
        """Our own prose: `code` spans become <code> in HTML and stay code in Markdown."""
        body = re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))
        self.html.append(f"<p>{body}</p>")
        self.md.append(text + "\n")

    def note(self, text: str) -> None:
        """Text that holds labels or other data: escaped for both formats, no markup."""
        self.html.append(f"<p>{html.escape(text)}</p>")
        self.md.append(md_text(text) + "\n")

    def table(self, frame: pd.DataFrame, table_id: str, caption: str) -> None:
        self.html.append(f"<figure><figcaption>{html.escape(caption)}</figcaption>"
                         f"{tables.to_html(frame, table_id)}</figure>")
        self.md.append(f"**{md_text(caption)}**\n\n{tables.to_markdown(frame)}")


def _world_section(page: _Page, results: Results, world: str, out: Path,
                   summary: pd.DataFrame, pairs: pd.DataFrame, name: str,
                   figures_too: bool = True) -> None:
    """One world's tables and figures; `name` is its file stem (`bench.labels.FileNames`)."""
    page.heading(2, f"World {world}", f"world-{name}")
    here = results.trials[results.trials["world"] == world]
    numeric = tables.table2(results.trials, world)
    shown = tables.table2_display(results.trials, world)
    caption = (f"Table 2 on {world}: path length (km) per trial; a failed trial shows its status, "
               f"and Average is over successful trials; cost optimised: {figures.cost_optimised(here)}; "
               f"{tables.limits_note(here)}")
    tables.write_table(numeric, shown, out / "tables" / f"table2_{name}", caption, folder=out)
    page.table(shown, f"table2-{name}", caption)
    caption = (f"Summary on {world} (Flyable: trials whose path reaches the goal, is "
               "collision-free and passes the flyability check, of all trials; travel time and "
               f"energy of successful trials, planned in {_currents_of(here)}")
    caption += f"; {tables.SCORE_NOTE})" if shows_scores(here) else ")"
    page.table(tables.summary_display(summary[summary["world"] == world], shows_currents(here)),
               f"summary-{name}", caption)
    world_pairs = pairs[pairs["world"] == world] if not pairs.empty else pairs
    if not world_pairs.empty:
        page.table(tables.pairwise_display(world_pairs), f"pairwise-{name}",
                   f"Pairwise comparison of path length on {world} (Holm-corrected; {PAIRS_NOTE})")
    if not figures_too:
        return
    pngs = figures.write_figures(results, world, out / "figures", name, report_dir=out)
    for key, fig in interactive.world_figures(results, world).items():
        div = fig.to_html(full_html=False, include_plotlyjs=False, div_id=f"fig-{key}-{name}",
                          config={"displaylogo": False, "responsive": True})
        page.html.append(f'<div class="figure">{div}</div>')
        if key in pngs:
            rel = pngs[key].relative_to(out).as_posix()
            page.md.append(f"![{key} on {md_text(world)}]({rel})\n")
        if key == "seabed" and "plan" in pngs:  # the plan view next to the 3D view
            page.html.append(_inline_png(pngs["plan"], f"plan view of {world}"))
            page.md.append(f"![plan view of {md_text(world)}]({pngs['plan'].relative_to(out).as_posix()})\n")


PAIRS_NOTE = ("smallest possible p: the lowest Holm p any outcome of these trials could give; "
              "where it is not below 0.05 the verdict is 'too few trials to decide (need at least "
              "N)', N counting paired trials in which the two costs differ, or trials per planner "
              "for Mann-Whitney")


def _currents_of(trials: pd.DataFrame) -> str:
    """The current fields the trials planned in, with their parameters where known."""
    column = "current_field" if "current_field" in trials.columns else "currents"
    if column not in trials.columns:
        return "still water"
    names = [c for c in dict.fromkeys(trials[column].fillna("").astype(str)) if c]
    return ", ".join("still water" if c == "none" else c for c in names) or "still water"


def _mixed_score_notes(summary: pd.DataFrame) -> list[str]:
    if "score_fields" not in summary.columns:
        return []
    mixed = summary[summary["score_fields"].fillna(0) > 1]
    return [f"{row.planner} on {row.world} was scored in several fields ({row.score_field}): "
            "its scores are not pooled; report those runs separately" for row in mixed.itertuples()]


def _inline_png(path: Path, alt: str) -> str:
    """An <img> with the PNG inlined, so the page stays one offline file."""
    import base64

    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<div class="figure"><img alt="{html.escape(alt)}" style="max-width:100%" '
            f'src="data:image/png;base64,{data}"></div>')


STYLE = """
body{font-family:system-ui,sans-serif;max-width:1250px;margin:2em auto;padding:0 1em;color:#222}
table.data{border-collapse:collapse;font-size:.85em;margin:.5em 0 1.5em}
table.data th,table.data td{padding:.25em .6em;text-align:right;border-bottom:1px solid #ddd}
table.data th{border-bottom:2px solid #444} table.data td.k{text-align:left}
figure{overflow-x:auto;margin:0} figcaption{font-weight:600;margin-top:1em} .figure{margin:1em 0} code{background:#f3f3f3}
"""


def _html_document(body: list[str], title: str) -> str:
    js = plotly.offline.get_plotlyjs()  # inlined once: the page works offline
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{STYLE}</style>"
            f'<script type="text/javascript">{js}</script></head><body>'
            + "\n".join(body) + "</body></html>\n")


def _suite_of(results: Results) -> Any:
    """The suite of a suite run (`suite.toml` in the results folders), or None; folders of
    different suites cannot be combined."""
    from bench.errors import UsageError
    from bench.suites import load_suite

    files = [src.path / "suite.toml" for src in results.sources]
    found = [f for f in files if f.is_file()]
    if not found:
        return None
    if len(found) != len(files) or len({f.read_bytes() for f in found}) > 1:
        raise UsageError("these results folders ran different suites (or not all ran one): "
                         "report them separately")
    return load_suite(found[0])


def _cross_problem_section(page: _Page, results: Results, suite: Any, out: Path) -> None:
    from bench.report.crossview import cross_problem_view, view_fragments, write_cross_problem

    keys = results.trials[["run_key", "problem", "planner", "trial"]]
    samples = results.progress[["run_key", "iteration", "time_s", "best_cost", "checks"]]
    progress = samples.merge(keys, on="run_key") if not samples.empty else None
    view = cross_problem_view(results.trials, suite.strata_of(), progress=progress)
    pngs = write_cross_problem(view, out)
    fragment_html, fragment_md = view_fragments(view, pngs, out)
    page.para(f"Suite {suite.full_name}: {len(suite)} problems. The cross-problem view comes first; "
              "the per-problem tables follow (their figures are left out for suites).")
    page.html.append(fragment_html)
    page.md.append(fragment_md)


def build_report(results_dirs: list[Path], out_dir: Path | None = None) -> Path:
    """Write report.html, report.md, tables (CSV + LaTeX) and figures (PNG + SVG) into out_dir
    (default: the first results dir); return the path of report.html. `out_dir` is a folder
    (made if missing), never a results folder's own file (`storage.output_folder`); every file
    is written atomically and no link is followed inside it (`storage.atomic_write`)."""
    results_dirs = [Path(d) for d in results_dirs]
    if out_dir is not None:
        check_output(Path(out_dir))  # before the (slow) read: nothing is written to a bad path
    results = load_results(results_dirs)
    out = output_folder(Path(out_dir) if out_dir is not None else results_dirs[0])
    summary = summarise(results.trials)
    pairs = compare(results.trials)
    title = "seabench comparison report"
    page = _Page()
    page.heading(1, title)
    page.para(f"{len(results.trials)} trials of {results.trials['planner'].nunique()} planners on "
              f"{len(results.world_labels)} world(s), from {len(results.sources)} results "
              "folder(s). Lengths in km, times in seconds.")
    for note in [*results.notes, *_mixed_score_notes(summary)]:
        page.note(f"Note: {note}.")
    page.heading(2, "Method", "method")
    page.para(METHODS)
    suite = _suite_of(results)
    if suite is not None:
        _cross_problem_section(page, results, suite, out)
    names = FileNames(results.world_labels)
    for world in results.world_labels:
        _world_section(page, results, world, out, summary, pairs, names[world],
                       figures_too=suite is None)
    tables.write_table(summary.set_index(["world", "planner"]),
                       tables.summary_display(summary, shows_currents(results.trials)),
                       out / "tables" / "summary", "Summary per planner and world", folder=out)
    if not pairs.empty:
        tables.write_table(pairs.set_index(["world", "planner_a", "planner_b"]),
                           tables.pairwise_display(pairs), out / "tables" / "pairwise",
                           f"Pairwise comparisons of path length (Holm-corrected; {PAIRS_NOTE})", folder=out)
    page.heading(2, "Provenance", "provenance")
    page.table(_provenance(results), "provenance", "Results folders")
    write_text_atomic(out / "report.md", "\n".join(page.md), folder=out)  # a reader never sees half
    report = out / "report.html"
    write_text_atomic(report, _html_document(page.html, title), folder=out)
    return report
