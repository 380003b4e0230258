"""Ocean figures: a plan-view map of a world (depth shading and contours, land and coastline,
current arrows at the planning depth, paths on top) and current arrows for the 3D view.

`plan_view` and `arrows_3d` take a built `World` and `CurrentField`. The harness saves what the
report needs into `worlds/<stem>.npz` at the start of a run (`arrow_grid` at the planning depth,
`arrow_layers` for 3D), and the report draws from those arrays (`plan_view_arrays`,
`cone_trace`), so it needs no model file. Every figure is titled with the cost that was
optimised.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bench.currents import CurrentField
from bench.geo import GeoFrame
from bench.world import World

ARROWS = 22  # arrows per side of the plan view
GRATICULE_STEPS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 30.0)  # degrees
GRATICULE_LINES = 7  # at most this many meridians (and parallels) across a map
KEY_SPEEDS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)  # m/s an arrow key can show


def planning_depth(world: World, paths: dict[str, np.ndarray]) -> float:
    """The depth (m below sea level) the arrows are drawn at: the median depth of the paths'
    waypoints, else of the start and goal."""
    points = [p for p in paths.values() if p is not None and len(p)]
    z = np.concatenate([p[:, 2] for p in points]) if points else np.array([world.start[2], world.goal[2]])
    z = z[np.isfinite(z)]
    return float(world.surface_z - np.median(z)) if z.size else float(world.surface_z / 2)


def arrow_grid(
    world: World, currents: CurrentField, depth_m: float, t: float = 0.0, n: int = ARROWS
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x, y, u, v of an n x n grid of arrows at `depth_m` below the surface (NaN over land)."""
    (x0, y0), (x1, y1) = world.bounds[0, :2], world.bounds[1, :2]
    gx, gy = np.meshgrid(np.linspace(x0, x1, n + 2)[1:-1], np.linspace(y0, y1, n + 2)[1:-1])
    z = np.full_like(gx, world.surface_z - depth_m)
    seabed = world.heightfield.height_at(gx, gy)
    c = currents.velocity(np.stack([gx, gy, z], axis=-1), t)
    below = (z <= seabed) | (seabed >= world.surface_z)  # in the seabed or on land: no arrow
    u = np.where(below, np.nan, c[..., 0])
    v = np.where(below, np.nan, c[..., 1])
    return gx, gy, u, v


def _step(span: float, steps: tuple[float, ...], most: int) -> float:
    """The smallest step that puts at most `most` lines across `span`."""
    return next((s for s in steps if span / s <= most), steps[-1])


def degrees(value: float, step: float, positive: str, negative: str) -> str:
    """A graticule label: 5°E, 12.5°S, 0°, 180° (longitudes folded into -180..180)."""
    if positive == "E":
        value = (value + 180.0) % 360.0 - 180.0
        value = 180.0 if np.isclose(value, -180.0) else value
    decimals = max(0, int(-np.floor(np.log10(step) + 1e-9)))
    text = f"{abs(value):.{decimals}f}"
    if float(text) == 0.0 or (positive == "E" and float(text) == 180.0):
        return f"{text}\u00b0"
    return f"{text}\u00b0{positive if value > 0 else negative}"


