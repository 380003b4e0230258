"""Choose the values the paper leaves open, for both ant colonies, by one procedure.

Procedure (the same for `aco` and `aco_pso`): a full grid over each variant's open parameters,
every configuration run on the same tuning worlds (`seamounts` seeds 1-3 with 15 and with 30
seamounts, and `canyon` seeds 1-3 with walls high enough to force detours; never `paper`) with
the same trial seeds and Table 1's budget (10 ants, 100 iterations); the score is the mean gap
to `lattice_optimum` (length / optimum - 1) over all runs, and the lowest score wins (ties: lower
maximum gap, then the first configuration in grid order). A winner on an edge of its grid led to
extending the grid there. The result is frozen as the planners' defaults and recorded in
docs/paper-notes.md, together with the evaluation on `paper` (`--evaluate-paper`, which only
reports and never chooses).

    python benchmarks/tune_aco.py [--trials 5] [--worlds 1,2,3] [--top 5] [--jobs 2] [--csv DIR]
    python benchmarks/tune_aco.py --evaluate-paper  # report only: frozen defaults on `paper`
"""

from __future__ import annotations

import argparse
import itertools
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
import pandas as pd

from bench.plugins import load_registry
from bench.problem import Problem
from bench.world import World

GRIDS: dict[str, dict[str, list[Any]]] = {
    "aco_pso": {
        "q0": [0.0, 0.3, 0.6, 0.9, 0.95, 0.99],
        "initial_pheromone": [0.01, 0.1, 1.0, 10.0],
        "delta_tau": [None, 0.0],
        "global_update": ["iteration", "best"],
        "turn_penalty": [0.0, 100.0],
        "heuristic": ["pso", "pso_goal"],
        "eta_draw": ["step", "candidate"],
        "global_attractor": ["iteration", "best"],
    },
    "aco": {
        "alpha": [1.0, 2.0],
        "beta": [1.0, 2.0, 5.0, 10.0, 20.0, 50.0],
        "rho": [0.02, 0.1, 0.5],
        "initial_pheromone": [0.01, 0.1, 1.0, 10.0, 100.0],
        "pheromone_on": ["edge", "node"],
    },
}


CANYON = {"wall_height": 1150.0, "meander": 5000.0, "width": 3000.0}  # walls force 3-9 % detours


def tuning_worlds(seeds: list[int], counts: tuple[int, ...] = (15, 30)) -> list[World]:
    """Seamount fields (near-straight optima) and walled canyons (forced detours)."""
    registry = load_registry()
    seamounts = [
        registry.make_world_factory("seamounts", seed=s, count=c).build()
        for c in counts
        for s in seeds
    ]
    canyons = [registry.make_world_factory("canyon", seed=s, **CANYON).build() for s in seeds]
    return seamounts + canyons


def optimum(world: World) -> float:
    registry = load_registry()
    problem = Problem(world, world.start, world.goal)
    result = registry.make_planner("lattice_optimum").plan(problem)
    if not result.status:
        raise RuntimeError(f"{world.name}: no lattice path ({result.message}); pick other seeds")
    return float(result.cost)


_WORKER: dict[str, Any] = {}  # per process: the tuning worlds, their optima and the trial count


def _init_worker(seeds: list[int], trials: int) -> None:
    worlds = tuning_worlds(seeds)
    _WORKER.update(worlds=worlds, optima=[optimum(w) for w in worlds], trials=trials)


def _score(planner_id: str, params: dict[str, Any]) -> dict[str, Any]:
    """Gaps of one configuration over every tuning world and trial seed."""
    planner = load_registry().make_planner(planner_id, **params)
    gaps = []
    for world, best in zip(_WORKER["worlds"], _WORKER["optima"], strict=True):
        for seed in range(_WORKER["trials"]):
            problem = Problem(world, world.start, world.goal, rng=np.random.default_rng(seed))
            result = planner.plan(problem)
            gaps.append(result.cost / best - 1.0 if result.status else np.inf)
    return {**params, "mean_gap": float(np.mean(gaps)), "max_gap": float(np.max(gaps))}


