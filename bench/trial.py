"""One trial as a value: what runs (world, planner, their resolved parameters and labels), under
which seed, budget, vehicle, cost, currents and flight-limit mode, and which smoother
post-processes its path. The local executor, Dask workers, the conformance checks and the results
folder all describe a trial with this one type; its `key` names it on disk.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.cost import CostModel, PathLength
from bench.currents import CurrentField, still_water
from bench.identity import canonical_json
from bench.problem import Budget, Problem
from bench.vehicle import Vehicle

if TYPE_CHECKING:
    from bench.world import World


@dataclass(frozen=True)
class Component:
    """A configured plugin: its registered id, its resolved parameters (defaults included) and
    the label that tells two configurations of one id apart. Like the trial, a value: its
    `params` are not changed after it is made (their JSON is computed once)."""

    id: str
    params: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def name(self) -> str:
        return self.label or self.id

    @cached_property
    def params_json(self) -> str:
        return canonical_json(self.params)

    @cached_property
    def _plain_params(self) -> dict[str, Any]:
        return json.loads(self.params_json)

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "label": self.name, "params": copy.deepcopy(self._plain_params)}

    def _key_dict(self) -> dict[str, Any]:
        """`to_dict` without the copy, for hashing only (the parent hashes every trial)."""
        return {"id": self.id, "label": self.name, "params": self._plain_params}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Component:
        return cls(str(data["id"]), dict(data.get("params") or {}), str(data.get("label", "")))


NO_SMOOTHER = Component("none")


@dataclass(frozen=True)
class Trial:
    """Everything that determines one trial's result (plain, picklable data)."""

    world: Component
    planner: Component
    index: int  # 1-based trial number
    seed: int
    budget: Budget = field(default_factory=Budget)
    vehicle: Vehicle = field(default_factory=Vehicle)
    cost: Component = field(default_factory=lambda: Component("length"))
    problem: str = ""  # the problem's id when the trial belongs to a suite
    currents: Component = field(default_factory=lambda: Component("none"))
    start_time_s: float = 0.0  # departure time in the current field's time
    score_currents: Component | None = None  # a second field the path is also scored on
    limits: str = "report"  # "report" or "enforce": whether success needs a flyable path
    smoother: Component = field(default_factory=lambda: Component("none"))

    def to_dict(self) -> dict[str, Any]:
        return self._as_dict(Component.to_dict)

    def _as_dict(self, component: Any) -> dict[str, Any]:
        return {
            "world": component(self.world),
            "planner": component(self.planner),
            "index": self.index,
            "seed": self.seed,
            "budget": self.budget.to_dict(),
            "vehicle": self.vehicle.to_dict(),
            "cost": component(self.cost),
            "problem": self.problem,
            "currents": component(self.currents),
            "start_time_s": self.start_time_s,
            "score_currents": None if self.score_currents is None else component(self.score_currents),
            "limits": self.limits,
            "smoother": component(self.smoother),
        }

    @cached_property
    def key(self) -> str:
        """Hash of the whole resolved configuration: equal keys mean the same trial (computed
        once per trial: the parent asks for it several times per recorded row)."""
        return hashlib.sha256(canonical_json(self._as_dict(Component._key_dict)).encode()).hexdigest()[:16]

    @cached_property
    def plan_key(self) -> str:
        """The key of the planning run this trial records: trials that differ only in their
        smoother share one planning run (the planner plans once, each smoother post-processes
        the same path)."""
        if self.smoother == NO_SMOOTHER:
            return self.key
        return replace(self, smoother=NO_SMOOTHER).key

    @property
    def method(self) -> str:
        """The row's planner label: the planner's, with `+smoother` when a smoother is applied."""
        smoother = self.smoother.name
        return self.planner.name if smoother == NO_SMOOTHER.id else f"{self.planner.name}+{smoother}"

    def make_problem(
        self,
        world: World,
        currents: CurrentField | None = None,
        cost: CostModel | None = None,
        start_time_s: float | None = None,
    ) -> Problem:
        """The trial's problem on its (already built) world: the random stream depends on the
        trial seed alone, so every executor hands a planner the same stream. `currents` and
        `cost` are the objects built from this trial's components (default: still water,
        length); the problem binds the cost to its vehicle, currents and effort counter.
        `start_time_s` defaults to the trial's own."""
        return Problem(
            world,
            world.start,
            world.goal,
            self.vehicle,
            self.budget,
            np.random.default_rng(self.seed),
            self.seed,
            cost if cost is not None else PathLength(),
            currents=currents if currents is not None else still_water(),
            start_time_s=self.start_time_s if start_time_s is None else start_time_s,
        )
