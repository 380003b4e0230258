"""Declarations of planners, worlds, metrics, currents, costs and smoothers, and the registry
that makes them by id.

After Gymnasium: a spec (id, lazy "module:Attr" entry point, default kwargs) is separate from
construction, and `make_*` merges keyword overrides and says "did you mean" for typos.
"""

from __future__ import annotations

import copy
import importlib
import re
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, TypeVar

from bench.errors import (
    ParameterError,
    PluginAPIWarning,
    PluginError,
    RegistrationError,
    UnknownCost,
    UnknownCurrents,
    UnknownMetric,
    UnknownPlanner,
    UnknownSmoother,
    UnknownWorld,
)
from bench.schema import CORE_NAMES, Column

if TYPE_CHECKING:  # the bases of what specs point at; they import the registry's users
    from bench.cost import CostModel
    from bench.currents import CurrentFactory
    from bench.params import Parameterized
    from bench.planner import Planner
    from bench.smoothing import Smoother
    from bench.world import WorldFactory

    P = TypeVar("P", bound=Parameterized)


@dataclass(frozen=True)
class PlannerSpec:
    id: str
    entry_point: str | type[Planner]  # "module:Class" (imported lazily) or the class itself
    kwargs: dict[str, Any] = field(default_factory=dict)  # defaults on top of the class's
    description: str = ""
    plugin: str = field(default="", compare=False, repr=False, kw_only=True)  # set at registration

    def load(self) -> type[Planner]:
        return _load(self, "entry_point")


@dataclass(frozen=True)
class WorldSpec:
    id: str
    entry_point: str | type[WorldFactory]
    kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    plugin: str = field(default="", compare=False, repr=False, kw_only=True)

    def load(self) -> type[WorldFactory]:
        return _load(self, "entry_point")


@dataclass(frozen=True)
class MetricSpec:
    """A per-trial metric: `fn(context) -> {column: value}` (see `bench.metrics.MetricContext`).

    `columns` declares every column the metric writes, with its type (`bench.schema.Column`);
    a value of another type, or a column it did not declare, is recorded as the metric's failure.
    """

    id: str
    fn: str | Callable[..., dict[str, Any]]
    description: str = ""
    columns: tuple[Column, ...] = ()
    plugin: str = field(default="", compare=False, repr=False, kw_only=True)

    def load(self) -> Callable[..., dict[str, Any]]:
        return _load(self, "fn")


@dataclass(frozen=True)
class CurrentSpec:
    """A current plugin: a `bench.currents.CurrentFactory` subclass whose `build(world)` returns a
    `bench.currents.CurrentField`."""

    id: str
    entry_point: str | type[CurrentFactory]
    kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    plugin: str = field(default="", compare=False, repr=False, kw_only=True)

    def load(self) -> type[CurrentFactory]:
        return _load(self, "entry_point")


@dataclass(frozen=True)
class SmootherSpec:
    """A path post-processor: `entry_point` is a `bench.smoothing.Smoother` subclass (or
    "module:Class"), made with `kwargs` on top of its constructor defaults."""

    id: str
    entry_point: str | type[Smoother]
    kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    plugin: str = field(default="", compare=False, repr=False, kw_only=True)

    def load(self) -> type[Smoother]:
        return _load(self, "entry_point")


@dataclass(frozen=True)
class CostSpec:
    """A path cost plugin: a `bench.cost.CostModel` subclass (parameters are its keywords)."""

    id: str
    entry_point: str | type[CostModel]
    kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    plugin: str = field(default="", compare=False, repr=False, kw_only=True)

    def load(self) -> type[CostModel]:
        return _load(self, "entry_point")


ComponentSpec = PlannerSpec | WorldSpec | CurrentSpec | CostSpec | SmootherSpec  # what make_* build
AnySpec = ComponentSpec | MetricSpec


