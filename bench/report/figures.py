"""Static figures for papers (matplotlib, Agg): PNG and SVG of every plot in the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.labels import display_labels, mpl_text  # noqa: E402
from bench.report.curves import Band, bands, colours, representative_paths  # noqa: E402
from bench.report.data import Results, Seabed  # noqa: E402
from bench.storage import atomic_write, make_folder  # noqa: E402

FORMATS = ("png", "svg")
MAX_SURFACE = 120  # grid points per side drawn in 3D
LABEL_WIDTH = 40  # characters of a planner label shown in a legend or under a box


def figure_names(planners: list[str]) -> dict[str, str]:
    """Planner labels as figures show them: shortened, still distinct, `$` escaped (mathtext)."""
    return {p: mpl_text(shown) for p, shown in display_labels(planners, LABEL_WIDTH).items()}


def _names(planners: list[str], names: dict[str, str] | None) -> dict[str, str]:
    return names if names is not None else figure_names(planners)


def _tick_labels(trials: pd.DataFrame, planners: list[str], names: dict[str, str]) -> list[str]:
    failed = trials.groupby("planner")["success"].agg(lambda s: int((~s).sum()))
    return [f"{names[p]}\n({failed[p]} failed)" if failed.get(p, 0) else names[p] for p in planners]


def _box(ax: plt.Axes, trials: pd.DataFrame, planners: list[str], column: str,
         only_success: bool, colour: dict[str, str], names: dict[str, str]) -> None:
    data = []
    for p in planners:
        g = trials[trials["planner"] == p]
        g = g[g["success"]] if only_success else g
        data.append(g[column].dropna().to_numpy(float))
    keep = [i for i, d in enumerate(data) if d.size]
    if keep:
        bp = ax.boxplot([data[i] for i in keep], positions=[i + 1 for i in keep], widths=0.5,
                        patch_artist=True, showfliers=False)
        for patch, i in zip(bp["boxes"], keep, strict=True):
            patch.set_facecolor(colour[planners[i]])
            patch.set_alpha(0.35)
    rng = np.random.default_rng(0)  # fixed jitter: identical figures on every build
    for i, d in enumerate(data):
        ax.scatter(i + 1 + rng.uniform(-0.12, 0.12, d.size), d, s=14, color=colour[planners[i]],
                   zorder=3)
    ax.set_xticks(range(1, len(planners) + 1), _tick_labels(trials, planners, names), fontsize=8)
    ax.grid(axis="y", alpha=0.3)


def length_box(trials: pd.DataFrame, planners: list[str], colour: dict[str, str],
               names: dict[str, str] | None = None) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    _box(ax, trials, planners, "length_km", True, colour, _names(planners, names))
    ax.set_ylabel("path length (km), successful trials")
    ax.set_title("Path length per planner")
    return fig


def time_box(trials: pd.DataFrame, planners: list[str], colour: dict[str, str],
             names: dict[str, str] | None = None) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    _box(ax, trials, planners, "planning_time_s", False, colour, _names(planners, names))
    times = trials["planning_time_s"].dropna()
    if len(times) and times.min() > 0 and times.max() / times.min() > 100:
        ax.set_yscale("log")
    ax.set_ylabel("planning wall time (s), all trials")
    ax.set_title("Planning time per planner")
    return fig


EFFORT_LABEL = "collision checks so far (points + segments, table lookups included)"


def band_plot(curves: list[Band], colour: dict[str, str], xlabel: str, title: str,
              log_x: bool = False, names: dict[str, str] | None = None) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    names = _names([b.planner for b in curves], names)
    for b in curves:
        c = colour[b.planner]
        ax.fill_between(b.grid, b.q25, b.q75, color=c, alpha=0.2, step="post", linewidth=0)
        ax.step(b.grid, b.median, where="post", color=c, label=f"{names[b.planner]} (n={b.n_trials})")
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("best cost (km)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def scatter(trials: pd.DataFrame, planners: list[str], colour: dict[str, str],
            names: dict[str, str] | None = None) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    names = _names(planners, names)
    for p in planners:
        g = trials[(trials["planner"] == p) & trials["success"]]
        ax.scatter(g["planning_time_s"], g["length_km"], s=18, color=colour[p], label=names[p])
    ax.set_xlabel("planning wall time (s)")
    ax.set_ylabel("path length (km)")
    ax.set_title("Cost against time (successful trials)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def stride(seabed: Seabed) -> int:
    return max(1, int(np.ceil(max(seabed.z.shape) / MAX_SURFACE)))


def seabed_3d(seabed: Seabed, paths: dict[str, dict[str, np.ndarray]],
              colour: dict[str, str], names: dict[str, str] | None = None) -> plt.Figure:
    """The paper's Figs. 5 and 7: seabed surface, best (solid) and median (dashed) paths."""
    names = _names(list(paths), names)
    fig = plt.figure(figsize=(7.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    s = stride(seabed)
    gx, gy = np.meshgrid(seabed.x[::s] / 1000, seabed.y[::s] / 1000)
    ax.plot_surface(gx, gy, seabed.z[::s, ::s] / 1000, cmap="terrain", alpha=0.55, linewidth=0,
                    antialiased=True)
    for planner, kinds in paths.items():
        for kind, style in (("best", "-"), ("median", "--")):
            if kind in kinds:
                p = kinds[kind] / 1000
                ax.plot(p[:, 0], p[:, 1], p[:, 2], style, color=colour[planner], linewidth=1.6,
                        label=f"{names[planner]} ({kind})")
    ax.scatter(*(seabed.start / 1000), color="green", s=40, marker="o", label="start")
    ax.scatter(*(seabed.goal / 1000), color="red", s=40, marker="*", label="goal")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.set_zlabel("z (km)")
    if seabed.arrows3d is not None and len(seabed.arrows3d):
        a = seabed.arrows3d
        span = max(np.ptp(gx), np.ptp(gy)) / 25.0  # km of arrow of the fastest current
        fastest = float(np.nanmax(np.hypot(a[:, 3], a[:, 4])))
        scale = span / max(fastest, 1e-9)
        ax.quiver(a[:, 0] / 1000, a[:, 1] / 1000, a[:, 2] / 1000, a[:, 3] * scale, a[:, 4] * scale,
                  a[:, 5] * scale, color="teal", alpha=0.6, linewidth=0.8,
                  label=f"currents (longest arrow: {fastest:.2g} m/s)")  # the 3D view's arrow key
    ax.set_box_aspect((np.ptp(gx), np.ptp(gy), 0.3 * max(np.ptp(gx), np.ptp(gy))))
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Seabed with each planner's best and median path")
    return fig


def cost_optimised(trials: pd.DataFrame) -> str:
    """The cost the planners optimised in these trials (every figure's title names it)."""
    if "cost_name" not in trials.columns:
        return "length"
    return ", ".join(dict.fromkeys(trials["cost_name"].astype(str).replace("", "length"))) or "length"


def plan_view(seabed: Seabed, paths: dict[str, dict[str, np.ndarray]], colour: dict[str, str],
              names: dict[str, str], cost: str, world: str = "") -> plt.Figure:
    """The world from above (depth, land and coast, current arrows at the planning depth), with
    each planner's best path (`bench.report.ocean.plan_view` on the saved arrays)."""
    from bench.report.ocean import plan_view_arrays

    best = {names[p]: kinds["best"] for p, kinds in paths.items() if "best" in kinds}
    shown = {names[p]: colour[p] for p in paths}
    fig = plan_view_arrays(seabed.x, seabed.y, seabed.z, seabed.surface, seabed.start, seabed.goal,
                           best, seabed.arrows, cost, mpl_text(world), colours=shown, geo=seabed.geo)
    return fig


def world_figures(results: Results, world: str) -> dict[str, plt.Figure]:
    """Every static figure of one world, keyed by file stem; each title names the cost."""
    trials = results.trials[results.trials["world"] == world]
    planners = results.planners_on(world)
    colour = colours(planners)
    names = figure_names(planners)
    figs = {"length": length_box(trials, planners, colour, names),
            "time": time_box(trials, planners, colour, names),
            "scatter": scatter(trials, planners, colour, names)}
    conv = bands(results, world, "iteration")
    if conv:
        figs["convergence"] = band_plot(conv, colour, "iteration",
                                        "Best fitness against iteration (median, IQR)", names=names)
    anytime = bands(results, world, "time_s")
    if anytime:
        figs["anytime"] = band_plot(anytime, colour, "time (s)",
                                    "Anytime: best cost against time (median, IQR)", log_x=True,
                                    names=names)
    effort = bands(results, world, "checks")
    if effort:
        figs["effort"] = band_plot(effort, colour, EFFORT_LABEL,
                                   "Anytime: best cost against effort (median, IQR)", log_x=True,
                                   names=names)
    cost = cost_optimised(trials)
    if world in results.worlds:
        paths = representative_paths(results, world)
        figs["seabed"] = seabed_3d(results.worlds[world], paths, colour, names)
    for fig in figs.values():
        ax = fig.axes[0]
        ax.set_title(f"{ax.get_title()} (cost optimised: {cost})", fontsize=10)
    if world in results.worlds:  # titled with the cost by ocean.plan_view itself
        figs["plan"] = plan_view(results.worlds[world], paths, colour, names, cost, world)
    return figs


def save_figure(fig: Any, path: Path, report_dir: Path | None = None) -> None:
    """`path` as PNG or SVG (by its suffix), written atomically, no link followed below
    `report_dir` (`storage.atomic_write`)."""
    fmt = path.suffix.lstrip(".")
    with atomic_write(path, folder=report_dir) as fh:
        fig.savefig(fh, format=fmt, dpi=150 if fmt == "png" else None, bbox_inches="tight",
                    metadata={"Date": None} if fmt == "svg" else None)


def write_figures(results: Results, world: str, folder: Path, slug: str,
                  report_dir: Path | None = None) -> dict[str, Path]:
    """Save PNG and SVG of each figure in `folder` (inside `report_dir`); return the PNG paths
    (for the Markdown report)."""
    make_folder(folder, folder=report_dir)
    out = {}
    plt.rcParams["svg.hashsalt"] = "seabench"  # stable SVG ids between builds
    for name, fig in world_figures(results, world).items():
        for fmt in FORMATS:
            save_figure(fig, folder / f"{name}_{slug}.{fmt}", report_dir)
        out[name] = folder / f"{name}_{slug}.png"
        plt.close(fig)
    return out
