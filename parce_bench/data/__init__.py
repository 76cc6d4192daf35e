"""The benchmark's datasets: ID splits (train / holdout / test) and OOD images with masks.

:func:`load_dataset` returns ``{"train", "holdout", "test", "ood"}`` → :class:`ImageSet`. The
first call renders the images in the simulator's training worlds (see
:mod:`parce_bench.sim.dataset`) and stores them in the artifact cache under a key of exactly
the config that determines them (:func:`dataset_key`); later calls load them from the cache.

* ID images are split 72/18/10 per class (stratified) into train / holdout / test; their
  masks are all False. OOD images carry label −1 and exact unfamiliar-pixel masks.
* The simulator's datasets also hold ``"novel"``: images of the held-out object kinds
  (:func:`parce_bench.sim.assets.novel_kinds`), with masks, evaluated beside the OOD set and
  never used to build, fit, tune or calibrate anything.
* ``labels="clusters"`` replaces the simulator's class labels by the paper's alternative:
  k-means clusters of PCA-reduced image features (colour thumbnail + local contrast).
* ``data_dir`` brings your own images in torchvision ImageFolder layout instead::

      data_dir/ID/<class>/*.png        in-distribution images, one folder per class
      data_dir/OOD/**/*.png            OOD images
      data_dir/OOD_masks/**/<stem>.png optional masks (non-zero = unfamiliar), same relative
                                       path and file stem as the OOD image

  Images (8 bits per channel) are resized to the profile's size. Folders and files whose
  name starts with ``.`` (``.ipynb_checkpoints``) and ``__MACOSX`` are skipped; a class
  folder without images is refused. Without masks the regional evaluation is left out.
"""

from __future__ import annotations

import dataclasses
import numbers
from pathlib import Path
from typing import TYPE_CHECKING, Any

from parce_bench.cache import ArtifactCache, as_cache, code_identity
from parce_bench.data.clusters import cluster_labelled
from parce_bench.data.folder import checked_folder, folder_fingerprint, read_image_folder
from parce_bench.data.simulator import generate, generation_config
from parce_bench.data.splits import SPLIT_FRACTIONS, split_id, summarize
from parce_bench.errors import ConfigError
from parce_bench.imageset import ImageSet, load_splits, save_splits
from parce_bench.profile import ProfileConfig, as_profile

if TYPE_CHECKING:
    from parce_bench.run import RunConfig

LABELLINGS = ("simulator", "clusters")


#: The simulator modules that render a dataset (their code identity is in its cache key).
RENDER_CODE = (
    "parce_bench.camera",
    "parce_bench.sim.assets",
    "parce_bench.sim.dataset",
    "parce_bench.sim.maps",
    "parce_bench.sim.rendering",
    "parce_bench.sim.terrain",
    "parce_bench.sim.world",
)


def dataset_key(
    profile: ProfileConfig,
    seed: int,
    data_dir: str | Path | None = None,
    labels: str = "simulator",
) -> dict[str, Any]:
    """Exactly the config that determines the dataset (the cache key; models key on it too)."""
    # numpy's and torch's seed range; checked here, not deep inside numpy's generator
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**32:
        raise ConfigError(f"seed must be a whole number in [0, 2**32), got {seed!r}.")
    folder = check_data_options(data_dir, labels)
    common = {"labels": labels, "splits": SPLIT_FRACTIONS, "seed": seed}
    if folder is not None:
        size = {"image_height": profile.image_height, "image_width": profile.image_width}
        return {
            "source": "folder",
            "folder": str(folder),
            "files": folder_fingerprint(folder),
            **size,
            **common,
        }
    from parce_bench.sim.dataset import GENERATOR_VERSION

    return {
        "source": "simulator",
        "generator_version": GENERATOR_VERSION,
        "code": code_identity(*RENDER_CODE),
        "generation": dataclasses.asdict(generation_config(profile, seed)),
        **common,
    }


def load_dataset(
    profile: ProfileConfig | str,
    seed: int,
    cache: ArtifactCache | str | Path | None = None,
    data_dir: str | Path | None = None,
    labels: str = "simulator",
    progress: bool = True,
    workers: int = 1,
) -> dict[str, ImageSet]:
    """The dataset's four splits, built through the cache on first use.

    Args:
        profile: image size and image counts (or a profile's name, e.g. ``"quick"``).
        seed: generation (and split) seed.
        cache: the artifact cache or its folder (default: ``ArtifactCache()`` at
            ``$PARCE_BENCH_CACHE``).
        data_dir: a folder of your own images (ImageFolder layout, see the module docstring)
            instead of the simulator's.
        labels: ``"simulator"`` (exact ground-truth classes) or ``"clusters"`` (k-means).
        progress: show progress bars while building.
        workers: processes that render the images (the same images for any number; not
            part of the cache key).
    """
    profile, cache = as_profile(profile), as_cache(cache)
    key = dataset_key(profile, seed, data_dir, labels)

    def build(folder: Path) -> None:
        novel = None
        if data_dir is not None:
            id_all, ood = read_image_folder(checked_folder(data_dir), profile)
        else:
            id_all, ood, novel = generate(profile, seed, progress, workers)
        if labels == "clusters":
            id_all = cluster_labelled(id_all, len(id_all.class_names), seed)
            ood = dataclasses.replace(ood, class_names=list(id_all.class_names))
        try:
            splits = {**split_id(id_all, seed), "ood": ood}
            if novel is not None:  # held out: evaluated only, never fitted or calibrated on
                splits["novel"] = dataclasses.replace(novel, class_names=list(id_all.class_names))
        except ConfigError as error:
            if labels != "clusters":
                raise
            raise ConfigError(
                f"{error} With data_labels=clusters the classes are k-means clusters, which "
                "can be small: give more ID images (profile.id_images, or more files in "
                "data_dir) or use data_labels=simulator."
            ) from error
        save_splits(folder, splits, meta={"key": key, "summary": summarize(splits)})

    folder = cache.get_or_build("dataset", key, build)
    return load_splits(folder)


def dataset_from_config(
    run: RunConfig, cache: ArtifactCache | None = None, workers: int = 1
) -> dict[str, ImageSet]:
    """:func:`load_dataset` with the run's ``profile``, ``seed``, ``data_dir`` and
    ``data_labels``, rendered by ``workers`` processes."""
    return load_dataset(
        run.profile,
        run.seed,
        cache,
        data_dir=run.data_dir,
        labels=run.data_labels,
        workers=workers,
    )


def check_data_options(data_dir: Any, labels: Any) -> Path | None:
    """The ``data_dir`` folder (None without one); refuses one that is not a path to an image
    folder, and unknown ``labels``."""
    if labels not in LABELLINGS:
        raise ConfigError(f"data_labels must be one of {list(LABELLINGS)}, got {labels!r}.")
    if data_dir is None:
        return None
    # a bare number is a folder name Hydra parsed as an int (data_dir=2026)
    if (
        isinstance(data_dir, bool)
        or not isinstance(data_dir, str | Path | int)
        or not str(data_dir)
    ):
        raise ConfigError(
            f"data_dir must be the path of an image folder, got {data_dir!r} "
            f"({type(data_dir).__name__})."
        )
    return checked_folder(data_dir)
