"""Numba JIT time, accounted apart from planning.

Compiling a kernel (or loading it from numba's on-disk cache) is not planning: on a fresh install
it takes tens of seconds on a slow machine, and a trial that paid for it would be slower, or
killed mid-compile, for a reason that has nothing to do with the planner. So:

- the harness compiles every kernel a campaign uses before the first trial (`warm_up` of each
  component), in the parent, where forked workers inherit the result;
- whatever JIT work still happens inside a trial (a third-party planner without `warm_up`) is
  measured here, reported as the trial's `compile_time_s`, and left out of its time budget and
  of its hard limit: the clock of `bench.termination.timed` and the worker's phase reports
  subtract it.

JIT work is what happens while numba holds its global compiler lock (compilation and cache
loads alike); nested acquisitions count once.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

_lock_state = threading.local()


@dataclass
class JitClock:
    """Seconds of JIT work in this process so far (wall and CPU), and the real compilations."""

    wall_s: float = 0.0
    cpu_s: float = 0.0
    compiles: int = 0  # kernels compiled (not loaded from the cache)
    # called when JIT work begins and ends in this process (the worker tells its parent)
    on_enter: Callable[[], None] | None = None
    on_exit: Callable[[float], None] | None = None  # with the wall seconds it took
    on_compile: Callable[[str], None] | None = None  # a real compilation begins: the kernel's name
    _listeners: list = field(default_factory=list)


CLOCK = JitClock()


def _enter() -> None:
    depth = getattr(_lock_state, "depth", 0)
    _lock_state.depth = depth + 1
    if depth == 0:
        _lock_state.began = (time.perf_counter(), time.process_time())
        if CLOCK.on_enter is not None:
            CLOCK.on_enter()


def _exit() -> None:
    depth = getattr(_lock_state, "depth", 0) - 1
    _lock_state.depth = max(depth, 0)
    if depth == 0:
        wall0, cpu0 = _lock_state.began
        wall = time.perf_counter() - wall0
        CLOCK.wall_s += wall
        CLOCK.cpu_s += time.process_time() - cpu0
        if CLOCK.on_exit is not None:
            CLOCK.on_exit(wall)


def install() -> JitClock:
    """Start accounting in this process (once; forked children inherit the listeners)."""
    if CLOCK._listeners:
        return CLOCK
    from numba.core import event

    class _Lock(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            _enter()

        def on_end(self, ev: event.Event) -> None:
            _exit()

    class _Compile(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            if CLOCK.on_compile is not None and getattr(_lock_state, "compiling", 0) == 0:
                dispatcher = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
                CLOCK.on_compile(getattr(dispatcher, "__qualname__", "") or str(dispatcher))
            _lock_state.compiling = getattr(_lock_state, "compiling", 0) + 1

        def on_end(self, ev: event.Event) -> None:
            _lock_state.compiling = max(getattr(_lock_state, "compiling", 1) - 1, 0)
            if _lock_state.compiling == 0:
                CLOCK.compiles += 1

    for kind, listener in (("numba:compiler_lock", _Lock()), ("numba:compile", _Compile())):
        event.register(kind, listener)
        CLOCK._listeners.append((kind, listener))
    return CLOCK


@dataclass
class JitSpan:
    """JIT seconds (wall and CPU) between `start` and `stop`, e.g. inside one `solve`."""

    wall_s: float = 0.0
    cpu_s: float = 0.0
    compiles: int = 0
    _at_start: tuple[float, float, int] = (0.0, 0.0, 0)

    def start(self) -> JitSpan:
        self._at_start = (CLOCK.wall_s, CLOCK.cpu_s, CLOCK.compiles)
        return self

    def stop(self) -> JitSpan:
        wall0, cpu0, compiles0 = self._at_start
        self.wall_s, self.cpu_s = CLOCK.wall_s - wall0, CLOCK.cpu_s - cpu0
        self.compiles = CLOCK.compiles - compiles0
        return self
