"""Comparison tables from a folder of run results (the report task's logic)."""

import json
from pathlib import Path

import pytest

from parce_bench.errors import CorruptArtifactError
from parce_bench.report.sweep import NoResultsError, collect_runs, comparison_tables, plugin_label

pytestmark = pytest.mark.unit


def _write_run(folder, estimator, planner_name, auroc, success, trials=10, **config):
    folder.mkdir(parents=True)
    pair = {"ks": auroc - 0.1, "auroc": auroc, "fpr95": 1 - auroc, "n": [10, 5]}
    nav = {
        "success_rate": success,
        "timeout_rate": 1 - success,
        "collision_rate": 0.1,
        "navigation_time": 60.0,
        "path_length": 30.0,
        "trials": trials,
    }
    results = {
        "overall": {
            "correct_vs_misclassified": pair,
            "correct_vs_ood": pair,
            "misclassified_vs_ood": pair,
            "seconds_per_image": 0.001,
        },
        "navigation": {planner_name: {**nav, "per_scenario": {"astro1": nav}}},
        "config": {
            "estimator": {"name": estimator, "value": 1.0},
            "mapper": {"name": "none"},
            **config,
        },
        "status": "complete",
    }
    (folder / "results.json").write_text(json.dumps(results))


def test_rows_per_estimator_and_planner_with_best_in_bold(tmp_path):
    _write_run(tmp_path / "0", "none", "baseline", auroc=0.7, success=0.5)
    _write_run(tmp_path / "1", "none", "trajectory_both", auroc=0.7, success=0.9)
    runs = collect_runs(tmp_path)
    tables = comparison_tables(runs)
    assert set(tables) == {"overall", "navigation", "navigation_astro1"}
    assert len(tables["overall"].rows) == 1  # same estimator config → one row
    nav = tables["navigation"]
    assert [row[2] for row in nav.rows] == ["baseline", "trajectory_both"]
    markdown = nav.to_markdown()
    assert "**90.0**" in markdown and "| 50.0 |" in markdown  # rates in %
    assert r"\textbf{90.0}" in nav.to_latex()


def test_labels_show_non_default_parameters():
    assert plugin_label("estimator", {"name": "none", "value": 1.0}) == "none"
    assert plugin_label("estimator", {"name": "none", "value": 0.5}) == "none(value=0.5)"
    assert plugin_label("estimator", None) == "(not recorded)"  # not the plugin named none


def test_folder_without_results_says_so(tmp_path):
    with pytest.raises(NoResultsError, match="No results.json"):
        collect_runs(tmp_path)
    with pytest.raises(NoResultsError, match="does not exist"):
        collect_runs(tmp_path / "missing")


def test_a_sweep_whose_jobs_all_run_says_so_not_no_results(tmp_path, caplog):
    for job in ("estimator=a", "estimator=b"):
        (tmp_path / job).mkdir()
        (tmp_path / job / "results.json").write_text(json.dumps({"status": "running"}))
    with pytest.raises(NoResultsError, match="2 still running") as error:
        collect_runs(tmp_path)
    assert "No results.json" not in str(error.value)


def test_failed_jobs_are_named_by_their_folders(tmp_path, caplog):
    _write_run(tmp_path / "ok", "none", "baseline", auroc=0.7, success=0.5)
    (tmp_path / "bad").mkdir()
    failed = {"status": "failed", "error": "ConfigError: channels"}
    (tmp_path / "bad" / "results.json").write_text(json.dumps(failed))
    with caplog.at_level("WARNING", logger="parce_bench"):
        assert len(collect_runs(tmp_path)) == 1
    assert f"Left out 1 failed job(s): {tmp_path / 'bad'}" in caplog.text


def test_navigation_rows_name_the_oracle_and_non_default_planner_parameters(tmp_path):
    oracle = {"navigation": {"oracle": True}}
    _write_run(tmp_path / "0", "none", "trajectory_both", 0.7, 0.9, **oracle)
    _write_run(
        tmp_path / "1",
        "none",
        "trajectory_both",
        0.7,
        0.6,
        planner={"name": "trajectory_both", "memory_replans": 0},
        **oracle,
    )
    _write_run(tmp_path / "2", "none", "trajectory_both", 0.7, 0.2)
    rows = comparison_tables(collect_runs(tmp_path))["navigation"].rows
    assert sorted(tuple(row[:3]) for row in rows) == [
        ("none", "none", "trajectory_both"),
        ("oracle", "oracle", "trajectory_both"),
        ("oracle", "oracle", "trajectory_both(memory_replans=0)"),
    ]


