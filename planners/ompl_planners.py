"""OMPL's geometric planners (RRT*, Informed RRT*, BIT*, PRM*, FMT*, ...) as seabench planners.

One adapter, `OMPLPlanner`, turns a `Problem` into an OMPL problem (in `planners._ompl_backend`):
a 3D real vector space over the world's bounds, a state validity checker and a motion validator
backed by the world's exact collision checker (the sphere at a state, the capsule swept along a
motion), start and goal with the problem's goal tolerance, and path length (or `problem.cost`) as
the optimisation objective. Each registered planner is a subclass whose constructor keywords are
the OMPL planner's settings, each declared once in the class's `ompl_params` table
(`OMPLParam`: default, constraint, doc, OMPL setter, tuning range), from which its `__init__`
signature, `param_constraints`, `tuning_space`, `configure` and the docstring's parameter list
follow. This module does not import OMPL, so listing planners and building experiments stays
fast; the backend is imported by `preload()` in the campaign's parent process (so every forked
trial inherits it) or on first use.
"""

from __future__ import annotations

import gc
import inspect
from dataclasses import dataclass
from typing import Any, ClassVar

from bench.cost import PathLength
from bench.errors import ParameterError
from bench.flyability import impossible_under_limits
from bench.hookspecs import hookimpl
from bench.params import Choice, Constraint, Distribution, Interval, Real
from bench.planner import Planner, PlannerCapabilities
from bench.problem import Problem
from bench.registry import PlannerSpec
from bench.result import PlanResult
from bench.status import PlanStatus
from bench.termination import TerminationCondition

_SEED_MODULUS = 2**31 - 1
# "real": RealVectorStateSpace(3), straight motions; the others are OMPL 2.0.1's 3D Dubins-airplane
# spaces built from the vehicle's turning radius and pitch limits (docs/ompl.md)
STATE_SPACES = ("real", "owen", "vana", "vanaowen")
_BOOL = Choice((True, False))
_RANGE = Interval(0.0, 1e7)  # metres; 0 (like None) lets OMPL choose 20% of the longest extent
_FRACTION = Interval(0.0, 1.0)


@dataclass(frozen=True)
class OMPLParam:
    """One setting of an OMPL wrapper, declared once.

    `setter` names the OMPL planner's method that applies it (`configure` calls it with the
    value as a bool, int or float, as the constraint says; a value of None is not set, so OMPL
    keeps its own default); "" marks a setting seabench applies itself (simplify, the state
    space). `tune` is its range in `bench tune`'s space (None: not tuned)."""

    default: Any
    constraint: Constraint
    doc: str
    setter: str = ""
    tune: Distribution | None = None

    def for_ompl(self, value: Any) -> bool | int | float:
        if isinstance(self.constraint, Choice):
            return bool(value)
        if isinstance(self.constraint, Interval) and self.constraint.integer:
            return int(value)
        return float(value)

    @property
    def annotation(self) -> str:
        if isinstance(self.constraint, Choice):
            return " | ".join(sorted({type(o).__name__ for o in self.constraint.options}))
        kind = "int" if isinstance(self.constraint, Interval) and self.constraint.integer else "float"
        return f"{kind} | None" if self.default is None else kind


# seabench's own settings, common to every wrapper (last in each signature, as before the tables)
_SIMPLIFY = {"simplify": OMPLParam(False, _BOOL, "run OMPL's PathSimplifier on the solution "
                                   "(shortcutting, vertex reduction, B-spline smoothing) after "
                                   "planning; its time is reported as `stats[\"simplify_time_s\"]`.")}
_STOP = {"stop_at_first_solution": OMPLParam(False, _BOOL, "(optimizing planners) stop at the first "
                                             "solution instead of using the whole budget, by setting "
                                             "the objective's cost threshold to infinity.")}
_SPACE = {"state_space": OMPLParam("real", Choice(STATE_SPACES), "\"real\" (R^3, straight motions, the "
                                   "default) or a 3D Dubins-airplane space built from the vehicle's "
                                   "`min_turn_radius` and climb / dive limits: \"owen\" (Owen, Beard and "
                                   "McLain 2014), \"vana\" (Vana et al. 2020), \"vanaowen\" (Moll's hybrid). "
                                   "Motions are the space's curves, checked densely; the returned path "
                                   "is the dense flown path. Only RRT, RRT-Connect and RRT* work in these "
                                   "spaces in OMPL 2.0.1 (docs/ompl.md).")}
