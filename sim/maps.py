"""Top-down maps of a scenario: terrain classes, obstacle footprints, route and driven paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Patch, Polygon

from parce_bench.sim.scenarios import Scenario
from parce_bench.sim.terrain import CLASS_NAMES, Terrain

#: One colour per ID class, in CLASS_NAMES order.
CLASS_COLORS = (
    "#e8e2c8",  # sunny_smooth
    "#8d96a8",  # gray_smooth
    "#c9b98a",  # sunny_bumpy
    "#5f6878",  # gray_bumpy
    "#f3d9a4",  # light_crater
    "#2b2f3a",  # dark_crater
    "#b5651d",  # crater_edge
    "#6b8e23",  # hill
)


def plot_top_down(
    terrain: Terrain,
    scenario: Scenario | None = None,
    ax: Axes | None = None,
    trajectories: list[np.ndarray] | None = None,
    margin_m: float = 8.0,
) -> Axes:
    """Draw the class map, obstacles, start, waypoints and driven ``(N, 2+)`` trajectories.

    With a scenario the view is cropped to its route plus ``margin_m``. Without ``ax`` a new
    figure is made (pyplot-free, so no display is needed): save it with ``ax.figure.savefig``.
    """
    if ax is None:
        ax = Figure(figsize=(7, 5.5), layout="constrained").add_subplot()
    cmap = ListedColormap(CLASS_COLORS)
    ax.imshow(
        terrain.class_map,
        origin="lower",
        extent=terrain.extent,
        cmap=cmap,
        vmin=-0.5,
        vmax=len(CLASS_NAMES) - 0.5,
        interpolation="nearest",
    )
    handles = [Patch(color=c, label=n) for c, n in zip(CLASS_COLORS, CLASS_NAMES, strict=True)]
    if scenario is not None:
        for obstacle in scenario.obstacles:
            ax.add_patch(Polygon(obstacle.footprint(), closed=True, color="red", alpha=0.9))
        route = np.array([scenario.start[:2], *scenario.waypoints])
        ax.plot(route[:, 0], route[:, 1], "w--", lw=1, label="straight route")
        ax.plot(*scenario.start[:2], "o", color="white", mec="k", label="start")
        for i, (x, y) in enumerate(scenario.waypoints):
            ax.add_patch(Circle((x, y), scenario.goal_radius, fill=False, color="cyan", lw=1.5))
            ax.annotate(str(i), (x, y), color="cyan", ha="center", va="center")
        low = route.min(axis=0) - margin_m
        high = route.max(axis=0) + margin_m
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_title(f"{scenario.name} (time limit {scenario.time_limit:.0f} s)")
        handles.append(Patch(color="red", label="unfamiliar obstacle"))
    for trajectory in trajectories or []:
        ax.plot(trajectory[:, 0], trajectory[:, 1], lw=1.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    return ax


def save_scenario_map(terrain: Terrain, scenario: Scenario, path: str | Path) -> Path:
    """Write the top-down map of a scenario as a PNG."""
    ax = plot_top_down(terrain, scenario)
    ax.figure.savefig(path, dpi=110)
    return Path(path)