@dataclass
class Registry:
    """All declarations of one plugin-manager session, with the plugin each came from."""

    planners: dict[str, PlannerSpec] = field(default_factory=dict)
    worlds: dict[str, WorldSpec] = field(default_factory=dict)
    metrics: dict[str, MetricSpec] = field(default_factory=dict)
    currents: dict[str, CurrentSpec] = field(default_factory=dict)
    costs: dict[str, CostSpec] = field(default_factory=dict)
    smoothers: dict[str, SmootherSpec] = field(default_factory=dict)
    sources: dict[tuple[str, str], str] = field(default_factory=dict)  # (kind, id) -> plugin

    def add(self, spec: AnySpec, source: str) -> AnySpec:
        """Register `spec` from plugin `source`: every field is checked (one `RegistrationError`
        line naming the plugin, the spec and the field), earlier API forms are read (with a
        `PluginAPIWarning`), and the spec is stored stamped with its plugin (`spec.plugin`)."""
        kind = _kind_of(spec)
        if kind is None:
            names = ", ".join(k.spec_type.__name__ for k in _KINDS.values())
            raise RegistrationError(f"plugin {source!r}: {_show(spec)} is not one of {names}")
        spec = _checked(spec, kind, source)
        table = getattr(self, _KINDS[kind].attr)
        if spec.id in table:
            other = self.sources[(kind, spec.id)]
            raise RegistrationError(
                f"{kind} id {spec.id!r} is registered twice: by {other!r} and by {source!r}"
            )
        table[spec.id] = spec
        self.sources[(kind, spec.id)] = source
        return spec

    def add_declarations(self, hook_name: str, specs: Any, source: str) -> None:
        """Register what plugin `source`'s `hook_name` returned: a list of that hook's specs.
        None, accepted since API 1.0 as "nothing", is read as [] with a `PluginAPIWarning`."""
        kind = HOOKS[hook_name]
        spec_type = _KINDS[kind].spec_type
        expected = spec_type.__name__
        if specs is None:
            warnings.warn(PluginAPIWarning(f"plugin {source!r}: {hook_name} returned None, read as no "
                                           f"declarations; return a list of {expected} ([] for none)"), stacklevel=2)
            return
        if isinstance(specs, SPEC_TYPES):
            name = type(specs).__name__
            raise RegistrationError(f"plugin {source!r}: {hook_name} returned a single {name} "
                                    f"{_show(specs.id)}, not a list; return [{name}(...)]")
        if not isinstance(specs, (list, tuple)):
            raise RegistrationError(f"plugin {source!r}: {hook_name} must return a list of {expected}, "
                                    f"got {_show(specs)}")
        for i, spec in enumerate(specs):
            if not isinstance(spec, spec_type):
                what = f"a {type(spec).__name__} {_show(spec.id)}" if isinstance(spec, SPEC_TYPES) else _show(spec)
                raise RegistrationError(f"plugin {source!r}: {hook_name} returned {what} as item {i}; "
                                        f"each item must be a {expected}")
        for spec in specs:
            self.add(spec, source)

    def _spec(self, kind: str, spec_id: str) -> Any:
        table = getattr(self, _KINDS[kind].attr)
        if spec_id not in table:
            raise _KINDS[kind].unknown(spec_id, table)
        return table[spec_id]

    def planner_spec(self, planner_id: str) -> PlannerSpec:
        return self._spec("planner", planner_id)

    def world_spec(self, world_id: str) -> WorldSpec:
        return self._spec("world", world_id)

    def metric_spec(self, metric_id: str) -> MetricSpec:
        return self._spec("metric", metric_id)

    def currents_spec(self, currents_id: str) -> CurrentSpec:
        return self._spec("currents", currents_id)

    def cost_spec(self, cost_id: str) -> CostSpec:
        return self._spec("cost", cost_id)

    def smoother_spec(self, smoother_id: str) -> SmootherSpec:
        return self._spec("smoother", smoother_id)

    def make_planner(self, planner_id: str, **overrides: Any) -> Planner:
        spec = self.planner_spec(planner_id)
        return _construct(spec, spec.load(), "planner", overrides)

    def make_world_factory(self, world_id: str, **overrides: Any) -> WorldFactory:
        spec = self.world_spec(world_id)
        return _construct(spec, spec.load(), "world", overrides)

    def make_currents(self, currents_id: str, **overrides: Any) -> CurrentFactory:
        """A current factory (`factory.build(world) -> CurrentField`), parameters checked."""
        spec = self.currents_spec(currents_id)
        return _construct(spec, spec.load(), "currents", overrides)

    def make_cost(self, cost_id: str, **overrides: Any) -> CostModel:
        """An unbound cost model; `Problem` binds it to its vehicle, currents and effort."""
        spec = self.cost_spec(cost_id)
        return _construct(spec, spec.load(), "cost", overrides)

    def make_smoother(self, smoother_id: str, **overrides: Any) -> Smoother:
        spec = self.smoother_spec(smoother_id)
        return _construct(spec, spec.load(), "smoother", overrides)


@dataclass(frozen=True)
class _Kind:
    spec_type: type[AnySpec]
    attr: str  # the Registry table
    unknown: type  # the error for an id nobody registered
    hook: str  # the hook that declares this kind
    base: tuple[str, str] | None  # (module, class) an entry point subclasses; None: a function
    base_doc: str  # how the docs name that base


