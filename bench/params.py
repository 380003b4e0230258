"""scikit-learn style configuration: constructor keywords are the parameters.

`__init__` only stores its keyword arguments; `get_params`, `set_params` and `clone` are derived
from the signature, so a planner or world never spells a parameter more than once.
"""

from __future__ import annotations

import copy
import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from bench.errors import ParameterError
from bench.identity import canonical_json

if TYPE_CHECKING:
    from bench.registry import ComponentSpec

CLOSED = ("both", "left", "right", "neither")


def _describe(value: Any) -> str:
    """A value for an error message: short, on one line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass(frozen=True)
class Interval:
    """A numeric range. `None` leaves a side open; `closed` says which ends belong to it.

    NaN is never inside an interval, and neither are the infinities unless `allow_inf` (a
    parameter for which "no limit" is a meaning): `nan < low` is False, so without this check a
    NaN would pass every bound.
    """

    low: float | None = None
    high: float | None = None
    integer: bool = False
    closed: str = "both"  # "both", "left" (low <= v < high), "right" (low < v <= high), "neither"
    allow_inf: bool = False

    def __post_init__(self) -> None:
        if self.closed not in CLOSED:
            raise ValueError(f"closed must be one of {CLOSED}, got {self.closed!r}")

    def check(self, name: str, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{name} must be a number, got {_describe(value)}")
        if isinstance(value, float) and math.isnan(value):
            raise ParameterError(f"{name} must be a number, got NaN")
        if isinstance(value, float) and math.isinf(value) and not self.allow_inf:
            raise ParameterError(f"{name} must be finite, got {value!r}")
        if self.integer and not math.isinf(value) and int(value) != value:
            raise ParameterError(f"{name} must be an integer, got {_describe(value)}")
        low_ok = self.low is None or (
            value >= self.low if self.closed in ("both", "left") else value > self.low
        )
        high_ok = self.high is None or (
            value <= self.high if self.closed in ("both", "right") else value < self.high
        )
        if not (low_ok and high_ok):
            raise ParameterError(f"{name} must be {self.describe()}, got {_describe(value)}")

    def describe(self) -> str:
        """The range in words, e.g. "in (0, 1e+06]" or ">= 1"."""
        lo_bracket = "[" if self.closed in ("both", "left") else "("
        hi_bracket = "]" if self.closed in ("both", "right") else ")"
        kind = "an integer " if self.integer else ""
        if self.low is not None and self.high is not None:
            return f"{kind}in {lo_bracket}{self.low:g}, {self.high:g}{hi_bracket}"
        if self.low is not None:
            return f"{kind}{'>=' if lo_bracket == '[' else '>'} {self.low:g}"
        if self.high is not None:
            return f"{kind}{'<=' if hi_bracket == ']' else '<'} {self.high:g}"
        return f"{kind}a finite number" if not self.allow_inf else f"{kind}a number"


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of values, compared with their type: `1` is not `True`, `0.0` not `False`."""

    options: tuple[Any, ...]

    def check(self, name: str, value: Any) -> None:
        if not any(value == o and type(value) is type(o) for o in self.options):
            raise ParameterError(
                f"{name} must be one of {list(self.options)}, got {_describe(value)}"
            )


@dataclass(frozen=True)
class Vector:
    """`n` finite numbers given as "a,b,c" or a sequence (points, extents, spacings, ranges).

    Each element must lie in [low, high] (`positive`: in (0, high]).
    """

    n: int
    low: float | None = None
    high: float | None = None
    positive: bool = False
    form: str = ""  # how to write it, e.g. "x,y,z in metres" (default: "n comma-separated numbers")

    def check(self, name: str, value: Any) -> None:
        form = self.form or f"{self.n} comma-separated numbers"
        if isinstance(value, str):
            parts: list[Any] = [p for p in value.replace(" ", "").split(",") if p]
        elif isinstance(value, (list, tuple)):
            parts = list(value)
        else:
            raise ParameterError(f"{name} must be {form}, got {_describe(value)}")
        try:
            numbers = [_number(p) for p in parts]
        except (TypeError, ValueError):
            raise ParameterError(f"{name} must be {form}, got {_describe(value)}") from None
        if len(numbers) != self.n:
            raise ParameterError(f"{name} must be {form}, got {_describe(value)}")
        if not all(math.isfinite(v) for v in numbers):
            raise ParameterError(f"{name} must be {form}, all finite, got {_describe(value)}")
        for v in numbers:
            if (self.positive and not v > 0) or (self.low is not None and v < self.low) or (
                self.high is not None and v > self.high
            ):
                raise ParameterError(
                    f"{name}: every value must be {self.describe()}, got {_describe(value)}"
                )

    def describe(self) -> str:
        low = "0" if self.positive and self.low is None else (None if self.low is None else f"{self.low:g}")
        open_low = "(" if self.positive and (self.low is None or self.low <= 0) else "["
        high = None if self.high is None else f"{self.high:g}"
        if low is not None and high is not None:
            return f"in {open_low}{low}, {high}]"
        if low is not None:
            return f"{'>' if open_low == '(' else '>='} {low}"
        return f"<= {high}" if high is not None else "finite"


