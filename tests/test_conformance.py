"""The conformance kit over every registered estimator and mapper: no new test per plugin."""

import pytest

from parce_bench.registry import estimators, mappers
from parce_bench.testing import check_estimator, check_mapper


@pytest.mark.parametrize("name", estimators.names())
def test_estimator_conformance(name, perception):
    models, train, holdout, images = perception
    check_estimator(estimators.create(name), models, train, holdout, images)


@pytest.mark.parametrize("name", mappers.names())
def test_mapper_conformance(name, perception):
    models, train, holdout, images = perception
    check_mapper(mappers.create(name), models, train, holdout, images)
