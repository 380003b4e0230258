"""The declared schema of `runs.parquet`: one row per trial, every column typed.

The harness, the metrics, the storage and the report all use these declarations, so a column has
one name, one type and one meaning everywhere, and a run in which every trial failed has exactly
the dtypes of a successful one. Types are deliberately few and never nullable except floats:
strings are "" when empty (and pass `bench.text.clean_text`: valid Unicode, control characters
escaped, at most 64 KiB), booleans are False when unknown, counts are 0, and a float without a
value is NaN (null in Parquet), which keeps pandas dtypes stable whatever the trials did.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from bench.text import clean_text

DTYPES = ("string", "int64", "float64", "bool")


class SchemaError(ValueError):
    """A value that does not fit its declared column (the message names the column)."""


@dataclass(frozen=True)
class Column:
    """One column of `runs.parquet`: a name, a type (one of `DTYPES`) and what it means."""

    name: str
    dtype: str
    doc: str = ""

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise ValueError(f"column {self.name!r}: dtype must be one of {DTYPES}, got {self.dtype!r}")
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"column name {self.name!r} is not an identifier")
        object.__setattr__(self, "doc", clean_text(str(self.doc)))  # a plugin's text: data

    @property
    def missing(self) -> Any:
        """The value of this column when nothing was measured."""
        return {"string": "", "int64": 0, "float64": math.nan, "bool": False}[self.dtype]

    def coerce(self, value: Any) -> Any:
        """`value` as this column's Python type; `SchemaError` when it is not one."""
        if value is None:
            return self.missing
        kind = self.dtype
        if hasattr(value, "item") and getattr(value, "ndim", 0) == 0:
            value = value.item()  # numpy scalars
        if kind == "string":
            if not isinstance(value, str):
                raise SchemaError(f"{self.name} must be a string, got {type(value).__name__}")
            return clean_text(value)  # valid Unicode, control characters escaped, capped
        if kind == "bool":
            if not isinstance(value, bool):
                raise SchemaError(f"{self.name} must be True or False, got {value!r:.40}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SchemaError(f"{self.name} must be a number, got {value!r:.40}")
        if kind == "int64":
            if isinstance(value, float) and not value.is_integer():
                raise SchemaError(f"{self.name} must be an integer, got {value!r}")
            if abs(value) >= 2**63:
                raise SchemaError(f"{self.name} is out of the int64 range: {value!r:.40}")
            return int(value)
        return float(value)


def _c(name: str, dtype: str, doc: str) -> Column:
    return Column(name, dtype, doc)


# Columns the harness writes for every trial, in file order; metric columns follow them.
CORE_COLUMNS: tuple[Column, ...] = (
    _c("run_key", "string", "hash of the trial's resolved configuration (labels, cost, currents, limits mode and smoother included) and seed"),
    _c("problem", "string", "the problem's id in a suite; empty outside suites"),
    _c("planner", "string", "planner label (the id unless the experiment gave a label), with +smoother when a smoother post-processed the path (aco_pso+turns)"),
    _c("planner_id", "string", "the registered planner id"),
    _c("planner_params", "string", "the planner's resolved parameters (defaults included), JSON"),
    _c("code_hash", "string", "hash of the planner's and the smoother's source files when the row was made (`bench.identity.code_identity`): after a resume with --allow-code-change, each row keeps its own"),
    _c("world", "string", "world label (the id unless the experiment gave a label)"),
    _c("world_id", "string", "the registered world id"),
    _c("world_params", "string", "the world's resolved parameters, JSON"),
    _c("trial", "int64", "1-based trial number (Table 2's '1 time', '2 times', ...)"),
    _c("seed", "int64", "the trial seed, derived from the root seed with numpy's SeedSequence"),
    _c("status", "string", "exact, approximate, failed, timeout, error, crash, invalid_start, invalid_goal, invalid_result, infeasible (the currents make the path, or every path, impossible), infeasible_limits (the vehicle's limits make the problem impossible)"),
    _c("success", "bool", "status is exact and the harness's own FCL check found the recorded path collision-free; with limits = enforce, also flyable"),
    _c("collision_free", "bool", "the harness's FCL check of the recorded path (after smoothing; False without a path)"),
    _c("lattice_planner", "bool", "the planner plans on the world's lattice (capability)"),
    _c("planning_time_s", "float64", "wall-clock seconds of `solve`, measured in the worker, without numba JIT work (compile_time_s)"),
    _c("cpu_time_s", "float64", "CPU seconds of the trial process during `solve`, without numba JIT work"),
    _c("prepare_time_s", "float64", "this planner's own preparation on this world (`prepare`), without shared world caches"),
    _c("world_prepare_time_s", "float64", "build time of the shared world caches this planner used (collision model, lattice tables), whoever built them"),
    _c("total_time_s", "float64", "planning + prepare + world_prepare: what a user of this planner alone would pay"),
    _c("compile_time_s", "float64", "numba JIT work (compiling or loading kernels) inside `solve` and the `prepare` it used, kept out of planning_time_s and the budget; 0 if none (the harness compiles kernels before the first trial)"),
    _c("clock", "string", "clock of the time limit: wall or cpu"),
    _c("iterations", "float64", "iterations recorded through the termination condition; NaN for planners without an iteration count"),
    _c("point_checks", "int64", "sphere-at-a-point collision queries made during `solve`, counted by the checker (and the shared lattice machinery for table lookups)"),
    _c("segment_checks", "int64", "swept-sphere (segment) collision queries made during `solve`: by the checker, or answered from the shared lattice edge table (one per candidate edge examined)"),
    _c("swept_length_m", "float64", "total length of the segments checked during `solve` (table lookups included)"),
    _c("cost_evals", "int64", "edge-cost evaluations made during `solve`, counted by the cost model (and reads of the lattice problem's cost table)"),
    _c("cached_checks", "int64", "of point_checks + segment_checks: those answered from a precomputed table (lattice edge lookups)"),
    _c("cached_cost_evals", "int64", "of cost_evals: those read from the lattice problem's precomputed cost table"),
    _c("prepare_checks", "int64", "collision queries made to prepare: the planner's own `prepare` plus the builds of the shared world caches it used (node and edge tables, lattice problem), whoever built them"),
    _c("cost_name", "string", "the cost the planners were asked to optimise (length by default)"),
    _c("cost", "float64", "the recorded path's cost under cost_name in the trial's currents, computed by the harness; NaN without a path or when the currents make it infeasible (status infeasible)"),
    _c("optimum_cost", "float64", "the reference optimum's cost (lattice_optimum on the world's lattice) under cost_name and the same currents"),
    _c("gap_to_optimum", "float64", "cost / optimum_cost - 1 for successful trials; relative to the lattice optimum, so an off-lattice planner can be negative"),
    _c("currents", "string", "the current field the trial planned in (its label or id; none: still water)"),
    _c("travel_time_s", "float64", "seconds to fly the recorded path at the vehicle's through-water speed in the trial's currents, from start_time_s (bench.cost.score_path); NaN when infeasible or without a path"),
    _c("energy_j", "float64", "joules to fly the recorded path, (hotel_power_w + drag_k s^3) t per segment, at the speed policy of the cost; NaN when infeasible or without a path"),
    _c("raw_travel_time_s", "float64", "travel_time_s of the planner's path before smoothing"),
    _c("score_currents", "string", "the second field the path was scored on ([score_currents]); empty when none"),
    _c("score_travel_time_s", "float64", "travel time of the recorded path in the score_currents field; NaN when it cannot be flown there or without score_currents"),
    _c("score_energy_j", "float64", "energy of the recorded path in the score_currents field; NaN when it cannot be flown there"),
    _c("score_reached", "bool", "the recorded path can still be flown to the goal in the score_currents field (finite travel time)"),
    _c("error", "string", "why the trial failed or what went wrong around it; empty when nothing did"),
)

CORE_NAMES = frozenset(c.name for c in CORE_COLUMNS)


def harness_columns() -> tuple[Column, ...]:
    """Every column the harness writes: the core columns, then the flight-limit mode, the
    smoother's columns and the flyability check's (declared next to the code that measures
    them, in bench.smoothing and bench.flyability, which import this module)."""
    from bench.flyability import FLYABILITY_COLUMNS, LIMITS_COLUMN, RAW_FLYABILITY_COLUMNS
    from bench.smoothing import SMOOTHING_COLUMNS

    return (*CORE_COLUMNS, LIMITS_COLUMN, *SMOOTHING_COLUMNS, *FLYABILITY_COLUMNS,
            *RAW_FLYABILITY_COLUMNS)


class RowSchema:
    """The columns of one campaign: the harness's columns, then each selected metric's."""

    def __init__(self, columns: Iterable[Column]):
        self.columns: tuple[Column, ...] = tuple(columns)
        self.by_name: dict[str, Column] = {}
        for col in self.columns:
            if col.name in self.by_name:
                raise SchemaError(f"column {col.name!r} is declared twice")
            self.by_name[col.name] = col

    @classmethod
    def with_metrics(cls, metric_columns: Sequence[Column]) -> RowSchema:
        harness = harness_columns()
        clash = sorted({c.name for c in metric_columns} & {c.name for c in harness})
        if clash:
            raise SchemaError(f"a metric declares the core column {clash[0]!r}")
        return cls((*harness, *metric_columns))

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.columns]

    def empty_row(self) -> dict[str, Any]:
        return {c.name: c.missing for c in self.columns}

    def coerce(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """Every column present and typed; unknown keys are a `SchemaError`."""
        unknown = sorted(set(row) - set(self.by_name))
        if unknown:
            raise SchemaError(f"undeclared column {unknown[0]!r}")
        return {c.name: c.coerce(row.get(c.name)) for c in self.columns}

    def to_json(self) -> list[dict[str, str]]:
        return [{"name": c.name, "dtype": c.dtype, "doc": c.doc} for c in self.columns]

    @classmethod
    def from_json(cls, data: Sequence[Mapping[str, str]]) -> RowSchema:
        return cls(Column(d["name"], d["dtype"], d.get("doc", "")) for d in data)

    def arrow(self) -> Any:
        import pyarrow as pa

        types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
        return pa.schema(
            [pa.field(c.name, types[c.dtype], nullable=c.dtype == "float64") for c in self.columns]
        )

    def pandas_dtypes(self) -> dict[str, str]:
        return {c.name: ("object" if c.dtype == "string" else c.dtype) for c in self.columns}
