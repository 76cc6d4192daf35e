"""The chaos test: a small job SIGKILLed once in each stage ends as an unkilled run does.

Both runs build everything on fresh caches, so this is also the determinism test of the build
path (dataset, training, fitting, dynamics fit): two builds give the same results.json.
"""

import json

import pytest

from parce_bench.chaos import ChaosReport, chaos_run, differences, leftover_temporaries

#: A job small enough for the suite: fewer images than the quick profile, one scenario.
SMALL_JOB = [
    "profile=quick",
    "torch_threads=1",
    "profile.id_images=160",  # 20 per class: every split still holds every class
    "profile.ood_images=16",
    "profile.novel_images=8",
    "profile.eval_images=16",
    "scenario=astro1",
    "navigation.fit_steps=200",
    "navigation.gif=false",
    "navigation.plots=false",
]


@pytest.mark.integration
@pytest.mark.slow
def test_a_job_killed_in_every_stage_ends_as_an_unkilled_run(tmp_path):
    report = chaos_run(SMALL_JOB, tmp_path, kills=4, seed=0)
    assert report.problems() == [], (tmp_path / "chaos.log").read_text()[-3000:]
    assert report.kills == 4 and report.reruns == 4
    assert report.trials_expected == 1
    assert "data" in report.kills_by_stage  # the first kill aims at the data stage
    trials = (tmp_path / "chaos" / "run" / "trials.jsonl").read_text().splitlines()
    assert len(trials) == 1


@pytest.mark.unit
def test_differences_name_the_changed_paths_and_ignore_timing():
    a = {"overall": {"auroc": 0.9, "seconds_per_image": 0.01}, "stage_seconds": {"data": 3}}
    b = {"overall": {"auroc": 0.8, "seconds_per_image": 0.02}, "trials": [1]}
    assert differences(a, b) == ["overall.auroc", "trials"]
    assert differences(a, json.loads(json.dumps(a))) == []
    assert differences([{"wall_seconds": 1, "x": 1}], [{"wall_seconds": 2, "x": 1}]) == []


@pytest.mark.unit
def test_leftover_temporaries_are_atomic_writes_and_build_folders_not_locks(tmp_path):
    (tmp_path / "models" / ".abc.x1y2").mkdir(parents=True)  # a killed build
    (tmp_path / "models" / ".abc.lock").write_text("")
    (tmp_path / ".results.json.q9.tmp").write_text("{")  # a killed atomic write
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text("")
    assert leftover_temporaries(tmp_path) == [".results.json.q9.tmp", "models/.abc.x1y2"]


@pytest.mark.unit
def test_a_report_names_each_failed_check():
    report = ChaosReport(final_returncode=0, trials_expected=5, trials_duplicated=1)
    report.leftovers = ["models/.abc.x1y2"]
    assert report.problems() == [
        "trials: 0 lost, 1 duplicated, 0 differing of 5",
        "temporary files left: ['models/.abc.x1y2']",
    ]
    assert ChaosReport(final_returncode=0).problems() == []
