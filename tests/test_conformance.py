"""The conformance kit over every registered estimator and mapper: no new test per plugin."""

import dataclasses

import numpy as np
import pytest
import torch

from parce_bench.metrics import compare_groups
from parce_bench.registry import estimators, mappers
from parce_bench.testing import check_estimator, check_mapper

pytestmark = pytest.mark.integration


#: Training cut short for the conformance checks, which check the interface (fit, shapes,
#: determinism, input checks, save → load), not how well a network learned; the tests of
#: what a plugin scores below use its defaults.
SHORT_TRAINING = {"epochs": 1, "min_steps": 10, "members": 2}


def _short(registry, name):
    fields = {field.name for field in dataclasses.fields(registry.get(name).Params)}
    return registry.create(name, **{k: v for k, v in SHORT_TRAINING.items() if k in fields})


@pytest.mark.parametrize("name", estimators.names())
def test_estimator_conformance(name, perception):
    models, train, holdout, images = perception
    check_estimator(_short(estimators, name), models, train, holdout, images)


@pytest.mark.parametrize("name", mappers.names())
def test_mapper_conformance(name, perception):
    models, train, holdout, images = perception
    check_mapper(_short(mappers, name), models, train, holdout, images)


# Higher = more competent, for every plugin: a sign error in an adapter (pytorch-ood's
# detectors return "larger = more OOD") would pass every check above. The quick profile's
# 4-epoch classifier is too weak for one test to fit all methods (its AUROC of test against
# OOD frames is 0.45–0.50 for the softmax family), so each family is checked against a
# reference it must agree with (values measured on these models, 2026-12-17):

#: Scores from the classifier's confidence: rank correlation with its max softmax 0.69–1.00.
CONFIDENCE_SCORES = (
    "dice",
    "energy",
    "ensemble",
    "entropy",
    "mc_dropout",
    "odin",
    "parce",
    "react",
    "softmax",
    "temperature",
)
#: Distances in feature space: uniform-noise frames score below ID frames (AUROC 0.88–0.97).
FEATURE_DISTANCES = ("klmatching", "knn", "mahalanobis", "vim")


def _fitted_estimator(name, perception):
    models, train, holdout, _ = perception
    return estimators.create(name).fit(models, train, holdout)


@pytest.mark.parametrize("name", CONFIDENCE_SCORES)
def test_confidence_scores_rise_with_the_classifiers_max_softmax(name, perception, quick_dataset):
    from scipy.stats import spearmanr

    from parce_bench.training import predict_logits

    frames = np.concatenate([quick_dataset["test"].images[:40], quick_dataset["ood"].images[:40]])
    max_softmax = torch.softmax(predict_logits(perception[0].classifier, frames), dim=1)
    scores = _fitted_estimator(name, perception).score(frames)
    correlation = spearmanr(scores, max_softmax.amax(dim=1).numpy()).statistic
    assert correlation > 0.5, f"{name}: rank correlation {correlation:.2f} with max softmax"


#: Measured on the lunar world's quick models (test accuracy 0.31, 4 epochs on 344 frames at
#: 48×64): the class-conditional Gaussians of these two score uniform noise frames as familiar
#: (AUROC 0.49 and 0.00). Kept as a strict expected failure, so a change that makes them
#: separate noise again shows up; to be re-measured with the world's tables (issue 30).
NOISE_BLIND_ON_QUICK_MODELS = {"mahalanobis", "vim"}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(
            name,
            marks=pytest.mark.xfail(
                strict=True, reason="scores noise as familiar on the quick lunar models"
            ),
        )
        if name in NOISE_BLIND_ON_QUICK_MODELS
        else name
        for name in FEATURE_DISTANCES
    ],
)
def test_feature_distances_score_noise_below_familiar_frames(name, perception, quick_dataset):
    familiar = quick_dataset["test"].images[:24]
    noise = np.random.default_rng(0).integers(0, 256, familiar.shape, dtype=np.uint8)
    estimator = _fitted_estimator(name, perception)
    auroc = compare_groups(estimator.score(familiar), estimator.score(noise))["auroc"]
    assert auroc > 0.75, f"{name}: AUROC {auroc:.2f} of familiar vs noise frames"


@pytest.mark.parametrize(
    "name",
    [n for n in estimators.names() if n not in ("none", *CONFIDENCE_SCORES, *FEATURE_DISTANCES)],
)
def test_other_estimators_score_a_pasted_object_lower(
    name, perception, quick_dataset, novel_images
):
    """The default for a plugin of neither family (openmax: AUROC 0.62): the same test frames
    with and without a pasted novel object."""
    novel, _ = novel_images
    familiar = quick_dataset["test"].images[: len(novel)]
    estimator = _fitted_estimator(name, perception)
    auroc = compare_groups(estimator.score(familiar), estimator.score(novel))["auroc"]
    assert auroc > 0.55, f"{name}: AUROC {auroc:.2f} of familiar vs novel-object frames"


@pytest.mark.parametrize("name", [n for n in mappers.names() if n != "none"])
def test_mapper_marks_a_novel_object_as_less_competent(name, perception, novel_images):
    """Pixels of a pasted novel object against the rest of the same frames (padim, parce and
    reconstruction all separate them on these models)."""
    models, train, holdout, _ = perception
    novel, masks = novel_images
    maps = mappers.create(name).fit(models, train, holdout).map(novel)
    auroc = compare_groups(maps[~masks], maps[masks])["auroc"]
    assert auroc > 0.6, f"{name}: AUROC {auroc:.2f} of the frame's other pixels vs the object's"