def _number(part: Any) -> float:
    if isinstance(part, bool):
        raise TypeError("a boolean is not a number")
    return float(part)


@dataclass(frozen=True)
class Text:
    """A string (a file path, an id): printable, at most `max_length` characters.

    `many`: a list of such strings is accepted too (several mesh files).
    """

    max_length: int = 4096
    many: bool = False

    def check(self, name: str, value: Any) -> None:
        items = value if self.many and isinstance(value, (list, tuple)) else [value]
        for item in items:
            if not isinstance(item, str):
                kind = "a string or a list of strings" if self.many else "a string"
                raise ParameterError(f"{name} must be {kind}, got {_describe(value)}")
            if len(item) > self.max_length:
                raise ParameterError(
                    f"{name} must be at most {self.max_length} characters, got {len(item)}"
                )
            if not item.isprintable():
                raise ParameterError(
                    f"{name} must not contain control characters, got {_describe(item)}"
                )


Constraint = Interval | Choice | Vector | Text


@dataclass(frozen=True)
class Real:
    """A tunable float in [low, high]; `log` samples it uniformly in log space (low > 0)."""

    low: float
    high: float
    log: bool = False

    def __post_init__(self) -> None:
        if not self.low < self.high or (self.log and self.low <= 0):
            raise ValueError(f"Real range needs low < high (and low > 0 with log), got {self}")


@dataclass(frozen=True)
class Integer:
    """A tunable integer in [low, high] (both included); `log` samples it in log space."""

    low: int
    high: int
    log: bool = False

    def __post_init__(self) -> None:
        if not self.low < self.high or (self.log and self.low <= 0):
            raise ValueError(f"Integer range needs low < high (and low > 0 with log), got {self}")


@dataclass(frozen=True)
class Categorical:
    """A tunable choice among `choices` (None, bools, numbers or strings), unordered."""

    choices: tuple[Any, ...]

    def __post_init__(self) -> None:
        if len(self.choices) < 2:
            raise ValueError(f"Categorical needs two or more choices, got {self.choices!r}")


Distribution = Real | Integer | Categorical  # what a planner's `tuning_space` maps names to

_P = TypeVar("_P", bound="Parameterized")


class Parameterized:
    """Base for planners and world factories: parameters come from `__init__`'s keywords."""

    param_constraints: ClassVar[Mapping[str, Constraint]] = {}  # Mapping: a subclass may narrow it
    spec: ComponentSpec | None  # what the registry made it from (`Registry.make_*`); unset otherwise

    @classmethod
    def param_names(cls) -> list[str]:
        if cls.__init__ is object.__init__:  # no __init__ of its own: no parameters
            return []
        sig = inspect.signature(cls.__init__)
        names = []
        for p in list(sig.parameters.values())[1:]:
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise TypeError(f"{cls.__name__}.__init__ must not take *args or **kwargs")
            names.append(p.name)
        return names

    @classmethod
    def param_defaults(cls) -> dict[str, Any]:
        if cls.__init__ is object.__init__:
            return {}
        sig = inspect.signature(cls.__init__)
        return {
            n: (None if p.default is inspect.Parameter.empty else p.default)
            for n, p in list(sig.parameters.items())[1:]
        }

    def get_params(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.param_names()}

    def set_params(self: _P, **params: Any) -> _P:
        valid = set(self.param_names())
        for key, value in params.items():
            if key not in valid:
                raise ParameterError(
                    f"{type(self).__name__} has no parameter {key!r}; it takes: {', '.join(sorted(valid))}"
                )
            setattr(self, key, value)
        return self

    def clone(self: _P) -> _P:
        return type(self)(**copy.deepcopy(self.get_params()))

    def validate_params(self) -> None:
        """Check `param_constraints`; called before any work, not in `__init__`."""
        for name, constraint in self.param_constraints.items():
            value = getattr(self, name)
            if value is not None:
                constraint.check(name, value)

    def params_json(self) -> str:
        return canonical_json(self.get_params())

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