# One table for every kind of plugin
_KINDS: dict[str, _Kind] = {
    "planner": _Kind(PlannerSpec, "planners", UnknownPlanner, "bench_register_planners",
                     ("bench.planner", "Planner"), "bench.Planner"),
    "world": _Kind(WorldSpec, "worlds", UnknownWorld, "bench_register_worlds",
                   ("bench.world", "WorldFactory"), "bench.WorldFactory"),
    "metric": _Kind(MetricSpec, "metrics", UnknownMetric, "bench_register_metrics", None,
                    "function fn(context) -> dict"),
    "currents": _Kind(CurrentSpec, "currents", UnknownCurrents, "bench_register_currents",
                      ("bench.currents", "CurrentFactory"), "bench.currents.CurrentFactory"),
    "cost": _Kind(CostSpec, "costs", UnknownCost, "bench_register_costs",
                  ("bench.cost", "CostModel"), "bench.cost.CostModel"),
    "smoother": _Kind(SmootherSpec, "smoothers", UnknownSmoother, "bench_register_smoothers",
                      ("bench.smoothing", "Smoother"), "bench.smoothing.Smoother"),
}
HOOKS: dict[str, str] = {k.hook: kind for kind, k in _KINDS.items()}  # registration hook -> kind
SPEC_TYPES: tuple[type[AnySpec], ...] = tuple(k.spec_type for k in _KINDS.values())


def _kind_of(spec: Any) -> str | None:
    return next((kind for kind, k in _KINDS.items() if isinstance(spec, k.spec_type)), None)


def _show(value: Any, width: int = 60) -> str:
    """A value for an error line: its repr on one line, cut at `width` characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def _where(spec: Any, field_name: str) -> str:
    """How an error names a spec field: "plugin 'p': MetricSpec 'depth' field 'columns'"."""
    plugin = f"plugin {spec.plugin!r}: " if getattr(spec, "plugin", "") else ""
    return f"{plugin}{type(spec).__name__} {_show(spec.id)} field {field_name!r}"


_ENTRY_POINT = re.compile(r"[^\W\d]\w*(\.[^\W\d]\w*)*:[^\W\d]\w*(\.[^\W\d]\w*)*")


def _target_field(kind: str) -> str:
    return "fn" if kind == "metric" else "entry_point"


def _target_problem(obj: Any, kind: str) -> str:
    """Why `obj` cannot be what a spec of `kind` points at ("" when it can). The base class is
    looked up in sys.modules, never imported: a class that subclasses it has imported it."""
    k = _KINDS[kind]
    if k.base is None:
        return "" if callable(obj) else f"must be a {k.base_doc} or a 'module:function' string, got {_show(obj)}"
    base = getattr(sys.modules.get(k.base[0]), k.base[1], None)
    if isinstance(obj, type):
        try:
            if base is not None and issubclass(obj, base):
                return ""
        except TypeError:
            pass
        return f"class {obj.__qualname__} is not a subclass of {k.base_doc}"
    if base is not None and isinstance(obj, base):
        return f"is an instance of {type(obj).__name__}; give the class itself"
    return f"must be a {k.base_doc} subclass or a 'module:Class' string, got {_show(obj)}"


def _kwargs_problem(spec: Any, cls: type[Parameterized]) -> str:
    """Why the spec's default parameters do not fit the class it names ("" when they do)."""
    try:
        valid = set(cls.param_names())
    except Exception as exc:  # a plugin's class whose signature cannot be read
        return f"the parameters of {cls.__qualname__} cannot be read: {type(exc).__name__}: {exc}"
    unknown = sorted(set(spec.kwargs) - valid)
    if unknown:
        return (f"{cls.__qualname__} has no parameter {unknown[0]!r}; it takes: "
                f"{', '.join(sorted(valid)) or 'none'}")
    return ""


