"""`make_suite`: sample start/goal pairs on seeded worlds, keep the feasible ones, measure their
difficulty and pick a stratified, world-balanced selection (docs/suites.md).

Sampling rules:
- start and goal are free lattice nodes of the world (the safety sphere touches nothing and stays
  under the surface), so lattice and continuous planners start from the same point;
- the goal's lattice plane lies ahead of the start's along x, within the reach of the window
  (|dj| <= wy, |dk| <= wz per plane), because the paper's forward lattice moves one plane along x
  per step; the straight start-goal distance is at least `min_distance`;
- a pair is kept only when the exact lattice optimum exists (`LatticeOptimum`, in-process).
"""

from __future__ import annotations

import hashlib
import math
import re
import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np

from bench.cost import CostModel, PathLength
from bench.errors import UsageError, in_context
from bench.identity import with_file_contents
from bench.lattice import NODE_BYTES, lattice_shape
from bench.lattice_problem import resolve_window
from bench.problem import Problem
from bench.registry import Registry
from bench.resources import check_allocation, format_bytes
from bench.suites.measure import LINE_STEP_M, LX, measure
from bench.suites.model import (
    MAX_PROBLEMS,
    NO_CURRENTS,
    Difficulty,
    Strata,
    Suite,
    SuiteError,
    SuiteProblem,
)
from bench.suites.worldspec import WorldChoice, parse_worlds
from bench.trial import Component, canonical_json
from bench.vehicle import Vehicle
from bench.world import ClearProblemWarning, World, build_world

COSTS: dict[str, type] = {"length": PathLength}
NAME_RE = re.compile(r"^[a-z0-9][a-z0-9_-]*$")
VERSIONED_RE = re.compile(r"^(?P<name>.+)-v(?P<version>\d+)$")
ENDPOINT_KEYS = ("start", "goal")
MAX_SEED = 2**31 - 1
# Bounds (docs/suites.md): `--problems 1000000000` used to build terrains until memory ran out.
MAX_TRIES_PER_PROBLEM = 10_000  # pairs drawn per wanted problem: a stratum no world can fill stops
PROBLEM_BYTES = 8 * 1024  # per problem in memory while a suite is made, written or read (measured 7 KB)
HEIGHT_CELL_BYTES = 40  # per seabed grid cell of a terrain: heights, cell maxima, their pyramid


@dataclass
class Terrain:
    """One built world of a suite, with the lattice nodes a start or goal may use."""

    component: Component  # id and resolved parameters, without endpoints
    world: World
    nodes: np.ndarray  # (n, 3) lattice indices: free for the sphere and under the surface
    positions: np.ndarray  # (n, 3) the same nodes in metres
    window: tuple[int, int]


@dataclass
class Candidate:
    terrain: int  # index into the world's terrains
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    difficulty: Difficulty
    stratum: str


def split_name(name: str, version: int | None) -> tuple[str, int]:
    """`auv-small` + version, or `auv-small-v2` (the version in the name)."""
    match = VERSIONED_RE.match(name)
    if match:
        found = int(match["version"])
        if version is not None and version != found:
            raise SuiteError(f"suite name {name!r} says version {found} but version={version}")
        name, version = match["name"], found
    if not NAME_RE.match(name):
        raise SuiteError(
            f"suite name {name!r}: use lower-case letters, digits, '-' and '_' (e.g. auv-small)"
        )
    version = 1 if version is None else int(version)
    if version < 1:
        raise SuiteError(f"suite version must be >= 1, got {version}")
    return name, version


def _split(n: int, k: int, offset: int = 0) -> list[int]:
    """n items over k bins as evenly as possible; the remainder goes to bins offset, offset+1..."""
    base, extra = divmod(n, k)
    return [base + (1 if (i - offset) % k < extra else 0) for i in range(k)]


def _stable_key(value: object) -> int:
    return int.from_bytes(hashlib.sha256(canonical_json(value).encode()).digest()[:4], "big")


def _sampling_key(choice: WorldChoice) -> int:
    """The seed key of a world choice: a parameter naming a file counts by the file's content, so
    one grid file gives the same problems wherever it lives (a suite is made on one machine and
    re-made on another)."""
    return _stable_key([choice.id, with_file_contents(dict(choice.params))])


def _terrain_params(factory: object) -> dict:
    """Resolved parameters worth storing: endpoints removed, unset (None) values left out."""
    params = factory.get_params()  # type: ignore[attr-defined]
    return {k: v for k, v in params.items() if k not in ENDPOINT_KEYS and v is not None}


