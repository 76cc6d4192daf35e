"""Camera rendering with PyBullet's CPU TinyRenderer, and exact per-pixel ground truth.

The view and projection matrices come from the shared
:class:`~parce_bench.camera.CameraModel`, so the planners project paths with the same camera
that drew the image. Ground truth per pixel:

* unfamiliar pixels: the segmentation buffer names the body each pixel shows;
* terrain class: the depth buffer is unprojected through the camera model to world (x, y) and
  looked up in the terrain's class map (the terrain is one body, so segmentation alone cannot
  tell its classes apart);
* sky: segmentation id −1, painted black (the lunar sky).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from parce_bench.camera import CameraModel
from parce_bench.sim.terrain import Terrain

SKY_ID = -1


@dataclass(frozen=True)
class RenderConfig:
    """TinyRenderer lighting.

    Attributes:
        shadows: cast shadows from the sun (about doubles the render time).
        ambient, diffuse, specular: the renderer's light coefficients; the texture already
            carries the terrain's low-sun shading, so the diffuse share is moderate.
    """

    shadows: bool = True
    ambient: float = 0.55
    diffuse: float = 0.5
    specular: float = 0.02

    def __post_init__(self) -> None:
        for name in ("ambient", "diffuse", "specular"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"render {name} must be ≥ 0, got {getattr(self, name)}.")


@dataclass
class Frame:
    """One rendered camera frame.

    Attributes:
        rgb: ``(H, W, 3)`` uint8, sky black.
        depth: ``(H, W)`` PyBullet depth buffer (0..1, non-linear).
        segmentation: ``(H, W)`` int body id per pixel, −1 for sky.
        position, rotation: the rover ground frame the camera was mounted on.
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    position: np.ndarray
    rotation: np.ndarray


def render_frame(
    client: p,
    camera: CameraModel,
    position: np.ndarray,
    rotation: np.ndarray,
    sun_direction: np.ndarray,
    config: RenderConfig,
) -> Frame:
    """Render what the camera mounted on the rover ground frame ``(position, rotation)`` sees."""
    _, _, rgba, depth, seg = client.getCameraImage(
        camera.width,
        camera.height,
        viewMatrix=camera.view_matrix(position, rotation),
        projectionMatrix=camera.projection_matrix(),
        lightDirection=list(sun_direction),
        shadow=int(config.shadows),
        lightAmbientCoeff=config.ambient,
        lightDiffuseCoeff=config.diffuse,
        lightSpecularCoeff=config.specular,
        renderer=p.ER_TINY_RENDERER,
    )
    shape = (camera.height, camera.width)
    segmentation = np.reshape(np.asarray(seg), shape).astype(np.int64)
    rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (*shape, 4))[..., :3].copy()
    rgb[segmentation == SKY_ID] = 0
    return Frame(rgb, np.reshape(np.asarray(depth), shape), segmentation, position, rotation)


def pixel_world_points(frame: Frame, camera: CameraModel) -> np.ndarray:
    """World points ``(H, W, 3)`` each pixel shows (meaningless for sky pixels)."""
    return camera.unproject_depth(frame.depth, frame.position, frame.rotation)


def pixel_classes(
    frame: Frame, camera: CameraModel, terrain: Terrain, terrain_body: int
) -> np.ndarray:
    """Terrain class index per pixel, −1 where the pixel shows sky or any other body."""
    points = pixel_world_points(frame, camera)
    classes = terrain.class_at(points[..., :2]).astype(np.int64)
    return np.where(frame.segmentation == terrain_body, classes, -1)


def object_mask(frame: Frame, bodies: list[int]) -> np.ndarray:
    """Boolean mask of the pixels that show any of ``bodies``."""
    return np.isin(frame.segmentation, np.asarray(bodies, dtype=np.int64))