def test_a_row_pooled_over_trainings_shows_their_count_and_range(tmp_path):
    profile = {"name": "default", "epochs": 30, "training_threads": 2, "trials": 10}
    one_thread = {**profile, "training_threads": 1}
    # seed 0 in two blocks of trial seeds: one training; seed 1 and a one-thread training
    _write_run(tmp_path / "a", "none", "trajectory_both", 0.7, 0.8, seed=0, profile=profile)
    _write_run(
        tmp_path / "b",
        "none",
        "trajectory_both",
        0.7,
        0.6,
        seed=0,
        profile={**profile, "trials": 5},  # navigation-only field: same models
        navigation={"first_trial": 10},
    )
    _write_run(tmp_path / "c", "none", "trajectory_both", 0.7, 0.5, seed=1, profile=profile)
    _write_run(tmp_path / "d", "none", "trajectory_both", 0.7, 0.2, seed=0, profile=one_thread)
    (row,) = comparison_tables(collect_runs(tmp_path))["navigation"].rows
    assert row[8:] == [40, 3, "20–70", "10–10"]  # seed 0 pools to 70 %
    assert row[3] == pytest.approx(52.5)  # rates in %, as in the per-run table

    _write_run(tmp_path / "oracle", "none", "baseline", 0.7, 0.9, navigation={"oracle": True})
    single = {r[2]: r for r in comparison_tables(collect_runs(tmp_path))["navigation"].rows}
    assert single["baseline"][9:] == [None, None, None]  # the oracle uses no trained model


def test_a_planner_that_read_no_competency_is_labelled_so(tmp_path):
    """The runner records what a planner did not read as null: the baseline's row names
    neither estimator nor mapper, whatever the config's (unused) ones were, nor any training;
    turning_overall's names no mapper."""
    _write_run(tmp_path / "a", "parce", "baseline", 0.7, 0.2)
    _write_run(tmp_path / "b", "parce", "trajectory_both", 0.7, 0.8)
    _write_run(tmp_path / "c", "parce", "turning_overall", 0.7, 0.4)
    for folder, estimator, mapper in (
        ("a", None, None),
        ("b", "parce", "none"),
        ("c", "parce", None),
    ):
        path = tmp_path / folder / "results.json"
        results = json.loads(path.read_text())
        for entry in results["navigation"].values():
            entry.update(estimator=estimator, mapper=mapper)
        path.write_text(json.dumps(results))
    rows = {r[2]: r for r in comparison_tables(collect_runs(tmp_path))["navigation"].rows}
    assert rows["baseline"][:2] == ["—", "—"] and rows["baseline"][9] is None
    assert rows["trajectory_both"][:2] == ["parce(value=1.0)", "none"]
    assert rows["turning_overall"][:2] == ["parce(value=1.0)", "—"]  # read no map
    assert rows["turning_overall"][9] == 1  # but a trained model's score


def test_failed_jobs_are_left_out_and_a_corrupt_file_is_named(tmp_path, caplog):
    _write_run(tmp_path / "ok", "none", "baseline", auroc=0.7, success=0.5)
    failed = tmp_path / "failed"
    failed.mkdir()
    (failed / "results.json").write_text(json.dumps({"status": "failed", "error": "ConfigError"}))
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "results.json").write_text(json.dumps({"status": "running", "overall": {}}))
    with caplog.at_level("WARNING", logger="parce_bench"):
        runs = collect_runs(tmp_path)
    assert [Path(run["_folder"]).name for run in runs] == ["ok"]
    assert "Left out 1 failed job(s)" in caplog.text and "ConfigError" in caplog.text
    assert "Left out 1 unfinished job(s)" in caplog.text and "killed" in caplog.text
    (failed / "results.json").write_text('{"status": "compl')  # cut by a killed job
    with pytest.raises(CorruptArtifactError, match="not valid JSON .*rerun the job"):
        collect_runs(tmp_path)
    with pytest.raises(NoResultsError, match="is a file; give the folder"):
        collect_runs(failed / "results.json")


def test_a_navigation_entry_is_labelled_by_its_own_setup(tmp_path):
    """Planners run into one folder one after another: each entry keeps the estimator it
    ran with, though the folder's config is the last run's (here an evaluate of knn)."""
    _write_run(tmp_path / "a", "knn", "turning_overall", 0.7, 0.4)
    path = tmp_path / "a" / "results.json"
    results = json.loads(path.read_text())
    entry = results["navigation"]["turning_overall"]
    entry["config"] = {"estimator": {"name": "softmax"}, "seed": 3}
    path.write_text(json.dumps(results))
    (row,) = comparison_tables(collect_runs(tmp_path))["navigation"].rows
    assert row[0] == "softmax"


