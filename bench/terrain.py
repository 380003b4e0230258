"""The seabed as a height grid z(y, x) and its exact triangle mesh.

The mesh splits every cell along the same diagonal, and `height_at` interpolates on exactly those
triangles, so "below the seabed" means the same thing to the numpy height test and to FCL.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from bench.errors import WorldError

if TYPE_CHECKING:
    import trimesh


def read_only(value: object, dtype: type = float) -> np.ndarray:
    """A read-only view of `value` as an array (no copy when it already is one): what every
    shared array a plugin can reach is, so no planner, smoother or metric can change what
    another trial sees (writing raises, and is that plugin's failure)."""
    view: np.ndarray = np.asarray(value, dtype=dtype).view()
    view.flags.writeable = False
    return view


@dataclass(frozen=True, eq=False)
class Heightfield:
    """Seabed elevation `z[j, i]` (metres, z up) at `x[i]`, `y[j]` (metres, strictly increasing)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray

    def __post_init__(self) -> None:
        x, y, z = (read_only(a) for a in (self.x, self.y, self.z))
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "z", z)
        if x.ndim != 1 or y.ndim != 1 or len(x) < 2 or len(y) < 2:
            raise WorldError("a height grid needs at least 2 x 2 points")
        if z.shape != (len(y), len(x)):
            raise WorldError(f"height grid shape {z.shape} does not match y, x ({len(y)}, {len(x)})")
        if not (np.all(np.diff(x) > 0) and np.all(np.diff(y) > 0)):
            raise WorldError("height grid coordinates must be strictly increasing")
        if not np.all(np.isfinite(z)):
            raise WorldError(f"height grid has {int((~np.isfinite(z)).sum())} missing (NaN) values")

    @property
    def extent(self) -> tuple[float, float, float, float]:
        return float(self.x[0]), float(self.x[-1]), float(self.y[0]), float(self.y[-1])

    @cached_property
    def cell_max(self) -> np.ndarray:
        """Highest vertex of each cell, shape (ny-1, nx-1): an upper bound of the surface there."""
        z = self.z
        return read_only(np.maximum.reduce([z[:-1, :-1], z[:-1, 1:], z[1:, :-1], z[1:, 1:]]))

    def cell_index(self, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell (column, row) containing each point; points outside are clamped to the edge cells."""
        i = np.clip(np.searchsorted(self.x, px, side="right") - 1, 0, len(self.x) - 2)
        j = np.clip(np.searchsorted(self.y, py, side="right") - 1, 0, len(self.y) - 2)
        return i, j

    def max_in_boxes(
        self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray
    ) -> np.ndarray:
        """Upper bound of the surface over each box [x0, x1] x [y0, y1]: the highest vertex of
        every cell the box touches. Vectorised over boxes; the loop is over the few cells per box."""
        i0, j0 = self.cell_index(np.asarray(x0, float), np.asarray(y0, float))
        i1, j1 = self.cell_index(np.asarray(x1, float), np.asarray(y1, float))
        out = np.full(np.shape(i0), -np.inf)
        cells = self.cell_max
        for di in range(int((i1 - i0).max(initial=0)) + 1):
            ii = np.minimum(i0 + di, i1)
            for dj in range(int((j1 - j0).max(initial=0)) + 1):
                np.maximum(out, cells[np.minimum(j0 + dj, j1), ii], out=out)
        return out

    def height_at(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Surface height on the mesh triangles; outside the grid the edge is extended flat."""
        px = np.clip(np.asarray(px, float), self.x[0], self.x[-1])
        py = np.clip(np.asarray(py, float), self.y[0], self.y[-1])
        i, j = self.cell_index(px, py)
        u = (px - self.x[i]) / (self.x[i + 1] - self.x[i])
        v = (py - self.y[j]) / (self.y[j + 1] - self.y[j])
        z = self.z
        h00, h10, h01, h11 = z[j, i], z[j, i + 1], z[j + 1, i], z[j + 1, i + 1]
        lower = h00 + u * (h10 - h00) + v * (h11 - h10)  # triangle (00, 10, 11), u >= v
        upper = h00 + v * (h01 - h00) + u * (h11 - h01)  # triangle (00, 11, 01), u < v
        return np.where(u >= v, lower, upper)

    def vertices_faces(self) -> tuple[np.ndarray, np.ndarray]:
        nx, ny = len(self.x), len(self.y)
        gx, gy = np.meshgrid(self.x, self.y)
        vertices = np.column_stack([gx.ravel(), gy.ravel(), self.z.ravel()])
        idx = np.arange(nx * ny).reshape(ny, nx)
        v00, v10 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
        v01, v11 = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
        faces = np.concatenate(
            [np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])]
        )
        return vertices, faces.astype(np.int64)

    def to_mesh(self) -> trimesh.Trimesh:
        import trimesh

        vertices, faces = self.vertices_faces()
        return trimesh.Trimesh(vertices, faces, process=False)

    def resampled(self, spacing: float) -> Heightfield:
        """The same surface on a coarser or finer regular grid (for oversized inputs)."""
        x0, x1, y0, y1 = self.extent
        nx = max(2, int(round((x1 - x0) / spacing)) + 1)
        ny = max(2, int(round((y1 - y0) / spacing)) + 1)
        x, y = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
        gx, gy = np.meshgrid(x, y)
        return Heightfield(x, y, self.height_at(gx, gy))
