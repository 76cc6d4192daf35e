"""Shared fixtures: small real data and models, built once per test session."""

import atexit
import os
import shutil
import tempfile

import numpy as np
import pytest

# Tests build their own artifacts (datasets, models) in a fresh cache, so they exercise the
# real build paths; set PARCE_BENCH_TEST_CACHE to a folder to reuse one while developing.
# The fresh cache is made by the process that starts the run (pytest-xdist's controller) and
# shared by its workers, which inherit the environment: the cache's file locks let one worker
# build an artifact while another waits for it, so the quick dataset and models are built
# once per run. It is removed when that process ends: each run would leave ~30 MB behind.
SESSION_CACHE = "PARCE_BENCH_TEST_SESSION_CACHE"
if os.environ.get("PARCE_BENCH_TEST_CACHE"):
    os.environ["PARCE_BENCH_CACHE"] = os.environ["PARCE_BENCH_TEST_CACHE"]
elif os.environ.get(SESSION_CACHE) and "PYTEST_XDIST_WORKER" in os.environ:
    os.environ["PARCE_BENCH_CACHE"] = os.environ[SESSION_CACHE]
else:
    os.environ[SESSION_CACHE] = tempfile.mkdtemp(prefix="parce_bench_test_cache_")
    os.environ["PARCE_BENCH_CACHE"] = os.environ[SESSION_CACHE]
    atexit.register(shutil.rmtree, os.environ[SESSION_CACHE], ignore_errors=True)


def pytest_configure(config):
    """Each xdist worker runs torch on one thread: the workers share the cores (one each), and
    two-thread workers on a two-core machine would oversubscribe it."""
    if "PYTEST_XDIST_WORKER" in os.environ:
        import torch

        torch.set_num_threads(1)


#: Fixtures that render the quick dataset or train the quick models: a test that uses one is
#: slow (the first use in a worker builds them).
BUILDING_FIXTURES = {"quick_dataset", "models"}


def pytest_collection_modifyitems(config, items):
    """Every test is marked unit or integration (its module's ``pytestmark``); tests that
    need the quick dataset or models are also marked slow, so ``-m "not slow"`` skips them."""
    unmarked = []
    for item in items:
        if not {"unit", "integration"} & {mark.name for mark in item.iter_markers()}:
            unmarked.append(item.nodeid)
        if BUILDING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
    if unmarked:
        raise pytest.UsageError(
            f"Mark these tests unit or integration (pytestmark in their module): {unmarked[:5]}"
        )
    # the longest test (a few minutes on its own) starts first, so that it does not run
    # alone at the end while the other worker has nothing left to do (stable sort)
    items.sort(key=lambda item: LONGEST_TEST not in item.nodeid)


#: The suite's longest test.
LONGEST_TEST = "test_chaos.py::test_a_job_killed_in_every_stage"


@pytest.fixture(scope="session")
def quick_profile():
    """The quick profile (conf/profile/quick.yaml) as a ProfileConfig."""
    from parce_bench.profile import load_profile

    return load_profile("quick")


@pytest.fixture(scope="session")
def quick_dataset(quick_profile):
    """The quick profile's simulator dataset (seed 0): {train, holdout, test, ood} ImageSets.

    Built once per test session through the artifact cache (about 30 s on 2 cores).
    """
    from parce_bench.data import load_dataset

    return load_dataset(quick_profile, seed=0, progress=False, workers=os.cpu_count() or 1)


@pytest.fixture(scope="session")
def models(quick_dataset, quick_profile):
    """Real models trained on the quick dataset with the quick profile (4 epochs, ~10 s).

    The same cache key as ``python -m parce_bench profile=quick``, so end-to-end runs in the
    tests reuse them.
    """
    import torch

    from parce_bench.training import load_models

    torch.set_num_threads(1)
    return load_models(quick_profile, seed=0, splits=quick_dataset)


@pytest.fixture(scope="session")
def novel_images(quick_dataset):
    """ID test images with an obviously novel object pasted in, and its masks.

    A saturated red-and-white box covering a large part of the frame: no terrain class
    looks like it, so every competency estimator should notice it.
    """
    rng = np.random.default_rng(0)
    images = quick_dataset["test"].images[:24].copy()
    n, h, w, _ = images.shape
    masks = np.zeros((n, h, w), dtype=bool)
    for i in range(n):
        bh, bw = rng.integers(h // 3, h // 2 + 1), rng.integers(w // 3, w // 2 + 1)
        top, left = rng.integers(h // 3, h - bh + 1), rng.integers(0, w - bw + 1)
        masks[i, top : top + bh, left : left + bw] = True
        images[i, top : top + bh, left : left + bw] = (230, 40, 30)
        images[i, top + bh // 3 : top + 2 * bh // 3, left : left + bw] = (250, 250, 250)
    return images, masks


@pytest.fixture(scope="session")
def perception(models, quick_dataset):
    """(models, train, holdout, check_images) for the conformance kit: real data and models."""
    check = np.concatenate([quick_dataset["test"].images[:3], quick_dataset["ood"].images[:3]])
    return models, quick_dataset["train"], quick_dataset["holdout"], check
