"""A wall-clock alarm for code that loops in Python (an import, a constructor, a world build, a
metric): after `seconds` the main thread gets `exc`. Code stuck in C does not see it; the worker's
hard limit (a killed process) is the backstop there."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

from bench.errors import UsageError


@contextlib.contextmanager
def alarm(seconds: float, exc: type[BaseException] = TimeoutError) -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum: int, frame: Any) -> None:
        raise exc(f"did not finish within {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, _raise)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def seconds_from_env(name: str, default: float) -> float:
    """A time limit from the environment variable `name` (seconds, above 0 and below 1e9), or
    `default` when it is unset; anything else is a one-line UsageError."""
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        seconds = float(text)
    except ValueError:
        seconds = math.nan
    if not 0.0 < seconds < 1e9:
        raise UsageError(f"${name} = {text[:40]!r}: give a number of seconds above 0 and below 1e9 "
                         f"(default {default:g})")
    return seconds
