"""Shared fixtures: small worlds built directly, so core tests do not depend on world plugins."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from bench.terrain import Heightfield
from bench.world import World

REPO = Path(__file__).resolve().parents[1]

# pytest-xdist's workers get COLUMNS=80 from execnet; a plain run has none. The CLI's tables are
# asserted on, so every run renders them the same way (the CLI's own default for pipes).
for _name in ("COLUMNS", "LINES"):
    os.environ.pop(_name, None)


def _shared_data() -> Path:
    """$SEABENCH_SHARED_DATA, else the first existing of <repo>/../shared/data and
    /work/shared/data (a worktree at /work/wt/NAME has no ../shared)."""
    if os.environ.get("SEABENCH_SHARED_DATA"):
        return Path(os.environ["SEABENCH_SHARED_DATA"])
    for candidate in (REPO.parent / "shared" / "data", Path("/work/shared/data")):
        if candidate.is_dir():
            return candidate
    return REPO.parent / "shared" / "data"


SHARED_DATA = _shared_data()


@pytest.fixture(scope="session", autouse=True)
def _collision_kernels_in_the_cache() -> None:
    """Compile the collision kernels into numba's on-disk cache before any test: a `bench`
    subprocess then loads them in well under the 2 s after which a set-up phase prints a line,
    so the one-line-error tests see one line even on a fresh clone (empty cache)."""
    from bench.warmup import warm_up_collision

    warm_up_collision()


def shared_file(name: str) -> Path:
    """A real data file from the shared folder; the test is skipped when it is absent."""
    path = SHARED_DATA / name
    if not path.is_file():
        pytest.skip(f"shared data file {path} is not present")
    return path


def hill_world(
    seed: int = 0, n_hills: int = 4, size: float = 10_000.0, cell: float = 250.0, obstacles=(), ridge: bool = True
) -> World:
    """A small seeded world of Gaussian hills; start and goal high above the seabed."""
    rng = np.random.default_rng(seed)
    x = np.arange(0.0, size + cell / 2, cell)
    y = np.arange(0.0, size * 0.8 + cell / 2, cell)
    gx, gy = np.meshgrid(x, y)
    z = 100.0 + 20.0 * np.sin(gx / 700.0) * np.cos(gy / 900.0)
    # a central hill (top 1350 m) across the straight line start-goal at 1400 m
    z = z + ridge * 1250.0 * np.exp(-((gx - size / 2) ** 2 + (gy - 4000.0) ** 2) / (2 * 900.0**2))
    for _ in range(n_hills):
        cx, cy = rng.uniform(0.2 * size, 0.8 * size), rng.uniform(0.1 * size, 0.7 * size)
        z = z + rng.uniform(300, 1100) * np.exp(
            -((gx - cx) ** 2 + (gy - cy) ** 2) / (2 * rng.uniform(600, 1500) ** 2)
        )
    bounds = [[0, 0, 0], [x[-1], y[-1], 1600.0]]
    start = [1000.0, 4000.0, 1400.0]
    goal = [9000.0, 4000.0, 1400.0]
    return World(
        "hills", Heightfield(x, y, z), bounds, start, goal, [1000.0, 1000.0, 200.0], list(obstacles)
    )


@pytest.fixture
def hills() -> World:
    return hill_world()
