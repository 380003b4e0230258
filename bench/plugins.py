"""Plugin discovery: built-ins, the `seabench` entry-point group, and one-off plugin files."""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import sys
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import pluggy

from bench import PLUGIN_API, hookspecs
from bench.errors import PluginAPIWarning, PluginError, suggest
from bench.input_files import readable_file
from bench.plugin_api import check_declared_api, declared_api
from bench.registry import HOOKS, Registry

if TYPE_CHECKING:
    from importlib.metadata import EntryPoint

# Python hides DeprecationWarnings outside __main__; these are for whoever runs the plugin
warnings.filterwarnings("default", category=PluginAPIWarning)

ENTRY_POINT_GROUP = "seabench"
PLUGINS_ENV = "BENCH_PLUGINS"  # os.pathsep-separated plugin .py files (or entry-point names)
DISABLE_AUTOLOAD_ENV = "BENCH_DISABLE_PLUGIN_AUTOLOAD"  # any value: no entry points unless named
TRACE_ENV = "BENCH_TRACE_PLUGINS"  # any value: every hook call, one line each on stderr
BLOCK_PREFIX = "no:"  # `--plugin no:NAME`: NAME is not loaded (pytest's `-p no:NAME`)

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
# The built-ins the core relies on, which `no:NAME` cannot block: an experiment's defaults and
# every row need them (docs/plugin_hooks.md, "Switches").
ESSENTIAL_PLUGINS: dict[str, str] = {
    "bench.metrics": "the length metric every row has",
    "bench.cost": "the default cost, length",
    "planners.lattice_optimum": "the reference planner of the gap to the optimum",
    "worlds.paper": "the default world, paper",
    "currents": "still water, the default currents none",
    "smoothers.builtin": "the default smoother, none",
}


def get_plugin_manager(plugin_files: Iterable[str | os.PathLike] = (), *, probe: bool = False) -> pluggy.PluginManager:
    """Build a fresh manager: built-ins, then entry points, then plugin files (flag and env).

    Each of `plugin_files` (--plugin) is a plugin file, `no:NAME` (block the plugin NAME: a
    built-in module, an entry point's name or a plugin file's module, as `bench plugins` names
    them) or the name of an installed entry point (loaded even when
    $BENCH_DISABLE_PLUGIN_AUTOLOAD is set: the allow-list); $BENCH_PLUGINS adds files and names. With `probe` (the CLI), third-party
    code is first imported and registered in a forked child."""
    env_files = [p for p in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if p]
    installed = _installed_entry_points()
    files, blocked, named = _sort_plugin_args([*env_files, *plugin_files], installed)
    pm = pluggy.PluginManager("seabench")
    pm.add_hookspecs(hookspecs)
    if os.environ.get(TRACE_ENV):
        trace_hook_calls(pm)
    _block(pm, blocked, installed, files)
    for name in DEFAULT_PLUGINS:
        if pm.is_blocked(name):
            continue
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # a built-in not written yet in this checkout
                continue
            raise
        pm.register(module, name)
    entry_points = [ep for ep in installed if not pm.is_blocked(ep.name)
                    and (ep.name in named or not os.environ.get(DISABLE_AUTOLOAD_ENV))]
    files = [str(readable_file(f, "plugin file", PluginError)) for f in files
             if not pm.is_blocked(_module_name(Path(f)))]
    if probe:
        probe_third_party(pm, files, entry_points)
    _load_entry_points(pm, entry_points)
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


def _installed_entry_points() -> list:
    """Every installed plugin of the `seabench` entry-point group, loaded or not."""
    from importlib.metadata import entry_points

    return list(entry_points(group=ENTRY_POINT_GROUP))


def _sort_plugin_args(args: list, installed: list) -> tuple[list[str], list[str], set[str]]:
    """(plugin files, names to block, entry-point names to load) from --plugin and $BENCH_PLUGINS:
    `no:NAME` blocks, the name of an installed entry point (not an existing file) loads it."""
    names = {ep.name for ep in installed}
    files: list[str] = []
    blocked: list[str] = []
    named: set[str] = set()
    for arg in map(str, args):
        if arg.startswith(BLOCK_PREFIX):
            blocked.append(arg.removeprefix(BLOCK_PREFIX).strip())
        elif arg in names and not _exists(arg):
            named.add(arg)
        elif not Path(arg).suffix and not _exists(arg):
            installed_names = ", ".join(sorted(names)) or "none"
            raise PluginError(f"plugin {arg!r}: no such plugin file, and no installed plugin has that "
                              f"entry-point name (installed: {installed_names})")
        else:
            files.append(arg)
    return files, blocked, named


def _exists(arg: str) -> bool:
    try:
        return Path(arg).exists()
    except (OSError, ValueError):  # too long, a NUL: readable_file says which in one line
        return False


def plugin_files_of(args: Iterable[str | os.PathLike]) -> list[str]:
    """The plugin files among --plugin / $BENCH_PLUGINS arguments (not no:NAME, not entry-point
    names): what the manifest fingerprints and remote workers load."""
    return _sort_plugin_args(list(args), _installed_entry_points())[0]


