"""The `bench` command line: a thin layer over the library (harness, registry, report)."""

from __future__ import annotations

import contextlib
import importlib
import inspect
import math
import os
import sys
import time
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from bench.cli_suite import suite_app
from bench.cli_tune import tune_command
from bench.console import print_line, print_whole, safe_cells, safe_text
from bench.errors import BenchError, UsageError, in_context
from bench.experiment import Experiment, load_experiment, parse_assignments, with_overrides
from bench.settings import EXECUTION, run_options

if TYPE_CHECKING:
    from rich.text import Text

    from bench.params import Parameterized

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Benchmark 3D path planners for AUVs over seabed terrain.",
)
world_app = typer.Typer(no_args_is_help=True, help="Inspect and export worlds.")
app.add_typer(world_app, name="world")
app.add_typer(suite_app, name="suite")
app.command("tune")(tune_command)

out = Console(highlight=False)
if not out.is_terminal and "COLUMNS" not in os.environ:
    out = Console(highlight=False, width=160)  # logs and pipes: no wrapped tables
err = Console(stderr=True, highlight=False)
_state: dict[str, Any] = {"plugins": []}


def _registry():
    from bench.plugins import build_registry, get_plugin_manager, plugin_distributions

    pm = get_plugin_manager(_state["plugins"], probe=True)
    return build_registry(pm), plugin_distributions(pm), pm


@app.callback()
def _main(
    plugin: Annotated[
        list[str] | None,
        typer.Option("--plugin", help="Load a plugin from a .py file, or an installed plugin by its entry-point "
                     "name; no:NAME blocks plugin NAME (repeatable). Also: $BENCH_PLUGINS. "
                     "$BENCH_DISABLE_PLUGIN_AUTOLOAD=1: no installed plugins unless named; "
                     "$BENCH_TRACE_PLUGINS=1: print every hook call."),
    ] = None,
) -> None:
    _state["plugins"] = list(plugin or [])


# -- run ----------------------------------------------------------------------------------------
def run(
    experiment: Annotated[Path | None, typer.Argument(help="Experiment TOML file (optional).")] = None,
    results_dir: Annotated[Path, typer.Option("--results-dir", help="Where run folders go.")] = Path("results"),
    resume: Annotated[Path | None, typer.Option("--resume", help="Re-run only the missing trials of this results folder.")] = None,
    allow_code_change: Annotated[bool, typer.Option("--allow-code-change", help="With --resume: go on although a plugin's code changed (each row keeps its code_hash).")] = False,
    report: Annotated[bool, typer.Option("--report", help="Write the comparison report when done.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or progress lines.")] = False,
    **options: Any,
) -> None:
    """Run planners on worlds for N seeded trials; print the Table 2-style summary."""
    # `options`: the values of the experiment settings' options (`run_signature`), by keyword
    from bench.harness import CampaignInterrupted, run_campaign

    declared = run_options(Experiment)
    given = {o.keyword: _given(options.get(o.keyword)) for _, o in declared}
    if resume is not None:
        refused = ["EXPERIMENT"] if experiment is not None else []
        refused += [o.names[0] for s, o in declared if s.role != EXECUTION and given[o.keyword] is not None]
        if refused:
            raise UsageError(
                f"--resume takes the experiment from {resume}/config.json: drop {refused[0]} "
                "(start a new run to change the experiment)"
            )
        exp = _saved_experiment(resume, {o.keyword: given[o.keyword] for s, o in declared if s.role == EXECUTION})
    else:
        for _, o in declared:
            if o.assignments:
                given[o.keyword] = parse_assignments(given[o.keyword] or [], o.names[0])
        exp = load_experiment(experiment) if experiment is not None else Experiment()
        exp = with_overrides(exp, **given)
    view = ProgressView(quiet)
    view.phase("loading plugins")
    try:
        registry, plugins, _ = _registry()
        outcome = run_campaign(
            exp, registry, results_dir, resume, view.trial, view.start, plugins,
            plugin_files=_plugin_files(), on_phase=view.phase, allow_code_change=allow_code_change,
        )
    except CampaignInterrupted as exc:
        view.stop()
        print_line(err, f"interrupted: {exc}")
        print_line(err, f"resume with: bench run --resume {exc.run_dir}")
        raise typer.Exit(130) from None
    finally:
        view.stop()
    from bench.storage import load_trials

    if resume is not None and outcome.ran == 0:
        print_line(out, f"Nothing to resume: all {outcome.skipped} trials of {outcome.run_dir} are done.")
    trials_df = load_trials(outcome.run_dir)
    trials_df.attrs["run_dir"] = str(outcome.run_dir)
    print_tables(trials_df)
    if report:
        from bench.report import build_report

        page = build_report([outcome.run_dir])
        print_line(out, f"Report: {page}")
    print_line(out, f"Results: {outcome.run_dir}")