def build_terrain(registry: Registry, choice: WorldChoice, seed: int | None, vehicle: Vehicle) -> Terrain:
    """Build the world of `choice` (with `seed` if the world takes one and the user did not fix it)."""
    overrides = dict(choice.params)
    bad = sorted(set(overrides) & set(ENDPOINT_KEYS))
    if bad:
        raise SuiteError(f"world spec {choice.text!r}: a suite samples {bad[0]}; do not fix it")
    if seed is not None:
        overrides["seed"] = seed
    with warnings.catch_warnings():  # the suite samples its own problems, not the default one
        warnings.simplefilter("ignore", ClearProblemWarning)
        try:
            factory = registry.make_world_factory(choice.id, **overrides)
            world = build_world(factory, vehicle)
        except UsageError as exc:
            raise SuiteError(in_context(f"world {choice.text!r}", str(exc))) from None
        params = _terrain_params(factory)
        again = build_world(registry.make_world_factory(choice.id, **params), vehicle)
    if not np.array_equal(again.heightfield.z, world.heightfield.z):
        raise SuiteError(f"world {choice.text!r} does not rebuild from its stored parameters")
    radius = vehicle.safety_radius
    lattice = world.lattice(radius)
    idx = np.argwhere(lattice.node_free)
    under = lattice.positions(idx)[:, 2] + radius <= world.bounds[1, 2]
    probe = Problem(world, world.start, world.goal, vehicle)
    window = resolve_window(probe, None, None, LX)
    nodes = idx[under]
    return Terrain(Component(choice.id, params), world, nodes, lattice.positions(nodes), window)


def sample_pair(
    terrain: Terrain, rng: np.random.Generator, min_distance: float, attempts: int = 20
) -> tuple[np.ndarray, np.ndarray] | None:
    """A random start node and a random goal node ahead of it along x that the forward lattice
    can reach (window) and that lie at least `min_distance` apart; None if none was found."""
    nodes, pos = terrain.nodes, terrain.positions
    if len(nodes) < 2:
        return None
    wy, wz = terrain.window
    for _ in range(attempts):
        s = int(rng.integers(len(nodes)))
        d = nodes - nodes[s]
        ok = (d[:, 0] > 0) & (np.abs(d[:, 1]) <= wy * d[:, 0]) & (np.abs(d[:, 2]) <= wz * d[:, 0])
        ok &= np.linalg.norm(pos - pos[s], axis=1) >= min_distance
        cand = np.flatnonzero(ok)
        if cand.size:
            return pos[s], pos[cand[int(rng.integers(cand.size))]]
    return None


