"""Plugin discovery: built-ins, the `seabench` entry-point group, and one-off plugin files."""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import sys
import warnings
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType
from typing import Any

import pluggy

from bench import PLUGIN_API, hookspecs
from bench.errors import PluginAPIWarning, PluginError
from bench.input_files import readable_file
from bench.plugin_api import check_declared_api, declared_api
from bench.registry import HOOKS, Registry

# Python hides DeprecationWarnings outside __main__; these are for whoever runs the plugin
warnings.filterwarnings("default", category=PluginAPIWarning)

ENTRY_POINT_GROUP = "seabench"
PLUGINS_ENV = "BENCH_PLUGINS"  # os.pathsep-separated list of plugin .py files
DISABLE_AUTOLOAD_ENV = "BENCH_DISABLE_PLUGIN_AUTOLOAD"

DEFAULT_PLUGINS: tuple[str, ...] = (
    "bench.metrics",
    "bench.cost",
    "bench.heading",
    "planners.ompl_planners",
    "planners.aco",
    "planners.lattice_optimum",
    "planners.grid_search",
    "worlds.paper",
    "worlds.procedural",
    "worlds.grid",
    "worlds.mesh",
    "worlds.ocean_model",
    "currents",
    "smoothers.builtin",
)


def get_plugin_manager(plugin_files: Iterable[str | os.PathLike] = (), *, probe: bool = False) -> pluggy.PluginManager:
    """Build a fresh manager: built-ins, then entry points, then plugin files (flag and env).
    With `probe` (the CLI), third-party code is first imported and registered in a forked child."""
    plugin_files = list(plugin_files)
    pm = pluggy.PluginManager("seabench")
    pm.add_hookspecs(hookspecs)
    for name in DEFAULT_PLUGINS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # a built-in not written yet in this checkout
                continue
            raise
        pm.register(module, name)
    env_files = [p for p in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if p]
    files = [readable_file(p, "plugin file", PluginError) for p in [*env_files, *plugin_files]]
    if probe:
        probe_third_party(pm, files)
    _load_entry_points(pm)
    for path in files:
        module = load_plugin_file(path)
        if pm.is_registered(module) or pm.has_plugin(module.__name__):
            continue
        label = Path(path).name
        check_declared_api(module, label)
        try:
            pm.register(module, module.__name__)
        except pluggy.PluginValidationError as exc:
            raise PluginError(f"plugin {label!r}: {_validation_line(exc)}") from None
    _check_hooks(pm)
    return pm