def _given(value: Any) -> Any:
    """An option's value, None when it was not given (a repeatable option given no time: [])."""
    return None if isinstance(value, (list, tuple)) and not value else value


_RUN_OWN = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in inspect.signature(run).parameters.values()
            if p.kind is not inspect.Parameter.VAR_KEYWORD]  # the file and the options of the run itself


def run_signature() -> inspect.Signature:
    """`run`'s parameters for Typer: the experiment file, an option for each option of the
    experiment's settings (`bench.settings`, in declaration order), then the run's own options."""
    settings = []
    for _, o in run_options(Experiment):
        kind: Any = list[str] if o.assignments else o.kind
        settings.append(inspect.Parameter(o.keyword, inspect.Parameter.KEYWORD_ONLY, default=None,
                                          annotation=Annotated[kind | None, typer.Option(*o.names, help=o.help)]))
    return inspect.Signature([_RUN_OWN[0], *settings, *_RUN_OWN[1:]])


run.__signature__ = run_signature()  # type: ignore[attr-defined]
app.command()(run)


def _saved_experiment(resume: Path, execution: dict[str, Any]) -> Experiment:
    """The experiment of a results folder, with new execution settings (which do not change
    results); the harness then checks that its resolved configuration is unchanged."""
    import json
    from dataclasses import replace

    from bench.experiment import experiment_from_dict

    config = resume / "config.json"
    if not config.exists():
        raise UsageError(f"cannot resume {resume}: no config.json there")
    try:
        data = json.loads(config.read_text())
    except (ValueError, RecursionError) as exc:
        raise UsageError(f"cannot resume {resume}: config.json is not valid JSON ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise UsageError(f"cannot resume {resume}: config.json does not hold an experiment")
    for record in ("resolved", "inputs", "code"):  # the harness's records: what it resolved to,
        data.pop(record, None)  # the files it read, the code it ran
    exp = experiment_from_dict(data)
    if execution.get("executor") not in (None, exp.executor) and execution.get("scheduler") is None:
        exp = replace(exp, scheduler=None)  # a saved scheduler address belongs to the saved executor
    return with_overrides(exp, **execution)


def _plugin_files() -> tuple[str, ...]:
    """Plugin files from $BENCH_PLUGINS and --plugin, for workers that must load them (Dask)."""
    from bench.plugins import PLUGINS_ENV, plugin_files_of

    env = [p for p in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if p]
    return tuple(plugin_files_of([*env, *_state["plugins"]]))


class ProgressView:
    """What the campaign is doing, then trials done, failures, ETA.

    On a terminal: a spinner naming each set-up phase (compiling kernels, building worlds,
    solving references), then a live bar. When stderr is a pipe or a file: a set-up phase that
    is still running after PLAIN_INTERVAL_S is one line (a set-up of seconds prints nothing, so a
    bad input stays one error line), then a plain progress line every PLAIN_INTERVAL_S and at
    the end. Nothing with --quiet.
    """

    PLAIN_INTERVAL_S = 10.0

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.live = not quiet and err.is_terminal
        self.total = self.done = self.failures = 0
        self._t0 = self._last = time.monotonic()
        self.bar = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[failures]} failed"), TimeElapsedColumn(), TextColumn("ETA"),
            TimeRemainingColumn(), console=err, auto_refresh=False, disable=not self.live,
        )
        self._task: Any = None
        self._status: Any = None  # the set-up spinner (terminal)
        self._timer: Any = None  # the delayed set-up line (pipe)

    def phase(self, text: str) -> None:
        """A set-up phase begins (the previous one ended)."""
        if self.quiet:
            return
        if self.live:
            if self._status is None:
                self._status = err.status(safe_text(text), spinner="dots")
                self._status.start()
            else:
                self._status.update(safe_text(text))
            return
        import threading

        self._cancel_timer()
        self._timer = threading.Timer(self.PLAIN_INTERVAL_S, print_line, (err, f"{text} ..."))
        self._timer.daemon = True
        self._timer.start()

    def _cancel_timer(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _end_phases(self) -> None:
        self._cancel_timer()
        if self._status is not None:
            self._status.stop()
            self._status = None

    def start(self, total: int) -> None:
        self._end_phases()
        self.total, self._t0 = total, time.monotonic()
        if self.live:
            self._task = self.bar.add_task("trials", total=total, failures=0)
            self.bar.start()
            self.bar.refresh()

    def trial(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failures += 0 if row["success"] else 1
        if self.live:
            self.bar.update(self._task, advance=1, failures=self.failures)
            self.bar.refresh()
        elif not self.quiet:
            now = time.monotonic()
            if now - self._last >= self.PLAIN_INTERVAL_S or self.done == self.total:
                self._last = now
                print_line(err, self.line(now - self._t0))

    def line(self, elapsed: float) -> str:
        left = self.total - self.done
        eta = elapsed / self.done * left if self.done else float("nan")
        eta_text = "-" if math.isnan(eta) else _clock(eta)
        return (
            f"trials {self.done}/{self.total}, {self.failures} failed, "
            f"elapsed {_clock(elapsed)}, ETA {eta_text}"
        )

    def stop(self) -> None:
        self._end_phases()
        if self.live:
            self.bar.stop()


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def _trial_columns_that_fit(wide: Any, width: int) -> int:
    """How many trial columns of Table 2 fit beside the planner, Average and Successes columns
    (rich pads each cell by one space a side and draws one border per column)."""
    def cell(texts: list[str]) -> int:
        return max(len(t) for t in texts) + 3

    used = 1 + cell(["planner", *map(str, wide.index)]) + cell(["Average", "00.00"])
    used += cell(["Successes", *wide["Successes"]])
    shown = 0
    for col in wide.columns[:-2]:
        used += cell([col, "000.00"])
        if used > width:
            break
        shown += 1
    return max(shown, 1)


def print_tables(trials: Any) -> None:
    """Table 2 per world (as the report's), then the summary with the harness's gap column, the
    flyable rate and, in currents or under a time/energy cost, travel time and energy."""
    import pandas as pd

    from bench.report.data import read_config, with_field_texts
    from bench.report.stats import score_fields, shows_currents, summarise
    from bench.report.tables import limits_note, table2

    if trials.empty:
        print_line(out, "no trials ran")
        return
    if "problem" in trials.columns and (trials["problem"].astype(str) != "").any():
        print_suite_tables(trials)
        return
    run_dir = trials.attrs.get("run_dir")
    trials = with_field_texts(trials, read_config(Path(run_dir)) if run_dir else {})
    summ = summarise(trials).set_index(["world", "planner"])
    ok = trials[trials["success"]]
    gaps = ok.groupby(["world", "planner"])["gap_to_optimum"].mean()
    for world in dict.fromkeys(trials["world"]):
        here = trials[trials["world"] == world]
        wide = table2(trials, world)
        shown = _trial_columns_that_fit(wide, out.width)
        title = f"Path length (km) on {world}: Table 2 layout; {limits_note(here)}"
        if shown < len(wide.columns) - 2:
            title += f" (first {shown} of {len(wide.columns) - 2} trials; all in the report)"
        table = Table(title=safe_text(title), title_justify="left")
        table.add_column("planner", style="bold", no_wrap=True)
        for col in [*wide.columns[:shown], *wide.columns[-2:]]:
            table.add_column(safe_text(col), justify="right", style="cyan" if col == "Average" else None,
                             no_wrap=True)
        for planner, row in wide.iterrows():
            cells = [_fmt(v) if not pd.isna(v) else safe_text("fail", "red") for v in row.iloc[:shown]]
            table.add_row(*safe_cells([planner, *cells, _fmt(row["Average"]), row["Successes"]]))
        print_whole(out, table)
        ocean = shows_currents(here)
        scored = score_fields(here)
        cost_name = ", ".join(dict.fromkeys(here["cost_name"].astype(str))) if "cost_name" in here else "length"
        caption = (f"Summary on {world}: lengths in km, median planning time in s, gap to the lattice "
                   f"optimum under cost {cost_name}")
        caption += ", mean travel time in h and energy in kJ (successful trials)" if ocean else ""
        if scored:
            caption += (f"; scored h, scored kJ: the same paths flown in {' / '.join(scored)} "
                        "(--score-currents), mean over the successful trials that still reach the "
                        "goal there (reached, of all trials)")
        s = Table(title=safe_text(caption), title_justify="left")
        columns = ["planner", "success", "flyable", "mean", "std", "best", "median", "time", "gap"]
        columns += ["travel h", "kJ"] if ocean else []
        columns += ["scored h", "scored kJ", "reached"] if scored else []
        for col in columns:
            s.add_column(col, justify="left" if col == "planner" else "right", no_wrap=True)
        for planner, r in summ.loc[world].iterrows():
            rate = r["success_rate"]
            colour = "green" if rate == 1 else ("yellow" if rate > 0 else "red")
            gap = gaps.get((world, planner), float("nan"))
            cells = [
                planner, safe_text(f"{rate:.0%}", colour), _rate(r["flyable_rate"]),
                _fmt(r["mean_km"]), _fmt(r["std_km"]), _fmt(r["best_km"]), _fmt(r["median_km"]),
                _fmt(r["median_time_s"], 3), "-" if pd.isna(gap) else f"{100 * gap:.2f}%",
            ]
            if ocean:
                cells += [_fmt(r["mean_travel_time_h"], 3), _fmt(r["mean_energy_kj"], 1)]
            if scored:
                reached = r["score_reached"]
                cells += [_fmt(r["mean_score_travel_time_h"], 3), _fmt(r["mean_score_energy_kj"], 1),
                          "-" if pd.isna(reached) else f"{int(reached)}/{int(r['trials'])}"]
            s.add_row(*safe_cells(cells))
        print_whole(out, s)
    errors = trials.loc[trials["error"].astype(str) != "", ["planner", "world", "trial", "status", "error"]]
    for _, e in errors.head(10).iterrows():
        print_line(err, f"{e['planner']} on {e['world']}, trial {e['trial']}: "
                        f"{in_context(str(e['status']), str(e['error']))}", "yellow")


def _rate(value: Any) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.0%}"


def print_suite_tables(trials: Any) -> None:
    """A suite run: success per stratum and average ranks across problems (the per-problem
    tables are in the report)."""
    from pathlib import Path as _Path

    from bench.report.crossproblem import rank_test, ranking_problem, scores, success_by_stratum
    from bench.report.tables import too_few
    from bench.suites import load_suite

    source = _Path(str(trials.attrs.get("run_dir", "")))
    suite_file = source / "suite.toml"
    strata = load_suite(suite_file).strata_of() if suite_file.is_file() else {
        p: "all" for p in trials["problem"].unique()}
    success = success_by_stratum(trials, strata)
    table = Table(title=safe_text(f"Success per stratum over {trials['problem'].nunique()} problems "
                                  "(95% Wilson interval)"), title_justify="left")
    for col in ("stratum", "planner", "problems", "success", "interval"):
        table.add_column(col, justify="left" if col in ("planner", "stratum") else "right")
    for _, r in success.iterrows():
        table.add_row(*safe_cells([r["stratum"], r["planner"], r["problems"],
                                   f"{r['successes']}/{r['trials']}", f"{r['ci_low']:.2f}-{r['ci_high']:.2f}"]))
    print_whole(out, table)
    table_of_scores = scores(trials)
    if ranking_problem(table_of_scores):  # one planner: a result, not a mistake
        out.print(f"Average rank by cost over problems: none, {ranking_problem(table_of_scores)}.")
        return
    test = rank_test(table_of_scores)
    friedman = (f"Friedman p = {test.pvalue:.3g}" if math.isfinite(test.pvalue)
                else "Friedman's test needs 3 or more planners")
    if math.isfinite(test.pvalue) and not test.decidable:
        friedman += f", {too_few(test.problems_needed or 0, 'problems')}"
    ranks = Table(title=safe_text(f"Average rank by cost over problems ({friedman}; 1 is best, failures "
                                  "rank last), and the mean gap to the lattice optimum"), title_justify="left")
    ranks.add_column("planner")
    ranks.add_column("mean rank", justify="right")
    ranks.add_column("gap", justify="right")
    gaps = trials[trials["success"]].groupby("planner")["gap_to_optimum"].mean()
    for planner, rank in test.mean_ranks.sort_values().items():
        gap = gaps.get(planner, float("nan"))
        ranks.add_row(*safe_cells([planner, f"{rank:.2f}", "-" if not math.isfinite(gap) else f"{100 * gap:.2f}%"]))
    print_whole(out, ranks)


# -- list / plugins -----------------------------------------------------------------------------
def _params_text(cls: type[Parameterized], overrides: dict[str, Any]) -> str:
    defaults = {**cls.param_defaults(), **overrides}
    return ", ".join(f"{k}={v!r}" for k, v in defaults.items()) or "-"


_LISTED = (  # (title, Registry table, kind in Registry.sources)
    ("Planners", "planners", "planner"), ("Worlds", "worlds", "world"),
    ("Currents", "currents", "currents"), ("Costs", "costs", "cost"), ("Smoothers", "smoothers", "smoother"),
)


@app.command("list")
def list_cmd() -> None:
    """Show every planner, world, metric, current field, cost and smoother with the plugin it
    comes from and its parameters (defaults) or, for a metric, its columns."""
    registry, _, _ = _registry()
    for title, attr, kind in _LISTED:
        table = Table(title=title, title_justify="left", show_lines=False)
        table.add_column("id", style="bold cyan")
        table.add_column("source")
        table.add_column("description")
        table.add_column("parameters (defaults)")
        for sid, spec in sorted(getattr(registry, attr).items()):
            params: str | Text
            try:  # a "module:Class" is imported here: the built-ins' modules are light
                params = _params_text(spec.load(), spec.kwargs)
            except BenchError as exc:
                params = safe_text(exc, "red")
            table.add_row(*safe_cells([sid, registry.sources[(kind, sid)], spec.description, params]))
        out.print(table)
        if title == "Worlds":
            table = Table(title="Metrics", title_justify="left")
            for col in ("id", "source", "description", "columns"):
                table.add_column(col, style="bold cyan" if col == "id" else None)
            for mid, metric in sorted(registry.metrics.items()):
                table.add_row(*safe_cells([mid, registry.sources[("metric", mid)], metric.description,
                                           ", ".join(c.name for c in metric.columns)]))
            out.print(table)


@app.command()
def plugins() -> None:
    """Show every loaded plugin: where it comes from (built-in, an installed package's entry
    point, a file), the plugin API it declares, and the ids it registered by kind."""
    from bench import PLUGIN_API
    from bench.plugin_api import declared_api
    from bench.plugins import DEFAULT_PLUGINS, plugin_label
    from bench.registry import HOOKS

    registry, dists, pm = _registry()
    versions = {d["plugin"]: f"{d['dist']} {d['version']}" for d in dists if "dist" in d}
    given: dict[str, dict[str, list[str]]] = {}
    for (kind, sid), source in registry.sources.items():
        given.setdefault(source, {}).setdefault(kind, []).append(sid)
    table = Table(title=f"Plugins (this seabench provides plugin API {PLUGIN_API})", title_justify="left")
    table.add_column("plugin")
    table.add_column("source", no_wrap=True)
    table.add_column("plugin API")
    table.add_column("gives (ids by kind)")
    for name, plugin in pm.list_name_plugin():
        if plugin is None:  # blocked (no:NAME)
            continue
        built_in = name in DEFAULT_PLUGINS
        api = declared_api(plugin) or (PLUGIN_API if built_in else "undeclared")
        if name in versions:
            source = f"entry point of {versions[name]}"
        else:
            source = "built-in" if built_in else "file " + str(getattr(plugin, "__file__", ""))
        ids = given.get(plugin_label(pm, plugin), {})
        parts = []
        for hook in sorted(h.name for h in pm.get_hookcallers(plugin) or []):
            kind = HOOKS.get(hook)
            if kind is None:
                parts.append(hook)
            else:
                parts.append(f"{kind}: {', '.join(sorted(ids.get(kind, []))) or '-'}")
        table.add_row(*safe_cells([name, source, api, "; ".join(parts)]))
    out.print(table)
    blocked = [name for name, plugin in pm.list_name_plugin() if plugin is None]
    if blocked:
        print_line(out, f"Blocked: {', '.join(blocked)}")


# -- world --------------------------------------------------------------------------------------
@world_app.command("show")
def world_show(
    name: Annotated[str, typer.Argument(help="World id, e.g. paper.")],
    world_param: Annotated[list[str] | None, typer.Option("--world-param", help="World parameter KEY=VALUE (repeatable).")] = None,
    export: Annotated[Path | None, typer.Option("--export", help="Write the mesh (.glb, .stl, .ply, .obj).")] = None,
    safety_radius: Annotated[float | None, typer.Option("--safety-radius", help="AUV safety radius (m); short for --vehicle safety_radius=R.")] = None,
    vehicle: Annotated[list[str] | None, typer.Option("--vehicle", help="Vehicle setting KEY=VALUE (repeatable), as for bench run: default endpoints leave room for it.")] = None,
    currents: Annotated[str | None, typer.Option("--currents", help="Current field to describe on the world (default: the world's own, if any).")] = None,
    current_param: Annotated[list[str] | None, typer.Option("--current-param", help="Parameter KEY=VALUE of --currents (repeatable).")] = None,
) -> None:
    """Print a world's summary (extent, land and water, depth range, projection and its
    distortion, free lattice fraction, straight-line distance, and for currents from a file its
    levels, records and policies), then check its start and goal: the summary is printed even
    when they cannot be placed (exit 2 then)."""
    from bench.experiment import vehicle_from
    from bench.vehicle import vehicle_problems
    from bench.world import build_world

    values = parse_assignments(vehicle or [], "--vehicle")
    if safety_radius is not None:
        if "safety_radius" in values:
            raise UsageError("give --safety-radius or --vehicle safety_radius=..., not both")
        values["safety_radius"] = safety_radius
    auv = vehicle_from(values, "--vehicle")
    problems = vehicle_problems(auv)
    if problems:
        raise UsageError(problems[0])
    registry, _, _ = _registry()
    factory = registry.make_world_factory(name, **parse_assignments(world_param or [], "--world-param"))
    world = build_world(factory, auv)
    safety_radius = auv.safety_radius
    summary = world.summary(safety_radius)
    params = parse_assignments(current_param or [], "--current-param")
    if params and currents is None:
        raise UsageError("--current-param needs --currents NAME")
    maker = registry.make_currents(currents, **params) if currents is not None else world.currents
    if maker is not None:
        from bench.currents import build_field

        summary.update(_current_rows(build_field(maker, world), world, auv))
    table = Table(title=safe_text(f"World {name}"), title_justify="left", show_header=False)
    table.add_column("key", style="bold")
    table.add_column("value")
    for key, value in summary.items():
        table.add_row(*safe_cells([key, _pretty(value)]))
    out.print(table)
    world.check_endpoints(safety_radius)  # a WorldError: one line, exit 2, after the summary
    if export is not None:
        if export.suffix.lower() not in (".glb", ".stl", ".ply", ".obj"):
            raise UsageError(f"--export {export}: use a .glb, .stl, .ply or .obj file name")
        world.all_meshes().export(export)
        print_line(out, f"Mesh: {export}")


CURRENT_ROWS = {"currents": "current field", "source": "current source", "layout": "current layout",
                "levels": "current levels", "time_span": "current records", "policies": "current policies"}


def _current_rows(field: Any, world: Any, vehicle: Any) -> dict[str, Any]:
    """What a field from a file covers, and what the vehicle departing at t = 0 would meet
    beyond it (as `bench run` warns)."""
    info = field.describe()
    rows = {label: info[k] for k, label in CURRENT_ROWS.items() if info.get(k) not in (None, "", [])}
    try:
        lines = field.extrapolations(world, vehicle, 0.0, vehicle.speed)
    except UsageError as exc:
        lines = [str(exc)]
    for n, line in enumerate(lines, 1):
        rows[f"current warning {n}"] = line
    return rows


def _pretty(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:,.3f}" if abs(value) < 10 else f"{value:,.0f}"
    if isinstance(value, list):
        return "[" + ", ".join(_pretty(v) for v in value) + "]"
    if isinstance(value, dict):
        return ", ".join(f"{k}={v}" for k, v in value.items() if v is not None)
    return str(value)


# -- report / export ----------------------------------------------------------------------------
@app.command()
def report(
    results: Annotated[list[Path], typer.Argument(help="One or more results folders to combine.")],
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Folder for the report (default: the first results folder).")] = None,
) -> None:
    """Write the comparison report (HTML, Markdown, CSV, LaTeX, figures)."""
    from bench.report import build_report

    page = build_report(list(results), output)
    print_line(out, f"Report: {page}")


@app.command()
def export(
    results: Annotated[Path, typer.Argument(help="Results folder.")],
    format: Annotated[str, typer.Option("--format", "-f", help="ompl-log, ompl-db or ioh (a suite run).")] = "ompl-log",
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Output file (ompl-*) or folder (ioh).")] = None,
    counter: Annotated[str, typer.Option("--ioh-evaluations", help="ioh: what counts as an evaluation (checks, point_checks, segment_checks, cost_evals, iterations).")] = "checks",
    value: Annotated[str, typer.Option("--ioh-value", help="ioh: the value logged, gap (to the optimum) or cost.")] = "gap",
    archive: Annotated[bool, typer.Option("--zip", help="ioh: also write FOLDER.zip for IOHanalyzer's upload.")] = False,
) -> None:
    """Export a run as an OMPL benchmark log, a Planner Arena database, or IOHprofiler data."""
    if format in ("ompl-log", "ompl-db"):
        from bench.report import export_ompl

        path = export_ompl(results, format, output if output is not None else Path("benchmark.log"))
    elif format == "ioh":
        from bench.report.ioh import export_run_ioh

        path = export_run_ioh(results, output if output is not None else results / "ioh",
                              counter=counter, value=value, archive=archive)
    else:
        raise UsageError(f"unknown export format {format!r}; use ompl-log, ompl-db or ioh")
    print_line(out, f"Exported: {path}")


def _click_exceptions() -> tuple[type[BaseException], ...]:
    """Click's exception classes: typer bundles its own click, and a plain click may be there too."""
    found: list[type[BaseException]] = []
    for module in ("typer._click.exceptions", "click.exceptions"):
        with contextlib.suppress(ImportError):
            found.append(importlib.import_module(module).ClickException)
    return tuple(found)


def _usage_line(exc: BaseException) -> str:
    """A click usage error as one line: the message, and the command it was about."""
    message = " ".join(str(getattr(exc, "format_message", lambda: str(exc))()).split())
    ctx = getattr(exc, "ctx", None)
    command = getattr(ctx, "command_path", "") if ctx is not None else ""
    where = f" (see: {command} --help)" if command else ""
    return f"error: {message}{where}"


def _one_line_warnings(message: Any, category: Any, filename: str, lineno: int, file: Any = None,
                       line: str | None = None) -> None:
    print_line(err, f"warning: {' '.join(str(message).split())}")


def main() -> None:
    """Entry point: user mistakes become one line on stderr and exit code 2, never a traceback."""
    import warnings

    warnings.showwarning = _one_line_warnings  # e.g. a damaged journal line: one line, not two
    clicks = _click_exceptions()
    try:
        code = app(standalone_mode=False)  # click returns, not raises, a typer.Exit's code here
        if isinstance(code, int) and code:
            sys.exit(code)
    except UsageError as exc:
        for line in str(exc).splitlines() or [type(exc).__name__]:
            print_line(err, f"error: {line}")
        sys.exit(2)
    except BenchError as exc:
        print_line(err, f"error: {exc}")
        sys.exit(2)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        print_line(err, "aborted")
        sys.exit(130)
    except KeyboardInterrupt:
        print_line(err, "interrupted")
        sys.exit(130)
    except clicks as exc:  # bad options, unknown commands, wrong types: the user's mistake
        print_line(err, _usage_line(exc))
        sys.exit(2)
    except Exception as exc:  # a bug of ours: one line, details on request
        if os.environ.get("BENCH_DEBUG"):
            traceback.print_exc()
        print_line(err, f"error: {type(exc).__name__}: {exc} (set BENCH_DEBUG=1 for the traceback)")
        sys.exit(1)


if __name__ == "__main__":
    main()
