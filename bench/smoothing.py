"""Path smoothing as an experiment factor: the `Smoother` contract and the harness-side guard.

A smoother post-processes a planner's path (`bench_register_smoothers`; built-ins in the
`smoothers` package). `apply_smoother` is what the harness calls: it gives the smoother a
problem with its own seeded generator, times it, and enforces the contract that a smoother never
turns a collision-free path into a colliding one (the world's FCL checker decides). Its outcome
carries the row values of `SMOOTHING_COLUMNS`.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.params import Parameterized
from bench.schema import Column

if TYPE_CHECKING:
    from bench.problem import Problem

SMOOTHER_STREAM = 0x5EAB  # mixed with the trial seed: the smoother's generator is its own


class Smoother(Parameterized):
    """Base class of smoother plugins.

    `__init__` takes keyword parameters with defaults and only stores them (as for planners).
    `smooth(path, problem)` returns the smoothed (N, 3) path, from the same start to the same
    end. It must not return a colliding path when `path` was collision-free: when it cannot do
    better safely it returns `path` and sets `self.fallback_` to the reason (cleared by
    `apply_smoother` before each call).
    """

    fallback_: str = ""

    def warm_up(self) -> None:
        """Compile (or load) the kernels `smooth` calls, before the first trial (as
        `bench.Planner.warm_up`)."""

    def smooth(self, path: np.ndarray, problem: Problem) -> np.ndarray:
        raise NotImplementedError


@dataclass(frozen=True)
class SmoothingOutcome:
    path: np.ndarray | None  # the path to record: the smoothed one, or the input after a fallback
    time_s: float  # seconds of `smooth` (the harness's own checks excluded)
    fell_back: bool  # the input was kept
    message: str  # why, when it was ("" otherwise)

    def row(self) -> dict[str, Any]:
        return {
            "smoothing_time_s": self.time_s,
            "smoothing_fell_back": self.fell_back,
            "smoothing_message": self.message,
        }


SMOOTHING_COLUMNS: tuple[Column, ...] = (
    Column("smoother", "string", "the smoother label ('none' when the path was not smoothed)"),
    Column("smoother_params", "string", "the smoother's resolved parameters, JSON"),
    Column("smoothing_time_s", "float64", "seconds the smoother took (added to nothing: planning_time_s is the planner's)"),
    Column("smoothing_fell_back", "bool", "the smoother kept the planner's path (see smoothing_message)"),
    Column("smoothing_message", "string", "why the smoother kept the planner's path; empty otherwise"),
    Column("raw_length_m", "float64", "length of the planner's path before smoothing"),
)


def smoothing_problem(problem: Problem) -> Problem:
    """A shallow copy of the trial's problem whose `rng` depends on the trial seed alone, so a
    seeded smoother gives the same path whatever the planner drew from its own generator."""
    out = copy.copy(problem)
    out.rng = np.random.default_rng([int(problem.seed), SMOOTHER_STREAM])
    return out


def apply_smoother(
    smoother: Smoother, path: np.ndarray, problem: Problem, resolution: float | None = None
) -> SmoothingOutcome:
    """Smooth `path`, keeping it when the result is malformed, moves an end point, raises, or
    collides while `path` did not (`checker.validate_path` at `resolution`, the checker of
    record)."""
    path = np.asarray(path, dtype=float)
    smoother.fallback_ = ""
    t0 = time.perf_counter()
    try:
        out = smoother.smooth(path.copy(), smoothing_problem(problem))
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a broken smoother (SystemExit too) must not lose the trial's path
        return SmoothingOutcome(path, time.perf_counter() - t0, True, f"smoother raised {type(exc).__name__}: {exc}")
    elapsed = time.perf_counter() - t0
    if smoother.fallback_:
        return SmoothingOutcome(path, elapsed, True, smoother.fallback_)
    out = np.asarray(out, dtype=float) if out is not None else None
    if out is None or out.ndim != 2 or out.shape[1] != 3 or len(out) < 2 or not np.all(np.isfinite(out)):
        return SmoothingOutcome(path, elapsed, True, "the smoother returned no valid (N, 3) path")
    if not (np.allclose(out[0], path[0], atol=1e-6) and np.allclose(out[-1], path[-1], atol=1e-6)):
        return SmoothingOutcome(path, elapsed, True, "the smoother moved the start or the end")
    checker = problem.checker
    if not checker.validate_path(out, resolution)[0] and checker.validate_path(path, resolution)[0]:
        return SmoothingOutcome(path, elapsed, True, "the smoothed path collides; kept the planner's")
    return SmoothingOutcome(out, elapsed, False, "")

