"""How much farther the waypoint is round remembered unfamiliar ground than straight ahead.

The paper's path cost looks only at where a 6 s path ends, so when a wide obstacle (the
ladder sets) stands between the rover and the waypoint, the cheapest paths keep heading at
its middle until the footprint check finally drops them a couple of metres short — too close
to turn round it inside the camera's 75° view. :func:`detour_lengths` gives each path's end
the extra way to the waypoint forced by the remembered cells (:mod:`.memory`), from one
Dijkstra pass on the memory's grid; the planner adds it to the path cost, so the rover turns
toward the open side as soon as the obstacle is remembered. With nothing in the way the
extra way is 0 and the cost is the paper's.
"""

from __future__ import annotations

import numpy as np
from skimage.graph import MCP_Geometric

from .memory import inflated_grid


def detour_lengths(
    cells: np.ndarray,
    cell: float,
    radius: float,
    goal: np.ndarray,
    ends: np.ndarray,
    margin: float = 5.0,
) -> np.ndarray:
    """Extra metres from each path end to ``goal`` round the inflated remembered cells.

    Args:
        cells: remembered cells ``(M, 2)`` (grid indices, ``floor(xy / cell)``).
        cell: grid size in metres.
        radius: inflation of every cell (the rover's half width plus clearance).
        goal: the waypoint ``(2,)``.
        ends: path end points ``(N, 2)``.
        margin: metres of grid around the ends and the goal, room for the way round.

    Returns:
        ``(N,)`` shortest way round minus the way with no cells at all, both on the same
        8-connected grid (so the grid's own metric error cancels). 0 when no cells are near,
        when the goal is walled in, or for an end inside an inflated cell.
    """
    ends = np.asarray(ends, dtype=np.float64)
    if len(cells) == 0:
        return np.zeros(len(ends))
    pad = int(np.ceil(margin / cell))
    end_cells = np.floor(ends / cell).astype(np.int64)
    goal_cell = np.floor(np.asarray(goal, dtype=np.float64) / cell).astype(np.int64)
    corners = np.vstack([end_cells, goal_cell])
    cover = np.vstack([corners.min(axis=0) - pad, corners.max(axis=0) + pad])
    blocked, low = inflated_grid(np.asarray(cells, dtype=np.int64), cover, radius, cell)
    goal_index = tuple(goal_cell - low)
    blocked[goal_index] = False  # a waypoint on remembered ground must still be reachable
    costs = np.where(blocked, np.inf, 1.0)
    to_goal, _ = MCP_Geometric(costs).find_costs([goal_index])
    steps = np.abs(end_cells - goal_cell)
    free = steps.max(axis=1) + (np.sqrt(2.0) - 1.0) * steps.min(axis=1)  # octile distance
    extra = (to_goal[tuple((end_cells - low).T)] - free) * cell
    return np.where(np.isfinite(extra), np.maximum(extra, 0.0), 0.0)
