"""Image validation and the plugin conventions every plugin inherits."""

import numpy as np
import pytest

from parce_bench.images import ImageInputError, check_images, to_numpy_images, to_tensor
from parce_bench.interfaces import NotFittedError
from parce_bench.registry import estimators


def test_uint8_and_float_give_the_same_tensor():
    images = np.random.default_rng(0).integers(0, 256, (2, 8, 10, 3), dtype=np.uint8)
    a, b = to_tensor(images), to_tensor(images.astype(np.float64) / 255)
    assert a.shape == (2, 3, 8, 10) and a.dtype == b.dtype
    assert np.allclose(a.numpy(), b.numpy(), atol=1e-6)
    np.testing.assert_array_equal(to_numpy_images(a), images)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros((8, 8, 3), np.uint8), "batch"),
        (np.zeros((1, 3, 8, 8), np.uint8), "shaped"),
        (np.zeros((0, 8, 8, 3), np.uint8), "empty"),
        (np.zeros((1, 8, 8, 3), np.int32), "dtype"),
        (np.full((1, 8, 8, 3), np.nan, np.float32), "NaN"),
        (np.full((1, 8, 8, 3), 2.0, np.float32), r"\[0, 1\]"),
        ([[1, 2, 3]], "numpy array"),
    ],
)
def test_bad_images_get_clear_errors(bad, message):
    with pytest.raises(ImageInputError, match=message):
        check_images(bad)


def test_wrong_size_is_reported_with_both_sizes():
    with pytest.raises(ImageInputError, match="96×128"):
        check_images(np.zeros((1, 48, 64, 3), np.uint8), expected_hw=(96, 128))


def test_unfitted_use_raises():
    from parce_bench.interfaces import OverallEstimator

    class NeedsFit(OverallEstimator):
        def _score(self, x):
            return x.mean(dim=(1, 2, 3))

    with pytest.raises(NotFittedError, match="not fitted"):
        NeedsFit().score(np.zeros((1, 8, 8, 3), np.uint8))


def test_constant_estimator_value_is_validated():
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        estimators.create("none", value=3.0)


def test_learned_scalars_keep_single_values_only():
    import torch

    from parce_bench.interfaces import OverallEstimator

    class Fitted(OverallEstimator):
        def _fit(self, models, train, holdout):
            self.z_ = 0.45
            self.count_ = np.int64(3)
            self.scale_ = torch.tensor([2.0])
            self.mu_ = np.arange(4.0)  # a per-class array: not a single value

        def _score(self, x):
            return x.mean(dim=(1, 2, 3))

    estimator = Fitted().fit(None, None, None)
    assert estimator.learned_scalars() == {"z": 0.45, "count": 3, "scale": 2.0}
    assert estimators.create("none").learned_scalars() == {}