def test_metric_rows_pooled_over_trainings_show_their_ranges_and_learned_values(tmp_path):
    for seed, auroc, z in ((0, 0.8, 0.45), (1, 0.9, 5.0), (2, 0.85, 5.0)):
        _write_run(tmp_path / str(seed), "none", "baseline", auroc=auroc, success=0.5, seed=seed)
        path = tmp_path / str(seed) / "results.json"
        results = json.loads(path.read_text())
        results["overall"]["learned"] = {"z": z}
        path.write_text(json.dumps(results))
    _write_run(tmp_path / "again", "none", "baseline", auroc=0.8, success=0.5, seed=0)
    table = comparison_tables(collect_runs(tmp_path))["overall"]
    (row,) = table.rows
    cell = dict(zip(table.columns, row, strict=True))
    assert cell["Trainings"] == 3  # the rerun of seed 0 is the same training
    assert cell["C–O AUROC range"] == "0.800–0.900"
    assert cell["C–O AUROC"] == pytest.approx((0.8 + 0.9 + 0.85) / 3)  # a training counts once
    assert cell["Learned"] == "z 0.45–5"


def test_a_single_training_has_no_range():
    runs = [{"overall": {"correct_vs_ood": {"auroc": 0.7}, "learned": {"z": 1.0}}, "config": {}}]
    table = comparison_tables(runs)["overall"]
    cell = dict(zip(table.columns, table.rows[0], strict=True))
    assert cell["Trainings"] == 1 and cell["C–O AUROC range"] is None and cell["Learned"] == "z 1"


def test_regional_tables_show_aupro_and_the_novel_sets_get_tables_of_their_own():
    pair = {"ks": 0.5, "auroc": 0.8, "fpr95": 0.6, "aupro": 0.4}
    regional = {"id_vs_unfamiliar": pair, "familiar_vs_unfamiliar": pair}
    runs = [{"regional": regional, "regional_novel": regional, "overall_novel": {}, "config": {}}]
    tables = comparison_tables(runs)
    assert set(tables) == {"regional", "regional_novel", "overall_novel"}
    cell = dict(
        zip(tables["regional_novel"].columns, tables["regional_novel"].rows[0], strict=True)
    )
    assert cell["ID–U AUPRO"] == 0.4 and cell["F–U AUROC"] == 0.8
    assert not any("AUPRO" in column for column in tables["overall_novel"].columns)


def test_the_ground_band_column_shows_where_a_run_has_it():
    old = {"ks": 0.5, "auroc": 0.8, "fpr95": 0.6, "aupro": 0.4}
    new = {**old, "ground_auroc": 0.7}
    runs = [
        {"regional": {"id_vs_unfamiliar": old}, "config": {"mapper": {"name": "padim"}}},
        {"regional": {"id_vs_unfamiliar": new}, "config": {"mapper": {"name": "parce"}}},
    ]
    table = comparison_tables(runs)["regional"]
    cells = {row[0]: dict(zip(table.columns, row, strict=True)) for row in table.rows}
    assert cells["parce"]["ID–U ground AUROC"] == 0.7
    assert cells["padim"]["ID–U ground AUROC"] is None  # older code: no band measured
    only_old = comparison_tables(runs[:1])["regional"]
    assert not any("ground" in column for column in only_old.columns)


def test_runs_at_two_image_sizes_get_rows_of_their_own():
    def run(height, width, auroc, success):
        profile = {"image_height": height, "image_width": width}
        config = {"seed": 0, "profile": profile, "estimator": {"name": "parce"}}
        navigation = {"trajectory_both": {"success_rate": success, "trials": 10}}
        overall = {"correct_vs_ood": {"auroc": auroc}}
        return {"config": config, "overall": overall, "navigation": navigation}

    runs = [run(240, 320, 0.7, 0.4), run(48, 64, 0.9, 0.6), run(96, 128, 0.8, 0.5)]
    tables = comparison_tables(runs)
    overall = tables["overall"]
    cells = [dict(zip(overall.columns, row, strict=True)) for row in overall.rows]
    assert [(c["Images"], c["C–O AUROC"], c["Trainings"]) for c in cells] == [
        ("48×64", 0.9, 1),  # smaller images first, by number
        ("96×128", 0.8, 1),
        ("240×320", 0.7, 1),
    ]
    navigation = tables["navigation"]
    rows = [dict(zip(navigation.columns, row, strict=True)) for row in navigation.rows]
    assert [(r["Images"], r["Success"]) for r in rows] == [
        ("48×64", 60.0),
        ("96×128", 50.0),
        ("240×320", 40.0),
    ]
    one_size = comparison_tables([run(96, 128, 0.8, 0.5), run(96, 128, 0.7, 0.4)])
    assert "Images" not in one_size["overall"].columns
    assert "Images" not in one_size["navigation"].columns
