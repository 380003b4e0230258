"""The report's tables (Table 2, summary, pairwise tests) and their CSV/LaTeX/Markdown/HTML forms."""

from __future__ import annotations

import html
import unicodedata
from pathlib import Path

import numpy as np
import pandas as pd

from bench.labels import md_text
from bench.report.stats import ALPHA
from bench.storage import make_folder, write_text_atomic

DASH = "\u2013"


def trial_header(n: int) -> str:
    """The paper's column names: '1 time', '2 times', ..."""
    return f"{n} time" if n == 1 else f"{n} times"


def table2(trials: pd.DataFrame, world: str) -> pd.DataFrame:
    """Lengths in km, one row per planner and one column per trial; NaN marks a failed trial."""
    g = trials[trials["world"] == world]
    km = g["length_km"].where(g["success"])
    wide = pd.DataFrame({"planner": g["planner"], "trial": g["trial"], "km": km}).pivot(
        index="planner", columns="trial", values="km")
    wide = wide.reindex(index=list(dict.fromkeys(g["planner"])))
    wide.columns = [trial_header(int(c)) for c in wide.columns]
    counts = g.groupby("planner", sort=False)["success"].agg(["sum", "size"])
    wide["Average"] = wide.mean(axis=1, skipna=True)
    wide["Successes"] = [f"{int(counts.loc[p, 'sum'])}/{int(counts.loc[p, 'size'])}" for p in wide.index]
    wide.index.name = "Planner"
    return wide


def limits_note(trials: pd.DataFrame) -> str:
    """What success means in these trials and how many paths are flyable (Table 2's title)."""
    modes = [m for m in dict.fromkeys(trials["limits"].astype(str)) if m] if "limits" in trials else []
    meaning = {"report": "successes need not be flyable", "enforce": "successes are flyable paths"}
    text = "; ".join(f"limits: {m} ({meaning.get(m, m)})" for m in modes or ["report"])
    if "flyable" in trials.columns and len(trials):
        from bench.report.stats import flyable_successes

        k, n = int(flyable_successes(trials).sum()), len(trials)
        text += f"; flyable paths to the goal: {k}/{n} ({k / n:.0%})"
    return text


def table2_display(trials: pd.DataFrame, world: str) -> pd.DataFrame:
    """Table 2 as text: a failed trial shows its status instead of a length."""
    numeric = table2(trials, world)
    g = trials[trials["world"] == world].set_index(["planner", "trial"])
    shown = numeric.astype(object)
    for planner in numeric.index:
        for col in numeric.columns[:-2]:
            trial = int(col.split()[0])
            value = numeric.loc[planner, col]
            if (planner, trial) not in g.index:
                shown.loc[planner, col] = ""
            elif np.isfinite(value):
                shown.loc[planner, col] = f"{value:.2f}"
            else:
                shown.loc[planner, col] = f"({_failure(g.loc[(planner, trial)])})"
    shown["Average"] = [_num(v) for v in numeric["Average"]]
    return shown


def _failure(row: pd.Series) -> str:
    """Why a trial is not a success, in a word: its status, or for an exact path what failed."""
    status = str(row["status"])
    if status != "exact":
        return status
    if not bool(row.get("collision_free", True)):
        return "collides"
    return "not flyable" if str(row.get("limits", "")) == "enforce" else status


def _num(value: float, digits: int = 2, suffix: str = "") -> str:
    if value is None or not np.isfinite(value):
        return DASH
    return f"{round(float(value), digits) + 0.0:.{digits}f}{suffix}"  # + 0.0: no "-0.0"


def _pvalue(p: float) -> str:
    if not np.isfinite(p):
        return DASH
    return "<0.001" if p < 0.001 else f"{p:.3f}"


