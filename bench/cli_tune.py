"""`bench tune`: the command-line face of `bench.tune` (tune a planner on a training suite with
Optuna, evaluate it on a held-out suite). The logic lives in the library; this prints."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from bench.console import print_line, safe_cells
from bench.errors import UsageError

_out = Console(highlight=False)
if not _out.is_terminal and "COLUMNS" not in os.environ:
    _out = Console(highlight=False, width=160)
_err = Console(stderr=True, highlight=False)


def tune_command(
    planner: Annotated[str | None, typer.Argument(help="Planner id to tune, e.g. aco (it must declare a tuning space).")] = None,
    suite: Annotated[str | None, typer.Option("--suite", help="Training suite (file or built-in name), e.g. small-train.")] = None,
    budget: Annotated[int | None, typer.Option("--budget", help="Configurations to score (Optuna trials, pruned ones included); the same for every planner compared.")] = None,
    test_suite: Annotated[str | None, typer.Option("--test-suite", help="Held-out suite the result is evaluated on, e.g. small-test.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the sampler and the trial seeds: the same seed gives the same study.")] = 0,
    trials_per_problem: Annotated[int, typer.Option("--trials-per-problem", help="Runs per training problem and configuration.")] = 3,
    test_trials: Annotated[int, typer.Option("--test-trials", help="Runs per test problem and configuration.")] = 5,
    batches: Annotated[int, typer.Option("--batches", help="Pruning checkpoints: the training problems in this many batches.")] = 4,
    failure_gap: Annotated[float, typer.Option("--failure-gap", help="The gap a failed run scores (1 = a path twice the optimum).")] = 1.0,
    time_limit: Annotated[float | None, typer.Option("--time-limit", "-t", help="Seconds per run (default 5, as bench run).")] = None,
    clock: Annotated[str, typer.Option("--clock", help="Clock of the time limit: wall or cpu.")] = "wall",
    max_iterations: Annotated[int | None, typer.Option("--max-iterations", help="Iteration budget per run.")] = None,
    max_checks: Annotated[int | None, typer.Option("--max-checks", help="Collision-query budget per run.")] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Parallel worker processes (default: one per core).")] = 0,
    results_dir: Annotated[Path, typer.Option("--results-dir", help="Where the study folder goes.")] = Path("results"),
    resume: Annotated[Path | None, typer.Option("--resume", help="Go on with this study folder (optionally with a larger --budget).")] = None,
) -> None:
    """Tune a planner's declared parameters on a training suite (Optuna TPE, median pruning,
    mean gap to the optimum, failures penalised), then evaluate presets, defaults and the tuned
    configuration on a held-out suite."""
    from bench.cli import _registry
    from bench.tune import TuneInterrupted, TuneSettings, resume_tune, tune

    registry, _, _ = _registry()
    view = _progress_line
    try:
        if resume is not None:
            given = {"PLANNER": planner, "--suite": suite, "--test-suite": test_suite,
                     "--time-limit": time_limit, "--max-iterations": max_iterations,
                     "--max-checks": max_checks}
            extra = [flag for flag, value in given.items() if value is not None]
            if extra:
                raise UsageError(f"--resume takes the study's settings from {resume}: drop {extra[0]} "
                                 "(only --budget may change)")
            outcome = resume_tune(resume, registry, budget, view)
        else:
            if planner is None or suite is None or budget is None:
                missing = "PLANNER" if planner is None else "--suite" if suite is None else "--budget"
                raise UsageError(f"bench tune needs {missing} (e.g. bench tune aco --suite small-train "
                                 "--budget 40), or --resume STUDY")
            limit = 5.0 if time_limit is None and max_iterations is None and max_checks is None else time_limit
            settings = TuneSettings(
                planner=planner, suite=suite, budget=budget, seed=seed,
                trials_per_problem=trials_per_problem, test_suite=test_suite, test_trials=test_trials,
                batches=batches, failure_gap=failure_gap, time_limit=limit,
                max_iterations=max_iterations, max_checks=max_checks, clock=clock, jobs=jobs,
            )
            outcome = tune(settings, registry, results_dir, view)
    except TuneInterrupted as exc:
        print_line(_err, f"interrupted: {exc}")
        print_line(_err, f"resume with: bench tune --resume {exc.study_dir}")
        raise typer.Exit(130) from None
    print_line(_out, f"Best configuration (mean training gap {100 * outcome.best_value:.3f} %): "
               + ", ".join(f"{k}={_value(v)}" for k, v in outcome.best_params.items()))
    if outcome.test is not None:
        _out.print(test_rich_table(outcome.test))
        print_line(_out, f"Test runs: {outcome.test_run}")
    print_line(_out, f"Study: {outcome.study_dir}")


def _progress_line(info: dict[str, Any]) -> None:
    what = "pruned" if info["pruned"] else "scored"
    print_line(_err, f"configuration {info['done']}/{info['budget']} {what}: mean gap "
               f"{100 * info['value']:.3f} % over {info['runs']} runs ({info['successes']} successful)")


def _value(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else repr(v)


def _pct(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{100 * v:.2f}%"


def test_rich_table(table: Any) -> Table:
    out = Table(title="On the test suite: mean gap to the optimum (failures scored as the failure "
                "gap), median gap, mean gap of successful runs; paired with the defaults "
                "(same problem and seed); and the mean gap on the training suite",
                title_justify="left")
    for col in ("configuration", "runs", "success", "mean gap", "median gap", "successful mean",
                "better / worse than defaults", "Wilcoxon p", "train mean gap"):
        out.add_column(col, justify="left" if col == "configuration" else "right")
    for _, r in table.iterrows():
        paired = ("-" if not math.isfinite(r["better_than_defaults"])
                  else f"{int(r['better_than_defaults'])} / {int(r['worse_than_defaults'])}")
        p = r["wilcoxon_p_vs_defaults"]
        out.add_row(*safe_cells([r["configuration"], r["runs"], f"{r['successes']}/{r['runs']}",
                                 _pct(r["mean_gap"]), _pct(r["median_gap"]), _pct(r["mean_gap_successful"]),
                                 paired, "-" if not math.isfinite(p) else f"{p:.2g}",
                                 _pct(float(r.get("train_mean_gap", math.nan)))]))
    return out
