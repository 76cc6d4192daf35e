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


@pytest.fixture(scope="session")
def perception():
    """(models, train, holdout, check_images) for the conformance kit."""
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, size=(24, 32, 40, 3), dtype=np.uint8)
    labels = np.arange(24) % 3
    names = ["a", "b", "c"]
    train = ImageSet(images[:12], labels[:12], names)
    holdout = ImageSet(images[12:18], labels[12:18], names)
    return None, train, holdout, images[18:]


@pytest.fixture(scope="session")
def quick_profile():
    """The quick profile (conf/profile/quick.yaml) as a ProfileConfig."""
    from importlib import resources

    import yaml

    from parce_bench.config import ProfileConfig, to_dataclass

    text = (resources.files("parce_bench.conf") / "profile" / "quick.yaml").read_text()
    return to_dataclass(yaml.safe_load(text), ProfileConfig, "profile")


@pytest.fixture(scope="session")
def quick_dataset(quick_profile):
    """The quick profile's simulator dataset (seed 0): {train, holdout, test, ood} ImageSets.

    Built once per test session through the artifact cache (about 30 s on 2 cores).
    """
    from parce_bench.datasets import load_dataset

    return load_dataset(quick_profile, seed=0, progress=False)