def graticule(ax: Any, geo: GeoFrame, extent_m: tuple[float, float, float, float]) -> dict[str, list[Any]]:
    """Meridians and parallels of `geo` drawn through the projection over a plan view in km
    (`extent_m` = x0, x1, y0, y1 in world metres), labelled in degrees where they leave the map:
    meridians along the top edge, parallels along the right edge. Returns the lines and the
    two label axes (`gid` "graticule" on each line)."""
    x0, x1, y0, y1 = extent_m
    gx, gy = np.meshgrid(np.linspace(x0, x1, 41), np.linspace(y0, y1, 41))
    lon, lat = geo.to_lonlat(gx, gy)
    lon = (lon - geo.lon0 + 180.0) % 360.0 - 180.0 + geo.lon0  # continuous across 180°
    ok = np.isfinite(lon) & np.isfinite(lat)
    if not ok.any():
        return {"lines": [], "labels": []}
    lon, lat = lon[ok], lat[ok]
    km = 1e-3
    out: dict[str, list[Any]] = {"lines": [], "labels": []}
    spans = {"lon": (lon.min(), lon.max()), "lat": (lat.min(), lat.max())}
    ticks: dict[str, tuple[list[float], list[str]]] = {"lon": ([], []), "lat": ([], [])}
    for kind, (low, high) in spans.items():
        step = _step(float(high - low), GRATICULE_STEPS, GRATICULE_LINES)
        values = np.arange(np.ceil(low / step - 1e-9) * step, high + 1e-9 * step, step)
        other = spans["lat" if kind == "lon" else "lon"]
        along = np.linspace(other[0], other[1], 200)
        for value in values:
            if kind == "lon":
                x, y = geo.to_world(np.full_like(along, value), along)
                where = float(np.interp(y1, y, x, left=np.nan, right=np.nan)) if np.all(np.diff(y) > 0) else np.nan
                label = degrees(float(value), step, "E", "W")
            else:
                x, y = geo.to_world(along, np.full_like(along, value))
                where = float(np.interp(x1, x, y, left=np.nan, right=np.nan)) if np.all(np.diff(x) > 0) else np.nan
                label = degrees(float(value), step, "N", "S")
            (line,) = ax.plot(np.asarray(x) * km, np.asarray(y) * km, color="k", lw=0.7, ls=(0, (4, 3)),
                              alpha=0.45, scalex=False, scaley=False, zorder=2, gid="graticule")
            out["lines"].append(line)
            if np.isfinite(where):
                ticks[kind][0].append(where * km)
                ticks[kind][1].append(label)
    top = ax.secondary_xaxis("top")
    top.set_xticks(ticks["lon"][0], ticks["lon"][1], fontsize=7)
    right = ax.secondary_yaxis("right")
    right.set_yticks(ticks["lat"][0], ticks["lat"][1], fontsize=7)
    for axis in (top, right):
        axis.tick_params(length=3, pad=1, colors="0.25")
    out["labels"] = [top, right]
    return out


def key_speed(speeds: np.ndarray) -> float:
    """The arrow key's speed: the largest round value (1-2-5) not above the fastest arrow."""
    fastest = float(np.nanmax(speeds)) if np.isfinite(speeds).any() else 0.0
    return max((v for v in KEY_SPEEDS if v <= fastest), default=KEY_SPEEDS[0])


def plan_view(
    world: World,
    paths: dict[str, np.ndarray],
    currents: CurrentField | None = None,
    cost_name: str = "length",
    t: float = 0.0,
    ax: Any = None,
    colours: dict[str, str] | None = None,
) -> Any:
    """Matplotlib figure of the world seen from above; returns the figure."""
    arrows = None
    if currents is not None and currents.max_speed > 0:
        depth_m = planning_depth(world, paths)
        arrows = (*arrow_grid(world, currents, depth_m, t), depth_m, t)
    hf = world.heightfield
    return plan_view_arrays(hf.x, hf.y, hf.z, world.surface_z, world.start, world.goal, paths,
                            arrows, cost_name, world.name, ax, colours, world.geo)


