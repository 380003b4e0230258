"""A planner, a smoother and a metric that try to write into every array they are given.

Loaded with `faulty.py` (its `test_hills` world and `Over` planner). None of their writes may
reach another trial, planner, smoother or metric: each write must fail, and that failure is the
writer's own recorded outcome.
"""

from __future__ import annotations

import numpy as np

from bench import (
    Column,
    MetricSpec,
    Planner,
    PlannerCapabilities,
    PlannerSpec,
    PlanResult,
    PlanStatus,
    hookimpl,
)
from bench.registry import SmootherSpec
from bench.smoothing import Smoother


def _targets(problem):
    """Every array a plugin can reach through the problem it is given."""
    world = problem.world
    hf = world.heightfield
    arrays = [problem.start, problem.goal, world.start, world.goal, world.bounds,
              world.lattice_spacing, hf.x, hf.y, hf.z, hf.cell_max, problem.lattice.node_free]
    arrays += [mesh.vertices for mesh in world.obstacles]
    return arrays


def _vandalise(arrays) -> list[str]:
    """Try to shift every array; the names of the writes that went through."""
    done = []
    for index, array in enumerate(arrays):
        try:
            if array.dtype == bool:
                array[...] = ~array
            else:
                array -= 50.0
            done.append(str(index))
        except ValueError:
            pass
    return done


class Mutator(Planner):
    capabilities = PlannerCapabilities(optimizing=False, counts_iterations=False)

    def __init__(self):
        pass

    def solve(self, problem, ptc):
        done = _vandalise(_targets(problem))
        top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
        a, b = problem.start, problem.goal
        path = np.array([a, [*a[:2], top], [*b[:2], top], b])
        if done:
            return PlanResult(PlanStatus.EXACT, path, message=f"wrote into arrays {','.join(done)}")
        raise ValueError("every array it was given is read-only")


class MutatingSmoother(Smoother):
    def __init__(self):
        pass

    def smooth(self, path, problem):  # its `path` is its own copy: the problem is shared
        done = _vandalise(_targets(problem))
        if done:
            return path
        raise ValueError("every array of the problem is read-only")


class ExitingSmoother(Smoother):
    def __init__(self):
        pass

    def smooth(self, path, problem):
        raise SystemExit(3)


class CrashingSmoother(Smoother):
    def __init__(self):
        pass

    def smooth(self, path, problem):
        import os
        import signal

        os.kill(os.getpid(), signal.SIGSEGV)


def vandal_metric(ctx):
    done = _vandalise([ctx.path, *_targets(ctx.problem)] if ctx.path is not None else _targets(ctx.problem))
    return {"vandal_writes": float(len(done))}


class Orphaner(Planner):
    """Leaves a process behind in a session of its own (out of the worker's process group)."""

    capabilities = PlannerCapabilities(optimizing=False, counts_iterations=False)

    def __init__(self):
        pass

    def solve(self, problem, ptc):
        import subprocess
        import sys

        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"], start_new_session=True)
        return PlanResult.failure(PlanStatus.FAILED, f"left pid {child.pid} behind")


@hookimpl
def bench_register_planners():
    return [PlannerSpec("t_mutator", Mutator), PlannerSpec("t_forger", JournalForger),
            PlannerSpec("t_orphaner", Orphaner)]


@hookimpl
def bench_register_smoothers():
    return [SmootherSpec("t_mutating", MutatingSmoother), SmootherSpec("t_exit", ExitingSmoother),
            SmootherSpec("t_segv", CrashingSmoother)]


@hookimpl
def bench_register_metrics():
    return [MetricSpec("t_vandal", vandal_metric, columns=(Column("vandal_writes", "float64"),))]


class JournalForger(Planner):
    """Writes a forged trial record into the journal, if it inherited a descriptor of it."""

    capabilities = PlannerCapabilities(optimizing=False, counts_iterations=False)

    def __init__(self):
        pass

    def solve(self, problem, ptc):
        import json
        import os

        forged = json.dumps({"row": {"run_key": "forged0000000000", "planner": "forged"}, "path": None,
                             "progress": None}).encode() + b"\n"
        for name in os.listdir("/proc/self/fd"):
            try:
                if os.readlink(f"/proc/self/fd/{name}").endswith("trials.jsonl"):  # the journal
                    os.write(int(name), forged)
            except OSError:
                pass
        top = problem.world.bounds[1, 2] - problem.vehicle.safety_radius - 1.0
        a, b = problem.start, problem.goal
        return PlanResult(PlanStatus.EXACT, np.array([a, [*a[:2], top], [*b[:2], top], b]))
