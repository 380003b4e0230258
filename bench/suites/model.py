"""What a problem suite is: problems (world, endpoints, vehicle, cost, currents), their measured
difficulty and the documented thresholds that sort them into strata.

Everything here is plain data: a suite file (`bench.suites.files`) holds exactly these fields, so
another tool can read a suite without seabench.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, field
from typing import Any

from bench.errors import UsageError
from bench.identity import with_file_contents
from bench.trial import Component, canonical_json
from bench.vehicle import Vehicle

FORMAT = "seabench-suite"
FORMAT_VERSION = 1
MAX_PROBLEMS = 100_000  # problems in a suite: a file of about 90 MB, hours to make (docs/suites.md)
NO_CURRENTS = Component("none")
LENGTH_COST = Component("length")


class SuiteError(UsageError):
    """A suite file or suite name that cannot be used (one line, no traceback)."""


@dataclass(frozen=True)
class Difficulty:
    """Measured, not guessed: what makes a problem easy or hard.

    `optimum_ratio` is the lattice optimum's cost over the straight line's cost (>= 1 for the
    length cost); `detour_ratio` is the optimum over the optimum of the same lattice without
    terrain, so it separates the terrain's share from the lattice's own staircase; `free_fraction`
    is the share of points along the straight line where the vehicle's sphere is free;
    `current_speed_ratio` is the strongest current over the vehicle's speed (0 without currents).
    """

    straight_line_m: float
    optimum_cost: float
    free_lattice_cost: float
    optimum_ratio: float
    detour_ratio: float
    free_fraction: float
    current_speed_ratio: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Difficulty:
        return cls(**{k: float(data[k]) for k in cls.__dataclass_fields__ if k in data})


@dataclass(frozen=True)
class Strata:
    """Thresholds that sort problems into easy / medium / hard (docs/suites.md).

    A problem is *hard* when any hard bound is crossed (a long detour, a mostly blocked straight
    line, or a strong current), *easy* when every easy bound holds (almost the straight line, all
    of it in open water, weak currents), and *medium* otherwise.
    """

    easy_max_detour: float = 1.02
    easy_min_free: float = 1.0
    easy_max_current: float = 0.1
    hard_min_detour: float = 1.10
    hard_max_free: float = 0.6
    hard_min_current: float = 0.5
    names: tuple[str, ...] = ("easy", "medium", "hard")

    def __post_init__(self) -> None:
        if len(self.names) != 3 or len(set(self.names)) != 3:
            raise SuiteError(f"strata: need three distinct names (easy, medium, hard), got {self.names}")
        if not (1.0 <= self.easy_max_detour < self.hard_min_detour):
            raise SuiteError("strata: need 1 <= easy_max_detour < hard_min_detour")
        if not (0.0 <= self.hard_max_free < self.easy_min_free <= 1.0):
            raise SuiteError("strata: need 0 <= hard_max_free < easy_min_free <= 1")
        if not (0.0 <= self.easy_max_current < self.hard_min_current):
            raise SuiteError("strata: need 0 <= easy_max_current < hard_min_current")

    def classify(self, d: Difficulty) -> str:
        easy, medium, hard = self.names
        if (d.detour_ratio >= self.hard_min_detour or d.free_fraction <= self.hard_max_free
                or d.current_speed_ratio >= self.hard_min_current):
            return hard
        if (d.detour_ratio <= self.easy_max_detour and d.free_fraction >= self.easy_min_free
                and d.current_speed_ratio <= self.easy_max_current):
            return easy
        return medium

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["names"] = list(self.names)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Strata:
        kwargs: dict[str, Any] = {k: float(v) for k, v in data.items() if k != "names"}
        if "names" in data:
            kwargs["names"] = tuple(str(n) for n in data["names"])
        return cls(**kwargs)


@dataclass(frozen=True)
class SuiteProblem:
    """One problem: a world (terrain parameters, without endpoints), start and goal in metres
    (world frame), the vehicle, the cost and the currents; plus its measured difficulty."""

    id: str
    world: Component  # terrain: id and resolved parameters, no start/goal
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    vehicle: Vehicle = field(default_factory=Vehicle)
    cost: Component = LENGTH_COST
    currents: Component = NO_CURRENTS
    stratum: str = ""
    difficulty: Difficulty | None = None

    def definition(self) -> dict[str, Any]:
        """The fields that define the problem (what the hash covers): not its id or measures."""
        return {
            "world": {"id": self.world.id, "params": dict(self.world.params)},
            "start": list(self.start),
            "goal": list(self.goal),
            "vehicle": self.vehicle.to_dict(),
            "cost": {"id": self.cost.id, "params": dict(self.cost.params)},
            "currents": {"id": self.currents.id, "params": dict(self.currents.params)},
        }

    @property
    def hash(self) -> str:
        """Content hash of the definition: equal hashes mean the same problem in any suite."""
        return _digest(self.definition())

    @property
    def terrain_key(self) -> str:
        """Hash of the world id and parameters alone: problems on one terrain share it, so a
        runner can build that world (and its lattice) once."""
        return _digest({"id": self.world.id, "params": with_file_contents(dict(self.world.params))})

    def world_component(self) -> Component:
        """The world a trial of this problem runs on: the terrain parameters plus this problem's
        start and goal, labelled with the problem id."""
        params = {**self.world.params, "start": list(self.start), "goal": list(self.goal)}
        return Component(self.world.id, params, self.id)


@dataclass(frozen=True)
class Suite:
    """A versioned, named list of problems, with how it was made and how it is stratified."""

    name: str
    version: int
    problems: tuple[SuiteProblem, ...]
    seed: int = 0
    description: str = ""
    strata: Strata = field(default_factory=Strata)
    generator: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        ids = [p.id for p in self.problems]
        dupes = sorted({i for i in ids if ids.count(i) > 1})
        if dupes:
            raise SuiteError(f"suite {self.name!r}: problem id {dupes[0]!r} appears twice")

    @property
    def full_name(self) -> str:
        return f"{self.name}-v{self.version}"

    def __len__(self) -> int:
        return len(self.problems)

    def problem(self, problem_id: str) -> SuiteProblem:
        for p in self.problems:
            if p.id == problem_id:
                return p
        raise SuiteError(f"suite {self.full_name} has no problem {problem_id!r}")

    def strata_of(self) -> dict[str, str]:
        """problem id -> stratum, for the cross-problem statistics."""
        return {p.id: p.stratum for p in self.problems}

    def terrain_keys(self) -> set[str]:
        return {p.terrain_key for p in self.problems}


def _digest(value: Any) -> str:
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()[:16]

