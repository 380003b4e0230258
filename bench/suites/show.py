"""`show_suite`: the strata of a suite as data (pandas), as a rich renderable and as text."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from bench.suites.files import resolve_suite
from bench.suites.model import Strata, Suite

MEASURES = ("detour_ratio", "optimum_ratio", "free_fraction", "straight_line_m")


def rules(strata: Strata) -> list[str]:
    """The thresholds in words, as docs/suites.md states them."""
    easy, medium, hard = strata.names
    return [
        f"{hard}: detour ratio >= {strata.hard_min_detour:g}, or free fraction <= "
        f"{strata.hard_max_free:g}, or current/speed >= {strata.hard_min_current:g}",
        f"{easy}: detour ratio <= {strata.easy_max_detour:g}, free fraction >= "
        f"{strata.easy_min_free:g} and current/speed <= {strata.easy_max_current:g}",
        f"{medium}: every other problem",
    ]


def problems_frame(suite: Suite) -> pd.DataFrame:
    """One row per problem: id, world, stratum, hash and the measured difficulty."""
    rows = []
    for p in suite.problems:
        d = p.difficulty.to_dict() if p.difficulty else {}
        rows.append({"problem": p.id, "world": p.world.id, "stratum": p.stratum, "hash": p.hash,
                     **d})
    return pd.DataFrame(rows)


def strata_frame(suite: Suite) -> pd.DataFrame:
    """One row per stratum (in the suite's order): how many problems, from which worlds, and the
    median of each difficulty measure."""
    probs = problems_frame(suite)
    worlds = list(dict.fromkeys(probs["world"]))
    rows = []
    for stratum in suite.strata.names:
        g = probs[probs["stratum"] == stratum]
        row: dict[str, object] = {"stratum": stratum, "problems": len(g)}
        for w in worlds:
            row[w] = int((g["world"] == w).sum())
        for m in MEASURES:
            row[f"median_{m}"] = float(g[m].median()) if m in g and len(g) else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


@dataclass
class SuiteSummary:
    suite: Suite
    strata: pd.DataFrame
    problems: pd.DataFrame
    rules: list[str]
    notes: list[str] = field(default_factory=list)

    @property
    def title(self) -> str:
        s = self.suite
        return f"Suite {s.full_name}: {len(s)} problems, seed {s.seed} (measures: medians)"

    def __rich__(self):
        from rich.console import Group
        from rich.table import Table

        from bench.console import safe_cells, safe_text

        table = Table(title=safe_text(self.title), title_justify="left")
        for col in self.strata.columns:
            table.add_column(safe_text(_header(col)), justify="left" if col == "stratum" else "right")
        for row in self.strata.itertuples(index=False):
            table.add_row(*safe_cells(_cell(v) for v in row))
        parts = [table, *safe_cells(self.rules)]
        parts += safe_cells(f"note: {n}" for n in self.notes)
        return Group(*parts)

    def text(self) -> str:
        shown = self.strata.copy()
        shown.columns = [_header(c) for c in shown.columns]
        body = shown.to_string(index=False, formatters={c: _cell for c in shown.columns})
        return "\n".join([self.title, body, *self.rules, *(f"note: {n}" for n in self.notes)])

    def __str__(self) -> str:
        return self.text()


HEADERS = {"median_detour_ratio": "detour", "median_optimum_ratio": "optimum/line",
           "median_free_fraction": "free line", "median_straight_line_m": "line (m)"}


def _header(col: str) -> str:
    """Short column names; the measures are medians over the stratum's problems."""
    return HEADERS.get(col, col)


def _cell(value: object) -> str:
    if isinstance(value, float):
        return "-" if value != value else (f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3f}")
    return str(value)


def show_suite(suite_or_path: Suite | str | Path) -> SuiteSummary:
    """The strata table of a suite (a `Suite`, a file or a built-in name)."""
    suite = suite_or_path if isinstance(suite_or_path, Suite) else resolve_suite(suite_or_path)
    notes = [str(n) for n in suite.generator.get("notes", [])]
    return SuiteSummary(suite, strata_frame(suite), problems_frame(suite), rules(suite.strata), notes)
