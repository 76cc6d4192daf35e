"""Paths and rover footprints in the camera image, through the shared :class:`CameraModel`.

Sampled paths live in the world frame; the camera sees them from the rover's current pose.
:func:`to_rover_frame` moves them into the rover ground frame (x forward, y left), where
``CameraModel.project_ground_points`` uses the very intrinsics and extrinsics the simulator
renders with. A footprint is a grid of points over the rover's real length × width at each
pose of the path (the reference projected a 0.3 × 0.4 m box with fixed pixel offsets and
zipped separately-filtered left/right corners, which misaligned them).
"""

from __future__ import annotations

import numpy as np

from parce_bench.camera import CameraModel


def to_rover_frame(xy: np.ndarray, state: np.ndarray) -> np.ndarray:
    """World points ``(..., 2)`` → the ground frame of a rover at ``state`` [x, y, θ, ...]."""
    cos, sin = np.cos(state[2]), np.sin(state[2])
    rel = np.asarray(xy, dtype=np.float64) - np.asarray(state[:2], dtype=np.float64)
    forward = cos * rel[..., 0] + sin * rel[..., 1]
    left = -sin * rel[..., 0] + cos * rel[..., 1]
    return np.stack([forward, left], axis=-1)


def to_world_frame(forward: np.ndarray, left: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Ground-frame offsets ``forward``, ``left`` of a rover at ``pose`` [x, y, θ, ...] (the
    last axis; leading axes broadcast with the offsets') → world points ``(..., 2)``."""
    pose = np.asarray(pose, dtype=np.float64)
    cos, sin = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    x = pose[..., 0] + cos * forward - sin * left
    y = pose[..., 1] + sin * forward + cos * left
    return np.stack([x, y], axis=-1)


def ground_box(
    state: np.ndarray, rear: float, front: float, width: float, along: int, across: int
) -> np.ndarray:
    """World points ``(along · across, 2)`` on a grid over the box of ground ``rear ≤ forward ≤
    front``, ``|left| ≤ width / 2`` in the frame of a rover at ``state`` (negative forward =
    behind its centre)."""
    forward, left = np.meshgrid(
        np.linspace(rear, front, along), np.linspace(-width / 2, width / 2, across)
    )
    return to_world_frame(forward, left, state).reshape(-1, 2)


def footprint_points(
    paths: np.ndarray,
    state: np.ndarray,
    length: float,
    width: float,
    n_along: int = 3,
    n_across: int = 5,
) -> np.ndarray:
    """Grid points covering the rover's footprint at every pose, in the current rover frame.

    Args:
        paths: world-frame states ``(N, K + 1, 5)``.
        state: the rover's current state (the frame the camera sees from).
        length, width: the rover's footprint in metres.
        n_along, n_across: grid points along and across the rover.

    Returns:
        ``(N, K + 1, n_along · n_across, 2)`` (forward, left) points.
    """
    along, across = np.meshgrid(
        np.linspace(-length / 2, length / 2, n_along),
        np.linspace(-width / 2, width / 2, n_across),
        indexing="ij",
    )
    offsets = np.stack([along.ravel(), across.ravel()], axis=-1)  # (M, 2) in the pose frame
    world = to_world_frame(offsets[:, 0], offsets[:, 1], paths[..., None, :])
    return to_rover_frame(world, state)


def continue_straight(paths: np.ndarray, distance: float, step: float = 0.2) -> np.ndarray:
    """Paths ``(N, K + 1, 5)`` with poses appended straight on from each end for ``distance`` m.

    Checking the ground a path would need next (its look-ahead) keeps the planner from
    choosing a short, slow path that stops just in front of an obstacle: such a path is safe
    for the next replan, but leaves the rover facing a wall it then creeps toward. The
    appended poses keep the final heading; ``distance = 0`` returns ``paths`` unchanged.
    """
    if distance <= 0:
        return paths
    count = int(np.ceil(distance / step))
    ahead = np.linspace(distance / count, distance, count)
    final = paths[:, -1:, :]
    extra = np.repeat(final, len(ahead), axis=1).copy()
    extra[..., 0] += ahead * np.cos(final[..., 2])
    extra[..., 1] += ahead * np.sin(final[..., 2])
    return np.concatenate([paths, extra], axis=1)


def in_field_of_view(camera: CameraModel, points: np.ndarray) -> np.ndarray:
    """Whether each path's points ``(N, K + 1, 2)`` (rover frame) stay in the camera's view.

    A path leaves the view when a point in front of the camera projects left or right of the
    image — the camera's horizontal angle of view decides, also for the ground just ahead of
    the bumper that projects below the image's bottom edge. Points behind the camera (under
    the rover) do not count.
    """
    uv, in_front = camera.project_ground_points(points)
    sideways = (uv[..., 0] < 0) | (uv[..., 0] >= camera.width)
    return ~np.any(in_front & sideways, axis=-1)


def min_competency_along(
    camera: CameraModel, competency_map: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """Minimum map value under each path's footprint points ``(N, ..., 2)`` → ``(N,)``.

    Only points that fall inside the image count (the strip just ahead of the bumper, below
    the image, was in view on earlier frames). A path of which the camera sees no point at
    all — it stays under the rover, e.g. turning in place — gets 0: nothing shows it is safe.
    """
    uv, in_front = camera.project_ground_points(points)
    visible = in_front & camera.in_image(uv)
    cols = np.clip(uv[..., 0].astype(np.int64), 0, camera.width - 1)
    rows = np.clip(uv[..., 1].astype(np.int64), 0, camera.height - 1)
    values = np.where(visible, competency_map[rows, cols], np.inf).reshape(len(uv), -1)
    minimum = values.min(axis=1)
    return np.where(np.isfinite(minimum), minimum, 0.0)


def ground_under_pixels(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Flat-ground (forward, left) point seen by each pixel ``(H, W, 2)`` and a sees-ground mask."""
    rays = camera.pixel_rays()
    down = rays[..., 2] < -1e-9
    distance = np.where(down, -camera.mount[2] / np.where(down, rays[..., 2], -1.0), 0.0)
    ground = camera.mount[:2] + rays[..., :2] * distance[..., None]
    return ground, down


def horizon_mirror_rows(
    camera: CameraModel, min_distance: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """For each pixel below the horizon, the row (same column) that looks as far above it.

    Returns ``(rows, valid)``, both ``(H, W)``: ``valid`` where the pixel sees the ground at
    least ``min_distance`` metres (horizontally) from the camera and its mirror row lies
    inside the image. Seen from a camera ``h`` above flat ground, the mirror of the ground
    point at distance ``d`` is the point ``2h`` high at that distance.
    """
    rays = camera.pixel_rays()
    slope = rays[..., 2] / np.hypot(rays[..., 0], rays[..., 1])  # tan(elevation), falls downward
    rows_f = np.arange(camera.height, dtype=np.float64)
    mirror = np.full(slope.shape, np.nan)
    for col in range(camera.width):  # once per camera (every replan when levelled)
        column = slope[:, col]
        mirror[:, col] = np.interp(-column, column[::-1], rows_f[::-1], left=np.nan, right=np.nan)
    valid = (slope < 0) & np.isfinite(mirror)
    if min_distance > 0:  # ground at distance d is seen at slope −h / d
        valid &= slope >= -camera.mount[2] / min_distance
    return np.where(valid, np.rint(mirror), 0).astype(np.int64), valid


def mirror_above_horizon(
    competency_map: np.ndarray,
    mirror_rows: np.ndarray,
    valid: np.ndarray,
    top_threshold: float | None = None,
    top_rows: int = 1,
) -> np.ndarray:
    """The map with each ground pixel capped by its mirror pixel above the horizon.

    Footprints are flat-ground points, so they read only pixels below the horizon; the part
    of an upright obstacle that rises above it — with a 0.9 m mast, the upper half of an
    astronaut and most of the habitat, which contrast with the black sky — never counts,
    however low the map scores it. An object of height ``H`` standing at distance ``d``
    shows its top ``H − h`` above the horizon and its base ``h`` below; mirroring the part
    above onto the ground below marks the ground under and behind an object up to ``2h`` tall
    (an astronaut: exactly its legs), and for a taller one also some ground in front of it
    (the habitat: from a third of its distance on). Conservative by construction.

    With ``top_threshold``, a column with a pixel below it in its ``top_rows`` rows (for a
    smoothed map, half its window: the window dilutes a region that runs out of the image) is
    left as it is: there the low region runs out of the image, the object's top is out of
    view and its height unknown, and the ``2h`` assumption fails for exactly the objects that
    matter — a tall one near the rover, whose mirror would mark the ground in front of it (an
    object up to ``2h`` tall reaches the top only once nearer than the nearest mirrored
    ground, so for it nothing that the mirror could mark is lost).
    """
    cols = np.broadcast_to(np.arange(competency_map.shape[1]), competency_map.shape)
    mirrored = competency_map[mirror_rows, cols]
    if top_threshold is not None:
        valid = valid & (competency_map[:top_rows].min(axis=0) >= top_threshold)
    return np.where(valid, np.minimum(competency_map, mirrored), competency_map)


def front_region_mask(
    camera: CameraModel, length: float, width: float, distance: float
) -> np.ndarray:
    """Pixels ``(H, W)`` showing the rover's footprint swept straight ahead for ``distance`` m.

    The region starts at the rover's front bumper (``length / 2`` ahead of its centre) and is
    the rover's width wide; the visible part begins where the camera first sees the ground.
    """
    ground, down = ground_under_pixels(camera)
    forward, left = ground[..., 0], ground[..., 1]
    return (
        down
        & (forward >= length / 2)
        & (forward <= length / 2 + distance)
        & (np.abs(left) <= width / 2)
    )
