"""Stall detection from odometry: the rover pushed against something it did not see.

A competency map can miss an obstacle (a grey rung, a suit as light as the regolith); the
rover then drives into it and, with the paper's planners, keeps choosing the same forward
path against it until the time limit — the collision is counted, and so is a timeout. A
real rover notices that its wheels turn but it does not move. :class:`StallDetector`
compares, at each replan, how far the rover moved since the last plan with how far that
plan would have taken it; when it moved less than ``ratio`` of that, the planner treats the
ground just ahead of the bumper as blocked (remembered like unfamiliar ground) and backs away.
"""

from __future__ import annotations

import numpy as np

from .projection import ground_box


class StallDetector:
    """Remembers the last drive's start and planned end; says whether the rover stalled.

    Args:
        ratio: a drive that covered less than this share of its planned distance stalled.
        min_planned: drives planned shorter than this (m) are never judged (creeping on
            purpose is not a stall).
    """

    def __init__(self, ratio: float = 0.25, min_planned: float = 0.5) -> None:
        if not 0 < ratio < 1 or min_planned <= 0:
            raise ValueError(
                "StallDetector needs 0 < ratio < 1 and min_planned > 0, got "
                f"{ratio}, {min_planned}."
            )
        self.ratio, self.min_planned = ratio, min_planned
        self.reset()

    def reset(self) -> None:
        """Nothing to compare with (a new trial, or after a safe manoeuvre)."""
        self.start: np.ndarray | None = None
        self.planned_end: np.ndarray | None = None
        self.goal: np.ndarray | None = None

    def expect(self, start: np.ndarray, planned_end: np.ndarray, goal: np.ndarray) -> None:
        """A drive from ``start`` toward ``planned_end`` (world x, y) begins now."""
        self.start = np.array(start[:2], dtype=np.float64)
        self.planned_end = np.array(planned_end[:2], dtype=np.float64)
        self.goal = np.array(goal[:2], dtype=np.float64)

    def stalled(self, position: np.ndarray, goal: np.ndarray) -> bool:
        """Whether the rover, now at ``position``, fell short of the last drive.

        A new waypoint ends the drive early on purpose, so a changed ``goal`` never counts.
        """
        if self.start is None or not np.allclose(goal[:2], self.goal):
            return False
        planned = float(np.hypot(*(self.planned_end - self.start)))
        moved = float(np.hypot(*(np.asarray(position[:2]) - self.start)))
        return planned >= self.min_planned and moved < self.ratio * planned


def ground_ahead(state: np.ndarray, length: float, width: float, depth: float = 0.4) -> np.ndarray:
    """World points ``(M, 2)`` covering ``depth`` m of ground in front of the bumper."""
    return ground_box(state, length / 2, length / 2 + depth, width, along=5, across=5)