_ANYTIME_COMMON = {**_SIMPLIFY, **_STOP, **_SPACE}
_FIRST_SOLUTION_COMMON = {**_SIMPLIFY, **_SPACE}  # planners that end at their first solution anyway


def _range(tune: Distribution | None = None) -> OMPLParam:
    return OMPLParam(None, _RANGE, "longest tree edge in metres; None lets OMPL use 20% of the "
                     "world's longest extent.", "setRange", tune)


def _goal_bias(tune: Distribution | None = None) -> OMPLParam:
    return OMPLParam(0.05, _FRACTION, "probability of sampling the goal.", "setGoalBias", tune)


def _flag(default: bool, doc: str, setter: str) -> OMPLParam:
    return OMPLParam(default, _BOOL, doc, setter)


def _derive_from_table(cls: type[OMPLPlanner]) -> None:
    """`__init__` (with the table's signature: it only stores its keywords), `param_constraints`,
    `tuning_space` and the docstring's parameter list, from `cls.ompl_params`."""
    table = cls.ompl_params
    positional = inspect.Parameter.POSITIONAL_OR_KEYWORD
    signature = inspect.Signature([
        inspect.Parameter("self", positional),
        *(inspect.Parameter(name, positional, default=p.default, annotation=p.annotation)
          for name, p in table.items()),
    ])

    def __init__(self: OMPLPlanner, *args: Any, **kwargs: Any) -> None:
        bound = signature.bind(self, *args, **kwargs)
        bound.apply_defaults()
        for name, value in list(bound.arguments.items())[1:]:
            setattr(self, name, value)

    __init__.__signature__ = signature  # type: ignore[attr-defined]
    __init__.__qualname__ = f"{cls.__qualname__}.__init__"
    __init__.__doc__ = f"Store the parameters of {cls.__name__} (generated from `ompl_params`)."
    cls.__init__ = __init__  # type: ignore[method-assign]
    cls.param_constraints = {name: p.constraint for name, p in table.items()}
    cls.tuning_space = {name: p.tune for name, p in table.items() if p.tune is not None}
    listed = "\n".join(f"{name} : {p.doc} Default {p.default!r}." for name, p in table.items())
    cls.__doc__ = f"{inspect.cleandoc(cls.__doc__ or '')}\n\nParameters\n----------\n{listed}\n"


AUV_RADIUS_MARGIN = 1.01  # the AUV spaces' turning radius: the vehicle's x this
AUV_PITCH_MARGIN_DEG = 0.1  # and their pitch limit: the vehicle's less this


def auv_motion_geometry(vehicle: Any) -> tuple[float, float, float]:
    """(turning radius, chord length, chord sagitta) of the AUV spaces' motion check.

    Motions are sampled every min(safety radius, radius) / 2 metres; a chord of length c on a
    turn of radius r is at most c^2 / (8 r) from the curve, so the chords are checked for a
    sphere grown by that much (`_ompl_backend._AUVSpace`)."""
    radius = float(vehicle.min_turn_radius) * AUV_RADIUS_MARGIN
    step = min(float(vehicle.safety_radius), radius) / 2.0
    return radius, step, step * step / (8.0 * radius)


def ompl_seed(seed: int) -> int:
    """OMPL's seed for a trial seed: in 1 .. 2**31 - 1, because OMPL ignores a seed of 0."""
    return int(seed) % _SEED_MODULUS + 1



