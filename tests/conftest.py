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
