"""Composable planner termination conditions, after OMPL's PlannerTerminationCondition.

Planners poll the condition inside their loops (`while not ptc(): ...`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class TerminationCondition:
    """A callable that answers True once planning must stop; `terminate()` forces it."""

    def __init__(self, predicate: Callable[[], bool] | None = None, description: str = "never"):
        self._predicate = predicate or (lambda: False)
        self._forced = threading.Event()
        self.description = description

    def __call__(self) -> bool:
        return self._forced.is_set() or bool(self._predicate())

    def terminate(self) -> None:
        self._forced.set()

    def __or__(self, other: TerminationCondition) -> TerminationCondition:
        return any_of(self, other)

    def __repr__(self) -> str:
        return f"TerminationCondition({self.description})"


def never() -> TerminationCondition:
    return TerminationCondition()


def timed(seconds: float) -> TerminationCondition:
    """True once `seconds` of wall-clock time have passed since this call."""
    deadline = time.perf_counter() + seconds
    cond = TerminationCondition(lambda: time.perf_counter() >= deadline, f"timed({seconds:g}s)")
    cond.deadline = deadline  # type: ignore[attr-defined]
    return cond


def any_of(*conditions: TerminationCondition) -> TerminationCondition:
    desc = " | ".join(c.description for c in conditions)
    return TerminationCondition(lambda: any(c() for c in conditions), desc)


def all_of(*conditions: TerminationCondition) -> TerminationCondition:
    desc = " & ".join(c.description for c in conditions)
    return TerminationCondition(lambda: all(c() for c in conditions), desc)
