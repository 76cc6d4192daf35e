"""ID and OOD images rendered in the simulator's training worlds (see
:mod:`parce_bench.sim.dataset`)."""

from __future__ import annotations

from parce_bench.data.splits import MIN_IMAGES_PER_CLASS
from parce_bench.errors import ConfigError
from parce_bench.imageset import ImageSet
from parce_bench.profile import ProfileConfig


def generation_config(profile: ProfileConfig, seed: int):
    """The simulator's :class:`~parce_bench.sim.dataset.GenerationConfig` for a profile."""
    from parce_bench.sim.dataset import GenerationConfig
    from parce_bench.sim.terrain import CLASS_NAMES

    per_class = profile.id_images // len(CLASS_NAMES)
    if per_class < MIN_IMAGES_PER_CLASS:  # refused before anything is rendered
        raise ConfigError(
            f"profile.id_images={profile.id_images} gives {per_class} images per terrain class "
            f"({len(CLASS_NAMES)} classes); the 72/18/10 train/holdout/test split needs "
            f"{MIN_IMAGES_PER_CLASS} per class: use profile.id_images ≥ "
            f"{MIN_IMAGES_PER_CLASS * len(CLASS_NAMES)}."
        )

    return GenerationConfig(
        image_height=profile.image_height,
        image_width=profile.image_width,
        id_images=profile.id_images,
        ood_images=profile.ood_images,
        novel_images=profile.novel_images,
        seed=seed,
    )


def generate(
    profile: ProfileConfig, seed: int, progress: bool, workers: int = 1
) -> tuple[ImageSet, ImageSet, ImageSet | None]:
    """ID images, OOD images and the held-out novel set (None when the profile asks for
    none), rendered by ``workers`` processes."""
    from parce_bench.sim.dataset import DatasetGenerator

    generator = DatasetGenerator(generation_config(profile, seed), workers)
    try:
        id_images, ood = generator.id_images(progress), generator.ood_images(progress)
        novel = generator.novel_images(progress) if profile.novel_images else None
        return id_images, ood, novel
    finally:
        generator.close()