def summary_display(summary: pd.DataFrame, ocean: bool = False) -> pd.DataFrame:
    """The per-(world, planner) summary with the intervals written out; the flyable count, and
    mean travel time and energy when `ocean` (the trials ran in currents or under a time or
    energy cost: `bench.report.stats.shows_currents`)."""
    s = summary
    out = pd.DataFrame({
        "World": s["world"], "Planner": s["planner"],
        "Success": [f"{k}/{n}" for k, n in zip(s["successes"], s["trials"], strict=True)],
        "Success 95% CI (Wilson)": [f"[{lo:.2f}, {hi:.2f}]" for lo, hi in
                                    zip(s["success_ci_low"], s["success_ci_high"], strict=True)],
        "Mean (km)": [_num(v) for v in s["mean_km"]],
        "Std (km)": [_num(v) for v in s["std_km"]],
        "Median (km)": [_num(v) for v in s["median_km"]],
        "Best (km)": [_num(v) for v in s["best_km"]],
        "Worst (km)": [_num(v) for v in s["worst_km"]],
        "Mean 95% CI (bootstrap)": [f"[{_num(lo)}, {_num(hi)}]" for lo, hi in
                                    zip(s["mean_ci_low_km"], s["mean_ci_high_km"], strict=True)],
        "Median time (s)": [_num(v, 3) for v in s["median_time_s"]],
        "Gap to lattice optimum": [_num(v, 2, " %") for v in s["gap_to_optimum_pct"]],
        "Failures": s["failures"].replace("", DASH),
    })
    if "flyable" in s.columns and s["flyable"].notna().any():
        out.insert(2, "Flyable", [_count(k, n) for k, n in zip(s["flyable"].astype(float), s["trials"], strict=True)])
    if ocean:
        at = list(out.columns).index("Gap to lattice optimum") + 1
        out.insert(at, "Mean travel time (h)", [_num(v, 3) for v in s["mean_travel_time_h"]])
        out.insert(at + 1, "Mean energy (kJ)", [_num(v, 1) for v in s["mean_energy_kj"]])
        if "score_field" in s.columns and (s["score_field"].fillna("") != "").any():
            scored: dict[str, pd.Series | list[str]] = {
                SCORED_IN: s["score_field"].fillna("").replace("", DASH),
                "Reached in score field": [_count(k, n) for k, n in zip(s["score_reached"], s["trials"], strict=True)],
                "Mean travel time in score field (h)": [_num(v, 3) for v in s["mean_score_travel_time_h"]],
                "Mean energy in score field (kJ)": [_num(v, 1) for v in s["mean_score_energy_kj"]],
            }
            for i, (name, values) in enumerate(scored.items()):
                out.insert(at + 2 + i, name, list(values))
    return out.set_index(["World", "Planner"])


SCORED_IN = "Scored in"
SCORE_NOTE = ("in score field: the same paths flown in the second current field named under "
              f"'{SCORED_IN}' (--score-currents: plan on a forecast, score on the next one); "
              "reached: successful trials whose path still reaches the goal there, of all trials; "
              "means over those")


def _count(k: float, n: int) -> str:
    return DASH if not np.isfinite(k) else f"{int(k)}/{n}"


def too_few(needed: int, unit: str = "trials") -> str:
    """The verdict of a test that cannot reach significance with the samples given."""
    return f"too few {unit} to decide (need at least {int(needed)})"


def pairwise_verdicts(pairs: pd.DataFrame) -> np.ndarray:
    """The better planner where the Holm p is below ALPHA; where no outcome of these trials could
    get it there, `too_few` (not "no significant difference", which would read as evidence);
    "no difference" when the two costs were equal in every paired trial."""
    better = np.where(pairs["a12"] > 0.5, pairs["planner_a"], pairs["planner_b"])
    equal = (pairs["test"] == "wilcoxon") & (pairs["informative"] == 0)
    verdict = np.where(pairs["decidable"], "no significant difference",
                       [too_few(n) for n in pairs["trials_needed"]])
    verdict = np.where(equal, "no difference (equal in every trial)", verdict)
    return np.where(pairs["p_holm"] < ALPHA, better, verdict)


