"""Identity of configured components, derived, never hand-written.

Every cache key (a current field, a cost model bound to its context, a lattice problem, a suite
terrain) is made here from what defines the object: its registered id, its resolved parameters,
and, for parameters that name a file, the file's content. A plugin that declares nothing gets a
correct key; two objects that differ in anything that matters never share one.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import os
from pathlib import Path
from typing import Any


def canonical_json(value: Any) -> str:
    """The JSON a key is hashed from: sorted keys, no whitespace, numpy values as Python ones."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=_plain)


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    return str(value)


def digest(value: Any, length: int = 16) -> str:
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()[:length]


_FILE_DIGESTS: dict[tuple[str, int, int], str] = {}


def file_sha256(path: str | os.PathLike) -> str:
    """The sha256 of a file's bytes, read in blocks (grids and meshes can be large); remembered
    per (path, size, modification time), so a key asked for again costs a `stat`."""
    stat = os.stat(path)
    memo = (str(Path(path).resolve()), stat.st_size, stat.st_mtime_ns)
    if memo not in _FILE_DIGESTS:
        sha = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                sha.update(block)
        _FILE_DIGESTS[memo] = sha.hexdigest()
    return _FILE_DIGESTS[memo]


def names_file(value: Any) -> bool:
    """A parameter value that names an existing file (a grid, a model, a mesh, a suite)."""
    if not isinstance(value, (str, os.PathLike)) or not str(value) or "\0" in str(value):
        return False
    try:
        return Path(value).is_file()
    except (OSError, ValueError):
        return False


def with_file_contents(params: Any) -> Any:
    """`params` with every value that names a file replaced by the file's sha256 (recursively):
    the same file gives the same identity wherever it lives, a changed file another."""
    if isinstance(params, dict):
        return {k: with_file_contents(v) for k, v in params.items()}
    if isinstance(params, (list, tuple)):
        return [with_file_contents(v) for v in params]
    if names_file(params):
        return {"file_sha256": file_sha256(params)}
    return params


def files_named_in(value: Any) -> list[str]:
    """Absolute paths of the existing files that `value` (parameters, recursively) names."""
    if isinstance(value, dict):
        return [f for v in value.values() for f in files_named_in(v)]
    if isinstance(value, (list, tuple)):
        return [f for v in value for f in files_named_in(v)]
    return [str(Path(value).resolve())] if names_file(value) else []


def file_fingerprint(path: str | os.PathLike) -> dict[str, Any]:
    """What the manifest records of an input file: absolute path, size and sha256 (None for the
    last two when it cannot be read)."""
    try:
        return {"path": str(Path(path).resolve()), "size": os.stat(path).st_size, "sha256": file_sha256(path)}
    except OSError:
        return {"path": str(Path(path).resolve()), "size": None, "sha256": None}


def component_identity(kind_id: str, params: dict[str, Any]) -> str:
    """Identity of a configured plugin: its id and resolved parameters, files by content."""
    return f"{kind_id}:{digest(with_file_contents(params))}"


def object_identity(obj: Any) -> str:
    """Identity of a Parameterized object: its registered spec id (else its class) and its
    parameters (files by content)."""
    spec = getattr(obj, "spec", None)
    kind_id = getattr(spec, "id", None) or f"{type(obj).__module__}.{type(obj).__qualname__}"
    return component_identity(str(kind_id), obj.get_params())


def code_files(obj: Any) -> list[str]:
    """The source files that define a plugin: the module of its class (or function) and the
    modules of the same top-level package it imports, also inside functions (a kernel module,
    a lazily imported backend): absolute paths, sorted. Empty for code with no source file."""
    import ast
    import importlib.util
    import sys
    import types

    target = obj if isinstance(obj, (type, types.FunctionType)) else type(obj)
    module = sys.modules.get(getattr(target, "__module__", "") or "")
    path = getattr(module, "__file__", None)
    if module is None or not path or not os.path.isfile(path):
        return []
    package = module.__name__.partition(".")[0]
    names: set[str] = set()
    with contextlib.suppress(OSError, SyntaxError, ValueError):
        for node in ast.walk(ast.parse(Path(path).read_bytes())):
            if isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module)
                names.update(f"{node.module}.{alias.name}" for alias in node.names)
    files = {str(Path(path).resolve())}
    for name in names:
        if name.partition(".")[0] != package:
            continue
        with contextlib.suppress(ImportError, ValueError, AttributeError):
            spec = importlib.util.find_spec(name)
            if spec is not None and spec.origin and os.path.isfile(spec.origin):
                files.add(str(Path(spec.origin).resolve()))
    return sorted(files)


def code_identity(obj: Any) -> str:
    """A hash of the source of `code_files(obj)`: it changes when the plugin's code does."""
    files = code_files(obj)
    return digest([[f, file_sha256(f)] for f in files if os.path.isfile(f)]) if files else "no source"


_TOKENS = itertools.count(1)


def unique_token(obj: Any) -> str:
    """A key that no other object in this process shares: for objects nothing else identifies
    (a cache miss at worst, never another object's result)."""
    return f"{type(obj).__qualname__}#{os.getpid()}-{next(_TOKENS)}"
