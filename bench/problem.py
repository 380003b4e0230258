"""The problem definition a planner receives (OMPL's ProblemDefinition, in spirit)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from bench.cost import PathCost, PathLength
from bench.termination import TerminationCondition, any_of, never, timed
from bench.vehicle import Vehicle

if TYPE_CHECKING:
    from bench.collision import CollisionChecker
    from bench.lattice import Lattice
    from bench.world import World


@dataclass(frozen=True)
class Budget:
    """Limits on one planning call; `None` leaves that limit off."""

    time_limit: float | None = None  # seconds of wall-clock planning time
    max_iterations: int | None = None  # planner iterations (ACO iterations, OMPL solve loops)

    def termination(self) -> TerminationCondition:
        return timed(self.time_limit) if self.time_limit is not None else never()


@dataclass
class Problem:
    world: World
    start: np.ndarray
    goal: np.ndarray
    vehicle: Vehicle = field(default_factory=Vehicle)
    budget: Budget = field(default_factory=Budget)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    seed: int = 0  # the trial seed that made `rng`; OMPL planners seed their own RNG from it
    cost: PathCost = field(default_factory=PathLength)
    goal_tolerance: float = 1.0  # metres

    def __post_init__(self) -> None:
        self.start = np.asarray(self.start, dtype=float).reshape(3)
        self.goal = np.asarray(self.goal, dtype=float).reshape(3)

    @classmethod
    def for_trial(cls, world: World, seed: int, vehicle: Vehicle, budget: Budget) -> Problem:
        """The problem of one trial: its generator comes from the trial seed alone, so every
        executor (local, Dask, conformance checks) gives a planner the same random stream."""
        return cls(world, world.start, world.goal, vehicle, budget, np.random.default_rng(seed), seed)

    @property
    def checker(self) -> CollisionChecker:
        return self.world.checker(self.vehicle.safety_radius)

    @property
    def lattice(self) -> Lattice:
        return self.world.lattice(self.vehicle.safety_radius)

    def termination(self, *extra: TerminationCondition) -> TerminationCondition:
        base = self.budget.termination()
        return any_of(base, *extra) if extra else base
