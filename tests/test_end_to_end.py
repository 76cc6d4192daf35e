"""The main job end to end on the quick profile: sweeps, resume, report, determinism.

These run the real command line (Hydra, joblib launcher, simulator, training, navigation) in
subprocesses, sharing this session's artifact cache.
"""

import json

import pytest
from helpers import run_cli, run_main

from parce_bench.chaos import differences

pytestmark = pytest.mark.integration

QUICK_NAV = ["profile=quick", "scenario=astro1", "trials=1", "navigation.gif=false"]


@pytest.mark.slow
def test_sweep_then_resume_then_report(tmp_path, models):
    sweep = [
        "-m",
        "task=evaluate",
        "estimator=softmax,energy",
        "mapper=none",
        "profile=quick",
        "hydra.sweep.dir=sweep",
    ]
    first = run_main(*sweep, cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    jobs = sorted(p for p in (tmp_path / "sweep").iterdir() if p.is_dir())
    assert len(jobs) == 2
    for job in jobs:
        assert json.loads((job / "results.json").read_text())["status"] == "complete"
    stamps = [(job / "results.json").stat().st_mtime_ns for job in jobs]

    # a killed sweep: one job's result is gone, the other is complete → only one job reruns
    (jobs[0] / "results.json").unlink()
    again = run_main(*sweep, cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    assert (jobs[0] / "results.json").is_file()
    assert (jobs[1] / "results.json").stat().st_mtime_ns == stamps[1]
    assert "Skipping" in (jobs[1] / "app.log").read_text()

    report = run_main("task=report", f"sweep_dir={tmp_path / 'sweep'}", cwd=tmp_path)
    assert report.returncode == 0, report.stderr[-3000:]
    table = (tmp_path / "sweep" / "report" / "overall.md").read_text()
    assert "| energy |" in table and "| softmax |" in table
    assert (
        report.stdout.strip() == (tmp_path / "sweep" / "report" / "tables.md").read_text().strip()
    )
    assert f"Comparison of 2 runs written to {tmp_path / 'sweep' / 'report'}" in report.stderr
    assert "**" in table  # best values in bold
    assert (tmp_path / "sweep" / "report" / "overall.tex").is_file()


@pytest.mark.slow
def test_same_command_twice_gives_identical_numbers(tmp_path, models):
    command = [
        "task=pipeline",
        "estimator=parce",
        "mapper=parce",
        "planner=trajectory_both",
        "torch_threads=1",  # the other xdist worker has the second core
        *QUICK_NAV,
    ]
    outcomes = []
    for name in ("a", "b"):
        result = run_cli(*command, f"hydra.run.dir={name}", cwd=tmp_path)
        assert result.returncode == 0, result.stderr[-3000:]
        assert "Navigation, all scenarios" in result.stdout
        assert "These tables come from one training (seed=0, profile=quick)" in result.stdout
        data = json.loads((tmp_path / name / "results.json").read_text())
        assert set(data) >= {"overall", "regional", "navigation", "config"}
        # the navigation records the z of the same fitted estimator
        learned = data["navigation"]["trajectory_both"]["learned"]
        assert learned["estimator"] == data["overall"]["learned"] and "z" in learned["estimator"]
        outcomes.append(data)
    assert differences(*outcomes) == []
