"""The plugin API's version, and what a plugin declares about the version it was written for.

`bench.PLUGIN_API` is "MAJOR.MINOR". A new minor only adds (hooks, spec fields, objects), so a
plugin written for 2.1 runs on 2.4; a new major changes or removes something plugins relied on,
and this seabench still reads every earlier form from `OLDEST_SUPPORTED` on where it can be read
unambiguously (docs/plugin_hooks.md, "Versions"). A plugin module declares its version as
`SEABENCH_PLUGIN_API = "2.4"`; a plugin that needs a newer major is refused in one line.
"""

from __future__ import annotations

import re
import warnings
from typing import Any

from bench import PLUGIN_API
from bench.errors import PluginAPIWarning, PluginError

DECLARATION = "SEABENCH_PLUGIN_API"  # the module attribute a plugin declares its version with
OLDEST_SUPPORTED = "1.0"  # the earliest documented form that is still read
_VERSION = re.compile(r"(\d+)\.(\d+)")


def parse_api(text: str) -> tuple[int, int]:
    """("2.4") -> (2, 4); `ValueError` for anything else."""
    match = _VERSION.fullmatch(text.strip()) if isinstance(text, str) else None
    if match is None:
        raise ValueError(f"not a 'MAJOR.MINOR' version: {text!r:.40}")
    return int(match[1]), int(match[2])


CURRENT = parse_api(PLUGIN_API)


def declared_api(plugin: Any) -> str:
    """The version a plugin declares (its `SEABENCH_PLUGIN_API`), or "" when it declares none."""
    value = getattr(plugin, DECLARATION, None)
    return "" if value is None else str(value).strip()


def check_declared_api(plugin: Any, label: str) -> str:
    """The plugin's declared version, checked against this install: one `PluginError` line when it
    is malformed, needs a newer major or predates the oldest form still read; a
    `PluginAPIWarning` when it needs a newer minor (what that minor added is missing here)."""
    value = getattr(plugin, DECLARATION, None)
    if value is None:
        return ""
    try:
        version = parse_api(value)
    except ValueError:
        raise PluginError(f"plugin {label!r}: {DECLARATION} must be a 'MAJOR.MINOR' string such as "
                          f"{PLUGIN_API!r}, got {' '.join(repr(value).split()):.40}") from None
    declared = value.strip()
    if version[0] > CURRENT[0]:
        raise PluginError(f"plugin {label!r} needs seabench plugin API {declared} ({DECLARATION}); "
                          f"this seabench provides {PLUGIN_API}: upgrade seabench")
    if version < parse_api(OLDEST_SUPPORTED):
        raise PluginError(f"plugin {label!r} declares plugin API {declared}; this seabench reads "
                          f"{OLDEST_SUPPORTED} to {PLUGIN_API} (docs/plugin_hooks.md, 'Versions')")
    if version > CURRENT:
        warnings.warn(PluginAPIWarning(
            f"plugin {label!r} was written for plugin API {declared}; this seabench provides "
            f"{PLUGIN_API}, without what {declared} added: upgrade seabench if it fails"), stacklevel=2)
    return declared
