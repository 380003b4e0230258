"""The problem definition a planner receives (OMPL's ProblemDefinition, in spirit)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from bench.cost import CostModel, PathLength
from bench.currents import CurrentField, still_water
from bench.effort import EffortCounter
from bench.termination import (
    CLOCKS,
    TerminationCondition,
    any_of,
    max_checks,
    max_iterations,
    never,
    timed,
)
from bench.terrain import read_only
from bench.vehicle import Vehicle

if TYPE_CHECKING:
    from bench.collision import CollisionChecker
    from bench.lattice import Lattice
    from bench.world import World


@dataclass(frozen=True)
class Budget:
    """Limits on one planning call; `None` leaves that limit off.

    Only an iteration (or check) budget makes a deterministic planner's result a pure function of
    its seed; a time budget depends on the machine, less so with `clock="cpu"`.
    """

    time_limit: float | None = None  # seconds of planning time on `clock`
    max_iterations: int | None = None  # planner iterations, as each planner defines one
    max_checks: int | None = None  # collision queries (points + segments) made by the planner
    clock: str = "wall"  # "wall" or "cpu" (CPU seconds of the trial process)

    def __post_init__(self) -> None:
        if self.clock not in CLOCKS:
            raise ValueError(f"unknown clock {self.clock!r}; use one of {', '.join(CLOCKS)}")

    def termination(self, effort: EffortCounter | None = None) -> TerminationCondition:
        """The one condition that enforces every limit of this budget."""
        parts = []
        if self.time_limit is not None:
            parts.append(timed(self.time_limit, self.clock))
        if self.max_iterations is not None:
            parts.append(max_iterations(self.max_iterations))
        if self.max_checks is not None:
            parts.append(max_checks(self.max_checks, effort if effort is not None else EffortCounter()))
        if not parts:
            return never()
        return parts[0] if len(parts) == 1 else any_of(*parts)

    def to_dict(self) -> dict[str, object]:
        return {
            "time_limit": self.time_limit,
            "max_iterations": self.max_iterations,
            "max_checks": self.max_checks,
            "clock": self.clock,
        }


_COST_CONTEXT = ("vehicle", "cost", "effort", "currents", "start_time_s")


@dataclass
class Problem:
    world: World
    start: np.ndarray
    goal: np.ndarray
    vehicle: Vehicle = field(default_factory=Vehicle)
    budget: Budget = field(default_factory=Budget)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    seed: int = 0  # the trial seed that made `rng`; OMPL planners seed their own RNG from it
    cost: CostModel = field(default_factory=PathLength)
    goal_tolerance: float = 1.0  # metres
    effort: EffortCounter = field(default_factory=EffortCounter)  # this trial's queries
    currents: CurrentField = field(default_factory=still_water)  # the water the vehicle moves in
    start_time_s: float = 0.0  # departure time, in the current field's time

    def __post_init__(self) -> None:
        # read-only views: a planner writing into its goal would move every later trial's goal
        self.start = read_only(np.asarray(self.start, dtype=float).reshape(3))
        self.goal = read_only(np.asarray(self.goal, dtype=float).reshape(3))

    def __setattr__(self, name: str, value: object) -> None:
        """The cost model is bound to this problem's vehicle, currents, start time and effort,
        and rebound whenever one of them (or the cost) is assigned."""
        super().__setattr__(name, value)
        if name in _COST_CONTEXT and all(k in self.__dict__ for k in _COST_CONTEXT):
            bind = getattr(self.cost, "bind", None)
            if bind is not None:
                bound = bind(self.vehicle, self.currents, self.start_time_s, self.effort)
                super().__setattr__("cost", bound)

    @classmethod
    def for_trial(cls, world: World, seed: int, vehicle: Vehicle, budget: Budget) -> Problem:
        """The problem of one trial: its generator comes from the trial seed alone, so every
        executor (local, Dask, conformance checks) gives a planner the same random stream."""
        return cls(world, world.start, world.goal, vehicle, budget, np.random.default_rng(seed), seed)

    @property
    def checker(self) -> CollisionChecker:
        """The world's checker for this vehicle, counting its queries into this problem's effort."""
        checker = self.world.checker(self.vehicle.safety_radius)
        checker.effort = self.effort
        return checker

    @property
    def lattice(self) -> Lattice:
        return self.world.lattice(self.vehicle.safety_radius)

    def termination(self, *extra: TerminationCondition) -> TerminationCondition:
        base = self.budget.termination(self.effort)
        return any_of(base, *extra) if extra else base
