"""World specs as a user types them: `seamounts`, `canyon(wall_height=800)`, `grid:FILE`,
`grid:FILE(cell_size=500)`, joined by commas: `seamounts,canyon,fractal,paper,grid:bay.nc`.

Values in parentheses are TOML literals (numbers, booleans, "strings", [arrays]), like
`--world-param`; a bare word is a string.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from bench.experiment import parse_value
from bench.suites.model import SuiteError

FILE_PARAMS = {"grid": "path", "mesh": "seabed"}  # `ID:FILE` sets this parameter


@dataclass(frozen=True)
class WorldChoice:
    """One world of a suite: a registered id and the parameters the user fixed."""

    id: str
    params: dict[str, Any] = field(default_factory=dict)
    text: str = ""  # as typed, for messages and the suite's generator record


def split_top_level(text: str, sep: str = ",") -> list[str]:
    """Split on `sep` outside parentheses, brackets and quotes."""
    parts: list[str] = []
    current: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
            if depth < 0:
                raise SuiteError(f"unbalanced ')' in {text!r}")
        elif ch == sep and depth == 0:
            parts.append("".join(current))
            current = []
            continue
        current.append(ch)
    if depth or quote:
        raise SuiteError(f"unbalanced brackets or quotes in {text!r}")
    parts.append("".join(current))
    return [p.strip() for p in parts]


def parse_world(text: str) -> WorldChoice:
    """`ID`, `ID(k=v, ...)`, `ID:FILE` or `ID:FILE(k=v, ...)`."""
    spec = text.strip()
    params: dict[str, Any] = {}
    if spec.endswith(")"):
        head, sep, inner = spec[:-1].partition("(")
        if not sep:
            raise SuiteError(f"world spec {text!r}: ')' without '('")
        for item in split_top_level(inner):
            if not item:
                continue
            key, eq, value = item.partition("=")
            if not eq or not key.strip().isidentifier():
                raise SuiteError(f"world spec {text!r}: parameters must be KEY=VALUE, got {item!r}")
            params[key.strip()] = parse_value(value.strip())
        spec = head.strip()
    world_id, colon, file = spec.partition(":")
    world_id = world_id.strip()
    if not world_id.isidentifier():
        raise SuiteError(f"world spec {text!r}: {world_id!r} is not a world id")
    if colon:
        if world_id not in FILE_PARAMS:
            raise SuiteError(
                f"world spec {text!r}: only {', '.join(sorted(FILE_PARAMS))} take ID:FILE"
            )
        if not file.strip():
            raise SuiteError(f"world spec {text!r}: give a file after ':'")
        params = {FILE_PARAMS[world_id]: file.strip(), **params}
    return WorldChoice(world_id, params, text.strip())


def parse_worlds(text: str | list[str]) -> list[WorldChoice]:
    """A comma-separated list (or a list) of world specs; at least one."""
    items = split_top_level(text) if isinstance(text, str) else [t.strip() for t in text]
    items = [t for t in items if t]
    if not items:
        raise SuiteError("no worlds given: use e.g. --worlds seamounts,canyon,fractal,paper")
    return [parse_world(t) for t in items]
