"""Random command sequences of the reference's three families, drawn all at once.

Each of the N sequences of H steps is, with equal chance:

* **straight**: a constant speed ``v ~ U[v_min, v_max]``, no turning;
* **arc**: constant ``v ~ U[v_min, v_max]`` and ``ω ~ U[−ω_max, ω_max]``;
* **turn then arc**: turn in place at ±ω_max for ``turn_steps``, then an arc of random speed
  whose turn rate has the opposite sign (so the rover side-steps an obstacle ahead).
"""

from __future__ import annotations

import numpy as np

FAMILIES = ("straight", "arc", "turn_then_arc")


def sample_commands(
    rng: np.random.Generator,
    n_paths: int,
    horizon: int,
    v_range: tuple[float, float] = (0.0, 0.8),
    omega_max: float = 0.4,
    turn_steps: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw ``n_paths`` command sequences.

    Returns:
        commands ``(N, H, 2)`` of [v, ω] and the family index ``(N,)`` into :data:`FAMILIES`.
    """
    if n_paths < 1 or horizon < 1:
        raise ValueError(f"Need n_paths ≥ 1 and horizon ≥ 1, got {n_paths} and {horizon}.")
    v_min, v_max = v_range
    if not v_min <= v_max or omega_max < 0:
        raise ValueError(f"Bad sampler bounds: v_range={v_range}, omega_max={omega_max}.")
    turn_steps = min(max(turn_steps, 0), horizon)
    family = rng.integers(0, len(FAMILIES), size=n_paths)
    speed = rng.uniform(v_min, v_max, size=n_paths)
    rate = rng.uniform(-omega_max, omega_max, size=n_paths)
    rate[family == 0] = 0.0

    commands = np.empty((n_paths, horizon, 2))
    commands[:, :, 0] = speed[:, None]
    commands[:, :, 1] = rate[:, None]

    turning = family == 2
    side = rng.choice([-1.0, 1.0], size=n_paths)
    turn_then = np.where(turning, side, 0.0)
    commands[turning, :turn_steps, 0] = 0.0
    commands[turning, :turn_steps, 1] = (turn_then * omega_max)[turning, None]
    # the arc after the turn bends back the other way
    commands[turning, turn_steps:, 1] = (-turn_then * np.abs(rate))[turning, None]
    return commands, family
