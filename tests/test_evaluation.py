"""task=evaluate end to end: Hydra composition, fitting through the cache, results and files."""

import json

import numpy as np
import pytest
from helpers import run_main
from hydra import compose, initialize_config_module

from parce_bench.app import register_configs
from parce_bench.cache import ArtifactCache
from parce_bench.errors import ConfigError
from parce_bench.evaluation import compare_or_empty, evaluation_splits
from parce_bench.perception import prepare_perception
from parce_bench.run import RunContext, load_run_config
from parce_bench.tasks.evaluate import evaluate

pytestmark = pytest.mark.integration


def _compose(*overrides):
    register_configs()
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        return load_run_config(
            compose("config", overrides=["task=evaluate", "profile=quick", *overrides])
        )


def _check_pair(section, n=None, regional=False):
    # regional pairs add the per-region overlap (AUPRO up to FPR 0.3) and the ground band's AUROC
    extra = {"aupro", "ground_auroc"} if regional else set()
    assert set(section) == {"ks", "auroc", "fpr95", "n"} | extra
    for key in ("ks", "auroc", "fpr95", *extra):
        assert 0.0 <= section[key] <= 1.0
    if n is not None:
        assert section["n"] == n


def test_evaluation_reads_the_profiles_share_of_test_and_ood(quick_dataset):
    test, ood = evaluation_splits(quick_dataset, limit=10)  # profile.eval_images
    assert len(test) == len(ood) == 10
    assert np.array_equal(ood.masks, quick_dataset["ood"].masks[:10])  # the first ten, aligned
    full_test, full_ood = evaluation_splits(quick_dataset, limit=None)
    assert len(full_test) == len(quick_dataset["test"]) > 10
    assert len(full_ood) == len(quick_dataset["ood"])
    no_ood = {**quick_dataset, "ood": quick_dataset["ood"].subset(slice(0, 0))}
    with pytest.raises(ConfigError, match="no OOD images to evaluate on"):
        evaluation_splits(no_ood, limit=None)  # a data_dir without OOD/


def test_evaluate_writes_the_design_schema(tmp_path, quick_dataset, models):
    run = _compose("estimator=parce", "estimator.calibrate_z=true", "mapper=parce")
    ctx = RunContext(output_dir=tmp_path, cache=ArtifactCache())
    perception = prepare_perception(run, ctx, splits=quick_dataset)
    assert perception.estimator.z_ != run.estimator.params.z  # calibrated on the holdout
    evaluate(run, ctx, perception)

    results = json.loads((tmp_path / "results.json").read_text())
    test, ood = quick_dataset["test"], quick_dataset["ood"].subset(slice(0, 96))
    overall = results["overall"]
    wrong = overall["misclassified"]
    assert 0 < wrong < len(test)  # the C–M pair needs both groups
    _check_pair(overall["correct_vs_misclassified"], [len(test) - wrong, wrong])
    _check_pair(overall["correct_vs_ood"], [len(test) - wrong, len(ood)])
    _check_pair(overall["misclassified_vs_ood"], [wrong, len(ood)])
    assert overall["seconds_per_image"] > 0 and overall["threads"] >= 1
    regional = results["regional"]
    n_unfamiliar = int(ood.masks.sum())
    _check_pair(regional["id_vs_unfamiliar"], [test.images[..., 0].size, n_unfamiliar], True)
    _check_pair(regional["familiar_vs_unfamiliar"], [int((~ood.masks).sum()), n_unfamiliar], True)
    assert results["config"]["estimator"]["name"] == "parce"
    # what calibration chose is recorded beside the scores
    assert overall["learned"] == {
        "z": perception.estimator.z_,
        "holdout_accuracy": perception.estimator.holdout_accuracy_,
    }
    assert regional["learned"] == perception.mapper.learned_scalars()
    for stem in ("overall", "regional"):
        for ext in ("md", "csv", "tex"):
            assert (tmp_path / f"{stem}.{ext}").stat().st_size > 0
    for plot in ("overall_scores.png", "regional_scores.png", "regional_examples.png"):
        assert (tmp_path / plot).stat().st_size > 1000

    # the second preparation loads the fitted estimator from the cache: same scores
    again = prepare_perception(run, ctx, splits=quick_dataset)
    images = ood.images[:4]
    assert (again.estimator.score(images) == perception.estimator.score(images)).all()
    assert (again.mapper.map(images) == perception.mapper.map(images)).all()


@pytest.mark.slow
def test_task_evaluate_through_the_command_line(tmp_path, models, quick_dataset, quick_profile):
    """``python -m parce_bench task=evaluate`` on the quick profile (data + models cached): the
    numbers it writes are those of the same plugins evaluated in this process."""
    result = run_main(
        "task=evaluate",
        "profile=quick",
        "estimator=knn",
        "estimator.k=5",
        "mapper=padim",
        "torch_threads=1",
        f"hydra.run.dir={tmp_path}",
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "C–O AUROC" in result.stdout and "ID–U AUROC" in result.stdout
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["config"]["estimator"] == {"name": "knn", "k": 5}
    _check_pair(results["overall"]["correct_vs_ood"])
    _check_pair(results["regional"]["id_vs_unfamiliar"], regional=True)
    from parce_bench.evaluation import evaluate_overall, evaluate_regional
    from parce_bench.registry import estimators, mappers

    train, holdout = quick_dataset["train"], quick_dataset["holdout"]
    test, ood = evaluation_splits(quick_dataset, quick_profile.eval_images)
    knn = estimators.create("knn", k=5).fit(models, train, holdout)
    overall, _ = evaluate_overall(knn, models.classifier, test, ood)
    regional, _, _ = evaluate_regional(
        mappers.create("padim").fit(models, train, holdout), test, ood
    )
    for section, expected in (("overall", overall), ("regional", regional)):
        for pair in ("correct_vs_ood", "id_vs_unfamiliar"):
            if pair in expected:
                for key in set(expected[pair]) & {"ks", "auroc", "fpr95", "aupro", "ground_auroc"}:
                    written = results[section][pair][key]
                    assert written == pytest.approx(expected[pair][key], abs=1e-9), (pair, key)


def test_the_ground_band_is_the_lowest_quarter_of_the_object_in_each_column():
    from parce_bench.evaluation import ground_band

    masks = np.zeros((3, 40, 20), dtype=bool)
    masks[0, 10:30, 5:10] = True  # 20 rows tall: the band is its lowest 5 rows
    masks[1, 10:30, 5:10] = True
    masks[1, 30:34, 7] = True  # a leg reaching lower: 24 rows tall, 6 rows of band
    band = ground_band(masks)
    assert np.array_equal(np.flatnonzero(band[0].any(axis=1)), np.arange(25, 30))
    assert band[0].sum() == 5 * 5 and not (band[0] & ~masks[0]).any()
    assert np.array_equal(np.flatnonzero(band[1][:, 7]), np.arange(28, 34))  # the leg's column
    assert np.array_equal(np.flatnonzero(band[1][:, 5]), np.arange(24, 30))  # the others'
    assert not band[2].any()  # an image without an object has no band
    assert ground_band(masks, share=1.0)[0].sum() == masks[0].sum()


def test_bad_plugin_value_is_a_config_error():
    with pytest.raises(ConfigError, match="mapper.grouping must be one of"):
        _compose("mapper=parce", "mapper.grouping=median")


def test_an_empty_group_gives_no_metrics_instead_of_failing():
    section = compare_or_empty(np.array([0.9, 0.8]), np.array([]))
    assert section == {"ks": None, "auroc": None, "fpr95": None, "n": [2, 0]}
