"""Suite files: one plain TOML file per suite (docs/suites.md), written byte-for-byte
reproducibly (fixed key order, sorted parameter tables, shortest round-trip floats, no
timestamps), and the built-in suites shipped in the `suites` package.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import sys
from importlib import resources
from pathlib import Path
from typing import Any

from bench.identity import names_file
from bench.input_files import readable_file
from bench.resources import format_bytes
from bench.suites.model import (
    FORMAT,
    FORMAT_VERSION,
    MAX_PROBLEMS,
    Difficulty,
    Strata,
    Suite,
    SuiteError,
    SuiteProblem,
)
from bench.trial import Component
from bench.vehicle import Vehicle

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

HEADER = (
    "# A seabench problem suite (format: docs/suites.md). Plain TOML: any TOML reader can load it.\n"
    "# Made by `bench suite make`; each problem's hash covers its definition, so do not edit it.\n"
)
BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
VERSIONED = re.compile(r"^(?P<name>.+)-v(?P<version>\d+)$")
MAX_FILE_BYTES = 256 * 1024 * 1024  # checked before parsing: MAX_PROBLEMS problems of up to 2.6 KB
PROBLEM_KEYS = ("id", "hash", "stratum", "start", "goal", "world", "vehicle", "cost", "currents",
                "difficulty")


# -- writing ----------------------------------------------------------------------------------------
def _key(key: str) -> str:
    return key if BARE_KEY.match(key) else _string(key)


def _string(text: str) -> str:
    # JSON's escapes are TOML's; raw UTF-8 stays raw (TOML forbids lone surrogates and DEL)
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _value(value: Any) -> str:
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:
        value = value.item()  # numpy scalars
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                          ("inf" if value > 0 else "-inf"))
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = ", ".join(f"{_key(str(k))} = {_value(v)}" for k, v in sorted(value.items()))
        return "{ " + items + " }"
    if value is None:
        raise SuiteError("a suite file cannot hold an unset (None) value: TOML has no null")
    raise SuiteError(f"a suite file cannot hold a {type(value).__name__} value ({value!r:.40})")


def _point(p: tuple[float, ...]) -> list[float]:
    return [float(v) for v in p]


def _component(c: Component) -> dict[str, Any]:
    return {"id": c.id, "params": dict(c.params)}


def problem_table(p: SuiteProblem) -> dict[str, Any]:
    """A problem as the file stores it (key order as written)."""
    return {
        "id": p.id,
        "hash": p.hash,
        "stratum": p.stratum,
        "start": _point(p.start),
        "goal": _point(p.goal),
        "world": _component(p.world),
        "vehicle": p.vehicle.to_dict(),
        "cost": _component(p.cost),
        "currents": _component(p.currents),
        "difficulty": p.difficulty.to_dict() if p.difficulty else {},
    }


def dumps_suite(suite: Suite) -> str:
    """The suite file's text: the same suite always gives the same bytes."""
    lines = [HEADER]
    head = {"format": FORMAT, "format_version": FORMAT_VERSION, "name": suite.name,
            "version": suite.version, "seed": suite.seed, "description": suite.description}
    lines += [f"{k} = {_value(v)}" for k, v in head.items()]
    lines += ["", "[generator]"]
    lines += [f"{_key(k)} = {_value(v)}" for k, v in sorted(suite.generator.items())]
    lines += ["", "[strata]"]
    lines += [f"{k} = {_value(v)}" for k, v in suite.strata.to_dict().items()]
    for p in suite.problems:
        lines += ["", "[[problems]]"]
        lines += [f"{k} = {_value(v)}" for k, v in problem_table(p).items()]
    return "\n".join(lines) + "\n"


def save_suite(suite: Suite, path: str | Path) -> Path:
    path = Path(path)
    if path.suffix != ".toml":
        raise SuiteError(f"suite files are TOML: name it {path.with_suffix('.toml').name}")
    from bench.storage import write_bytes_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, dumps_suite(suite).encode("utf-8"))  # whole, and never through a link
    return path


# -- reading ----------------------------------------------------------------------------------------
def _need(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in table:
        raise SuiteError(f"{where}: missing key {key!r}")
    value = table[key]
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise SuiteError(f"{where}: {key} has the wrong type ({type(value).__name__})")
    return value


def _read_component(table: dict[str, Any], key: str, where: str) -> Component:
    raw = _need(table, key, dict, where)
    params = raw.get("params", {})
    if not isinstance(params, dict):
        raise SuiteError(f"{where}: {key}.params must be a table")
    return Component(str(_need(raw, "id", str, f"{where} {key}")), dict(params))


def _read_point(table: dict[str, Any], key: str, where: str) -> tuple[float, float, float]:
    raw = _need(table, key, list, where)
    if len(raw) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw):
        raise SuiteError(f"{where}: {key} must be [x, y, z] in metres")
    return (float(raw[0]), float(raw[1]), float(raw[2]))


