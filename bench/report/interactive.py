"""Interactive plotly figures for the HTML report (the 3D seabed view can be rotated)."""

from __future__ import annotations

import html
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go

from bench.labels import display_labels
from bench.report.curves import Band, bands, colours, representative_paths
from bench.report.data import Results, Seabed
from bench.report.figures import stride

LABEL_WIDTH = 60  # characters of a planner label in a legend (the hover shows them all)
LAYOUT: dict[str, Any] = {"template": "plotly_white", "height": 420, "margin": {"l": 60, "r": 20, "t": 50, "b": 50}}


def _rgba(hex_colour: str, alpha: float) -> str:
    r, g, b = (int(hex_colour[i:i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


def _box(trials: pd.DataFrame, planners: list[str], colour: dict[str, str], column: str,
         only_success: bool, title: str, ytitle: str, names: dict[str, str]) -> go.Figure:
    fig = go.Figure()
    for p in planners:
        g = trials[trials["planner"] == p]
        failed = int((~g["success"]).sum())
        g = g[g["success"]] if only_success else g
        name = f"{names[p]} ({failed} failed)" if failed else names[p]
        fig.add_trace(go.Box(y=g[column], name=name, boxpoints="all", jitter=0.3, pointpos=0,
                             marker_color=colour[p], text=[f"trial {t}" for t in g["trial"]]))
    fig.update_layout(title=title, yaxis_title=ytitle, showlegend=False, **LAYOUT)
    return fig


def _finite_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True: a band is drawn only where both quartiles are known."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2], strict=True))


def _bands(curves: list[Band], colour: dict[str, str], title: str, xtitle: str,
           log_x: bool, names: dict[str, str]) -> go.Figure:
    fig = go.Figure()
    for b in curves:
        c = colour[b.planner]
        for lo, hi in _finite_runs(np.isfinite(b.q25) & np.isfinite(b.q75)):
            x = np.concatenate([b.grid[lo:hi], b.grid[lo:hi][::-1]])
            y = np.concatenate([b.q75[lo:hi], b.q25[lo:hi][::-1]])
            fig.add_trace(go.Scatter(x=x, y=y, fill="toself", fillcolor=_rgba(c, 0.2),
                                     hoverinfo="skip", line={"width": 0, "shape": "hv"},
                                     showlegend=False, legendgroup=b.planner))
        fig.add_trace(go.Scatter(x=b.grid, y=b.median, name=f"{names[b.planner]} (n={b.n_trials})",
                                 line={"color": c, "shape": "hv"}, legendgroup=b.planner))
    fig.update_layout(title=title, xaxis_title=xtitle, yaxis_title="best cost (km)", **LAYOUT)
    if log_x:
        fig.update_xaxes(type="log")
    return fig


def _scatter(trials: pd.DataFrame, planners: list[str], colour: dict[str, str],
             names: dict[str, str]) -> go.Figure:
    fig = go.Figure()
    for p in planners:
        g = trials[(trials["planner"] == p) & trials["success"]]
        fig.add_trace(go.Scatter(x=g["planning_time_s"], y=g["length_km"], mode="markers",
                                 name=names[p], marker={"color": colour[p], "size": 8},
                                 text=[f"trial {t}" for t in g["trial"]]))
    fig.update_layout(title="Cost against time (successful trials)",
                      xaxis_title="planning wall time (s)", yaxis_title="path length (km)", **LAYOUT)
    return fig


def _seabed(seabed: Seabed, paths: dict[str, dict[str, np.ndarray]],
            colour: dict[str, str], names: dict[str, str]) -> go.Figure:
    s = stride(seabed)
    fig = go.Figure(go.Surface(x=seabed.x[::s] / 1000, y=seabed.y[::s] / 1000,
                               z=seabed.z[::s, ::s] / 1000, colorscale="Earth", opacity=0.85,
                               showscale=False, name="seabed", hoverinfo="skip"))
    for planner, kinds in paths.items():
        for kind, dash in (("best", "solid"), ("median", "dash")):
            if kind in kinds:
                p = kinds[kind] / 1000
                fig.add_trace(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines",
                                           name=f"{names[planner]} ({kind})",
                                           line={"color": colour[planner], "width": 5, "dash": dash}))
    for point, name, c in ((seabed.start, "start", "green"), (seabed.goal, "goal", "red")):
        fig.add_trace(go.Scatter3d(x=[point[0] / 1000], y=[point[1] / 1000], z=[point[2] / 1000],
                                   mode="markers", name=name, marker={"color": c, "size": 5}))
    if seabed.arrows3d is not None and len(seabed.arrows3d):
        from bench.report.ocean import cone_trace

        for trace in cone_trace(seabed.arrows3d, scale=1e-3):  # km, as the surface
            fig.add_trace(trace)
    ex, ey = np.ptp(seabed.x), np.ptp(seabed.y)
    fig.update_layout(title="Seabed with each planner's best (solid) and median (dashed) path",
                      scene={"xaxis_title": "x (km)", "yaxis_title": "y (km)",
                             "zaxis_title": "z (km)", "aspectmode": "manual",
                             "aspectratio": {"x": ex / max(ex, ey), "y": ey / max(ex, ey), "z": 0.3}},
                      **{**LAYOUT, "height": 620})
    return fig


def world_figures(results: Results, world: str) -> dict[str, go.Figure]:
    trials = results.trials[results.trials["world"] == world]
    planners = results.planners_on(world)
    colour = colours(planners)
    # plotly escapes the JSON it embeds, but plotly.js reads <b>, <br>, ... in names as markup:
    # escaped entities are shown as the characters themselves, so a label reads as it is
    names = {p: html.escape(n, quote=False) for p, n in display_labels(planners, LABEL_WIDTH).items()}
    figs = {
        "length": _box(trials, planners, colour, "length_km", True,
                       "Path length per planner (successful trials)", "path length (km)", names),
        "time": _box(trials, planners, colour, "planning_time_s", False,
                     "Planning time per planner (all trials)", "wall time (s)", names),
        "scatter": _scatter(trials, planners, colour, names),
    }
    conv = bands(results, world, "iteration")
    if conv:
        figs["convergence"] = _bands(conv, colour, "Best fitness against iteration (median, IQR)",
                                     "iteration", False, names)
    anytime = bands(results, world, "time_s")
    if anytime:
        figs["anytime"] = _bands(anytime, colour, "Anytime: best cost against time (median, IQR)",
                                 "time (s)", True, names)
    effort = bands(results, world, "checks")
    if effort:
        figs["effort"] = _bands(effort, colour, "Anytime: best cost against effort (median, IQR)",
                                "collision checks so far (points + segments, table lookups included)",
                                True, names)
    if world in results.worlds:
        figs["seabed"] = _seabed(results.worlds[world], representative_paths(results, world),
                                 colour, names)
    from bench.report.figures import cost_optimised

    cost = cost_optimised(trials)
    for fig in figs.values():
        fig.update_layout(title=f"{fig.layout.title.text} (cost optimised: {cost})")
    return figs