def pairwise_display(pairs: pd.DataFrame) -> pd.DataFrame:
    """Pairwise tests with the winner named only when the Holm-corrected p is below ALPHA, and
    the smallest Holm p these trials could give at all."""
    if pairs.empty:
        return pd.DataFrame()
    out = pd.DataFrame({
        "World": pairs["world"], "A": pairs["planner_a"], "B": pairs["planner_b"],
        "Test": pairs["test"],
        "Failed A": [f"{f}/{n}" for f, n in zip(pairs["failed_a"], pairs["n_a"], strict=True)],
        "Failed B": [f"{f}/{n}" for f, n in zip(pairs["failed_b"], pairs["n_b"], strict=True)],
        "Median A (km)": [_num(v) for v in pairs["median_a"]],
        "Median B (km)": [_num(v) for v in pairs["median_b"]],
        "p": [_pvalue(p) for p in pairs["p_value"]],
        "p (Holm)": [_pvalue(p) for p in pairs["p_holm"]],
        "Smallest possible p (Holm)": [_pvalue(p) for p in pairs["p_holm_min"]],
        "A12": [_num(v) for v in pairs["a12"]],
        "Cliff's delta": [_num(v) for v in pairs["cliffs_delta"]],
        "Effect": pairs["effect"], "Shorter": pairwise_verdicts(pairs),
    })
    return out.set_index(["World", "A", "B"])


# ---------------------------------------------------------------- writers

LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                 "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
                 "^": r"\textasciicircum{}", "<": r"\textless{}", ">": r"\textgreater{}",
                 DASH: "--"}


def latex_escape(text: object) -> str:
    """Text safe inside a LaTeX table cell: specials escaped, control characters made spaces."""
    return "".join(LATEX_SPECIAL.get(ch, " " if _is_control(ch) else ch) for ch in str(text))


def _is_control(ch: str) -> bool:
    return unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp")


def _flat(frame: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Index levels become leading columns; numbers are written with two decimals."""
    flat = frame.reset_index() if any(n is not None for n in frame.index.names) else frame
    cells = [[_cell(v) for v in row] for row in flat.itertuples(index=False)]
    return [str(c) for c in flat.columns], cells


def _cell(value: object) -> str:
    if isinstance(value, (float, np.floating)):
        return _num(float(value))
    return str(value)


def to_latex(frame: pd.DataFrame, caption: str, label: str) -> str:
    """A booktabs table (needs only \\usepackage{booktabs}); no jinja2 involved."""
    header, rows = _flat(frame)
    align = "l" * (len(frame.index.names) if frame.index.names[0] else 0)
    align += "r" * (len(header) - len(align))
    lines = [r"\begin{table}[htbp]", r"\centering", f"\\caption{{{latex_escape(caption)}}}",
             f"\\label{{{label}}}", f"\\begin{{tabular}}{{{align}}}", r"\toprule",
             " & ".join(latex_escape(h) for h in header) + r" \\", r"\midrule"]
    lines += [" & ".join(latex_escape(c) for c in row) + r" \\" for row in rows]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def _md_escape(text: str) -> str:
    """A Markdown table cell: markup and HTML escaped (`bench.labels.md_text`), `|` too."""
    return md_text(text)


def to_markdown(frame: pd.DataFrame) -> str:
    header, rows = _flat(frame)
    lines = ["| " + " | ".join(_md_escape(h) for h in header) + " |",
             "|" + "|".join(" --- " if i < len(frame.index.names) else " ---: "
                            for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(_md_escape(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def to_html(frame: pd.DataFrame, table_id: str) -> str:
    header, rows = _flat(frame)
    keys = len(frame.index.names) if frame.index.names[0] is not None else 0
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f'<td class="{"k" if i < keys else "v"}">{html.escape(c)}</td>'
                                    for i, c in enumerate(row)) + "</tr>" for row in rows)
    return (f'<table class="data" id="{html.escape(table_id)}"><thead><tr>{head}</tr></thead>'
            f"<tbody>{body}</tbody></table>")


def write_table(numeric: pd.DataFrame, shown: pd.DataFrame, stem: Path, caption: str,
                folder: Path | None = None) -> None:
    """CSV keeps full precision for reuse; LaTeX gets the rounded, human-readable version. Both
    are written atomically, no link followed below `folder` (the report's; `storage.atomic_write`)."""
    make_folder(stem.parent, folder=folder)
    write_text_atomic(stem.with_suffix(".csv"), numeric.to_csv(index=True), folder=folder)
    write_text_atomic(stem.with_suffix(".tex"), to_latex(shown, caption, f"tab:{stem.name}"), folder=folder)