class OMPLPlanner(Planner):
    """Adapter over one OMPL geometric planner; subclasses name it and apply their settings.

    One iteration of the termination contract is one evaluation of OMPL's termination condition,
    which OMPL's planners do once per loop of `solve` (for PRM*, once per state or motion check).

    Subclasses declare their settings in `ompl_params` (`OMPLParam`), once: the table gives their
    `__init__`, `param_constraints`, `tuning_space`, `configure` and the parameter list below.
    """

    ompl_class: ClassVar[str] = ""  # the class name in ompl.geometric
    iteration_unit = "one evaluation of OMPL's termination condition (once per planner loop)"
    capabilities: ClassVar[PlannerCapabilities] = PlannerCapabilities(
        optimizing=True, anytime=True, deterministic_given_seed=False, needs_fresh_process=True
    )
    # PRM checks for a solution on a second C++ thread that evaluates the termination condition
    # while the main thread holds the GIL: a Python condition there deadlocks. Such planners get a
    # C++ condition that the validity callbacks (main thread) terminate instead.
    poll_in_callbacks: ClassVar[bool] = False
    # whether the planner works in the Dubins-airplane spaces (informed samplers raise for them,
    # PRM* hangs, FMT* found no path: docs/ompl.md)
    auv_spaces: ClassVar[bool] = False
    stop_at_first_solution: bool = False  # class default for planners without this parameter
    state_space: str = "real"
    ompl_params: ClassVar[dict[str, OMPLParam]] = _ANYTIME_COMMON

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "ompl_params" in cls.__dict__:  # a subclass without a table of its own inherits all
            _derive_from_table(cls)

    def validate_params(self) -> None:
        super().validate_params()
        if self.state_space != "real" and not self.auv_spaces:
            raise ParameterError(
                f"{type(self).__name__} cannot plan in state_space={self.state_space!r} with OMPL "
                "2.0.1; use rrt, rrtconnect or rrtstar, or state_space='real'"
            )

    def configure(self, planner: Any) -> None:
        """Apply this object's parameters through OMPL's explicit setters (`params()` fails), in
        the table's order; setters only: BIT*'s getters segfault before `setup`."""
        for name, param in self.ompl_params.items():
            value = getattr(self, name)
            if param.setter and value is not None:
                getattr(planner, param.setter)(param.for_ompl(value))

    @classmethod
    def preload(cls) -> None:
        """Import OMPL in the campaign's parent, so forked trials do not pay for it each time."""
        from planners import _ompl_backend  # noqa: F401

    def prepare(self, problem: Problem) -> None:
        """Build the collision checker, whose compiled tests then load outside the budget, and in
        an AUV space the FCL model of the motion check's grown sphere (no OMPL object is created,
        so the parent may call this before forking OMPL trials)."""
        problem.checker  # noqa: B018
        if self.state_space != "real" and problem.vehicle.min_turn_radius > 0:
            sagitta = auv_motion_geometry(problem.vehicle)[2]
            problem.world.checker(problem.vehicle.safety_radius + sagitta)

    # -- the contract --------------------------------------------------------------------------
    def solve(self, problem: Problem, ptc: TerminationCondition) -> PlanResult:
        self.validate_params()
        from planners import _ompl_backend as backend

        seed = ompl_seed(problem.seed)
        seeded = backend.seed_ompl(seed)  # first, before any OMPL planner or sampler exists
        checker = problem.checker
        if not checker.point_free(problem.start):
            return PlanResult.failure(
                PlanStatus.INVALID_START, "start collides or is out of bounds"
            )
        if not checker.point_free(problem.goal):
            return PlanResult.failure(PlanStatus.INVALID_GOAL, "goal collides or is out of bounds")
        if problem.goal_tolerance <= 0:
            raise ParameterError("goal_tolerance must be > 0 metres for OMPL planners")
        if self.poll_in_callbacks and not isinstance(problem.cost, PathLength):
            raise ParameterError(
                f"{type(self).__name__} supports only the path-length cost; use another planner"
            )
        if self.state_space != "real":
            if problem.vehicle.min_turn_radius <= 0:
                raise ParameterError(
                    f"state_space={self.state_space!r} needs a vehicle min_turn_radius > 0"
                )
            why = impossible_under_limits(problem.vehicle, problem.world, problem.start, problem.goal)
            if why:
                return PlanResult.failure(PlanStatus.INFEASIBLE_LIMITS, why, state_space=self.state_space)
        try:
            result = backend.solve_geometric(self, problem, ptc)
        finally:
            gc.collect()  # OMPL objects of `_solve` die here, not at interpreter exit
        result.stats.update(ompl_seed=seed, seed_applied=seeded)
        if not seeded:
            result.message = (result.message + "; " if result.message else "") + (
                "OMPL's RNG was already seeded in this process: not reproducible from the seed"
            )
        return result




_derive_from_table(OMPLPlanner)
_NOT_OPTIMIZING = PlannerCapabilities(
    optimizing=False, anytime=False, deterministic_given_seed=False, needs_fresh_process=True
)


