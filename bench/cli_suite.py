"""`bench suite`: make a problem suite, show its strata, list the built-in ones.

The integrator mounts it with `app.add_typer(suite_app, name="suite")`; user mistakes raise
`bench.errors.UsageError` subclasses, which `bench.cli.main` prints as one line (exit 2).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from bench.console import print_line, print_whole, safe_cells

suite_app = typer.Typer(no_args_is_help=True, help="Make and inspect problem suites (docs/suites.md).")
_out = Console(highlight=False)
if not _out.is_terminal and "COLUMNS" not in os.environ:
    _out = Console(highlight=False, width=160)  # logs and pipes: no wrapped tables (as bench.cli)


@suite_app.command("make")
def make(
    name: Annotated[str, typer.Argument(help="Suite name, e.g. auv-small (or auv-small-v2).")],
    worlds: Annotated[str, typer.Option("--worlds", "-w", help="Comma-separated world specs: seamounts,canyon,fractal,paper,grid:FILE; parameters as id(key=value,...).")] = "seamounts,canyon,fractal,paper",
    problems: Annotated[int, typer.Option("--problems", "-n", help="Number of problems.")] = 24,
    seed: Annotated[int, typer.Option("--seed", help="Suite seed: terrains and start/goal pairs derive from it.")] = 0,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Suite file to write (default: NAME-vVERSION.toml).")] = None,
    version: Annotated[int | None, typer.Option("--version", help="Suite version (default 1, or the -vN in NAME).")] = None,
    description: Annotated[str, typer.Option("--description", help="One line saying what the suite is for.")] = "",
    min_distance: Annotated[float, typer.Option("--min-distance", help="Smallest straight start-goal distance (m).")] = 8000.0,
    per_terrain: Annotated[int, typer.Option("--per-terrain", help="Problems per terrain (sets how many seeds each world gets).")] = 3,
    tries: Annotated[int, typer.Option("--tries", help="Start/goal pairs drawn per wanted problem, at most.")] = 20,
    exclude: Annotated[str | None, typer.Option("--exclude", help="A suite (file or name) whose terrains and problems to avoid, e.g. the training split.")] = None,
    safety_radius: Annotated[float, typer.Option("--safety-radius", help="The vehicle's safety radius (m).")] = 100.0,
) -> None:
    """Sample feasible start/goal pairs, stratify them by measured difficulty, write the file."""
    from bench.suites import resolve_suite, save_suite, show_suite
    from bench.suites.make import make_suite
    from bench.suites.model import SuiteError
    from bench.vehicle import Vehicle

    if not safety_radius > 0:
        raise SuiteError(f"--safety-radius must be > 0 metres, got {safety_radius}")
    suite = make_suite(
        name, worlds, problems, seed, version=version, description=description,
        vehicle=Vehicle(safety_radius=safety_radius), min_distance=min_distance,
        problems_per_terrain=per_terrain, tries_per_problem=tries,
        exclude=resolve_suite(exclude) if exclude else None,
    )
    path = save_suite(suite, output or Path(f"{suite.full_name}.toml"))
    _out.print(show_suite(suite))
    print_line(_out, f"Suite: {path}")


@suite_app.command("show")
def show(
    suite: Annotated[str, typer.Argument(help="Suite file or built-in name (e.g. auv-small).")],
    problems: Annotated[bool, typer.Option("--problems", help="Also list every problem.")] = False,
) -> None:
    """Print a suite's strata: problems per stratum and world, median difficulty, thresholds."""
    from rich.table import Table

    from bench.suites import show_suite

    summary = show_suite(suite)
    _out.print(summary)
    if problems:
        table = Table(title="Problems", title_justify="left")
        cols = ["problem", "world", "stratum", "detour_ratio", "optimum_ratio", "free_fraction",
                "straight_line_m", "hash"]
        for col in cols:
            table.add_column(col.replace("_", " "), justify="left" if col in ("problem", "world", "stratum", "hash") else "right")
        for row in summary.problems[cols].itertuples(index=False):
            table.add_row(*safe_cells(f"{v:.3f}" if isinstance(v, float) and abs(v) < 100 else
                                      f"{v:,.0f}" if isinstance(v, float) else v for v in row))
        print_whole(_out, table)


@suite_app.command("list")
def list_suites() -> None:
    """The built-in suites, with their size and description."""
    from rich.table import Table

    from bench.suites import builtin_suites, load_suite

    table = Table(title="Built-in suites", title_justify="left")
    for col in ("name", "problems", "worlds", "description"):
        table.add_column(col)
    for full, path in builtin_suites().items():
        s = load_suite(path)
        worlds = ", ".join(dict.fromkeys(p.world.id for p in s.problems))
        table.add_row(*safe_cells([full, len(s), worlds, s.description]))
    _out.print(table)
