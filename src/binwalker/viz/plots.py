"""Plots of the mission reports (matplotlib, PNG), written next to the report they show.

`run_map`: the site seen from above with the robot's path, the litter (collected and
unloaded, collected only, found but not collected, missed), the robot's own estimates, the
station and the ground the camera covered. `benchmark`: per suite, the items' success and
collection rates and every item's cycle time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; set before pyplot is imported
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.patches import Polygon

from binwalker.mission.planning.grid import Footprint, footprints

DPI = 120
# litter outcomes: (label, marker, face colour, edge colour)
OUTCOMES = {
    "unloaded": ("collected and unloaded", "o", "#2ca02c", "#1b5e20"),
    "collected": ("collected, not unloaded", "o", "none", "#2ca02c"),
    "found": ("found, not collected", "s", "#ff7f0e", "#a04000"),
    "missed": ("never detected", "X", "#d62728", "#7f0000"),
}


def _outcome(item: dict[str, Any], has_station: bool) -> str:
    if item.get("collected"):
        return "unloaded" if item.get("unloaded") or not has_station else "collected"
    return "found" if item.get("detected") else "missed"


def _corners(fp: Footprint) -> np.ndarray:
    c, s = math.cos(fp.yaw), math.sin(fp.yaw)
    local = [(fp.hx, fp.hy), (-fp.hx, fp.hy), (-fp.hx, -fp.hy), (fp.hx, -fp.hy)]
    return np.array([(fp.x + c * a - s * b, fp.y + s * a + c * b) for a, b in local])


def save(fig: Any, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def _draw_coverage(ax: Any, trace: Any) -> None:
    cov = trace.coverage() if trace is not None else None
    if cov is None:
        return
    xs, ys, seen, candidate = cov
    shown = np.where(seen & candidate, 1.0, np.where(candidate, 0.0, np.nan))
    res = float(xs[1] - xs[0]) if len(xs) > 1 else 0.25
    extent = (xs[0] - res / 2, xs[-1] + res / 2, ys[0] - res / 2, ys[-1] + res / 2)
    cmap = matplotlib.colors.ListedColormap(["#f2f2f2", "#cfe3f7"])
    ax.imshow(shown, origin="lower", extent=extent, cmap=cmap, vmin=0, vmax=1, zorder=0)


def _draw_path(ax: Any, trace: Any, fig: Any) -> None:
    path = trace.path() if trace is not None else np.zeros((0, 2))
    if len(path) < 2:
        return
    seg = np.stack([path[:-1], path[1:]], axis=1)
    lc = LineCollection(seg, cmap="viridis", linewidths=2.0, zorder=3)
    lc.set_array(np.asarray(trace.t[1:], float))
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, fraction=0.035, pad=0.02, label="simulated time [s]")
    ax.plot(*path[0], marker="*", ms=14, color="k", zorder=5, label="start")
    x, y, yaw = trace.pose[-1]
    ax.annotate(
        "",
        (x + 0.35 * math.cos(yaw), y + 0.35 * math.sin(yaw)),
        (x, y),
        arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.5},
        zorder=6,
    )


def run_map(path: Path, scenario: Any, report: dict[str, Any], trace: Any = None) -> Path:
    """The map of one run (`report` of `run.run_scenario`, `trace` its `RunTrace`), with the
    scenario's area to clean dashed."""
    cfg = scenario.scene
    fig, ax = plt.subplots(figsize=(9, 6.5))
    _draw_coverage(ax, trace)
    prints = footprints(cfg.obstacles, cfg.station)
    for k, fp in enumerate(prints):
        is_station = cfg.station is not None and k == len(prints) - 1
        colour = "#f0a030" if is_station else "#9e8b78"
        ax.add_patch(Polygon(_corners(fp), closed=True, fc=colour, ec="k", lw=0.8, zorder=2))
        if is_station:
            ax.text(fp.x, fp.y, "station", ha="center", va="center", fontsize=9, zorder=7)
    area = getattr(scenario, "search_area", None)  # `mission.area.Area`
    if area is not None:
        ax.add_patch(
            Polygon(
                area.vertices,
                closed=True,
                fill=False,
                ec="#2c7a2c",
                ls="--",
                lw=1.2,
                zorder=3,
                label=f"area to clean ({area.m2:.1f} m^2)",
            )
        )
    _draw_path(ax, trace, fig)
    has_station = cfg.station is not None
    seen_labels: set[str] = set()
    for lt, item in zip(cfg.litter, report.get("items", []), strict=False):
        key = _outcome(item, has_station)
        label, marker, face, edge = OUTCOMES[key]
        ax.scatter(
            lt.x,
            lt.y,
            marker=marker,
            s=110,
            facecolors=face,
            edgecolors=edge,
            linewidths=1.8,
            zorder=8,
            label=None if label in seen_labels else label,
        )
        seen_labels.add(label)
    tracks = trace.tracks() if trace is not None else []
    if tracks:
        tx, ty = [t[0] for t in tracks], [t[1] for t in tracks]
        ax.scatter(tx, ty, marker="+", s=60, c="k", zorder=9, label="robot's estimate")
    ax.plot([], [], color="#cfe3f7", lw=8, label="ground the camera covered")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"{report.get('scenario', '')}: {report.get('success', 0)}/{report.get('total', 0)} "
        f"items collected and unloaded, {report.get('sim_time_s', 0)} s simulated, "
        f"final state {report.get('final_state', '')}",
        fontsize=10,
    )
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    ax.grid(alpha=0.3)
    return save(fig, path)


def benchmark(path: Path, result: dict[str, Any], cycles: dict[str, Sequence[float]]) -> Path:
    """Per suite: items' success and collection rates (bars) and every collected item's
    cycle time (`cycles`: suite -> seconds)."""
    names = list(result)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    x = np.arange(len(names))
    succ = [result[n]["items_success_rate"] or 0.0 for n in names]
    coll = [result[n]["items_collected_rate"] or 0.0 for n in names]
    a1.bar(x - 0.18, coll, 0.34, label="collected", color="#9ecae1")
    a1.bar(x + 0.18, succ, 0.34, label="collected and unloaded", color="#3182bd")
    for k, n in enumerate(names):
        r = result[n]
        a1.text(k - 0.18, coll[k] + 0.02, f"{coll[k]:.2f}", ha="center", fontsize=9)
        a1.text(k + 0.18, succ[k] + 0.02, f"{succ[k]:.2f}", ha="center", fontsize=9)
        a1.text(k, -0.12, f"{r['scenarios']} scenarios, {r['items']} items", ha="center", size=8)
    a1.set_xticks(x, names)
    a1.set_xlim(-0.7, len(names) - 0.3)
    a1.set_ylim(0, 1.25)
    a1.set_ylabel("share of items")
    a1.set_title("items per suite")
    a1.legend(fontsize=8, loc="upper center", ncols=2)
    data = [list(cycles.get(n, [])) for n in names]
    if any(data):
        a2.boxplot([d or [np.nan] for d in data], positions=x, widths=0.5, showfliers=False)
        rng = np.random.default_rng(0)  # jitter of the dots only
        for k, d in enumerate(data):
            a2.scatter(k + rng.uniform(-0.12, 0.12, len(d)), d, s=14, alpha=0.7, zorder=3)
    a2.set_xticks(x, names)
    a2.set_xlim(-0.7, len(names) - 0.3)
    a2.set_ylabel("cycle time [s] (target chosen to item in the cabinet)")
    a2.set_title("cycle time per collected item")
    for ax in (a1, a2):
        ax.grid(axis="y", alpha=0.3)
    return save(fig, path)
