"""The plugin author's own test: parce_bench's conformance kit on real (quick) models."""

import numpy as np
import pytest
import torch
from parce_bench_maxlogit import MaxLogit

from parce_bench.images import to_tensor
from parce_bench.registry import estimators
from parce_bench.testing import check_estimator, quick_perception


def test_registered_through_the_entry_point():
    assert estimators.get("maxlogit") is MaxLogit


def test_conformance_kit():
    models, train, holdout, images = quick_perception()
    scores = check_estimator(MaxLogit(), models, train, holdout, images)
    with torch.no_grad():
        logits = models.classifier(to_tensor(images))
    np.testing.assert_allclose(scores, logits.max(dim=1).values.numpy(), atol=1e-5)


def test_bad_temperature():
    with pytest.raises(ValueError, match="temperature"):
        MaxLogit(temperature=0.0)
