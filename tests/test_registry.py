from dataclasses import dataclass

import numpy as np
import pytest
import torch

from parce_bench.interfaces import OverallEstimator
from parce_bench.registry import REGISTRIES, Registry, UnknownNameError, estimators, mappers


def test_builtins_come_from_entry_points():
    eps = {
        ep.name
        for ep in __import__("importlib.metadata").metadata.entry_points(
            group="parce_bench.estimators"
        )
    }
    assert set(estimators.names()) == eps
    assert "none" in estimators.names() and "none" in mappers.names()


def test_unknown_name_lists_known_and_closest():
    with pytest.raises(UnknownNameError) as error:
        estimators.get("nonee")
    message = str(error.value)
    assert "Did you mean 'none'" in message
    assert "Known estimators:" in message and "none" in message


def test_every_registered_plugin_loads_and_subclasses_its_interface():
    for kind, registry in REGISTRIES.items():
        for name in registry.names():
            cls = registry.get(name)
            assert issubclass(cls, registry.base), (kind, name)


@dataclass
class _P:
    scale: float = 2.0


class _Doubler(OverallEstimator):
    Params = _P
    probabilistic = False
    requires_fit = False

    def _score(self, x):
        return x.mean(dim=(1, 2, 3)) * self.params.scale


def test_programmatic_registration_and_wrong_base():
    registry = Registry("estimator", "parce_bench.no_such_group", OverallEstimator)
    registry.register("doubler", _Doubler)
    assert registry.names() == ["doubler"]
    est = registry.create("doubler", scale=3.0)
    scores = est.score(np.full((2, 8, 8, 3), 255, dtype=np.uint8))
    np.testing.assert_allclose(scores, [3.0, 3.0])
    with pytest.raises(TypeError, match="must subclass"):
        registry.register("bad", torch.nn.Linear)


def test_unknown_parameter_is_a_clear_error():
    with pytest.raises(TypeError, match="no parameter"):
        _Doubler(scal=1.0)
