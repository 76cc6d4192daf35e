"""Data-stage speed: the same images rendered by 1 and by N worker processes.

    python bench/data.py [--profile default] [--id-images 400] [--workers 2] [--seed 0]

Generates a profile's images (ID count scaled down by ``--id-images``, OOD and novel in the
profile's proportion) once in this process and once with ``--workers`` render workers, in the
same run on the same machine, and prints each one's seconds, the speed-up and whether the
images are byte-identical. Terrain generation (the same in both) is timed apart.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from parce_bench.data.simulator import generation_config
from parce_bench.profile import load_profile
from parce_bench.sim.dataset import DatasetGenerator


def generate(config, workers: int) -> tuple[list[np.ndarray], float, float]:
    start = time.perf_counter()
    generator = DatasetGenerator(config, workers=workers)
    setup = time.perf_counter() - start
    start = time.perf_counter()
    try:
        sets = [generator.id_images(False), generator.ood_images(False)]
        if config.novel_images:
            sets.append(generator.novel_images(False))
    finally:
        generator.close()
    arrays = [a for s in sets for a in (s.images, s.labels, s.masks)]
    return arrays, setup, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--id-images", type=int, default=400)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    profile = load_profile(args.profile)
    scale = args.id_images / profile.id_images
    config = generation_config(profile, args.seed)
    config = dataclasses.replace(
        config,
        id_images=args.id_images,
        ood_images=max(1, round(profile.ood_images * scale)),
        novel_images=round(profile.novel_images * scale),
    )
    print(
        f"profile {args.profile} ({config.image_height}×{config.image_width}): "
        f"{config.id_images} ID, {config.ood_images} OOD, {config.novel_images} novel images; "
        f"{os.cpu_count()} cores"
    )
    one, setup_one, seconds_one = generate(config, 1)
    many, setup_many, seconds_many = generate(config, args.workers)
    same = all(np.array_equal(a, b) for a, b in zip(one, many, strict=True))
    print(f"terrains: {setup_one:.1f} s and {setup_many:.1f} s (the same work)")
    print(f"1 process: {seconds_one:.1f} s to render")
    print(
        f"{args.workers} workers: {seconds_many:.1f} s to render, "
        f"×{seconds_one / seconds_many:.2f} faster; images identical: {same}"
    )


if __name__ == "__main__":
    main()