def _terrains(
    registry: Registry,
    choice: WorldChoice,
    count: int,
    suite_seed: int,
    vehicle: Vehicle,
    exclude: set[str],
    reserved: float = 0.0,
) -> list[Terrain]:
    """`count` terrains of one world spec, seeded from the suite seed and the spec itself (so a
    spec keeps its terrains when other specs are added); one terrain when the seed is fixed or the
    world takes none. The first one built tells whether all of them fit the memory budget, with
    `reserved` bytes already planned (the suite's other terrains and problems)."""
    cls = registry.world_spec(choice.id).load()
    seeded = "seed" in cls.param_names() and "seed" not in choice.params
    if not seeded:
        return [build_terrain(registry, choice, None, vehicle)]  # one terrain: within any budget
    rng = np.random.default_rng(
        np.random.SeedSequence(suite_seed, spawn_key=(_sampling_key(choice),))
    )
    out: list[Terrain] = []
    seen: set[int] = set()
    for _ in range(count * 20 + 20):  # a handful of redraws for excluded or repeated seeds
        if len(out) == count:
            break
        seed = int(rng.integers(0, MAX_SEED))
        if seed in seen:
            continue
        seen.add(seed)
        terrain = build_terrain(registry, choice, seed, vehicle)
        if len(seen) == 1:  # the first one tells what all of them will need
            check_allocation(reserved + count * terrain_bytes(terrain),
                             f"a suite's {count:,} terrains of world {choice.text!r} (about "
                             f"{format_bytes(terrain_bytes(terrain))} each)",
                             "make fewer problems, or more per terrain (--per-terrain)")
        probe = SuiteProblem("", terrain.component, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        if probe.terrain_key not in exclude:
            out.append(terrain)
    return out


def terrain_bytes(terrain: Terrain) -> float:
    """What a built terrain holds while a suite is made: its lattice and its seabed grid."""
    world = terrain.world
    nodes = float(np.prod(lattice_shape(world.bounds, world.lattice_spacing), dtype=float))
    return nodes * NODE_BYTES + world.heightfield.z.size * HEIGHT_CELL_BYTES


def _candidates(
    terrains: list[Terrain],
    quotas: dict[str, int],
    rng: np.random.Generator,
    *,
    vehicle: Vehicle,
    cost: CostModel,
    strata: Strata,
    min_distance: float,
    max_tries: int,
    line_step: float,
    exclude: set[str],
) -> tuple[list[Candidate], int]:
    """Draw pairs round-robin over the terrains until every stratum has its quota of feasible
    candidates (or `max_tries` pairs were drawn); return them in drawing order and the tries."""
    pool: list[Candidate] = []
    counts: Counter[str] = Counter()
    seen: set[tuple] = set()
    tries = 0
    while tries < max_tries and any(counts[s] < q for s, q in quotas.items()):
        for index, terrain in enumerate(terrains):
            tries += 1
            pair = sample_pair(terrain, rng, min_distance)
            if pair is None:
                continue
            start, goal = (tuple(round(float(v), 3) for v in p) for p in pair)
            key = (index, start, goal)
            if key in seen:
                continue
            seen.add(key)
            if exclude and _problem(terrain, start, goal, vehicle).hash in exclude:
                continue
            difficulty = measure(terrain.world, np.array(start), np.array(goal), vehicle, cost, line_step)
            if difficulty is None:
                continue
            stratum = strata.classify(difficulty)
            pool.append(Candidate(index, start, goal, difficulty, stratum))  # type: ignore[arg-type]
            counts[stratum] += 1
    return pool, tries


def _problem(terrain: Terrain, start: tuple, goal: tuple, vehicle: Vehicle) -> SuiteProblem:
    return SuiteProblem("", terrain.component, start, goal, vehicle)


def _round_robin(cands: list[Candidate], n: int) -> list[Candidate]:
    """Up to n candidates, alternating between terrains, each terrain's in drawing order."""
    queues: dict[int, list[Candidate]] = {}
    for c in cands:
        queues.setdefault(c.terrain, []).append(c)
    out: list[Candidate] = []
    while len(out) < n and any(queues.values()):
        for t in sorted(queues):
            if queues[t] and len(out) < n:
                out.append(queues[t].pop(0))
    return out


def select(pool: list[Candidate], quotas: dict[str, int], names: tuple[str, ...]) -> list[Candidate]:
    """Each stratum's quota (terrains alternating); a stratum short of candidates is made up from
    the others, the least represented first, so the world keeps its share of the suite."""
    chosen: list[Candidate] = []
    for s in names:
        chosen += _round_robin([c for c in pool if c.stratum == s], quotas[s])
    want = sum(quotas.values())
    while len(chosen) < want:
        taken = {id(c) for c in chosen}
        left = [c for c in pool if id(c) not in taken]
        if not left:
            break
        have = Counter(c.stratum for c in chosen)
        stratum = min({c.stratum for c in left}, key=lambda s: (have[s], names.index(s)))
        chosen += _round_robin([c for c in left if c.stratum == stratum], 1)
    return chosen


def make_suite(
    name: str,
    worlds: str | list[str],
    problems: int = 24,
    seed: int = 0,
    *,
    version: int | None = None,
    description: str = "",
    vehicle: Vehicle | None = None,
    cost: str = "length",
    min_distance: float = 8000.0,
    problems_per_terrain: int = 3,
    tries_per_problem: int = 20,
    strata: Strata | None = None,
    exclude: Suite | None = None,
    line_step: float = LINE_STEP_M,
    registry: Registry | None = None,
) -> Suite:
    """Sample a stratified suite of `problems` feasible problems on `worlds` (docs/suites.md).

    Problems are shared out evenly over the world specs, and within a world evenly over the
    strata; every world spec gets ceil(its share / `problems_per_terrain`) terrains (seeds drawn
    from `seed`). `exclude` (e.g. the training suite when making its test split) rules out its
    terrains and problems. The result depends only on the arguments: the same call gives the same
    suite, byte for byte once written.
    """
    name, version = split_name(name, version)
    vehicle = vehicle or Vehicle()
    strata = strata or Strata()
    if cost not in COSTS:
        raise SuiteError(f"unknown cost {cost!r}; known: {', '.join(sorted(COSTS))}")
    if not 1 <= problems <= MAX_PROBLEMS:
        raise SuiteError(f"a suite needs at least one problem and holds at most {MAX_PROBLEMS:,}, got {problems:,}")
    if seed < 0:
        raise SuiteError(f"seed must be >= 0, got {seed}")
    if not (min_distance >= 0 and math.isfinite(min_distance)):
        raise SuiteError(f"min_distance must be >= 0 metres, got {min_distance}")
    if not (1 <= problems_per_terrain <= MAX_PROBLEMS and 1 <= tries_per_problem <= MAX_TRIES_PER_PROBLEM):
        raise SuiteError(f"problems_per_terrain must be 1 to {MAX_PROBLEMS:,} and tries_per_problem 1 to "
                         f"{MAX_TRIES_PER_PROBLEM:,}, got {problems_per_terrain:,} and {tries_per_problem:,}")
    choices = parse_worlds(worlds)
    if registry is None:
        from bench.plugins import load_registry

        registry = load_registry()
    cost_model = COSTS[cost]()
    excluded_terrains = exclude.terrain_keys() if exclude else set()
    excluded_problems = {p.hash for p in exclude.problems} if exclude else set()
    shares = _split(problems, len(choices))
    selected: list[tuple[int, Terrain, Candidate]] = []
    notes: list[str] = []
    tried: list[int] = []
    reserved = float(problems * PROBLEM_BYTES)  # the problems, then every world's terrains
    for w, (choice, share) in enumerate(zip(choices, shares, strict=True)):
        if share == 0:
            tried.append(0)
            continue
        count = math.ceil(share / problems_per_terrain)
        terrains = _terrains(registry, choice, count, seed, vehicle, excluded_terrains, reserved)
        if not terrains:
            raise SuiteError(f"world {choice.text!r}: every terrain is excluded")
        reserved += count * terrain_bytes(terrains[0])
        # strata quotas rotate with the problems shared out so far: balanced over the suite
        quotas = dict(zip(strata.names, _split(share, len(strata.names), offset=sum(shares[:w])),
                          strict=True))
        rng = np.random.default_rng(
            np.random.SeedSequence(seed, spawn_key=(_sampling_key(choice), 1))
        )
        pool, tries = _candidates(
            terrains, quotas, rng, vehicle=vehicle, cost=cost_model, strata=strata,
            min_distance=min_distance, max_tries=tries_per_problem * share, line_step=line_step,
            exclude=excluded_problems,
        )
        tried.append(tries)
        chosen = select(pool, quotas, strata.names)
        if len(chosen) < share:
            raise SuiteError(
                f"world {choice.text!r}: only {len(chosen)} feasible start/goal pairs in {tries} "
                f"tries, {share} wanted; lower min_distance ({min_distance:g} m) or raise "
                "tries_per_problem"
            )
        got = Counter(c.stratum for c in chosen)
        short = [f"{s} {got[s]}/{q}" for s, q in quotas.items() if got[s] < q]
        if short:
            notes.append(f"{choice.text}: short of {', '.join(short)} after {tries} tries; "
                         "made up from the other strata")
        order = {s: i for i, s in enumerate(strata.names)}
        chosen.sort(key=lambda c: (order[c.stratum], c.terrain))
        selected += [(w, terrains[c.terrain], c) for c in chosen]
    present = Counter(c.stratum for _, _, c in selected)
    missing = [s for s in strata.names if present[s] == 0]
    if missing and problems >= len(strata.names):
        raise SuiteError(
            f"no {missing[0]!r} problem among the feasible pairs on {', '.join(c.text for c in choices)}; "
            "add a world with that kind of terrain or raise tries_per_problem"
        )
    digits = max(3, len(str(len(selected))))
    out = tuple(
        SuiteProblem(
            id=f"{terrain.component.id}-{n:0{digits}d}",
            world=terrain.component,
            start=c.start,
            goal=c.goal,
            vehicle=vehicle,
            cost=Component(cost),
            currents=NO_CURRENTS,
            stratum=c.stratum,
            difficulty=c.difficulty,
        )
        for n, (_, terrain, c) in enumerate(selected, start=1)
    )
    generator = {
        "worlds": [c.text for c in choices],
        "problems": problems,
        "seed": seed,
        "cost": cost,
        "min_distance_m": float(min_distance),
        "problems_per_terrain": problems_per_terrain,
        "tries_per_problem": tries_per_problem,
        "line_step_m": float(line_step),
        "lattice_lx": LX,
        "tries": tried,
        "excluded": exclude.full_name if exclude else "",
        "notes": notes,
    }
    return Suite(name, version, out, seed, description, strata, generator)


def remake_suite(suite: Suite, registry: Registry | None = None) -> Suite:
    """Make `suite` again from its generator record (the arguments it was made with)."""
    from bench.suites.files import resolve_suite

    g = suite.generator
    try:
        excluded = resolve_suite(g["excluded"]) if g.get("excluded") else None
        return make_suite(
            suite.name, list(g["worlds"]), int(g["problems"]), int(g["seed"]),
            version=suite.version, description=suite.description,
            vehicle=suite.problems[0].vehicle, cost=str(g["cost"]),
            min_distance=float(g["min_distance_m"]),
            problems_per_terrain=int(g["problems_per_terrain"]),
            tries_per_problem=int(g["tries_per_problem"]), strata=suite.strata,
            exclude=excluded, line_step=float(g["line_step_m"]), registry=registry,
        )
    except KeyError as exc:
        raise SuiteError(f"suite {suite.full_name}: its [generator] table lacks {exc}") from None
