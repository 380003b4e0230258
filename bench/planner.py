"""The planner contract: parameters in the constructor, a Problem in, a PlanResult out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from bench.params import Distribution, Parameterized
from bench.problem import Problem
from bench.result import PlanResult
from bench.termination import TerminationCondition, timed


@dataclass(frozen=True)
class PlannerCapabilities:
    """What the harness may assume (OMPL's PlannerSpecs, typed)."""

    optimizing: bool = True
    anytime: bool = False  # improves with more time: records best cost against time
    lattice: bool = False  # plans on the world's lattice: gap to the lattice optimum is reported
    deterministic_given_seed: bool = True  # same seed and iteration budget -> same path
    needs_fresh_process: bool = False  # e.g. OMPL: its RNG can be seeded once per process
    counts_iterations: bool = True  # calls `ptc.iteration()` per iteration, so honours max_iterations


class Planner(Parameterized):
    """Base class of planner plugins.

    `prepare` does the one-off work that depends only on the world and the parameters (it is timed
    apart from planning and may be shared by trials); `solve` plans and must poll `ptc`.
    """

    capabilities: ClassVar[PlannerCapabilities] = PlannerCapabilities()
    iteration_unit: ClassVar[str] = ""  # what one `ptc.iteration()` means for this planner
    # The parameters `bench tune` may change, with their ranges (`bench.params.Real`, `Integer`,
    # `Categorical`; docs/tuning.md); the others keep their defaults. Empty: not tunable.
    tuning_space: ClassVar[dict[str, Distribution]] = {}
    # Named configurations from the literature (overrides of the defaults) that `bench tune`
    # evaluates on the test suite next to the defaults and the tuned configuration.
    presets: ClassVar[dict[str, dict[str, Any]]] = {}

    @classmethod
    def preload(cls) -> None:
        """Import heavy modules in the campaign's parent, so that every forked trial process
        inherits them instead of importing them inside its timed `solve` (e.g. OMPL)."""

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernels `solve` calls, so that no trial pays
        for it: called once in the campaign's parent before the first trial, outside every
        budget, and by `plan`. It needs no problem: `bench.warmup.warm_up_by_planning` plans on
        tiny worlds. Whatever JIT work still falls inside `solve` is measured
        (`compile_time_s`) and kept out of the budget (docs/architecture.md)."""

    def prepare(self, problem: Problem) -> None:
        """Optional one-off preparation (lattice edges); results may be cached."""

    def solve(self, problem: Problem, ptc: TerminationCondition) -> PlanResult:
        raise NotImplementedError

    def plan(self, problem: Problem, time_limit: float | None = None) -> PlanResult:
        """Convenience: prepare and solve with the problem's budget or a time limit."""
        self.validate_params()
        type(self).preload()
        self.warm_up()
        problem.checker  # noqa: B018 - the world's collision model, built before the clock starts
        self.prepare(problem)
        ptc = timed(time_limit) if time_limit is not None else problem.termination()
        return self.solve(problem, ptc)
