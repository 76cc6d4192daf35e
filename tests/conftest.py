"""Shared fixtures: small real data and models, built once per test session."""

import numpy as np
import pytest

from parce_bench.data import ImageSet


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
