"""A short memory of unfamiliar ground, so an obstacle still counts after it leaves the view.

The paper's planners see only the current frame. Passing an obstacle turns it out of the
camera's view; the next replan then finds every path "competent" and heads straight back
toward the goal — into the obstacle, or into a loop of seeing it, turning away and turning
back that eats the time limit. :class:`GroundMemory` keeps the ground points of low-competency
pixels (flat-ground projection of the regional map) in world coordinates for a number of
replans, on a grid of ``cell`` metres; a path whose centre line comes within ``radius`` of a
remembered cell is dropped like a path over low competency.

A pixel that shows an upright object sees, on flat ground, a point at or behind the object's
base, so remembered cells mark the object and the ground it hides — never ground in front of
it. Only pixels whose ground point lies within the planner's ``memory_range`` metres are
remembered: far away, a pixel covers metres of ground.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_dilation


class GroundMemory:
    """World cells seen with low competency, and when they were last seen.

    Args:
        replans: how many replans a cell stays remembered (0 = no memory, the paper).
        cell: grid size in metres.
    """

    def __init__(self, replans: int, cell: float = 0.2) -> None:
        if replans < 0 or cell <= 0:
            raise ValueError(f"GroundMemory needs replans ≥ 0 and cell > 0, got {replans}, {cell}.")
        self.replans, self.cell = replans, cell
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new trial)."""
        self.last_seen: dict[tuple[int, int], int] = {}
        self.now = 0

    def tick(self) -> None:
        """One replan has passed; cells older than ``replans`` are forgotten."""
        self.now += 1
        self.last_seen = {c: t for c, t in self.last_seen.items() if self.now - t < self.replans}

    def remember(self, points: np.ndarray) -> None:
        """Mark world points ``(M, 2)`` as unfamiliar ground, seen now."""
        if self.replans == 0 or len(points) == 0:
            return
        cells = np.unique(np.floor(np.asarray(points) / self.cell).astype(np.int64), axis=0)
        self.last_seen.update(((int(i), int(j)), self.now) for i, j in cells)

    def __len__(self) -> int:
        return len(self.last_seen)

    def holds_any(self, points: np.ndarray) -> bool:
        """Whether any world point ``(M, 2)`` lies in a remembered cell."""
        cells = np.floor(np.asarray(points) / self.cell).astype(np.int64)
        return any((int(i), int(j)) in self.last_seen for i, j in cells)

    def cells(self, keep_clear: np.ndarray | None = None, radius: float = 0.0) -> np.ndarray:
        """Remembered cells ``(M, 2)`` (grid indices ``floor(xy / cell)``), without those
        within ``radius`` of ``keep_clear`` when given."""
        cells = np.array(list(self.last_seen), dtype=np.int64).reshape(-1, 2)
        if keep_clear is None:
            return cells
        centres = (cells + 0.5) * self.cell
        return cells[np.hypot(*(centres - keep_clear).T) > radius]

    def blocked(self, paths_xy: np.ndarray, radius: float, keep_clear: np.ndarray) -> np.ndarray:
        """Whether each path ``(N, K + 1, 2)`` passes within ``radius`` of a remembered cell.

        Cells within ``radius`` of ``keep_clear`` (the rover's own position) are ignored: the
        rover cannot leave the ground it stands on, and must not freeze because of it.
        """
        cells = self.cells(keep_clear, radius)
        if len(cells) == 0:
            return np.zeros(len(paths_xy), dtype=bool)
        # a dense local grid over the paths, dilated by the radius: one lookup per path point
        path_cells = np.floor(paths_xy / self.cell).astype(np.int64)
        grid, low = inflated_grid(cells, path_cells.reshape(-1, 2), radius, self.cell)
        index = path_cells - low
        return grid[index[..., 0], index[..., 1]].any(axis=1)


def inflated_grid(
    cells: np.ndarray, cover: np.ndarray, radius: float, cell: float
) -> tuple[np.ndarray, np.ndarray]:
    """A boolean grid over the cells ``cover (P, 2)`` (plus ``radius``) with every cell of
    ``cells (M, 2)`` inflated to a disk of ``radius`` metres; returns it and its lowest index."""
    reach = int(np.ceil(radius / cell))
    low = cover.min(axis=0) - reach
    high = cover.max(axis=0) + reach
    inside = np.all((cells >= low) & (cells <= high), axis=1)
    grid = np.zeros(tuple(high - low + 1), dtype=bool)
    grid[tuple((cells[inside] - low).T)] = True
    offsets = np.arange(-reach, reach + 1) * cell
    disk = np.hypot(*np.meshgrid(offsets, offsets)) <= radius
    return binary_dilation(grid, structure=disk), low
