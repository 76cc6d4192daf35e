"""The safe manoeuvre: back up at half the top speed, then turn in place.

The turn goes toward the image half with more competency. When neither half offers any
competent pixel (the whole map is low) — or there is no map — the rover keeps turning the
way it turned last time, so repeated safe responses sweep the view round instead of rocking
back and forth; with no previous turn it turns toward the goal. (The reference turned right
whenever the map was all zero.)
"""

from __future__ import annotations

import numpy as np

from parce_bench.interfaces import Plan

from .dynamics import Dynamics

LEFT, RIGHT = 1.0, -1.0  # signs of ω: positive turns left (counter-clockwise)


def safe_turn_direction(
    competency_map: np.ndarray | None,
    threshold: float,
    previous: float | None,
    goal_side: float,
) -> float:
    """``LEFT`` (+1) or ``RIGHT`` (−1) for the turn of the safe manoeuvre.

    Args:
        competency_map: ``(H, W)`` map, or None when the planner has none.
        threshold: competency below this counts as low.
        previous: direction of the previous safe turn, None if there was none.
        goal_side: sign of the goal's bearing relative to the heading (+ = left).
    """
    fallback = previous if previous is not None else (LEFT if goal_side >= 0 else RIGHT)
    if competency_map is None or not (competency_map >= threshold).any():
        return fallback
    half = competency_map.shape[1] // 2
    left, right = competency_map[:, :half].mean(), competency_map[:, -half:].mean()
    if np.isclose(left, right):
        return fallback
    return LEFT if left > right else RIGHT  # image column 0 is the rover's left


def safe_manoeuvre(
    state: np.ndarray,
    dynamics: Dynamics,
    direction: float,
    top_speed: float = 0.8,
    turn_rate: float = 0.4,
    backup_time: float = 1.0,
    turn_time: float = 1.0,
) -> Plan:
    """Back up at ``top_speed / 2`` for ``backup_time``, then turn in place for ``turn_time``."""
    backup_steps = round(backup_time / dynamics.dt)
    turn_steps = round(turn_time / dynamics.dt)
    commands = np.zeros((backup_steps + turn_steps, 2))
    commands[:backup_steps, 0] = -top_speed / 2.0
    commands[backup_steps:, 1] = direction * turn_rate
    states = dynamics.rollout(state, commands[None])[0]
    return Plan(states=states, commands=commands, safe_response=True, info={"turn": direction})
