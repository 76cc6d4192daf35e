"""Perception networks and their training: shapes, accuracy, the inpainter, caching."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from parce_bench.cache import ArtifactCache
from parce_bench.errors import ConfigError
from parce_bench.images import to_tensor
from parce_bench.imageset import ImageSet
from parce_bench.models import Autoencoder, Classifier
from parce_bench.profile import ProfileConfig, load_profile
from parce_bench.segmentation import SegmenterParams, colour_segments, segment, segment_batch
from parce_bench.training import (
    TrainConfig,
    accuracy,
    ellipse_holes,
    load_models,
    models_config,
    train_classifier,
    train_inpainter,
    training_holes,
)

pytestmark = pytest.mark.integration


def test_shapes_of_the_networks():
    x = torch.rand(2, 3, 32, 40)
    net = Classifier(4, (32, 40))
    assert net(x).shape == (2, 4)
    assert net.features(x).shape == (2, 128)
    assert [m.shape[1:] for m in net.feature_maps(x)] == [(32, 16, 20), (64, 8, 10), (64, 4, 5)]
    out = Autoencoder((32, 40))(x)
    assert out.shape == x.shape and out.min() >= 0 and out.max() <= 1


def test_image_size_must_suit_the_conv_stack():
    with pytest.raises(ValueError, match="multiples of 8"):
        Classifier(4, (30, 40))


def test_trained_classifier_is_accurate(models, quick_dataset):
    assert models.image_size == (48, 64)
    assert models.class_names == quick_dataset["train"].class_names
    # 4 epochs on 344 small frames: above chance (1/8), far from the default profile's. The
    # lunar world's albedo units (0.08 / 0.12 under the same sun) are harder to tell apart at
    # 48×64 than the previous world's painted patches: 0.31 measured, at least twice chance
    assert accuracy(models.classifier, quick_dataset["test"]) > 0.25


def test_inpainter_fills_holes_better_than_the_autoencoder(models, quick_dataset):
    """The inpainter is trained on the hole's loss; the plain autoencoder never saw holes."""
    images = quick_dataset["holdout"].images[:16]
    x = to_tensor(images)
    holes = []
    for image in images:
        labels = segment(image, SegmenterParams())
        holes.append(colour_segments(labels)[labels] == 0)
    hole = torch.from_numpy(np.stack(holes)).unsqueeze(1)
    masked = x.masked_fill(hole, 1.0)

    def hole_loss(net):
        with torch.no_grad():
            error = (net(masked) - x).pow(2).masked_fill(~hole, 0)
        return float(error.sum() / (hole.sum() * 3))

    assert hole_loss(models.inpainter) < hole_loss(models.autoencoder)


def test_ellipse_holes_are_segment_sized_and_cross_the_horizon():
    holes = ellipse_holes(400, 48, 64, np.random.default_rng(0))
    area = holes.reshape(400, -1).mean(axis=1)
    assert holes.shape == (400, 48, 64) and holes.dtype == bool
    assert area.min() > 0 and area.max() <= np.pi * 0.30 * 0.25 + 1e-9
    # a hole across a horizontal line (the horizon of a frame) has pixels on both sides
    row = 20
    crosses = holes[:, :row].any(axis=(1, 2)) & holes[:, row:].any(axis=(1, 2))
    assert 0.2 < crosses.mean() < 0.8


def test_training_holes_mix_ellipses_with_segment_groups(quick_dataset):
    images = quick_dataset["holdout"].images[:40]
    labels = segment_batch(images, SegmenterParams())
    groups = np.stack([colour_segments(image_labels)[image_labels] for image_labels in labels])

    def is_a_group(hole, image_groups):
        return any(np.array_equal(hole, image_groups == g) for g in np.unique(image_groups))

    rng = np.random.default_rng(1)
    only_groups = training_holes(groups, 0.0, rng)
    assert all(is_a_group(h, g) for h, g in zip(only_groups, groups, strict=True))
    only_free = training_holes(groups, 1.0, rng)
    assert sum(is_a_group(h, g) for h, g in zip(only_free, groups, strict=True)) <= 2
    mixed = training_holes(groups, 0.5, rng)
    assert 10 <= sum(is_a_group(h, g) for h, g in zip(mixed, groups, strict=True)) <= 30


def test_free_holes_teach_the_inpainter_to_continue_the_sky(models, quick_dataset):
    """Segment holes never cross the horizon, so an inpainter trained on them alone fills a
    hole's sky part with ground; free (elliptic) holes teach it to continue the black sky."""
    train, holdout = quick_dataset["train"], quick_dataset["holdout"]
    fine_tune = TrainConfig(epochs=3, batch_size=32, patience=2)
    inpainters = {
        share: train_inpainter(
            models.autoencoder, train, holdout, fine_tune, SegmenterParams(), share
        )
        for share in (0.0, 0.5)
    }
    images = quick_dataset["test"].images
    holes = torch.from_numpy(ellipse_holes(len(images), 48, 64, np.random.default_rng(2)))
    sky = torch.from_numpy(images.max(axis=-1) < 8) & holes  # black sky inside a hole
    assert sky.sum() > 500
    x = to_tensor(images)
    masked = x.masked_fill(holes.unsqueeze(1), 1.0)
    with torch.no_grad():
        sky_value = {s: float(net(masked).mean(dim=1)[sky].mean()) for s, net in inpainters.items()}
    # measured 0.13 vs 0.21 on this data (the sky is 0)
    assert sky_value[0.5] < sky_value[0.0] - 0.03, sky_value