def plan_view_arrays(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    surface_z: float,
    start: np.ndarray,
    goal: np.ndarray,
    paths: dict[str, np.ndarray],
    arrows: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float] | None = None,
    cost_name: str = "length",
    name: str = "",
    ax: Any = None,
    colours: dict[str, str] | None = None,
    geo: GeoFrame | None = None,
) -> Any:
    """The plan view from plain arrays (a saved world): seabed heights `z` (ny, nx) on axes x, y,
    the surface height, endpoints, paths, `arrows` = (gx, gy, u, v, depth_m, t) or None, and a
    lon/lat graticule when the world has a geographic frame `geo`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7.5, 6.0), constrained_layout=True)
    else:
        fig = ax.figure
    km = 1e-3
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)
    depth = surface_z - z
    land = depth <= 0
    extent = (x[0] * km, x[-1] * km, y[0] * km, y[-1] * km)
    shaded = np.ma.masked_where(land, depth)
    image = ax.imshow(shaded, origin="lower", extent=extent, cmap="Blues", aspect="equal")
    fig.colorbar(image, ax=ax, shrink=0.8, label="depth below sea level (m)")
    if land.any():
        ax.imshow(np.ma.masked_where(~land, np.ones_like(depth)), origin="lower", extent=extent,
                  cmap="YlOrBr", vmin=0, vmax=3, aspect="equal")  # fmt: skip
        ax.contour(x * km, y * km, depth, levels=[0.0], colors="saddlebrown", linewidths=1.2)
    levels = np.linspace(max(float(depth[~land].min(initial=0.0)), 1.0), float(depth.max()), 8)
    if len(np.unique(levels)) > 1:
        ax.contour(x * km, y * km, depth, levels=levels[1:-1], colors="k", linewidths=0.4, alpha=0.4)
    title = f"{name}: plan view, cost optimised: {cost_name}" if name else f"Plan view, cost optimised: {cost_name}"
    if geo is not None:
        graticule(ax, geo, (float(x[0]), float(x[-1]), float(y[0]), float(y[-1])))
    if arrows is not None:
        gx, gy, u, v, depth_m, t = arrows
        u, v = np.asarray(u, float), np.asarray(v, float)
        title += f"\ncurrents at {float(depth_m):.0f} m depth, t = {float(t) / 3600:.1f} h"
        if np.nanmax(np.hypot(u, v), initial=0.0) > 0:
            q = ax.quiver(np.asarray(gx) * km, np.asarray(gy) * km, u, v, color="teal", alpha=0.8,
                          width=0.003, zorder=3)
            speed = key_speed(np.hypot(u, v))
            key = ax.quiverkey(q, 0.88, 0.035, speed, f"{speed:g} m/s", labelpos="N",
                               coordinates="axes", color="k", fontproperties={"size": 8}, zorder=6)
            key.text.set_bbox({"facecolor": "white", "alpha": 0.8, "edgecolor": "none", "pad": 1.5})
        else:  # nothing to draw, and no arrow to scale a key by
            title += ": none (0 m/s)"
    for i, (label, path) in enumerate(paths.items()):
        if path is None or len(path) < 2:
            continue
        colour = (colours or {}).get(label, f"C{i % 10}")
        ax.plot(path[:, 0] * km, path[:, 1] * km, "-", color=colour, lw=1.8, label=label)
    if np.all(np.isfinite(start)):
        ax.plot(start[0] * km, start[1] * km, "o", color="green", ms=7, label="start")
        ax.plot(goal[0] * km, goal[1] * km, "*", color="red", ms=11, label="goal")
    if geo is not None:  # the graticule's labels sit on the edges of the data
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x (km, east)")
    ax.set_ylabel("y (km, north)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.8)
    return fig


def arrow_layers(
    world: World, currents: CurrentField, t: float = 0.0, layers: int = 3, n: int = 10
) -> np.ndarray:
    """(M, 6) rows x, y, z, u, v, w of current arrows on a few depth layers (water only)."""
    rows = []
    column = world.surface_z - world.bounds[0, 2]
    for k in range(layers):
        depth = column * (k + 1) / (layers + 1)
        gx, gy, u, v = arrow_grid(world, currents, depth, t, n)
        ok = np.isfinite(u) & np.isfinite(v)
        zeros = np.zeros(int(ok.sum()))
        rows.append(np.column_stack([gx[ok], gy[ok], zeros + world.surface_z - depth, u[ok], v[ok], zeros]))
    return np.concatenate(rows) if rows else np.zeros((0, 6))


def cone_trace(arrows: np.ndarray, scale: float = 1.0) -> list[Any]:
    """A plotly Cone trace of (M, 6) arrows (x, y, z, u, v, w); coordinates times `scale`."""
    import plotly.graph_objects as go

    a = np.asarray(arrows, dtype=float).reshape(-1, 6)
    if not len(a):
        return []
    return [
        go.Cone(
            x=a[:, 0] * scale, y=a[:, 1] * scale, z=a[:, 2] * scale, u=a[:, 3], v=a[:, 4], w=a[:, 5],
            colorscale="Teal", sizemode="scaled", sizeref=1.0, anchor="tail",
            colorbar={"title": "m/s", "x": 1.08}, name="currents", showscale=True,
        )  # fmt: skip
    ]


def arrows_3d(
    world: World, currents: CurrentField, t: float = 0.0, layers: int = 3, n: int = 10
) -> list[Any]:
    """Plotly traces: current arrows (cones) on a few depth layers, for the 3D view."""
    return cone_trace(arrow_layers(world, currents, t, layers, n))