def _checked(spec: Any, kind: str, source: str) -> Any:
    """`spec` with its plugin, every field checked without importing anything; earlier forms of
    the API that are unambiguous are read as today's, with a `PluginAPIWarning`."""
    spec = replace(spec, plugin=source)

    def fail(field_name: str, why: str) -> None:
        raise RegistrationError(f"{_where(spec, field_name)}: {why}")

    if not isinstance(spec.id, str) or not spec.id.isidentifier():
        fail("id", f"{_show(spec.id)} is not a valid name (letters, digits and _, not starting with a digit)")
    target_field = _target_field(kind)
    target = getattr(spec, target_field)
    if isinstance(target, str):
        if not _ENTRY_POINT.fullmatch(target):
            fail(target_field, f"{_show(target)} is not a 'module:Attr' string (e.g. 'my_package.module:MyClass')")
    elif problem := _target_problem(target, kind):
        fail(target_field, problem)
    if not isinstance(spec.description, str):
        fail("description", f"must be a string, got {_show(spec.description)}")
    if kind == "metric":
        return replace(spec, columns=_checked_columns(spec, fail))
    if not isinstance(spec.kwargs, dict):
        fail("kwargs", f"must be a dict of parameter defaults, got {_show(spec.kwargs)}")
    if not all(isinstance(key, str) for key in spec.kwargs):
        fail("kwargs", f"parameter names must be strings, got {_show(list(spec.kwargs))}")
    if isinstance(target, type) and (problem := _kwargs_problem(spec, target)):
        fail("kwargs", problem)
    return spec


def _checked_columns(spec: MetricSpec, fail: Callable[[str, str], None]) -> tuple[Column, ...]:
    """A metric's columns as `Column`s. Plain names are API 1.x's form: read as float64 columns."""
    columns = spec.columns
    if isinstance(columns, (str, Column)) or not isinstance(columns, (tuple, list)):
        fail("columns", f"must be a tuple of bench.schema.Column, got {_show(columns)}")
    out: list[Column] = []
    names: list[str] = []
    for column in columns:
        if isinstance(column, str):
            names.append(column)
            try:
                column = Column(column, "float64")
            except ValueError as exc:
                fail("columns", str(exc))
        elif not isinstance(column, Column):
            fail("columns", f"{_show(column)} is not a bench.schema.Column")
        out.append(column)
    seen: set[str] = set()
    for column in out:
        if column.name in CORE_NAMES:
            fail("columns", f"{column.name!r} is a core column of runs.parquet (bench.schema.CORE_COLUMNS); choose another name")
        if column.name in seen:
            fail("columns", f"{column.name!r} is declared twice")
        seen.add(column.name)
    if names:
        warnings.warn(PluginAPIWarning(
            f"{_where(spec, 'columns')}: plain column names ({', '.join(map(repr, names))}) are the "
            "plugin API 1.x form, read as float64 columns; declare bench.schema.Column(name, dtype) "
            "instead (API 2.0)"), stacklevel=4)
    return tuple(out)


def _load(spec: Any, field_name: str) -> Any:
    """What a spec field points at, importing a "module:Attr" string on first use (so `bench list`
    imports no planner's heavy modules); a failure is one `PluginError` naming the plugin, the
    spec and the field."""
    target = getattr(spec, field_name)
    kind = _kind_of(spec)
    if isinstance(target, str):
        module_name, _, attr = target.partition(":")
        try:
            obj: Any = importlib.import_module(module_name)
        except KeyboardInterrupt:
            raise
        except ImportError as exc:
            raise PluginError(f"{_where(spec, field_name)}: cannot import {module_name!r}: {exc}") from None
        except BaseException as exc:  # SystemExit too: a plugin must not end bench silently
            raise PluginError(f"{_where(spec, field_name)}: importing {module_name!r} failed: "
                              f"{type(exc).__name__}: {' '.join(str(exc).split())}") from None
        for name in attr.split(".") if attr else ():
            if not hasattr(obj, name):
                raise PluginError(f"{_where(spec, field_name)}: {module_name!r} has no attribute {attr!r}")
            obj = getattr(obj, name)
        if kind is not None and (problem := _target_problem(obj, kind)):
            raise PluginError(f"{_where(spec, field_name)}: {target!r}: {problem}")
        if kind not in (None, "metric") and (problem := _kwargs_problem(spec, obj)):
            raise PluginError(f"{_where(spec, 'kwargs')}: {problem}")
        return obj
    return target


def _construct(spec: ComponentSpec, cls: type[P], kind: str, overrides: dict[str, Any]) -> P:
    """The object `spec` declares (its class `cls`), with its parameters (spec kwargs, then
    `overrides`) validated, stamped with the spec it was made from (Gymnasium's `env.spec`)."""
    kwargs = copy.deepcopy(spec.kwargs)
    kwargs.update(overrides)
    valid = set(cls.param_names())
    unknown = sorted(set(kwargs) - valid)
    if unknown:
        raise ParameterError(
            f"{kind} {spec.id!r} has no parameter {unknown[0]!r}; it takes: {', '.join(sorted(valid)) or 'none'}"
        )
    try:
        obj = cls(**kwargs)
    except TypeError as exc:
        raise ParameterError(f"{kind} {spec.id!r} with {kwargs}: {exc}") from exc
    obj.validate_params()
    obj.spec = spec
    return obj
