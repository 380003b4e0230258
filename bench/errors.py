"""Error types. Every user mistake is a `UsageError`: the CLI prints its message on one line."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class BenchError(Exception):
    """Base of every error seabench raises on purpose."""


class UsageError(BenchError):
    """A mistake by the user (bad name, bad parameter, bad file): shown without a traceback."""


class ConfigError(UsageError):
    """A malformed experiment file or command-line value."""


def suggest(name: str, known: Iterable[str]) -> str | None:
    """The known name closest to `name`, ignoring case (`RRTstar` -> `rrtstar`), or None."""
    by_lower: dict[str, str] = {}
    for k in known:
        by_lower.setdefault(k.lower(), k)
    if name.lower() in by_lower:
        return by_lower[name.lower()]
    hint = difflib.get_close_matches(name.lower(), list(by_lower), n=1)
    return by_lower[hint[0]] if hint else None


def in_context(context: str, message: str) -> str:
    """`context: message`: the one place where a message gets the name of what it is about.

    Nothing is said twice: a message that already starts with the context ("world 'grid':
    ..." from a world that names itself; "approximate: ..." under the status approximate) is
    kept as it is, and a message whose own leading "name: " the context already begins with
    loses it ("world 'grid' parameters" + "world 'grid': x" -> "world 'grid' parameters: x").
    Compared without regard to case or surrounding spaces.
    """
    head, text = " ".join(context.split()), " ".join(str(message).split())
    if not head or not text:
        return head or text
    if _begins_with(text, head):
        return text
    own, sep, rest = text.partition(": ")
    if sep and rest and _begins_with(head, own):
        text = rest
    return f"{head}: {text}"


def _begins_with(text: str, head: str) -> bool:
    """`text` starts with the words of `head` (any case), not with a longer word or name."""
    if text[: len(head)].lower() != head.lower():
        return False
    follow = text[len(head) : len(head) + 1]
    return not follow or not (follow.isalnum() or follow in "_'\"")


class UnknownName(UsageError):
    """A planner, world or metric id that no plugin registered."""

    kind = "name"

    def __init__(self, name: str, known: Iterable[str]):
        known = sorted(known)
        hint = suggest(name, known)
        msg = f"unknown {self.kind} {name!r}"
        msg += f"; did you mean {hint!r}?" if hint else f"; known: {', '.join(known)}"
        super().__init__(msg)
        self.name = name


class UnknownPlanner(UnknownName):
    kind = "planner"


class UnknownWorld(UnknownName):
    kind = "world"


class UnknownMetric(UnknownName):
    kind = "metric"


class UnknownCurrents(UnknownName):
    kind = "currents"


class UnknownCost(UnknownName):
    kind = "cost"


class UnknownSmoother(UnknownName):
    kind = "smoother"


class ParameterError(UsageError):
    """A parameter that a planner or world does not take, or a value out of its range."""


class WorldError(UsageError):
    """A world that cannot be built: corrupt file, empty mesh, start inside the seabed."""


class CurrentsError(UsageError):
    """A current field that cannot be built: a file without u/v, no overlap with the world, NaN
    currents in the water."""


class ResourceLimitError(UsageError):
    """A configuration whose arrays would not fit the memory budget (see `bench.resources`)."""


class RegistrationError(BenchError):
    """Two plugins registered the same id, or a plugin returned a malformed declaration."""


class PluginError(UsageError):
    """A plugin that cannot be imported or loaded."""


class PluginAPIWarning(DeprecationWarning):
    """A plugin uses an earlier form of the plugin API that is still read (string metric columns,
    a hook returning None) or declares a newer minor version than this seabench provides.

    A `DeprecationWarning`, so a plugin's own test suite can turn it into an error; Python hides
    those by default outside `__main__`, so `bench.plugins` shows this category explicitly."""
