"""Path cost models. The default is the paper's: Euclidean path length in metres.

Planners that optimise a cost ask `problem.cost` for edge costs, so ocean currents or energy models
can be plugged in later without touching planner code.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class PathCost(Protocol):
    name: str

    def edge_costs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Cost of each straight segment a[i] -> b[i] (arrays of shape (..., 3))."""

    def path_cost(self, path: np.ndarray) -> float:
        """Cost of a whole (N, 3) waypoint path."""


class PathLength:
    """Euclidean length in metres."""

    name = "length"

    def edge_costs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(b, float) - np.asarray(a, float), axis=-1)

    def path_cost(self, path: np.ndarray) -> float:
        path = np.asarray(path, float)
        if len(path) < 2:
            return 0.0
        return float(self.edge_costs(path[:-1], path[1:]).sum())

    def __repr__(self) -> str:
        return "PathLength()"


def path_length(path: np.ndarray) -> float:
    return PathLength().path_cost(path)