class RRT(OMPLPlanner):
    """RRT: the first solution of a rapidly-exploring random tree (not optimizing).

    Reference: S. M. LaValle, "Rapidly-exploring random trees", TR 98-11, Iowa State, 1998.
    """

    ompl_class = "RRT"
    capabilities = _NOT_OPTIMIZING
    auv_spaces = True
    ompl_params = {"range": _range(), "goal_bias": _goal_bias(), **_FIRST_SOLUTION_COMMON}


class RRTConnect(OMPLPlanner):
    """RRT-Connect: two trees grown towards each other; fast first solutions, not optimizing.

    Reference: J. J. Kuffner and S. M. LaValle, "RRT-Connect", ICRA 2000.
    """

    ompl_class = "RRTConnect"
    capabilities = _NOT_OPTIMIZING
    auv_spaces = True
    ompl_params = {"range": _range(), **_FIRST_SOLUTION_COMMON}


_RRTSTAR_OWN = {  # `bench tune`'s space (docs/tuning.md) is range, goal_bias and rewire_factor;
    # None for range (OMPL's 20 % of the extent) is not in it
    "range": _range(Real(100.0, 10_000.0, log=True)),
    "goal_bias": _goal_bias(Real(0.0, 0.3)),
    "rewire_factor": OMPLParam(1.1, Interval(1.0, 100.0), "scales the rewiring radius (or k) above "
                               "the optimality bound; >= 1.", "setRewireFactor", Real(1.0, 3.0)),
    "use_k_nearest": _flag(True, "rewire the k nearest neighbours instead of a radius.", "setKNearest"),
    "delay_collision_checking": _flag(True, "check a candidate parent's edge only when it would be "
                                      "chosen.", "setDelayCC"),
}


class RRTstar(OMPLPlanner):
    """RRT*: an RRT that rewires its tree, asymptotically optimal; anytime.

    Reference: S. Karaman and E. Frazzoli, "Sampling-based algorithms for optimal motion
    planning", IJRR 30(7), 2011.
    """

    ompl_class = "RRTstar"
    auv_spaces = True
    ompl_params = {**_RRTSTAR_OWN, **_ANYTIME_COMMON}


class InformedRRTstar(RRTstar):
    """Informed RRT*: RRT* that samples only the ellipsoid that can still improve the solution.

    Parameters as `RRTstar`. With a cost other than path length the ellipsoid is unknown and
    OMPL falls back to rejection sampling.

    Reference: J. D. Gammell, S. S. Srinivasa and T. D. Barfoot, "Informed RRT*", IROS 2014.
    """

    ompl_class = "InformedRRTstar"
    auv_spaces = False  # its informed sampler supports only R^n, SE(2), SE(3), Dubins, Reeds-Shepp


class SORRTstar(RRTstar):
    """Sorted Informed RRT*: informed RRT* that sorts each batch of samples by heuristic cost.

    Known hazard: OMPL 2.0.1's SORRTstar sometimes never returns from `solve` even with a time
    limit; the harness's hard wall-clock kill records that trial as a timeout.

    Reference: J. D. Gammell, S. S. Srinivasa and T. D. Barfoot, "Informed RRT*", IROS 2014
    (ordered sampling variant in OMPL).
    """

    ompl_class = "SORRTstar"
    auv_spaces = False  # informed sampler, as InformedRRTstar
    ompl_params = {
        **_RRTSTAR_OWN,
        "batch_size": OMPLParam(100, Interval(1, 1_000_000, integer=True), "samples per sorted batch.",
                                "setBatchSize"),
        **_ANYTIME_COMMON,
    }


class AORRTC(OMPLPlanner):
    """AORRTC: asymptotically optimal RRT-Connect (bidirectional, informed); anytime.

    Not registered: OMPL 2.0.1's AORRTC segfaults in `AOXRRTConnect::growTree` on our worlds
    (every seed tried on a 2 km ridge world, with ranges from 100 m up; ompl/ompl#1282, #1471).
    Register it from a plugin once OMPL is fixed: `PlannerSpec("aorrtc", AORRTC)`.

    Reference: T. S. Wilson, W. Thomason, Z. Kingston and J. D. Gammell, "AORRTC: Almost-surely
    asymptotically optimal planning with RRT-Connect", 2025.
    """

    ompl_class = "AORRTC"
    ompl_params = {"range": _range(), **_ANYTIME_COMMON}