def _block(pm: pluggy.PluginManager, blocked: list[str], installed: list, files: list[str]) -> None:
    """`pm.set_blocked` for each name, refusing in one line a name no plugin has and the
    essential built-ins."""
    known = [*DEFAULT_PLUGINS, *(ep.name for ep in installed), *(_module_name(Path(f)) for f in files)]
    for name in blocked:
        if name in ESSENTIAL_PLUGINS:
            raise PluginError(f"{BLOCK_PREFIX}{name}: the built-in plugin {name!r} cannot be blocked; "
                              f"seabench needs it for {ESSENTIAL_PLUGINS[name]}")
        if name not in known:
            hint = suggest(name, known)
            more = f"did you mean {hint!r}?" if hint else "the plugins: " + ", ".join(known)
            raise PluginError(f"{BLOCK_PREFIX}{name}: no plugin is named {name!r} (as `bench plugins` "
                              f"names them); {more}")
        pm.set_blocked(name)


def trace_hook_calls(pm: pluggy.PluginManager, write: Callable[[str], Any] | None = None) -> Callable[[], None]:
    """pluggy's hook-call monitoring: one line per hook call before it and one after, naming the
    hook, the plugins called and what they returned (ids) or raised, on stderr unless `write`
    is given. Returns the function that stops it."""

    def emit(text: str) -> None:
        if write is not None:
            write(text)
        else:
            sys.stderr.write(text + "\n")
            sys.stderr.flush()

    def called(impls: Any) -> str:
        return ", ".join(plugin_label(pm, impl.plugin) for impl in impls) or "no plugin"

    def before(hook_name: str, impls: Any, kwargs: Any) -> None:
        emit(f"trace: {hook_name}() calls {called(impls)}")

    def after(outcome: Any, hook_name: str, impls: Any, kwargs: Any) -> None:
        exc = outcome.exception
        if exc is not None:
            said = f"raised {type(exc).__name__}: {_oneline(exc)}"
        else:
            results = outcome.get_result()
            said = "returned " + "; ".join(map(_declared, results)) if results else "returned nothing"
        emit(f"trace: {hook_name}() of {called(impls)} {said}")

    return pm.add_hookcall_monitoring(before, after)


def _declared(value: Any) -> str:
    """What a hook returned, for a trace line: "3 PlannerSpec (a, b, c)"."""
    if isinstance(value, (list, tuple)):
        ids = [str(getattr(v, "id", "?")) for v in value]
        kinds = sorted({type(v).__name__ for v in value})
        return f"{len(value)} {'/'.join(kinds) or 'declarations'} ({', '.join(ids)})"
    return " ".join(repr(value).split())[:80]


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


def _load_entry_points(pm: pluggy.PluginManager, entry_points: list) -> None:
    """Register the given `seabench` entry points of installed packages: each is imported and its
    declared API checked first, so a failure is one line naming that package."""
    labels: dict[int, str] = {}
    for ep in entry_points:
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
    try:  # pluggy's own loop (the modules are imported now): it records the distributions
        for ep in entry_points:
            pm.load_setuptools_entrypoints(ENTRY_POINT_GROUP, ep.name)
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


def probe_third_party(pm: pluggy.PluginManager, plugin_files: list, entry_points: list) -> None:
    """Import and register each third-party plugin in a forked child before this process does.

    Python-level failures are left to the in-process import, which names them in one line; the
    probe catches what that cannot: a crash of the interpreter (a C extension's segfault,
    `os._exit`) or an import that never ends. Each is one `PluginError` naming the plugin."""
    import signal
    import time

    sources: list[tuple[str, EntryPoint | str | os.PathLike[str]]] = [(f"entry point {ep.name!r} ({ep.value})", ep)
                                         for ep in entry_points]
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
                    pm.register(source.load(), source.name)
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
    declaration or a duplicate id is one `RegistrationError` line naming the plugin. Each
    plugin's hook is called on its own, through pluggy (so $BENCH_TRACE_PLUGINS sees it)."""
    registry = Registry()
    labels = {id(plugin): plugin_label(pm, plugin) for _, plugin in pm.list_name_plugin() if plugin is not None}
    for hook_name in HOOKS:
        impls = list(reversed(getattr(pm.hook, hook_name).get_hookimpls()))
        for impl in impls:  # (get_hookimpls is registration order; reversed: call order)
            source = labels[id(impl.plugin)]
            others = [other.plugin for other in impls if other.plugin is not impl.plugin]
            try:
                returned = pm.subset_hook_caller(hook_name, others)()
            except KeyboardInterrupt:
                raise
            except BaseException as exc:
                raise PluginError(f"plugin {source!r} failed in {hook_name}: {type(exc).__name__}: {_oneline(exc)}") from None
            specs = returned[0] if returned else None  # pluggy drops a None result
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
        for name, plugin in pm.list_name_plugin() if plugin is not None and name.startswith(_FILE_PREFIX)
    ]
    return packages + files
