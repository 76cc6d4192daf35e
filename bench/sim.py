"""Simulator speed: render time per frame, physics real-time factor, dataset images per second.

    python bench/sim.py [--frames 40] [--episode-s 90] [--images 120]
    python bench/sim.py --baseline 27701ba [--sizes 48x64 240x320] [--rounds 3]

Every figure is printed beside a baseline measured in the same run on the same machine (so
the ratios, not the absolute numbers, carry over between machines):

* render: our lunar frame (heightfield + texture + shadows + objects) vs a bare reference
  scene (a flat plane, a Husky and a box) at the same image size;
* physics: an episode of our env's steps (camera off) vs a Husky on a plane at 240 Hz;
* dataset: accepted images per second vs raw renders per second of the same worlds.

With ``--baseline COMMIT`` it instead compares the render time per frame of this checkout's
world with that commit's (``astro1``, shadows on, at each ``--sizes``): each side renders in
processes of its own (the commit's code from a worktree, see ``baseline_checkout.py``),
alternating ``--rounds`` times, and the medians of CPU time and wall time per frame are printed
with the ratio this / baseline. CPU time is the figure to read on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np
import pybullet as p
import pybullet_data
from baseline_checkout import baseline_checkout, head_commit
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


def render_block(height: int, width: int, frames: int) -> dict[str, float]:
    """CPU and wall milliseconds per frame of ``astro1`` with shadows, after 3 warm-up frames
    (only APIs the baseline commits have too: this runs under either side's code)."""
    env = make_env(
        "astro1",
        camera=CameraModel(height=height, width=width),
        render=RenderConfig(shadows=True),
    )
    env.reset(seed=0)
    for _ in range(3):
        env.render_camera()
    cpu, wall = time.process_time(), time.perf_counter()
    for _ in range(frames):
        env.render_camera()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    env.close()
    return {"cpu_ms": 1e3 * cpu / frames, "wall_ms": 1e3 * wall / frames}


def image_size_arg(text: str) -> tuple[int, int]:
    """``96x128`` → (96, 128), for ``--sizes``."""
    try:
        height, width = (int(v) for v in text.split("x"))
    except ValueError:
        message = f"give a size as HEIGHTxWIDTH, e.g. 96x128, not {text!r}"
        raise argparse.ArgumentTypeError(message) from None
    return height, width


def compare_render(commit: str, sizes: list[tuple[int, int]], frames: int, rounds: int) -> None:
    """Render time per frame, this checkout against ``commit``, alternating processes."""
    print(f"render per frame, astro1 with shadows: {head_commit()} vs {commit}, {rounds} rounds")
    with baseline_checkout(commit) as baseline:
        sides = {"baseline": str(baseline), "this": sys.executable}
        print("\n| size | side | CPU ms/frame | wall ms/frame |\n|---|---|---|---|")
        for height, width in sizes:
            size = f"{height}x{width}"
            blocks: dict[str, list[dict[str, float]]] = {side: [] for side in sides}
            for _ in range(rounds):
                for side, python in sides.items():
                    command = [python, __file__, "--render-block", str(height), str(width)]
                    out = subprocess.run(
                        [*command, str(frames)], check=True, capture_output=True, text=True
                    )
                    blocks[side].append(json.loads(out.stdout.strip().splitlines()[-1]))
            median = {
                side: {k: statistics.median(b[k] for b in runs) for k in ("cpu_ms", "wall_ms")}
                for side, runs in blocks.items()
            }
            for side in sides:
                m = median[side]
                print(f"| {size} | {side} | {m['cpu_ms']:.1f} | {m['wall_ms']:.1f} |")
            cpu = median["this"]["cpu_ms"] / median["baseline"]["cpu_ms"]
            wall = median["this"]["wall_ms"] / median["baseline"]["wall_ms"]
            print(f"| {size} | ratio this / {commit} | ×{cpu:.2f} | ×{wall:.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--episode-s", type=float, default=90.0)
    parser.add_argument("--images", type=int, default=120)
    parser.add_argument("--baseline", help="compare render time with this commit")
    # the default camera's size and the paper's; this file also runs under the baseline's
    # code (--render-block), so it reads the default from the camera, not a newer constant
    default = CameraModel()
    parser.add_argument(
        "--sizes",
        nargs="*",
        type=image_size_arg,
        default=[(default.height, default.width), (240, 320)],
    )
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--render-block", nargs=3, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.render_block:
        print(json.dumps(render_block(*args.render_block)))
        return
    if args.baseline:
        compare_render(args.baseline, args.sizes, args.frames, args.rounds)
        return
    camera = CameraModel()
    bench_render(camera, args.frames)
    bench_physics(args.episode_s)
    bench_dataset(args.images, camera)


if __name__ == "__main__":
    main()
