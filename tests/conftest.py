"""Shared fixtures: small real data and models, built once per test session."""

import os
import tempfile

import numpy as np
import pytest

from parce_bench.data import ImageSet

# Tests build their own artifacts (datasets, models) in a fresh cache, so they exercise the
# real build paths; set PARCE_BENCH_TEST_CACHE to a folder to reuse one while developing.
os.environ["PARCE_BENCH_CACHE"] = os.environ.get("PARCE_BENCH_TEST_CACHE") or tempfile.mkdtemp(
    prefix="parce_bench_test_cache_"
)

#: Test-only stand-in for the simulator's dataset: textured class patterns and pasted objects.
SYNTHETIC_CLASSES = ["dark stripes", "bright stripes", "dark checks", "bright checks"]


def synthetic_images(labels, size, rng):
    """One textured pattern per class (brightness × texture) plus noise, uint8 (N, H, W, 3)."""
    h, w = size
    rows, cols = np.mgrid[0:h, 0:w]
    out = np.empty((len(labels), h, w, 3), dtype=np.uint8)
    for i, label in enumerate(labels):
        base = 70 if label % 2 == 0 else 150
        phase = rng.uniform(0, 2 * np.pi)
        if label < 2:
            texture = np.sin(rows / 2.0 + phase)
        else:
            texture = np.sign(np.sin(rows / 3.0 + phase) * np.sin(cols / 3.0 + phase))
        gray = base + 25 * texture + rng.normal(0, 6, (h, w))
        out[i] = np.clip(gray, 0, 255)[..., None].astype(np.uint8)
    return out


def paste_objects(images, rng):
    """OOD copies: a saturated red-and-white box pasted somewhere; returns (images, masks)."""
    images = images.copy()
    n, h, w, _ = images.shape
    masks = np.zeros((n, h, w), dtype=bool)
    for i in range(n):
        bh, bw = rng.integers(h // 3, h // 2 + 1), rng.integers(w // 3, w // 2 + 1)
        top, left = rng.integers(0, h - bh + 1), rng.integers(0, w - bw + 1)
        masks[i, top : top + bh, left : left + bw] = True
        images[i, top : top + bh, left : left + bw] = (230, 40, 30)
        images[i, top + bh // 3 : top + 2 * bh // 3, left : left + bw] = (250, 250, 250)
    return images, masks


def synthetic_splits(size=(32, 40), n_train=192, n_holdout=64, n_test=48, n_ood=24, seed=0):
    """train / holdout / test / ood ImageSets in the simulator's layout (OOD label -1)."""
    rng = np.random.default_rng(seed)
    k = len(SYNTHETIC_CLASSES)
    splits = {}
    for name, n in (("train", n_train), ("holdout", n_holdout), ("test", n_test)):
        labels = np.arange(n) % k
        images = synthetic_images(labels, size, rng)
        splits[name] = ImageSet(images, labels, SYNTHETIC_CLASSES, np.zeros(images.shape[:3]))
    ood, masks = paste_objects(synthetic_images(np.arange(n_ood) % k, size, rng), rng)
    splits["ood"] = ImageSet(ood, np.full(n_ood, -1), SYNTHETIC_CLASSES, masks)
    return splits


@pytest.fixture(scope="session")
def splits():
    """Small synthetic splits (32×40) shared by the model and estimator tests."""
    return synthetic_splits()


@pytest.fixture(scope="session")
def quick_profile():
    """A tiny training profile for the test models."""
    from parce_bench.config import ProfileConfig

    return ProfileConfig(
        name="test",
        image_height=32,
        image_width=40,
        id_images=304,
        ood_images=24,
        epochs=4,
        inpainter_epochs=2,
        batch_size=16,
        patience=2,
    )


@pytest.fixture(scope="session")
def models(splits, quick_profile):
    """Tiny real trained models (classifier, autoencoder, inpainter) on the synthetic splits."""
    import torch

    from parce_bench.training import load_models

    torch.set_num_threads(1)
    return load_models(quick_profile, seed=0, splits=splits)


@pytest.fixture(scope="session")
def perception(models, splits):
    """(models, train, holdout, check_images) for the conformance kit."""
    check = np.concatenate([splits["test"].images[:3], splits["ood"].images[:3]])
    return models, splits["train"], splits["holdout"], check


@pytest.fixture(scope="session")
def sim_quick_profile():
    """The quick profile (conf/profile/quick.yaml) as a ProfileConfig."""
    from importlib import resources

    import yaml

    from parce_bench.config import ProfileConfig, to_dataclass

    text = (resources.files("parce_bench.conf") / "profile" / "quick.yaml").read_text()
    return to_dataclass(yaml.safe_load(text), ProfileConfig, "profile")


@pytest.fixture(scope="session")
def quick_dataset(sim_quick_profile):
    """The quick profile's simulator dataset (seed 0): {train, holdout, test, ood} ImageSets.

    Built once per test session through the artifact cache (about 30 s on 2 cores).
    """
    from parce_bench.datasets import load_dataset

    return load_dataset(sim_quick_profile, seed=0, progress=False)
