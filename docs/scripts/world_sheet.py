"""A contact sheet of the lunar world: one view of each of the 8 terrain classes and of every
registered obstacle kind, at the default camera size and at the paper's 240×320.

    python docs/scripts/world_sheet.py            # → docs/images/world.png, world_240x320.png

Each class view is found the way the dataset finds its images: stand a few metres from a
ground cell of the class and keep the first view whose ground is at least 75 % that class
(exact, from the class map). Obstacles stand 4 m (wider ones farther) from a camera placed on
their sunward side, so their sunlit faces are seen; one more panel shows the astronaut
against the sun (its shadowed side). Everything is rendered by the simulator's own World.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from parce_bench.camera import DEFAULT_IMAGE_SIZE, CameraModel
from parce_bench.sim.assets import OBJECT_KINDS
from parce_bench.sim.rendering import RenderConfig, pixel_classes
from parce_bench.sim.terrain import CLASS_NAMES, TerrainConfig, generate_terrain
from parce_bench.sim.world import PlacedObject, World

IMAGES = Path(__file__).resolve().parents[1] / "images"
#: A training-world seed (the dataset's worlds start at 100 000).
WORLD_SEED = 100_000


def class_views(world: World, camera: CameraModel, rng: np.random.Generator) -> list:
    """(title, rgb) of one view per class."""
    terrain = world.terrain
    half = terrain.config.size_m / 2 - 12.0
    cells = terrain.config.texture_size
    coords = terrain.extent[0] + (np.arange(cells) + 0.5) * terrain.cell_m
    xs, ys = np.meshgrid(coords, coords)
    inside = (np.abs(xs) < half) & (np.abs(ys) < half)
    views = []
    for index, name in enumerate(CLASS_NAMES):
        mask = inside & (terrain.class_map == index)
        targets = np.stack([xs[mask], ys[mask]], axis=1)
        best = None
        for _ in range(400):
            target = targets[rng.integers(len(targets))]
            yaw = rng.uniform(-np.pi, np.pi)
            xy = target - rng.uniform(2.0, 5.0) * np.array([np.cos(yaw), np.sin(yaw)])
            frame = world.render(camera, *world.ground_pose(float(xy[0]), float(xy[1]), yaw))
            classes = pixel_classes(frame, camera, terrain, world.terrain_body)
            ground = classes[classes >= 0]
            share = float(np.mean(ground == index)) if ground.size else 0.0
            if best is None or share > best[0]:
                best = (share, frame.rgb)
            if share >= 0.75 and ground.size > 0.3 * classes.size:
                break
        views.append((f"{name} ({best[0]:.0%})", best[1]))
    return views


def object_views(world: World, camera: CameraModel) -> list:
    """(title, rgb) of every registered obstacle kind, sunlit, and the astronaut backlit."""
    terrain = world.terrain
    sun = terrain.config.sun_direction
    towards_sun = np.arctan2(sun[1], sun[0])
    views = []
    spots = [(kind, True) for kind in sorted(OBJECT_KINDS)] + [("astronaut", False)]
    for k, (kind, sunward) in enumerate(spots):
        size = float(np.ptp(PlacedObject(kind, 0.0, 0.0).footprint(), axis=0).max())
        distance = 4.0 * max(1.0, size / 3.0)
        site = np.array([-8.0 + 6.0 * k, -6.0])
        bearing = towards_sun if sunward else towards_sun + np.pi
        eye = site + distance * np.array([np.cos(bearing), np.sin(bearing)])
        heading = float(np.arctan2(*(site - eye)[::-1]))
        body = world.add_object(PlacedObject(kind, float(site[0]), float(site[1]), 90.0 + 30 * k))
        try:
            frame = world.render(camera, *world.ground_pose(float(eye[0]), float(eye[1]), heading))
        finally:
            world.remove_object(body)
        views.append(
            (f"{kind} ({'sun behind camera' if sunward else 'against the sun'})", frame.rgb)
        )
    return views


def sheet(views: list, path: Path, size: tuple[int, int]) -> None:
    columns = 4
    rows = int(np.ceil(len(views) / columns))
    scale = 2.2 if size[0] < 200 else 3.3
    figure = Figure(figsize=(columns * scale * size[1] / size[0], rows * scale + 0.4))
    for i, (title, rgb) in enumerate(views):
        ax = figure.add_subplot(rows, columns, i + 1)
        ax.imshow(rgb, interpolation="nearest")
        ax.set_title(title, fontsize=8)
        ax.set_axis_off()
    figure.suptitle(f"Lunar world at {size[0]}×{size[1]} (sun {_sun()})", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def _sun() -> str:
    config = TerrainConfig()
    return f"elevation {config.sun_elevation_deg:g}°, azimuth {config.sun_azimuth_deg:g}°"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="pose sampling seed")
    args = parser.parse_args()
    IMAGES.mkdir(parents=True, exist_ok=True)
    world = World(generate_terrain(TerrainConfig(), WORLD_SEED), RenderConfig())
    try:
        for (height, width), name in (
            (DEFAULT_IMAGE_SIZE, "world.png"),
            ((240, 320), "world_240x320.png"),
        ):
            camera = CameraModel(width=width, height=height)
            rng = np.random.default_rng(args.seed)
            views = class_views(world, camera, rng) + object_views(world, camera)
            sheet(views, IMAGES / name, (height, width))
            print(f"wrote {IMAGES / name}")
    finally:
        world.close()


if __name__ == "__main__":
    main()