def _read_problem(table: dict[str, Any], n: int, source: str, hand_written: bool = False) -> SuiteProblem:
    """A problem of a suite file; its `hash` must match its definition, and may be left out only
    in a file that says `hand_written = true` (docs/suites.md)."""
    where = f"{source}: problem {n}"
    pid = _need(table, "id", str, where)
    where = f"{source}: problem {pid!r}"
    vehicle_raw = _need(table, "vehicle", dict, where)
    unknown = sorted(set(vehicle_raw) - set(Vehicle.__dataclass_fields__))
    if unknown:
        raise SuiteError(f"{where}: unknown vehicle key {unknown[0]!r}")
    try:
        difficulty = Difficulty.from_dict(table["difficulty"]) if table.get("difficulty") else None
    except (TypeError, ValueError, KeyError) as exc:
        raise SuiteError(f"{where}: bad difficulty table ({exc})") from None
    problem = SuiteProblem(
        id=pid,
        world=_read_component(table, "world", where),
        start=_read_point(table, "start", where),
        goal=_read_point(table, "goal", where),
        vehicle=Vehicle(**{k: float(v) for k, v in vehicle_raw.items()}),
        cost=_read_component(table, "cost", where),
        currents=_read_component(table, "currents", where),
        stratum=str(table.get("stratum", "")),
        difficulty=difficulty,
    )
    stored = table.get("hash")
    if stored is None and not hand_written:
        raise SuiteError(f"{where} has no hash; `bench suite make` writes one for every problem, so "
                         "the file was edited: re-make it, or mark a suite written by hand with "
                         "hand_written = true at its top")
    if stored is not None and stored != problem.hash:
        raise SuiteError(f"{where}: hash {stored} does not match its definition ({problem.hash}); "
                         "was the file edited? Re-make it with `bench suite make`")
    return problem


def suite_from_dict(data: dict[str, Any], source: str = "suite") -> Suite:
    if data.get("format") != FORMAT:
        raise SuiteError(f"{source} is not a seabench suite (format = {data.get('format')!r})")
    fmt = _need(data, "format_version", int, source)
    if fmt > FORMAT_VERSION:
        raise SuiteError(f"{source} has format_version {fmt}; this seabench reads up to "
                         f"{FORMAT_VERSION}: upgrade seabench")
    problems = _need(data, "problems", list, source)
    if not problems:
        raise SuiteError(f"{source} holds no problems")
    if len(problems) > MAX_PROBLEMS:
        raise SuiteError(f"{source} holds {len(problems):,} problems; a suite holds at most {MAX_PROBLEMS:,}")
    hand_written = data.get("hand_written", False)
    if not isinstance(hand_written, bool):
        raise SuiteError(f"{source}: hand_written must be true or false, got {hand_written!r:.40}")
    strata_raw = data.get("strata", {})
    try:
        strata = Strata.from_dict(strata_raw) if strata_raw else Strata()
    except (TypeError, ValueError) as exc:
        raise SuiteError(f"{source}: bad [strata] table ({exc})") from None
    return Suite(
        name=str(_need(data, "name", str, source)),
        version=int(_need(data, "version", int, source)),
        problems=tuple(_read_problem(p, n, source, hand_written) for n, p in enumerate(problems, start=1)),
        seed=int(data.get("seed", 0)),
        description=str(data.get("description", "")),
        strata=strata,
        generator=dict(data.get("generator", {})),
    )


def load_suite(path: str | Path) -> Suite:
    path = readable_file(path, "suite file", SuiteError)
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise SuiteError(f"suite file {path} holds {format_bytes(size)}; a suite file holds at most "
                         f"{format_bytes(MAX_FILE_BYTES)} ({MAX_PROBLEMS:,} problems)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SuiteError(f"{path} is not a readable TOML suite file: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise SuiteError(f"{path}: arrays or tables nested too deeply to be a suite") from None
    return suite_from_dict(data, str(path))


# -- built-in suites and names --------------------------------------------------------------------
def builtin_dir() -> Path:
    """Where the shipped suites live: the `suites` package (repo folder `suites/`)."""
    return Path(str(resources.files("suites")))


def builtin_suites() -> dict[str, Path]:
    """Full name (`auv-small-v1`) -> file, for every shipped suite."""
    return {p.stem: p for p in sorted(builtin_dir().glob("*.toml"))}


def _latest(name: str, files: dict[str, Path]) -> Path | None:
    """`small-train` -> the highest `small-train-vN`; an exact full name as it is."""
    if name in files:
        return files[name]
    versions = []
    for full, path in files.items():
        match = VERSIONED.match(full)
        if match and match["name"] == name:
            versions.append((int(match["version"]), path))
    return max(versions)[1] if versions else None


def resolve_suite(name_or_path: str | Path) -> Suite:
    """A suite from a file path or a built-in name (`small-train`, or `small-train-v1`)."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or "/" in text or "\\" in text or "\0" in text or names_file(text):
        return load_suite(path)
    files = builtin_suites()
    found = _latest(text, files)
    if found is None:
        names = sorted(set(files) | {m["name"] for f in files if (m := VERSIONED.match(f))})
        hint = difflib.get_close_matches(text, names, n=1)
        tail = f"did you mean {hint[0]!r}?" if hint else f"built-in suites: {', '.join(names)}"
        raise SuiteError(f"unknown suite {text!r} (not a file either); {tail}")
    return load_suite(found)