def sweep(planner_id: str, seeds: list[int], trials: int, jobs: int = 1) -> pd.DataFrame:
    """Score the full grid; rows sorted by the procedure's ranking (a run is a pure function of
    its configuration and seed, so `jobs` changes only the wall-clock time)."""
    grid = GRIDS[planner_id]
    configs = [dict(zip(grid, v, strict=True)) for v in itertools.product(*grid.values())]
    if jobs <= 1:
        _init_worker(seeds, trials)
        rows = [_score(planner_id, c) for c in configs]
    else:
        with ProcessPoolExecutor(jobs, initializer=_init_worker, initargs=(seeds, trials)) as pool:
            rows = list(pool.map(_score, [planner_id] * len(configs), configs, chunksize=8))
    table = pd.DataFrame(rows)
    table["grid_order"] = np.arange(len(table))
    return table.sort_values(["mean_gap", "max_gap", "grid_order"]).reset_index(drop=True)


EVALUATION: dict[str, tuple[str, dict[str, Any]]] = {
    "aco_pso": ("aco_pso", {}),
    "aco": ("aco", {}),
    "aco_pso previous defaults (pso, tau0 0.1)": (
        "aco_pso",
        {"heuristic": "pso", "initial_pheromone": 0.1},
    ),
    "aco_pso literal Eq. (9)": ("aco_pso", {"heuristic": "literal"}),
    "aco_pso pso_via": ("aco_pso", {"heuristic": "pso_via"}),
    "aco_pso eta_draw=candidate": ("aco_pso", {"eta_draw": "candidate"}),
    "aco_pso global_attractor=best": ("aco_pso", {"global_attractor": "best"}),
    "aco classic AS (alpha 1, beta 2, rho 0.5, tau0 0.1)": (
        "aco",
        {"beta": 2.0, "rho": 0.5, "initial_pheromone": 0.1},
    ),
}


def evaluate_paper(trials: int = 30) -> pd.DataFrame:
    """Frozen defaults on `paper` (seed 0) over `trials` seeds: reported, never used to choose."""
    registry = load_registry()
    world = registry.make_world_factory("paper").build()
    best = optimum(world)
    rows = [{"planner": "lattice_optimum", "mean_m": best, "reached": 1.0}]
    for label, (planner_id, params) in EVALUATION.items():
        planner = registry.make_planner(planner_id, **params)
        costs, reached = [], 0
        for seed in range(trials):
            problem = Problem(world, world.start, world.goal, rng=np.random.default_rng(seed))
            result = planner.plan(problem)
            reached += result.status.value == "exact"
            costs.append(result.cost if result.status else np.nan)
        costs_a = np.array(costs, dtype=float)
        rows.append(
            {
                "planner": label,
                "mean_m": float(np.nanmean(costs_a)),
                "std_m": float(np.nanstd(costs_a)),
                "min_m": float(np.nanmin(costs_a)),
                "max_m": float(np.nanmax(costs_a)),
                "reached": reached / trials,
            }
        )
    table = pd.DataFrame(rows)
    table["mean_gap_%"] = 100.0 * (table["mean_m"] / best - 1.0)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--worlds", default="1,2,3", help="seamounts seeds")
    parser.add_argument("--top", type=int, default=5)
    parser.add_argument("--planners", default="aco_pso,aco", help="which grids to sweep")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--csv", default=None, help="directory for the full score tables")
    parser.add_argument("--evaluate-paper", action="store_true", help="report on paper, 30 seeds")
    args = parser.parse_args()
    if args.evaluate_paper:
        print(evaluate_paper().to_string(index=False, float_format="%.1f"))
        return
    seeds = [int(s) for s in args.worlds.split(",")]
    for planner_id in args.planners.split(","):
        t0 = time.perf_counter()
        table = sweep(planner_id, seeds, args.trials, args.jobs)
        if args.csv:
            table.to_csv(f"{args.csv}/tune_{planner_id}.csv", index=False)
        print(f"\n{planner_id}: {len(table)} configurations in {time.perf_counter() - t0:.1f} s")
        print(table.head(args.top).to_string(index=False))
        print("worst:", table.iloc[-1].to_dict())


if __name__ == "__main__":
    main()
