"""task=evaluate end to end: Hydra composition, fitting through the cache, results and files."""

import json

import pytest
from hydra import compose, initialize_config_module

from parce_bench.app import register_configs
from parce_bench.cache import ArtifactCache
from parce_bench.config import ConfigError
from parce_bench.evaluation import compare_or_empty
from parce_bench.perception import prepare_perception
from parce_bench.tasks import RunContext
from parce_bench.tasks.evaluate import evaluate


def _compose(*overrides):
    register_configs()
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        return compose("config", overrides=["task=evaluate", *overrides])


def test_evaluate_writes_the_design_schema(tmp_path, splits, quick_profile):
    cfg = _compose("estimator=parce", "mapper=parce", "estimator.calibrate_z=true")
    ctx = RunContext(output_dir=tmp_path, profile=quick_profile, cache=ArtifactCache())
    perception = prepare_perception(cfg, ctx, splits=splits)
    assert perception.estimator.z_ != cfg.estimator.z  # calibrated on the holdout split
    evaluate(cfg, ctx, perception)

    results = json.loads((tmp_path / "results.json").read_text())
    for pair in ("correct_vs_misclassified", "correct_vs_ood", "misclassified_vs_ood"):
        assert set(results["overall"][pair]) == {"ks", "auroc", "fpr95", "n"}
    assert results["overall"]["correct_vs_ood"]["auroc"] > 0.9
    assert results["overall"]["seconds_per_image"] > 0 and results["overall"]["threads"] >= 1
    n_test, n_ood = len(splits["test"]), len(splits["ood"])
    correct, ood = results["overall"]["correct_vs_ood"]["n"]
    assert ood == n_ood and correct + results["overall"]["misclassified"] == n_test
    for pair in ("id_vs_unfamiliar", "familiar_vs_unfamiliar"):
        assert set(results["regional"][pair]) == {"ks", "auroc", "fpr95", "n"}
    id_pixels, unfamiliar = results["regional"]["id_vs_unfamiliar"]["n"]
    assert id_pixels == splits["test"].images[..., 0].size
    assert unfamiliar == int(splits["ood"].masks.sum())
    assert results["regional"]["id_vs_unfamiliar"]["auroc"] > 0.8
    assert results["config"]["estimator"]["name"] == "parce"
    for stem in ("overall", "regional"):
        for ext in ("md", "csv", "tex"):
            assert (tmp_path / f"{stem}.{ext}").stat().st_size > 0
    for plot in ("overall_scores.png", "regional_scores.png", "regional_examples.png"):
        assert (tmp_path / plot).stat().st_size > 1000

    # the second preparation loads the fitted estimator from the cache: same scores
    again = prepare_perception(cfg, ctx, splits=splits)
    images = splits["ood"].images[:4]
    assert (again.estimator.score(images) == perception.estimator.score(images)).all()


def test_bad_plugin_value_is_a_config_error(tmp_path, splits, quick_profile):
    cfg = _compose("mapper=parce", "mapper.smoothing=median")
    ctx = RunContext(output_dir=tmp_path, profile=quick_profile, cache=ArtifactCache())
    with pytest.raises(ConfigError, match="smoothing must be one of"):
        prepare_perception(cfg, ctx, splits=splits)


def test_an_empty_group_gives_no_metrics_instead_of_failing():
    import numpy as np

    section = compare_or_empty(np.array([0.9, 0.8]), np.array([]))
    assert section == {"ks": None, "auroc": None, "fpr95": None, "n": [2, 0]}
