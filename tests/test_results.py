import json

from omegaconf import OmegaConf

from parce_bench.results import read_results, update_results


def test_sections_merge_and_config_is_stored(tmp_path):
    assert read_results(tmp_path) == {}
    update_results(tmp_path, {"overall": {"seconds_per_image": 0.1}})
    update_results(
        tmp_path, {"overall": {"correct_vs_ood": {"auroc": 0.9}}}, OmegaConf.create({"seed": 3})
    )
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["overall"] == {"seconds_per_image": 0.1, "correct_vs_ood": {"auroc": 0.9}}
    assert data["config"] == {"seed": 3}
