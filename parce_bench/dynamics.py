"""The reference vehicle model: a unicycle whose speeds follow the commands with a lag.

State ``[x, y, θ, v, ω]``, command ``[v_cmd, ω_cmd]``, time step ``dt``::

    x⁺ = x + dt·v·cos θ      y⁺ = y + dt·v·sin θ      θ⁺ = θ + dt·ω
    v⁺ = (1 − α)·v + α·v_cmd          ω⁺ = (1 − β)·ω + β·ω_cmd

Velocities are **signed** (backing up is v < 0; the reference code fitted and tracked |v|).
Roll-outs are vectorised over any number of command sequences: the two speed lags are
first-order linear filters (``scipy.signal.lfilter``) and heading and position are cumulative
sums, so there is no Python loop over paths or steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATE_DIM = 5
COMMAND_DIM = 2


@dataclass(frozen=True)
class Dynamics:
    """The reference model with lag factors ``alpha`` (linear) and ``beta`` (turn rate)."""

    alpha: float = 0.26
    beta: float = 0.35
    dt: float = 0.1

    def __post_init__(self) -> None:
        for name in ("alpha", "beta"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"Dynamics.{name} must be in (0, 1], got {value}.")
        if self.dt <= 0:
            raise ValueError(f"Dynamics.dt must be > 0, got {self.dt}.")

    def step(self, states: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """One step for states ``(..., 5)`` under commands ``(..., 2)``."""
        states = np.asarray(states, dtype=np.float64)
        commands = np.asarray(commands, dtype=np.float64)
        x, y, theta, v, w = np.moveaxis(states, -1, 0)
        return np.stack(
            [
                x + self.dt * v * np.cos(theta),
                y + self.dt * v * np.sin(theta),
                theta + self.dt * w,
                (1 - self.alpha) * v + self.alpha * commands[..., 0],
                (1 - self.beta) * w + self.beta * commands[..., 1],
            ],
            axis=-1,
        )

    def rollout(self, state: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """States ``(N, K + 1, 5)`` of command sequences ``(N, K, 2)`` from ``state``.

        ``state`` is one state ``(5,)`` shared by all sequences or one per sequence ``(N, 5)``.
        """
        commands = np.asarray(commands, dtype=np.float64)
        if commands.ndim != 3 or commands.shape[-1] != COMMAND_DIM:
            raise ValueError(f"commands must be shaped (N, K, 2), got {commands.shape}.")
        n, k = commands.shape[:2]
        start = np.broadcast_to(np.asarray(state, dtype=np.float64), (n, STATE_DIM))
        v = self._lag(commands[..., 0], start[:, 3], self.alpha)  # v_1 .. v_K
        w = self._lag(commands[..., 1], start[:, 4], self.beta)
        v_all = np.concatenate([start[:, 3:4], v], axis=1)  # v_0 .. v_K
        w_all = np.concatenate([start[:, 4:5], w], axis=1)
        theta = start[:, 2:3] + self.dt * np.concatenate(
            [np.zeros((n, 1)), np.cumsum(w_all[:, :k], axis=1)], axis=1
        )
        # position k+1 uses the speed and heading of step k
        dx = self.dt * v_all[:, :k] * np.cos(theta[:, :k])
        dy = self.dt * v_all[:, :k] * np.sin(theta[:, :k])
        x = start[:, 0:1] + np.concatenate([np.zeros((n, 1)), np.cumsum(dx, axis=1)], axis=1)
        y = start[:, 1:2] + np.concatenate([np.zeros((n, 1)), np.cumsum(dy, axis=1)], axis=1)
        return np.stack([x, y, theta, v_all, w_all], axis=-1)

    @staticmethod
    def _lag(command: np.ndarray, start: np.ndarray, gain: float) -> np.ndarray:
        """s_{k+1} = (1 − gain)·s_k + gain·u_k for every row, as a linear filter."""
        # imported on use: scipy.signal takes ~1.5 s to import, which a config check never needs
        from scipy.signal import lfilter

        initial = ((1 - gain) * start)[:, None]
        out, _ = lfilter([gain], [1.0, -(1.0 - gain)], command, axis=1, zi=initial)
        return out

    def jacobians(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linearisation ``A_k (K, 5, 5)``, ``B (5, 2)`` about reference states ``(K, 5)``.

        Unlike the paper's A_k (which freezes the heading), this keeps the heading column
        ∂(x, y)/∂θ = dt·v·(−sin θ, cos θ): without it a lateral error is uncontrollable.
        """
        states = np.asarray(states, dtype=np.float64)
        theta, v = states[:, 2], states[:, 3]
        a = np.tile(np.eye(STATE_DIM), (len(states), 1, 1))
        a[:, 0, 2] = -self.dt * v * np.sin(theta)
        a[:, 1, 2] = self.dt * v * np.cos(theta)
        a[:, 0, 3] = self.dt * np.cos(theta)
        a[:, 1, 3] = self.dt * np.sin(theta)
        a[:, 2, 4] = self.dt
        a[:, 3, 3] = 1 - self.alpha
        a[:, 4, 4] = 1 - self.beta
        b = np.zeros((STATE_DIM, COMMAND_DIM))
        b[3, 0], b[4, 1] = self.alpha, self.beta
        return a, b


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into [−π, π)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi
