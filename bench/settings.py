"""Experiment settings, each declared once.

A setting is a field of `bench.experiment.Experiment` whose default is `setting(...)`: the field's
name is its key in an experiment file and in `config.json`, its annotation its type (`X | None`:
None is a value), and the declaration gives its bounds or choices, the `bench run` options that
set it with their help, and its role on resume (`RESULT`, `RESOLVED`, `EXECUTION`, `LABEL`).
From the declarations come the experiment-file reader (`read_settings`), each setting's part of
`Experiment.validate` (`setting_problems`), `with_overrides` (`apply_options`), the options of
`bench run` (`run_options`), what `--resume` refuses (an option of any setting but an execution
one) and what it compares with the folder's `config.json` (`compared_settings`). Structured
settings (entries, the vehicle, ...) declare their own `parse`, `check` and `override`.

Cheap to import (the CLI starts with it): the standard library and `bench.errors` only.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Callable
from dataclasses import MISSING, Field, dataclass, field, fields, replace
from typing import Any

from bench.errors import ConfigError

RESULT = "result"  # changes results: a resume needs the same value as config.json
RESOLVED = "resolved"  # changes results as it resolves (plugin defaults): compared in Campaign.resolved()
EXECUTION = "execution"  # where and how trials run (jobs, executor, ...): a resume may change it
LABEL = "label"  # names the results folder: a resume keeps the folder's, nothing to compare
ROLES = (RESULT, RESOLVED, EXECUTION, LABEL)
PLAIN_KINDS: tuple[type, ...] = (int, float, str)

Override = Callable[[Any, dict[str, Any], "Setting"], Any]  # (experiment, options given, setting) -> experiment


@dataclass(frozen=True)
class Option:
    """A `bench run` option of a setting. Its value reaches `with_overrides` as `keyword` (the
    setting's name when empty); a repeatable KEY=VALUE option (`assignments`) as a dict."""

    names: tuple[str, ...]
    help: str
    keyword: str = ""
    assignments: bool = False
    kind: type | None = None  # the option's value type; None: the setting's own (plain settings)


def option(*names: str, help: str, keyword: str = "", assignments: bool = False,
           kind: type | None = None) -> Option:
    return Option(names, help, keyword, assignments, kind)


@dataclass(frozen=True)
class Setting:
    """One experiment setting. `bounds` (low, high; None: unbounded; NaN is out) and `choices`
    give the one-line problem "<label> must be <must>, got <value>" (`must` in words; a pair:
    the words for too low, too high); `check` gives the problems of a structured value. `parse`
    reads a structured setting's file value (plain ones are read by kind); `override` applies
    its options (a plain setting is set by any of its options)."""

    name: str = ""
    kind: Any = object  # int, float or str for a plain setting; filled in by `declared`
    nullable: bool = False  # None is a value ("none" in a file for a number): no limit, not chosen
    default: Any = None  # filled in by `declared`
    options: tuple[Option, ...] = ()
    role: str = RESULT
    label: str = ""  # how problems name it; empty: its name
    bounds: tuple[float | None, float | None] | None = None
    open_low: bool = False
    open_high: bool = False
    must: str | tuple[str, str] = ""
    choices: tuple[str, ...] = ()
    check: Callable[[Any], list[str]] | None = None
    parse: Callable[[Any], Any] | None = None
    override: Override | None = None

    def read(self, value: Any) -> Any:
        """The setting's value from an experiment file (TOML) or a config.json (JSON)."""
        if self.parse is not None:
            return self.parse(value)
        if self.nullable and (value is None or (self.kind is not str and value == "none")):
            return None
        if self.kind is str:
            if not isinstance(value, str):
                raise ConfigError(f"{self.name} must be a string, got {value!r}")
            return value
        return typed(value, self.kind, self.name)

    def problems(self, value: Any) -> list[str]:
        if value is None and self.nullable:
            return []
        label = self.label or self.name
        if self.choices and value not in self.choices:
            return [f"{label} must be one of {', '.join(self.choices)}, got {value!r}"]
        if self.bounds is not None:
            low, high = self.bounds
            too_low = low is not None and not (value > low if self.open_low else value >= low)
            too_high = high is not None and not (value < high if self.open_high else value <= high)
            if too_low or too_high:
                must = self.must if isinstance(self.must, str) else self.must[0 if too_low else 1]
                return [f"{label} must be {must}, got {value}"]
        return self.check(value) if self.check is not None else []


def setting(*options: Option, default: Any = MISSING, factory: Callable[[], Any] | None = None,
            role: str = RESULT, label: str = "", bounds: tuple[float | None, float | None] | None = None,
            open_low: bool = False, open_high: bool = False, must: str | tuple[str, str] = "",
            choices: tuple[str, ...] = (), check: Callable[[Any], list[str]] | None = None,
            parse: Callable[[Any], Any] | None = None, override: Override | None = None) -> Any:
    """The default of an `Experiment` field that declares it a setting (see `Setting`): its
    `bench run` options, its default (or `factory`) and the rest of its declaration."""
    if role not in ROLES:
        raise ValueError(f"unknown setting role {role!r}; use one of {', '.join(ROLES)}")
    if (default is MISSING) == (factory is None):
        raise TypeError("a setting needs a default or a factory (one of them)")
    declaration = Setting(options=options, role=role, label=label, bounds=bounds, open_low=open_low,
                          open_high=open_high, must=must, choices=choices, check=check, parse=parse,
                          override=override)
    if factory is not None:
        return field(default_factory=factory, metadata={"setting": declaration})
    return field(default=default, metadata={"setting": declaration})


def typed(value: Any, kind: type, key: str) -> Any:
    """A number from a file, as `kind`; booleans and strings are not numbers."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if kind is int and int(value) != value:
        raise ConfigError(f"{key} must be an integer, got {value!r}")
    return kind(value)


_DECLARED: dict[type, tuple[Setting, ...]] = {}


def declared(cls: type) -> tuple[Setting, ...]:
    """The settings of an experiment class, in field order, with name, kind, default and the
    keyword and type of each option filled in."""
    if cls not in _DECLARED:
        _DECLARED[cls] = _declare(cls)
    return _DECLARED[cls]


def _declare(cls: type) -> tuple[Setting, ...]:
    hints = typing.get_type_hints(cls)
    out: list[Setting] = []
    for f in fields(cls):  # an Experiment-like dataclass
        declaration = f.metadata.get("setting")
        if not isinstance(declaration, Setting):
            raise TypeError(f"{cls.__name__}.{f.name} is not declared with setting(...)")
        kind, nullable = _kind(hints[f.name])
        options = []
        for o in declaration.options:
            option_kind = o.kind or kind
            if not o.assignments and option_kind not in PLAIN_KINDS:
                raise TypeError(f"{cls.__name__}.{f.name}: option {o.names[0]} needs kind=int, float or str")
            options.append(replace(o, keyword=o.keyword or f.name, kind=option_kind))
        out.append(replace(declaration, name=f.name, kind=kind, nullable=nullable, default=_default(f),
                           options=tuple(options)))
    keywords = [o.keyword for s in out for o in s.options]
    twice = sorted({k for k in keywords if keywords.count(k) > 1})
    if twice:
        raise TypeError(f"{cls.__name__}: two options have the keyword {twice[0]!r}")
    return tuple(out)


def _kind(annotation: Any) -> tuple[Any, bool]:
    """The type of a setting and whether None is one of its values."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return (args[0] if len(args) == 1 else annotation), True
    return annotation, False


def _default(f: Field[Any]) -> Any:
    if f.default is MISSING and f.default_factory is not MISSING:
        return f.default_factory()
    return f.default


def read_settings(cls: type, data: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of `cls` that an experiment file or a config.json sets."""
    settings = declared(cls)
    keys = {s.name for s in settings}
    unknown = set(data) - keys
    if unknown:
        raise ConfigError(f"unknown experiment key {sorted(unknown)[0]!r}; known: {', '.join(sorted(keys))}")
    return {s.name: s.read(data[s.name]) for s in settings if s.name in data}


def setting_problems(exp: Any) -> list[str]:
    """Each setting's problems with its own value, in declaration order."""
    return [problem for s in declared(type(exp)) for problem in s.problems(getattr(exp, s.name))]


def apply_options(exp: Any, given: dict[str, Any]) -> Any:
    """`exp` with the given option values (by keyword; None: not given) on top, in declaration
    order (a structured setting's override sees every option given). A plain setting may also
    be given by its name."""
    settings = declared(type(exp))
    known = {o.keyword for s in settings for o in s.options} | {s.name for s in settings if s.override is None}
    unknown = sorted(set(given) - known)
    if unknown:
        raise TypeError(f"with_overrides() got an unexpected keyword argument {unknown[0]!r}")
    for s in settings:
        if s.override is not None:
            exp = s.override(exp, given, s)
            continue
        for keyword in dict.fromkeys([s.name, *(o.keyword for o in s.options)]):
            if given.get(keyword) is not None:
                exp = replace(exp, **{s.name: given[keyword]})
    return exp


def run_options(cls: type) -> list[tuple[Setting, Option]]:
    """Every `bench run` option of the settings, in declaration order."""
    return [(s, o) for s in declared(cls) for o in s.options]


def compared_settings(cls: type) -> tuple[Setting, ...]:
    """The settings a resume compares by their value in config.json (the `RESOLVED` ones are
    compared by what they resolve to)."""
    return tuple(s for s in declared(cls) if s.role == RESULT)


def execution_keys(cls: type) -> tuple[str, ...]:
    """The settings that do not change results: a resume may change them."""
    return tuple(s.name for s in declared(cls) if s.role == EXECUTION)
