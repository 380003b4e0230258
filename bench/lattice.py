"""The paper's lattice (Eq. 1-2): nodes at origin + (i, j, k) * lambda, planes P_i along x.

Node and edge feasibility are computed once per world and safety radius, vectorised, and cached:
every lattice planner shares them, and their cost is reported as preparation, not planning.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from bench._lattice_kernels import (
    PENDING,
    column_floors,
    forward_edges,
    prefilter_margin,
    strip_floors,
)
from bench.errors import WorldError
from bench.resources import check_allocation

if TYPE_CHECKING:
    from bench.collision import CollisionChecker
    from bench.world import World


def window_half_widths(
    spacing: np.ndarray, lx: float, yaw_deg: float, pitch_deg: float
) -> tuple[int, int]:
    """Half-widths of the selection domain, Eq. (4)-(6), rounded up to whole cells.

    `lx` is the forward visual distance in plane spacings. The paper writes L_y with the pitch
    angle and L_z with the yaw angle; we use yaw for the lateral (y) and pitch for the vertical (z)
    extent, which is what the vehicle's motion means (equal at Table 1's 22 degrees).
    """
    reach = lx * float(spacing[0])
    ly = 2.0 * reach * math.sin(math.radians(abs(yaw_deg)))
    lz = 2.0 * reach * math.sin(math.radians(abs(pitch_deg)))
    wy = math.ceil(ly / (2.0 * float(spacing[1])) - 1e-9)
    wz = math.ceil(lz / (2.0 * float(spacing[2])) - 1e-9)
    return max(wy, 0), max(wz, 0)


MAX_LX = 10.0  # largest forward visual distance L_x, in plane spacings (Table 1 uses 1)

# Peak bytes per lattice node while its feasibility is computed (positions, index grids, heights,
# the checker's temporaries): measured 175-220 B on the paper world, rounded up.
NODE_BYTES = 240
# Bytes per (node, window slot) of the forward edge tables: the bool table here, and the bool
# `allowed` and float64 `edge_cost` arrays the lattice planners derive from it.
EDGE_SLOT_BYTES = 10


def lattice_shape(bounds: np.ndarray, spacing: np.ndarray) -> tuple[int, int, int]:
    """Nodes along x, y, z of the lattice with `spacing` over `bounds` (Eq. 1-2).

    Counted in floating point first, so a tiny spacing gives a huge count, not an overflow.
    """
    bounds = np.asarray(bounds, dtype=float).reshape(2, 3)
    spacing = np.asarray(spacing, dtype=float).reshape(3)
    if not (np.all(np.isfinite(spacing)) and np.all(spacing > 0)):
        raise WorldError(f"lattice spacing must be three positive finite numbers, got {spacing.tolist()}")
    with np.errstate(over="ignore"):
        counts = np.floor((bounds[1] - bounds[0]) / spacing + 1e-9) + 1
    if not np.all(np.isfinite(counts)) or np.any(counts > 2**62):
        return (2**62, 2**62, 2**62)  # "astronomical": check_lattice_size refuses it
    return (int(counts[0]), int(counts[1]), int(counts[2]))


def check_lattice_size(bounds: np.ndarray, spacing: np.ndarray, what: str = "the lattice") -> None:
    """Refuse a lattice whose node feasibility would not fit the memory budget (one line)."""
    shape = lattice_shape(bounds, spacing)
    nodes = float(shape[0]) * shape[1] * shape[2]
    sizes = " x ".join(f"{n:,}" for n in shape) if nodes < 1e18 else "more than 10^18"
    spacing_text = ", ".join(f"{v:g}" for v in np.asarray(spacing, dtype=float).reshape(3))
    check_allocation(
        nodes * NODE_BYTES,
        f"{what} with spacing ({spacing_text}) m has {sizes} = {nodes:,.0f} nodes, which",
        "use a coarser lattice_spacing",
    )


class Lattice:
    def __init__(self, world: World, checker: CollisionChecker):
        self.world = world
        self.checker = checker
        self.origin = world.bounds[0].copy()
        self.spacing = world.lattice_spacing.copy()
        check_lattice_size(world.bounds, self.spacing, f"the lattice of world {world.name!r}")
        self.shape: tuple[int, int, int] = lattice_shape(world.bounds, self.spacing)
        self.prepare_stats: dict[str, float] = {}
        self._tables: dict[str, Any] = {}

    @property
    def n_nodes(self) -> int:
        return int(np.prod(self.shape))

    def positions(self, idx: npt.ArrayLike) -> np.ndarray:
        return self.origin + np.asarray(idx, dtype=float) * self.spacing

    def nearest_index(self, point: np.ndarray) -> np.ndarray:
        idx = np.rint((np.asarray(point, dtype=float) - self.origin) / self.spacing).astype(int)
        return np.clip(idx, 0, np.array(self.shape) - 1)

    def is_node(self, point: np.ndarray, tol: float = 1e-6) -> bool:
        point = np.asarray(point, dtype=float)
        return bool(np.all(np.abs(self.positions(self.nearest_index(point)) - point) <= tol))

    def all_positions(self) -> np.ndarray:
        """(nx, ny, nz, 3) node positions."""
        grids = np.meshgrid(*(np.arange(n) for n in self.shape), indexing="ij")
        return self.positions(np.stack(grids, axis=-1))

    def _shared(self, key: str, build: Callable[[], Any]) -> Any:
        """A table of this lattice, built once: a shared world cache whose build time and
        collision queries the world's ledger charges to every planner that uses it (the checker
        counts into the build's own counter meanwhile)."""
        ledger = self.world.ledger
        if key in self._tables:
            ledger.used(key)
            return self._tables[key]
        with ledger.building(key) as counter:
            outer, self.checker.effort = self.checker.effort, counter
            try:
                value = build()
            finally:
                self.checker.effort = outer
        if isinstance(value, np.ndarray):
            value.flags.writeable = False  # shared by every planner in this process
        self._tables[key] = value
        return value

    @property
    def node_free(self) -> np.ndarray:
        """Free nodes, built once per world and radius (a shared cache in the world's ledger)."""
        return self._shared(f"lattice nodes (r={self.checker.radius:g})", self._node_free)

    def _node_free(self) -> np.ndarray:
        """A column's nodes above its floor (the seabed under it grown by the radius) are free at
        once; the others are the checker's exact `points_free`."""
        t0 = time.perf_counter()
        checker = self.checker
        positions = self.all_positions().reshape(-1, 3)
        free = np.zeros(len(positions), dtype=bool)
        clear = np.zeros(len(positions), dtype=bool)
        if not checker.has_obstacles:
            xs, ys, zs = self._axes()
            reach = checker.radius + prefilter_margin(checker.radius, 0.0, float(np.abs(zs).max()))
            x, y, _, cm, *_rest, fpar, _stack, _obs = checker.kernel_args
            floor = column_floors(xs, ys, reach, x, y, cm, fpar)
            inside = np.all((positions >= checker.bounds[0]) & (positions <= checker.bounds[1]), axis=1)
            clear = inside & (zs[None, None, :] > floor[:, :, None]).reshape(-1)
            free[clear] = True
            checker.effort.point_checks += int(clear.sum())
        free[~clear] = checker.points_free(positions[~clear])
        self.prepare_stats["node_free_s"] = time.perf_counter() - t0
        return free.reshape(self.shape)

    def _axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node coordinates along x, y and z (as `positions` computes them)."""
        return tuple(self.origin[a] + np.arange(self.shape[a]) * self.spacing[a] for a in range(3))

    def forward_edge_free(self, wy: int, wz: int) -> np.ndarray:
        """[i, j, k, dj + wy, dk + wz]: edge (i, j, k) -> (i+1, j+dj, k+dk) exists and is free.

        One compiled pass over the table: edges between free nodes whose lower end is above their
        strip's floor (the seabed under it, grown by the radius) are free; the rest get the
        checker's exact compiled test, and the few it leaves open (near-tangent, near an obstacle)
        its FCL test.
        """
        key = (int(wy), int(wz))
        label = f"lattice edges (r={self.checker.radius:g}, window {key[0]},{key[1]})"
        return self._shared(label, lambda: self._forward_edge_free(key))

    def _forward_edge_free(self, key: tuple[int, int]) -> np.ndarray:
        nx, ny, nz = self.shape
        slots = (2 * key[0] + 1) * (2 * key[1] + 1)
        check_allocation(
            float(max(nx - 1, 0)) * ny * nz * slots * EDGE_SLOT_BYTES,
            f"the forward edge tables of world {self.world.name!r} for the window "
            f"({key[0]}, {key[1]}) ({slots} slots x {max(nx - 1, 0) * ny * nz:,} nodes)",
            "use a smaller window (window_y, window_z, lx) or a coarser lattice_spacing",
        )
        node_free = self.node_free
        t0 = time.perf_counter()
        checker = self.checker
        nx, ny, nz = self.shape
        table = np.zeros((max(nx - 1, 0), ny, nz, 2 * key[0] + 1, 2 * key[1] + 1), dtype=np.uint8)
        xs, ys, zs = self._axes()
        longest = float(np.linalg.norm(self.spacing * [1, key[0], key[1]]))
        margin = prefilter_margin(checker.radius, longest, float(np.abs(zs).max()))
        x, y, _, cm, *_rest, fpar, _stack, _obs = checker.kernel_args
        prefilter = not checker.has_obstacles
        if prefilter:
            floors = strip_floors(xs, ys, key[0], checker.radius + margin, x, y, cm, fpar)
        else:
            floors = np.full((2 * key[0] + 1, max(nx - 1, 0), ny), np.inf)
        checked, swept = forward_edges(
            node_free, floors, self.origin, self.spacing, key[0], key[1], prefilter,
            *checker.kernel_args, table,
        )
        checker.effort.segment_checks += checked
        checker.effort.swept_length_m += swept
        for i, j, k, a, b in np.argwhere(table == PENDING).tolist():
            src = self.positions([i, j, k])
            dst = self.positions([i + 1, j + a - key[0], k + b - key[1]])
            code = checker.classify(src, dst)
            table[i, j, k, a, b] = checker.decide(src, dst, code)
        out = table == 1
        self.prepare_stats[f"forward_edges_{key[0]}_{key[1]}_s"] = time.perf_counter() - t0
        return out

    def edges_free(self, a_idx: np.ndarray, b_idx: np.ndarray) -> np.ndarray:
        """Both nodes exist and are free and the swept sphere between them is free."""
        a_idx = np.atleast_2d(np.asarray(a_idx, dtype=int))
        b_idx = np.atleast_2d(np.asarray(b_idx, dtype=int))
        shape = np.array(self.shape)
        inside = np.all((a_idx >= 0) & (a_idx < shape) & (b_idx >= 0) & (b_idx < shape), axis=1)
        out = np.zeros(len(a_idx), dtype=bool)
        cand = np.flatnonzero(inside)
        a, b = a_idx[cand], b_idx[cand]
        nf = self.node_free
        ok = nf[a[:, 0], a[:, 1], a[:, 2]] & nf[b[:, 0], b[:, 1], b[:, 2]]
        cand, a, b = cand[ok], a[ok], b[ok]
        out[cand] = self.checker.segments_free(self.positions(a), self.positions(b))
        return out