def _oneline(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _validation_line(exc: pluggy.PluginValidationError) -> str:
    """pluggy's three-line complaint about a hook implementation, as one line."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if len(lines) >= 3 and lines[1].startswith("hookimpl definition: "):
        return f"hook implementation {lines[1].removeprefix('hookimpl definition: ')}: {' '.join(lines[2:])}"
    return _oneline(exc)


def _dist_label(dist: Any) -> str:
    return f"{dist.metadata['name']} {dist.version}"


def _entry_point_label(ep: Any) -> str:
    dist = getattr(ep, "dist", None)
    return _dist_label(dist) if dist is not None else f"entry point {ep.name}"


def _load_entry_points(pm: pluggy.PluginManager) -> None:
    """Register the `seabench` entry points of installed packages: each is imported and its
    declared API checked first, so a failure is one line naming that package."""
    labels: dict[int, str] = {}
    for ep in _third_party_entry_points():
        if pm.get_plugin(ep.name) is not None or pm.is_blocked(ep.name):
            continue
        label = _entry_point_label(ep)
        try:
            plugin = ep.load()
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a broken third-party package: one line, not a dead bench
            raise PluginError(f"plugin {label!r} (entry point {ep.value}) failed to import: "
                              f"{type(exc).__name__}: {_oneline(exc)}") from None
        check_declared_api(plugin, label)
        labels[id(plugin)] = label
    if not labels:
        return
    try:  # pluggy's own loop (the modules are imported now): it records the distributions
        pm.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
    except KeyboardInterrupt:
        raise
    except pluggy.PluginValidationError as exc:
        label = labels.get(id(exc.plugin), "an entry-point plugin")
        raise PluginError(f"plugin {label!r}: {_validation_line(exc)}") from None
    except BaseException as exc:
        raise PluginError(f"loading entry-point plugins failed: {type(exc).__name__}: {_oneline(exc)}") from None


def _check_hooks(pm: pluggy.PluginManager) -> None:
    """pluggy's `check_pending` in one line: a hook implementation that no hookspec declares
    (a typo, or a hook from a newer plugin API) names the plugin and the hook."""
    for name, caller in vars(pm.hook).items():
        if name.startswith("_") or caller.has_spec():
            continue
        for impl in caller.get_hookimpls():
            if impl.optionalhook:
                continue
            label = plugin_label(pm, impl.plugin)
            declared = declared_api(impl.plugin)
            newer = f"; it declares plugin API {declared}" if declared else ""
            known = ", ".join(sorted(h for h in vars(pm.hook) if getattr(pm.hook, h).has_spec()))
            raise PluginError(f"plugin {label!r} implements {name}, which is not a hook of seabench's "
                              f"plugin API {PLUGIN_API}{newer} (the hooks: {known})")


PROBE_TIMEOUT_ENV = "BENCH_PLUGIN_PROBE_TIMEOUT_S"
PROBE_TIMEOUT_S = 60.0  # a plugin's import and registration must finish within this (default)


def _probe_limit() -> float:
    """$BENCH_PLUGIN_PROBE_TIMEOUT_S in seconds: finite and positive, or the default."""
    text = os.environ.get(PROBE_TIMEOUT_ENV, "").strip()
    if not text:
        return PROBE_TIMEOUT_S
    try:
        limit = float(text)
    except ValueError:
        limit = math.nan
    if not (0.0 < limit < 1e9):
        raise PluginError(f"${PROBE_TIMEOUT_ENV} = {text!r}: give the plugin import limit in seconds, "
                          "above 0 and below 1e9 (default 60)")
    return limit


def _third_party_entry_points() -> list:
    if os.environ.get(DISABLE_AUTOLOAD_ENV):
        return []
    from importlib.metadata import entry_points

    return list(entry_points(group=ENTRY_POINT_GROUP))


def probe_third_party(pm: pluggy.PluginManager, plugin_files: list) -> None:
    """Import and register each third-party plugin in a forked child before this process does.

    Python-level failures are left to the in-process import, which names them in one line; the
    probe catches what that cannot: a crash of the interpreter (a C extension's segfault,
    `os._exit`) or an import that never ends. Each is one `PluginError` naming the plugin."""
    import signal
    import time

    sources: list[tuple[str, object]] = [(f"entry point {ep.name!r} ({ep.value})", ep)
                                         for ep in _third_party_entry_points()]
    sources += [(f"plugin file {Path(f)}", f) for f in plugin_files
                if Path(f).is_file() and _module_name(Path(f)) not in sys.modules]
    limit = _probe_limit()
    for name, source in sources:
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.dup2(devnull, 2)
                if isinstance(source, (str, os.PathLike)):
                    module = load_plugin_file(source)
                    pm.register(module, module.__name__)
                else:
                    pm.register(source.load(), source.name)  # type: ignore[attr-defined]
                build_registry(pm)
            except BaseException:  # noqa: S110 - reported by the in-process import, in one line
                pass
            os._exit(0)
        deadline = time.monotonic() + limit
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                raise PluginError(f"{name} did not finish importing and registering in {limit:g} s "
                                  f"(${PROBE_TIMEOUT_ENV} sets the limit)")
            time.sleep(0.005)
        if os.WIFSIGNALED(status):
            sig = signal.Signals(os.WTERMSIG(status)).name
            raise PluginError(f"{name} crashed the interpreter while importing or registering ({sig})")
        if os.WEXITSTATUS(status) != 0:
            raise PluginError(f"{name} ended the process with exit code {os.WEXITSTATUS(status)} "
                              "while importing or registering")


_FILE_PREFIX = "bench_plugin_"


def _module_name(file: Path) -> str:
    return f"{_FILE_PREFIX}{file.stem}"


def load_plugin_file(path: str | os.PathLike) -> ModuleType:
    file = readable_file(path, "plugin file", PluginError)
    name = _module_name(file)
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise PluginError(f"not a Python plugin file: {file}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except KeyboardInterrupt:
        del sys.modules[name]
        raise
    except BaseException as exc:  # SystemExit too: a plugin must not end bench silently
        del sys.modules[name]
        raise PluginError(f"plugin file {file} failed to import: {type(exc).__name__}: {_oneline(exc)}") from None
    return module


def plugin_label(pm: pluggy.PluginManager, plugin: object) -> str:
    """How messages and `bench list` name a plugin: its distribution and version, a plugin file's
    name, or the module name of a built-in."""
    for each, dist in pm.list_plugin_distributions():
        if each is plugin:
            return _dist_label(dist)
    name = pm.get_name(plugin) or repr(plugin)
    file = getattr(plugin, "__file__", None)
    if name.startswith(_FILE_PREFIX) and file:
        return Path(file).name
    return name


def build_registry(pm: pluggy.PluginManager) -> Registry:
    """Collect every plugin's declarations, each checked (`Registry.add`); a malformed
    declaration or a duplicate id is one `RegistrationError` line naming the plugin."""
    registry = Registry()
    labels = {id(plugin): plugin_label(pm, plugin) for _, plugin in pm.list_name_plugin()}
    for hook_name in HOOKS:
        caller = getattr(pm.hook, hook_name)
        for impl in reversed(caller.get_hookimpls()):  # registration order
            source = labels[id(impl.plugin)]
            try:
                specs = impl.function()
            except KeyboardInterrupt:
                raise
            except BaseException as exc:
                raise PluginError(f"plugin {source!r} failed in {hook_name}: {type(exc).__name__}: {_oneline(exc)}") from None
            registry.add_declarations(hook_name, specs, source)
    return registry


def load_registry(plugin_files: Iterable[str | os.PathLike] = ()) -> Registry:
    return build_registry(get_plugin_manager(plugin_files))


def plugin_distributions(pm: pluggy.PluginManager) -> list[dict[str, str]]:
    """The installed plugin packages and the plugin files loaded, with the plugin API each
    declares ("" when none): what the manifest records of the plugins a run used."""
    packages = [
        {"plugin": pm.get_name(plugin) or "", "dist": dist.metadata["name"], "version": dist.version,
         "api": declared_api(plugin)}
        for plugin, dist in pm.list_plugin_distributions()
    ]
    files = [
        {"plugin": name, "file": str(Path(getattr(plugin, "__file__", "") or name).resolve()),
         "api": declared_api(plugin)}
        for name, plugin in pm.list_name_plugin() if name.startswith(_FILE_PREFIX)
    ]
    return packages + files
