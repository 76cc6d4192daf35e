"""Simulator speed: render time per frame, physics real-time factor, dataset images per second.

    python bench/sim.py [--frames 40] [--episode-s 90] [--images 120]

Every figure is printed beside a baseline measured in the same run on the same machine (so
the ratios, not the absolute numbers, carry over between machines):

* render: our lunar frame (heightfield + texture + shadows + objects) vs a bare reference
  scene (a flat plane, a Husky and a box) at the same image size;
* physics: an episode of our env's steps (camera off) vs a Husky on a plane at 240 Hz;
* dataset: accepted images per second vs raw renders per second of the same worlds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pybullet as p
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from parce_bench.camera import CameraModel
from parce_bench.sim import make_env
from parce_bench.sim.dataset import DatasetGenerator, GenerationConfig
from parce_bench.sim.native_output import native_output_silenced
from parce_bench.sim.rendering import RenderConfig


def _seconds(fn, repeats: int) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def baseline_scene() -> tuple[BulletClient, int]:
    # the same C-level prints (argv[0]=, URDF b3Warnings) our simulator keeps off the terminal
    with native_output_silenced():
        client = BulletClient(connection_mode=p.DIRECT)
        client.setAdditionalSearchPath(pybullet_data.getDataPath())
        client.setGravity(0, 0, -9.81)
        client.loadURDF("plane.urdf")
        husky = client.loadURDF("husky/husky.urdf", [0, 0, 0.2])
    box = client.createCollisionShape(p.GEOM_BOX, halfExtents=[0.3, 0.3, 0.9])
    client.createMultiBody(0, box, basePosition=[4, 0, 0.9])
    return client, husky


def bench_render(camera: CameraModel, frames: int) -> None:
    client, _ = baseline_scene()
    view = camera.view_matrix(np.zeros(3), np.eye(3))
    projection = camera.projection_matrix()

    def bare() -> None:
        client.getCameraImage(
            camera.width, camera.height, view, projection, renderer=p.ER_TINY_RENDERER
        )

    base = _seconds(bare, frames)
    client.disconnect()
    print(f"render {camera.height}×{camera.width}: bare plane+Husky+box {1e3 * base:.1f} ms/frame")
    for shadows in (False, True):
        env = make_env("astro1", camera=camera, render=RenderConfig(shadows=shadows))
        env.reset(seed=0)
        ours = _seconds(env.render_camera, frames)
        print(
            f"  lunar world, shadows={shadows}: {1e3 * ours:.1f} ms/frame "
            f"(×{ours / base:.2f} the bare scene)"
        )
        env.close()


def bench_physics(episode_s: float) -> None:
    client, husky = baseline_scene()
    client.setPhysicsEngineParameter(fixedTimeStep=1 / 240)
    wheels = [2, 3, 4, 5]
    client.setJointMotorControlArray(
        husky, wheels, p.VELOCITY_CONTROL, targetVelocities=[4.0] * 4, forces=[60.0] * 4
    )
    steps = int(episode_s * 240)
    base = _seconds(client.stepSimulation, steps) * steps
    client.disconnect()
    env = make_env("habitat1", camera_every=10**6, image_height=48, image_width=64)
    env.reset(seed=0)
    control_steps = int(episode_s * 10)
    start = time.perf_counter()
    for k in range(control_steps):
        env.step((0.8, 0.3 * np.sin(0.05 * k)))
    ours = time.perf_counter() - start
    env.close()
    print(
        f"physics, {episode_s:.0f} s episode: Husky on a plane at 240 Hz {base:.2f} s wall "
        f"({episode_s / base:.0f}× real time); env at {env.config.physics_hz} Hz (camera off) "
        f"{ours:.2f} s wall ({episode_s / ours:.0f}× real time, ×{ours / base:.2f} the baseline)"
    )


def bench_dataset(images: int, camera: CameraModel) -> None:
    config = GenerationConfig(
        image_height=camera.height,
        image_width=camera.width,
        id_images=images,
        ood_images=max(1, images // 5),
        train_worlds=2,
    )
    start = time.perf_counter()
    generator = DatasetGenerator(config)
    setup = time.perf_counter() - start
    world = generator.worlds[0]
    pose = world.ground_pose(0.0, 0.0, 0.0)
    raw = _seconds(lambda: world.render(generator.camera, *pose), 20)
    start = time.perf_counter()
    generator.id_images(progress=False)
    id_rate = images / (time.perf_counter() - start)
    start = time.perf_counter()
    generator.ood_images(progress=False)
    ood_rate = config.ood_images / (time.perf_counter() - start)
    generator.close()
    print(
        f"dataset {camera.height}×{camera.width}: {setup:.1f} s to build 2 worlds; raw render "
        f"{1 / raw:.0f}/s; ID {id_rate:.1f} images/s (×{id_rate * raw:.2f} of raw), "
        f"OOD {ood_rate:.1f} images/s (×{ood_rate * raw:.2f} of raw)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--episode-s", type=float, default=90.0)
    parser.add_argument("--images", type=int, default=120)
    args = parser.parse_args()
    camera = CameraModel()
    bench_render(camera, args.frames)
    bench_physics(args.episode_s)
    bench_dataset(args.images, camera)


if __name__ == "__main__":
    main()