def test_free_hole_share_is_checked(quick_dataset):
    with pytest.raises(ConfigError, match="inpainter_free_holes"):
        ProfileConfig(inpainter_free_holes=1.5)
    with pytest.raises(ValueError, match="free_hole_share"):
        train_inpainter(
            Autoencoder((48, 64)),
            quick_dataset["train"],
            quick_dataset["holdout"],
            TrainConfig(epochs=1),
            SegmenterParams(),
            -0.1,
        )


def test_models_are_cached(quick_dataset, quick_profile, models):
    folder = ArtifactCache().path("models", models_config(quick_profile, 0, quick_dataset))
    manifest = (folder / "manifest.json").stat().st_mtime_ns
    again = load_models(quick_profile, seed=0, splits=quick_dataset)
    assert (folder / "manifest.json").stat().st_mtime_ns == manifest  # loaded, not rebuilt
    for a, b in zip(again.classifier.parameters(), models.classifier.parameters(), strict=True):
        assert torch.equal(a, b)
    # each network's training time and epochs are kept beside the weights
    report = json.loads((folder / "meta.json").read_text())["training"]
    assert set(report) == {"classifier", "autoencoder", "inpainter"}
    assert report["inpainter"]["epochs"] == quick_profile.inpainter_epochs
    assert 1 <= report["autoencoder"]["epochs"] <= quick_profile.autoencoder_epochs
    assert all(entry["seconds"] > 0 for entry in report.values())


def test_training_refuses_ood_images(quick_dataset):
    ood = quick_dataset["ood"]
    with pytest.raises(ValueError, match="OOD images"):
        train_classifier(ood, quick_dataset["holdout"], TrainConfig(epochs=1))


def test_load_models_names_missing_splits(quick_profile, quick_dataset):
    with pytest.raises(KeyError, match="holdout"):
        load_models(quick_profile, 0, {"train": quick_dataset["train"]})


def test_same_seed_same_weights(quick_dataset):
    small = ImageSet(
        quick_dataset["train"].images[:32],
        quick_dataset["train"].labels[:32],
        quick_dataset["train"].class_names,
    )
    config = TrainConfig(epochs=1, batch_size=16, seed=3)
    a = train_classifier(small, quick_dataset["holdout"], config)
    b = train_classifier(small, quick_dataset["holdout"], config)
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))


def test_train_classifier_trains_another_architecture(quick_dataset):
    train, holdout = quick_dataset["train"], quick_dataset["holdout"]
    built = []

    def linear(num_classes, image_size):
        built.append((num_classes, tuple(image_size)))
        return torch.nn.Sequential(
            torch.nn.Flatten(), torch.nn.Linear(3 * image_size[0] * image_size[1], num_classes)
        )

    config = TrainConfig(epochs=2, batch_size=32, seed=5)
    net = train_classifier(train, holdout, config, architecture=linear)
    assert built == [(len(train.class_names), tuple(train.image_size))]
    assert isinstance(net, torch.nn.Sequential) and not net.training
    assert 1 <= len(net.history_) <= 2
    torch.manual_seed(config.seed)  # the same seeded start the trainer built it from
    start = linear(len(train.class_names), train.image_size)
    assert not torch.equal(start[1].weight, net[1].weight)  # trained, not just built
    assert accuracy(net, holdout) > 1.5 / len(train.class_names)  # better than chance


def test_trained_models_do_not_depend_on_the_runs_thread_count(tmp_path, quick_dataset):
    # a sweep job runs torch on one thread, a plain run on two; the cached models they build
    # under one key must be the same, so training pins profile.training_threads
    profile = dataclasses.replace(
        load_profile("quick"), epochs=1, autoencoder_epochs=1, inpainter_epochs=0
    )
    splits = {"train": quick_dataset["train"], "holdout": quick_dataset["holdout"]}
    before = torch.get_num_threads()
    built = []
    try:
        for run_threads in (1, 2):
            torch.set_num_threads(run_threads)
            cache = ArtifactCache(tmp_path / f"run_{run_threads}_threads")
            built.append(load_models(profile, seed=0, splits=splits, cache=cache))
            assert torch.get_num_threads() == run_threads  # the run's count is restored
    finally:
        torch.set_num_threads(before)
    for net in ("classifier", "autoencoder"):
        a, b = (getattr(models, net).state_dict() for models in built)
        assert all(torch.equal(a[name], b[name]) for name in a), f"{net} weights differ"
    other = dataclasses.replace(profile, training_threads=profile.training_threads + 1)
    assert models_config(other, 0, splits) != models_config(profile, 0, splits)
    with pytest.raises(ConfigError, match="training_threads"):
        dataclasses.replace(profile, training_threads=0)


def test_train_config_is_checked():
    with pytest.raises(ValueError, match="epochs"):
        TrainConfig(epochs=0)


@pytest.mark.slow
def test_task_train_prints_accuracy_and_misclassified(tmp_path, models):
    from helpers import run_main

    result = run_main(
        "task=train",
        "profile=quick",
        f"hydra.run.dir={tmp_path}",
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "test images misclassified" in result.stdout
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["status"] == "complete" and results["error"] is None
    training = results["training"]
    assert 0 < training["misclassified"] < training["test_images"]
    assert 0 < training["test_accuracy"] < 1
    counts = np.array(training["confusion"]["counts"])
    assert training["confusion"]["classes"] == models.class_names
    assert counts.shape == (len(models.class_names),) * 2
    assert counts.sum() == training["test_images"]
    assert np.trace(counts) == training["test_images"] - training["misclassified"]
    assert "confusion (rows: true class, columns: predicted class)" in result.stdout
    assert (tmp_path / "confusion.png").stat().st_size > 0
