"""Planners and a metric whose text is hostile: lone surrogates, rich markup, terminal escape
sequences, carriage returns, NUL, 100 MB of text (issue 19, "text is data"). Loaded with
`--plugin` next to `faulty.py` (which has `test_hills`); each planner's path (when it returns
one) goes over the top of `test_hills`, so its row is about its text only.
"""

from __future__ import annotations

import numpy as np

from bench import (
    Column,
    MetricSpec,
    Planner,
    PlannerCapabilities,
    PlannerSpec,
    PlanResult,
    PlanStatus,
    hookimpl,
)

SURROGATES = "lone \ud800 and \udfff, a pair \ud83d\ude00"
MARKUP = "[/] [link=http://x]click[/link] [bold red]loud[/] [/yellow]"
ESCAPES = "\x1b[2J\x1b[31mred\x1b[0m \x1b]8;;http://x\x07link\x1b]8;;\x07 \rOVERWRITTEN \x00 \x07 \u202eevil"
HUGE_CHARACTERS = 100 * 2**20  # a 100 MB message
METRIC_TEXT = f"{SURROGATES} {MARKUP} {ESCAPES} " + "m" * 200_000  # over the 64 KiB cap


def _over(problem) -> np.ndarray:
    top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
    a, b = problem.start, problem.goal
    return np.array([a, [*a[:2], top], [*b[:2], top], b], dtype=float)


class _Base(Planner):
    capabilities = PlannerCapabilities(optimizing=False, counts_iterations=False)


class Surrogates(_Base):
    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.FAILED, None, message=SURROGATES)


class Markup(_Base):
    """An exact path whose message is rich markup (an exact row shows its message as error)."""

    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.EXACT, _over(problem), message=MARKUP)


class Escapes(_Base):
    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.FAILED, None, message=ESCAPES)


class Huge(_Base):
    def solve(self, problem, ptc):
        return PlanResult(PlanStatus.FAILED, None, message="begin " + "x" * HUGE_CHARACTERS + " end")


class RaisesHostile(_Base):
    """Raises with all of it in the exception's text (which the worker prints to the log)."""

    def solve(self, problem, ptc):
        raise RuntimeError(f"{SURROGATES} {MARKUP} {ESCAPES}")


def hostile_note(ctx):
    return {"x_note": METRIC_TEXT}


@hookimpl
def bench_register_planners():
    return [PlannerSpec("x_surrogates", Surrogates), PlannerSpec("x_markup", Markup),
            PlannerSpec("x_escapes", Escapes), PlannerSpec("x_huge", Huge),
            PlannerSpec("x_raises", RaisesHostile)]


@hookimpl
def bench_register_metrics():
    return [MetricSpec("x_text", hostile_note, "a string full of hostile text",
                       (Column("x_note", "string", f"a note {MARKUP} {ESCAPES}"),))]