class BITstar(OMPLPlanner):
    """BIT*: batch informed trees, a heuristic graph search over batches of samples; anytime.

    Reference: J. D. Gammell, T. D. Barfoot and S. S. Srinivasa, "Batch Informed Trees (BIT*)",
    IJRR 39(5), 2020.
    """

    ompl_class = "BITstar"
    ompl_params = {
        "samples_per_batch": OMPLParam(100, Interval(1, 1_000_000, integer=True),
                                       "informed samples added per batch.", "setSamplesPerBatch"),
        "rewire_factor": OMPLParam(1.1, Interval(1.0, 100.0), "scales the connection radius (or k); "
                                   ">= 1.", "setRewireFactor"),
        "use_k_nearest": _flag(True, "connect to the k nearest samples instead of a radius.",
                               "setUseKNearest"),
        "strict_queue_ordering": _flag(True, "re-sort the edge queue on every rewiring (slower, exact "
                                       "ordering).", "setStrictQueueOrdering"),
        "pruning": _flag(True, "prune samples and vertices that cannot improve the solution.",
                         "setPruning"),
        "prune_threshold_fraction": OMPLParam(0.05, _FRACTION, "relative cost improvement that "
                                              "triggers a prune.", "setPruneThresholdFraction"),
        "delay_rewiring": _flag(False, "delay rewiring until a first solution exists.",
                                "setDelayRewiringUntilInitialSolution"),
        **_ANYTIME_COMMON,
    }


class PRMstar(OMPLPlanner):
    """PRM*: a probabilistic roadmap with the asymptotically optimal connection rule; anytime.

    No tuning parameters (k follows from the roadmap size). The best cost is not observable
    while it runs, so its progress has one row, the final cost. Its solution check runs on a
    second thread, so it is not reproducible even under an iteration budget, and an "iteration"
    is one state or motion check (the termination condition is polled from those callbacks).

    Reference: S. Karaman and E. Frazzoli, IJRR 30(7), 2011.
    """

    ompl_class = "PRMstar"
    poll_in_callbacks = True


class FMT(OMPLPlanner):
    """FMT*: fast marching tree over a fixed batch of samples; asymptotically optimal in n.

    Reference: L. Janson, E. Schmerling, A. Clark and M. Pavone, "Fast marching tree", IJRR
    34(7), 2015.
    """

    ompl_class = "FMT"
    capabilities = PlannerCapabilities(
        optimizing=True, anytime=False, deterministic_given_seed=False, needs_fresh_process=True
    )
    ompl_params = {
        "num_samples": OMPLParam(1000, Interval(2, 1_000_000, integer=True), "samples drawn up front.",
                                 "setNumSamples"),
        "radius_multiplier": OMPLParam(1.1, Interval(0.1, 100.0), "scales the connection radius (or k) "
                                       "above the optimality bound.", "setRadiusMultiplier"),
        "nearest_k": _flag(True, "connect to the k nearest samples instead of a radius.", "setNearestK"),
        "cache_collision_checks": _flag(True, "remember failed edges.", "setCacheCC"),
        "heuristics": _flag(False, "order the wavefront by cost-to-come plus cost-to-go.", "setHeuristics"),
        "extended": _flag(True, "add samples and continue when the first batch finds no solution.",
                          "setExtendedFMT"),
        **_FIRST_SOLUTION_COMMON,
    }


PLANNERS: dict[str, tuple[type[OMPLPlanner], str]] = {
    "rrt": (RRT, "OMPL RRT: first solution of a random tree (not optimizing)"),
    "rrtconnect": (RRTConnect, "OMPL RRT-Connect: bidirectional RRT, first solution"),
    "rrtstar": (RRTstar, "OMPL RRT*: asymptotically optimal, anytime"),
    "informed_rrtstar": (InformedRRTstar, "OMPL Informed RRT*: RRT* with ellipsoidal sampling"),
    "sorrtstar": (SORRTstar, "OMPL Sorted Informed RRT* (may hang: harness kills it)"),
    "bitstar": (BITstar, "OMPL BIT*: batch informed trees, anytime"),
    "prmstar": (PRMstar, "OMPL PRM*: optimal probabilistic roadmap, anytime"),
    "fmt": (FMT, "OMPL FMT*: fast marching tree over a fixed sample batch"),
}


@hookimpl
def bench_register_planners() -> list[PlannerSpec]:
    return [
        PlannerSpec(id=pid, entry_point=f"{__name__}:{cls.__name__}", description=desc)
        for pid, (cls, desc) in PLANNERS.items()
    ]
