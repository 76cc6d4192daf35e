"""The rover: pybullet_data's Husky under physics, driven by (v, ω) through its wheel motors.

The Husky is skid-steered: each side's wheels turn at ``(v ∓ ω · track_eff / 2) / r``. Wheels
slip sideways when the rover turns, so the effective track ``track_eff`` is wider than the
geometric one (``track_slip_factor``), and how much they slip depends on the ground. Like the
real Husky's velocity controller (which closes the loop on odometry), an integral term on the
measured speed and yaw rate makes the achieved (v, ω) follow the command on any ground.

The rover ground frame is the URDF's ``base_footprint`` (on the ground under the rover's
centre, x forward, z up) — the frame the :class:`~parce_bench.camera.CameraModel`
mount is given in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data

from parce_bench.sim.native_output import native_output_silenced

HUSKY_URDF = "husky/husky.urdf"
WHEEL_JOINTS = ("front_left_wheel", "rear_left_wheel", "front_right_wheel", "rear_right_wheel")


@dataclass(frozen=True)
class RoverConfig:
    """Drive parameters.

    Attributes:
        wheel_torque: maximum motor torque per wheel (N·m); limits acceleration.
        track_slip_factor: effective skid-steer track / geometric track.
        integral_gain: gain (1/s) of the integral feedback on speed and yaw rate.
        max_correction: bound of the integral correction (m/s and rad/s).
        rollover_tilt_deg: the rover counts as rolled over beyond this tilt from upright.
    """

    wheel_torque: float = 60.0
    track_slip_factor: float = 1.7
    integral_gain: float = 4.0
    max_correction: float = 1.0
    rollover_tilt_deg: float = 60.0

    def __post_init__(self) -> None:
        for name in ("wheel_torque", "track_slip_factor"):
            if not getattr(self, name) > 0:
                raise ValueError(f"rover {name} must be positive, got {getattr(self, name)}.")
        for name in ("integral_gain", "max_correction"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"rover {name} must be ≥ 0, got {getattr(self, name)}.")
        if not 0 < self.rollover_tilt_deg <= 180:
            raise ValueError(
                f"rover rollover_tilt_deg must be in (0, 180], got {self.rollover_tilt_deg}."
            )


class Rover:
    """A Husky in a PyBullet client (``visuals``: load its meshes for rendering).

    Attributes:
        body: the PyBullet body id.
        length, width: extent (m) of the URDF's collision geometry (chassis and wheels).
        wheel_radius, track: wheel radius and distance between left and right wheels (m).
    """

    def __init__(self, client: p, config: RoverConfig, visuals: bool = False) -> None:
        self.client = client
        self.config = config
        client.setAdditionalSearchPath(pybullet_data.getDataPath())
        # The mast camera never sees the Husky itself, but TinyRenderer would still draw its
        # meshes (and their shadows) in every frame — about 10 ms — so visuals are optional.
        flags = 0 if visuals else p.URDF_IGNORE_VISUAL_SHAPES
        with native_output_silenced():  # b3Warnings about the URDF's inertia-less links
            self.body = client.loadURDF(HUSKY_URDF, [0.0, 0.0, 0.0], flags=flags)
        names = {
            client.getJointInfo(self.body, j)[1].decode(): j
            for j in range(client.getNumJoints(self.body))
        }
        self.wheels = [names[name] for name in WHEEL_JOINTS]
        self.length, self.width, self.wheel_radius, self.track = self._measure()
        self._command = (0.0, 0.0)  # commanded (v, ω)
        self._correction = (0.0, 0.0)  # integral feedback on (v, ω)
        # state(), update() and touching() run at every physics sub-step; pybullet_utils'
        # BulletClient builds a new partial for each attribute access, so bind them once.
        self._read_pose = client.getBasePositionAndOrientation
        self._read_velocity = client.getBaseVelocity
        self._read_contacts = client.getContactPoints
        self._set_motors = client.setJointMotorControlArray

    def _measure(self) -> tuple[float, float, float, float]:
        """Size of the collision geometry, measured at the origin with zero yaw."""
        links = range(-1, self.client.getNumJoints(self.body))
        boxes = [
            np.array(self.client.getAABB(self.body, link))
            for link in links
            if self.client.getCollisionShapeData(self.body, link)
        ]
        low = np.min([box[0] for box in boxes], axis=0)
        high = np.max([box[1] for box in boxes], axis=0)
        wheel = np.array(self.client.getAABB(self.body, self.wheels[0]))
        left = self.client.getLinkState(self.body, self.wheels[0])[4]
        right = self.client.getLinkState(self.body, self.wheels[2])[4]
        radius = float(wheel[1, 2] - wheel[0, 2]) / 2.0
        return float(high[0] - low[0]), float(high[1] - low[1]), radius, abs(left[1] - right[1])

    def place(self, x: float, y: float, z: float, yaw: float) -> None:
        """Put the rover at rest with its ground frame at (x, y, z), heading ``yaw`` (rad)."""
        orientation = p.getQuaternionFromEuler([0.0, 0.0, yaw])
        self.client.resetBasePositionAndOrientation(self.body, [x, y, z], orientation)
        self.client.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        for joint in range(self.client.getNumJoints(self.body)):
            self.client.resetJointState(self.body, joint, 0.0, 0.0)
        self._correction = (0.0, 0.0)
        self.drive(0.0, 0.0)

    def drive(self, v: float, omega: float) -> None:
        """Command forward speed ``v`` (m/s) and yaw rate ``omega`` (rad/s)."""
        self._command = (float(v), float(omega))
        self._set_wheels()

    def update(self, dt: float) -> np.ndarray:
        """Integrate the speed and yaw-rate errors over a physics step of ``dt`` seconds.

        Returns the :meth:`state` it read (the state after that physics step).
        """
        state = self.state()
        gain, bound = self.config.integral_gain * dt, self.config.max_correction
        # Plain floats, not numpy 2-vectors: numpy's per-call overhead was 40 µs of every
        # sub-step (the same values: float64 arithmetic either way).
        self._correction = tuple(
            min(bound, max(-bound, correction + gain * (command - float(measured))))
            for correction, command, measured in zip(
                self._correction, self._command, state[3:5], strict=True
            )
        )
        self._set_wheels()
        return state

    def _set_wheels(self) -> None:
        v = self._command[0] + self._correction[0]
        omega = self._command[1] + self._correction[1]
        half_track = 0.5 * self.track * self.config.track_slip_factor
        left = (v - omega * half_track) / self.wheel_radius
        right = (v + omega * half_track) / self.wheel_radius
        self._set_motors(
            self.body,
            self.wheels,
            p.VELOCITY_CONTROL,
            targetVelocities=[left, left, right, right],
            forces=[self.config.wheel_torque] * 4,
        )

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and 3×3 rotation of the rover ground frame."""
        position, orientation = self.client.getBasePositionAndOrientation(self.body)
        rotation = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        return np.array(position), rotation

    def state(self) -> np.ndarray:
        """``[x, y, θ, v, ω]``: position, heading, forward speed and yaw rate."""
        position, orientation = self._read_pose(self.body)
        linear, angular = self._read_velocity(self.body)
        # Row-major 3×3 rotation: forward is column 0 (m[0], m[3], m[6]), up column 2. In
        # plain floats, atan2 and the dot products may differ from numpy's in the last float64
        # bit, never in the float32 state (300,000 random poses each, and trial digests, compared).
        m = p.getMatrixFromQuaternion(orientation)
        heading = math.atan2(m[3], m[0])
        speed = linear[0] * m[0] + linear[1] * m[3] + linear[2] * m[6]
        yaw_rate = angular[0] * m[2] + angular[1] * m[5] + angular[2] * m[8]
        return np.array([position[0], position[1], heading, speed, yaw_rate], dtype=np.float32)

    def rolled_over(self) -> bool:
        """Whether the rover tilts more than ``rollover_tilt_deg`` from upright."""
        _, rotation = self.pose()
        return bool(rotation[2, 2] < np.cos(np.radians(self.config.rollover_tilt_deg)))

    def touching(self, bodies: frozenset[int]) -> bool:
        """Whether the rover touches any of ``bodies`` after the last physics step."""
        return any(c[2] in bodies for c in self._read_contacts(bodyA=self.body))
