"""The rover's mast camera: one model for rendering, ground truth and path projection.

The simulator renders with the view and projection matrices computed here, and the planners
project paths into the image with the very same intrinsics and extrinsics — no hand-tuned
offsets (the reference code used fixed offsets instead of the camera's extrinsics).

Frames:

* **rover ground frame**: origin on the ground below the rover's centre, x forward, y left,
  z up. The camera mount is given in this frame.
* **camera frame**: x right, y up, z forward (along the optical axis).
* **pixels**: ``u`` = column, ``v`` = row, continuous, pixel ``(r, c)`` covers
  ``[c, c + 1) × [r, r + 1)``; the optical axis hits ``(W / 2, H / 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

#: The default image size ``(height, width)`` of every camera, simulator and profile: the
#: default profile's, chosen by measuring the regional map's ground-level detection against
#: the first run's time (docs/results/image_size.md).
DEFAULT_IMAGE_SIZE = (48, 64)


@dataclass(frozen=True)
class CameraModel:
    """Pinhole camera with PyBullet's vertical field of view.

    Args:
        width, height: image size in pixels.
        fov_y_deg: vertical field of view in degrees.
        near, far: clipping planes in metres.
        mount_forward, mount_left, mount_up: camera position in the rover ground frame (m).
        pitch_deg: downward tilt of the optical axis (positive looks down).
        body_roll, body_pitch: attitude (rad) of the rover body relative to the frame that
            points are given in — PyBullet's roll and pitch (``R = Rz(yaw) Ry(pitch)
            Rx(roll)``; pitch > 0 is nose down). 0 for rendering, which passes the body's
            full rotation; :meth:`levelled` sets them so that the planner can project into a
            frame taken while the rover stood on a slope (:mod:`planners.projection`).
    """

    width: int = DEFAULT_IMAGE_SIZE[1]
    height: int = DEFAULT_IMAGE_SIZE[0]
    fov_y_deg: float = 60.0
    near: float = 0.05
    far: float = 60.0
    mount_forward: float = 0.35
    mount_left: float = 0.0
    mount_up: float = 0.9
    pitch_deg: float = 12.0
    body_roll: float = 0.0
    body_pitch: float = 0.0

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValueError(
                f"Image size {self.height}×{self.width} is too small to render; use at least 16×16."
            )
        if not 1.0 < self.fov_y_deg < 179.0:
            raise ValueError(f"fov_y_deg must be in (1, 179), got {self.fov_y_deg}.")
        if not 0.0 < self.near < self.far:
            raise ValueError(f"Need 0 < near < far, got near={self.near}, far={self.far}.")

    # --- intrinsics -----------------------------------------------------------------------
    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels)."""
        return (self.height / 2.0) / math.tan(math.radians(self.fov_y_deg) / 2.0)

    @property
    def fov_x_deg(self) -> float:
        return math.degrees(2.0 * math.atan((self.width / 2.0) / self.focal_px))

    def projection_matrix(self) -> list[float]:
        """OpenGL projection matrix, column-major: ``p.computeProjectionMatrixFOV``'s, with the
        principal point shifted by half a pixel to match TinyRenderer's pixel sampling."""
        f = 1.0 / math.tan(math.radians(self.fov_y_deg) / 2.0)
        n, fa = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = f / self.aspect
        m[1, 1] = f
        # TinyRenderer samples pixel (r, c) half a pixel off its centre (at column c and row
        # r + 1 of our convention); this sub-pixel shift of the principal point makes every
        # rendered pixel show the ray through its centre, as project_rover_points assumes
        # (checked in tests/test_sim_env.py against rendered markers and the depth buffer).
        m[0, 2] = 1.0 / self.width
        m[1, 2] = 1.0 / self.height
        m[2, 2] = (fa + n) / (n - fa)
        m[2, 3] = 2.0 * fa * n / (n - fa)
        m[3, 2] = -1.0
        return m.T.ravel().tolist()

    # --- extrinsics -----------------------------------------------------------------------
    def levelled(self, body_rotation: np.ndarray) -> CameraModel:
        """This camera on a rover whose body has world rotation ``body_rotation`` (3×3),
        described in the rover's *level* ground frame (heading kept, roll and pitch removed).

        Flat-ground projections through the result are right on a slope: the mast camera
        pitches with the body (a 3° pitch moves the ground 2.5 m ahead by 5 rows at 96×128).
        """
        rotation = np.asarray(body_rotation, dtype=np.float64)
        if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
            raise ValueError(
                f"body_rotation must be a finite 3×3 rotation matrix, got shape {rotation.shape}."
            )
        pitch = math.asin(float(np.clip(-rotation[2, 0], -1.0, 1.0)))
        roll = math.atan2(float(rotation[2, 1]), float(rotation[2, 2]))
        return replace(self, body_roll=roll, body_pitch=pitch)

    def _tilt(self) -> np.ndarray:
        """Rotation of the rover body in the frame points are given in (Ry(pitch) Rx(roll))."""
        cr, sr = math.cos(self.body_roll), math.sin(self.body_roll)
        cp, sp = math.cos(self.body_pitch), math.sin(self.body_pitch)
        roll = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        pitch = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        return pitch @ roll

    def _axes_in_rover(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Camera right, up and forward axes expressed in the rover ground frame."""
        pitch = math.radians(self.pitch_deg)
        forward = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
        right = np.array([0.0, -1.0, 0.0])
        up = np.cross(right, forward)
        tilt = self._tilt()
        return tilt @ right, tilt @ up, tilt @ forward

    @property
    def mount(self) -> np.ndarray:
        """Camera position in the rover ground frame (tilted with the body)."""
        return self._tilt() @ np.array([self.mount_forward, self.mount_left, self.mount_up])

    def pose_in_world(
        self, rover_position: np.ndarray, rover_rotation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera eye and rotation (columns: right, up, forward) in the world frame.

        Args:
            rover_position: world position of the rover ground frame's origin.
            rover_rotation: 3×3 rotation of the rover ground frame in the world.
        """
        rotation = np.asarray(rover_rotation, dtype=np.float64)
        eye = np.asarray(rover_position, dtype=np.float64) + rotation @ self.mount
        axes = np.stack(self._axes_in_rover(), axis=1)
        return eye, rotation @ axes

    def view_matrix(self, rover_position: np.ndarray, rover_rotation: np.ndarray) -> list[float]:
        """OpenGL view matrix, column-major, as ``p.computeViewMatrix`` gives."""
        eye, rot = self.pose_in_world(rover_position, rover_rotation)
        right, up, forward = rot[:, 0], rot[:, 1], rot[:, 2]
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, -forward
        m[:3, 3] = -m[:3, :3] @ eye
        return m.T.ravel().tolist()

    # --- projection -----------------------------------------------------------------------
    def project_rover_points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project points given in the rover ground frame into the image.

        Args:
            points: ``(..., 3)`` array of (forward, left, up) coordinates in metres.

        Returns:
            ``uv`` of shape ``(..., 2)`` (column, row; continuous) and a boolean ``in_front``
            mask of points in front of the camera (beyond the near plane).
        """
        points = np.asarray(points, dtype=np.float64)
        right, up, forward = self._axes_in_rover()
        rel = points - self.mount
        x_cam, y_cam, z_cam = rel @ right, rel @ up, rel @ forward
        in_front = z_cam > self.near
        safe_z = np.where(in_front, z_cam, 1.0)
        u = self.width / 2.0 + self.focal_px * x_cam / safe_z
        v = self.height / 2.0 - self.focal_px * y_cam / safe_z
        return np.stack([u, v], axis=-1), in_front

    def project_ground_points(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project flat-ground points ``(..., 2)`` (forward, left) of the rover frame."""
        xy = np.asarray(xy, dtype=np.float64)
        points = np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], axis=-1)
        return self.project_rover_points(points)

    def in_image(self, uv: np.ndarray) -> np.ndarray:
        """Whether continuous pixel coordinates fall inside the image."""
        u, v = uv[..., 0], uv[..., 1]
        return (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)

    def pixel_rays(self) -> np.ndarray:
        """Unit rays ``(H, W, 3)`` through each pixel centre, in the rover ground frame."""
        cols = np.arange(self.width) + 0.5
        rows = np.arange(self.height) + 0.5
        uu, vv = np.meshgrid(cols, rows)
        x_cam = (uu - self.width / 2.0) / self.focal_px
        y_cam = -(vv - self.height / 2.0) / self.focal_px
        right, up, forward = self._axes_in_rover()
        rays = x_cam[..., None] * right + y_cam[..., None] * up + forward
        return rays / np.linalg.norm(rays, axis=-1, keepdims=True)

    def depth_buffer_to_distance(self, depth: np.ndarray) -> np.ndarray:
        """PyBullet's non-linear depth buffer (0..1) → distance along the optical axis (m)."""
        depth = np.asarray(depth, dtype=np.float64)
        return self.far * self.near / (self.far - (self.far - self.near) * depth)

    def unproject_depth(
        self, depth: np.ndarray, rover_position: np.ndarray, rover_rotation: np.ndarray
    ) -> np.ndarray:
        """World points ``(H, W, 3)`` seen by each pixel, from a rendered depth buffer."""
        z_axis = self.depth_buffer_to_distance(depth)
        rays = self.pixel_rays()
        _, _, forward = self._axes_in_rover()
        distance = z_axis / (rays @ forward)  # z-depth → range along each pixel's ray
        points_rover = self.mount + rays * distance[..., None]
        rotation = np.asarray(rover_rotation, dtype=np.float64)
        return np.asarray(rover_position) + points_rover @ rotation.T
