"""Composable planner termination conditions, after OMPL's PlannerTerminationCondition.

The contract every planner follows: poll the condition in its loops (`while not ptc(): ...`) and
call `ptc.iteration()` once per iteration, where each planner documents what one iteration is
(an ACO colony iteration, one OMPL termination check, one A* expansion). The condition therefore
knows the iteration budget as well as the clock, and a budget is enforced in one place.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from bench import jit

if TYPE_CHECKING:
    from bench.effort import EffortCounter

CLOCKS = ("wall", "cpu")


def clock_function(clock: str) -> Callable[[], float]:
    """`wall`: monotonic wall-clock seconds; `cpu`: CPU seconds of this (trial) process; both
    without the time numba spent compiling or loading kernels (`bench.jit`), which is not
    planning.

    CPU time makes a time-limited trial do about the same work on a busy machine as on a quiet
    one: the planner is charged only for the time it was actually running.
    """
    if clock == "wall":
        return lambda: time.perf_counter() - jit.CLOCK.wall_s
    if clock == "cpu":
        return lambda: time.process_time() - jit.CLOCK.cpu_s
    raise ValueError(f"unknown clock {clock!r}; use one of {', '.join(CLOCKS)}")


class TerminationCondition:
    """A callable that answers True once planning must stop; `terminate()` forces it.

    `iteration()` counts one planner iteration; composite conditions pass the count on to the
    conditions they are made of, so `any_of(timed(5), max_iterations(100))` stops at whichever
    comes first.
    """

    def __init__(
        self,
        predicate: Callable[[], bool] | None = None,
        description: str = "never",
        children: Sequence[TerminationCondition] = (),
    ):
        self._predicate = predicate or (lambda: False)
        self._forced = threading.Event()
        self._children = tuple(children)
        self.iterations = 0
        self.description = description

    def __call__(self) -> bool:
        return self._forced.is_set() or bool(self._predicate())

    def iteration(self, count: int = 1) -> None:
        """Record `count` finished planner iterations."""
        self.iterations += count
        for child in self._children:
            child.iteration(count)

    def terminate(self) -> None:
        self._forced.set()

    @property
    def forced(self) -> bool:
        return self._forced.is_set()

    def __or__(self, other: TerminationCondition) -> TerminationCondition:
        return any_of(self, other)

    def __repr__(self) -> str:
        return f"TerminationCondition({self.description})"


def never() -> TerminationCondition:
    return TerminationCondition()


def timed(seconds: float, clock: str = "wall") -> TerminationCondition:
    """True once `seconds` of the given clock have passed since this call."""
    now = clock_function(clock)
    deadline = now() + seconds
    unit = "s" if clock == "wall" else " CPU s"
    cond = TerminationCondition(lambda: now() >= deadline, f"timed({seconds:g}{unit})")
    cond.deadline = deadline  # type: ignore[attr-defined]
    cond.clock = clock  # type: ignore[attr-defined]
    return cond


def max_iterations(n: int) -> TerminationCondition:
    """True once `n` iterations were recorded with `iteration()`."""
    cond = TerminationCondition(description=f"max_iterations({n})")
    cond._predicate = lambda: cond.iterations >= n
    return cond


def max_checks(n: int, effort: EffortCounter) -> TerminationCondition:
    """True once the trial made `n` collision queries (points and segments), as counted by the
    collision checker, whichever planner asked them."""
    return TerminationCondition(lambda: effort.checks >= n, f"max_checks({n})")


def any_of(*conditions: TerminationCondition) -> TerminationCondition:
    desc = " | ".join(c.description for c in conditions)
    return TerminationCondition(lambda: any(c() for c in conditions), desc, conditions)


def all_of(*conditions: TerminationCondition) -> TerminationCondition:
    desc = " & ".join(c.description for c in conditions)
    return TerminationCondition(lambda: all(c() for c in conditions), desc, conditions)
