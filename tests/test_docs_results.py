"""docs/scripts: the README's and docs' results tables and pictures are generated."""

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "docs" / "scripts"


def _load(name: str):
    """A docs script as a module (docs/scripts is not a package)."""
    spec = importlib.util.spec_from_file_location(f"docs_{name}", SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # a dataclass's string annotations are looked up there
    spec.loader.exec_module(module)
    return module


def _script():
    return _load("results_tables")


def test_committed_tables_are_what_the_script_writes():
    stale = [
        str(path.relative_to(ROOT))
        for path, text in _script().generated().items()
        if not path.is_file() or path.read_text() != text
    ]
    assert not stale, f"run python docs/scripts/results_tables.py: {stale} are out of date"


def _evaluated(seed: int, auroc: float) -> dict:
    """A results.json as task=evaluate writes it, cut to what the overall table reads."""
    config = {"task": "evaluate", "seed": seed, "profile": {"name": "quick"}}
    config["estimator"] = {"name": "parce"}
    overall = {"correct_vs_ood": {"auroc": auroc, "ks": 0.5, "fpr95": 0.4}, "learned": {"z": 1}}
    return {"status": "complete", "config": config, "overall": overall}


def test_readme_block_gets_the_pooled_tables(tmp_path):
    runs = tmp_path / "docs" / "results" / "runs" / "demo"
    for seed, auroc in ((0, 0.7), (1, 0.9)):
        (runs / f"s{seed}").mkdir(parents=True)
        (runs / f"s{seed}" / "results.json").write_text(json.dumps(_evaluated(seed, auroc)))
    (runs / "about.md").write_text("Two trainings of a demo.\n")
    readme = "intro\n<!-- results:demo:start -->\nold\n<!-- results:demo:end -->\nrest\n"
    (tmp_path / "README.md").write_text(readme)
    out = _script().generated(tmp_path)
    text = out[tmp_path / "README.md"]
    block = text.split("<!-- results:demo:start -->\n")[1].split("<!-- results:demo:end -->")[0]
    assert "old" not in block and text.endswith("<!-- results:demo:end -->\nrest\n")
    row = next(line for line in block.splitlines() if line.startswith("| parce"))
    assert "0.8" in row and "0.700–0.900" in row and "| 2 |" in row
    page = out[tmp_path / "docs" / "results" / "demo.md"]
    assert page.startswith("# Results: demo") and block.strip() in page
    assert page.index("Two trainings of a demo.") < page.index("**Overall")


def test_the_per_training_table_shows_each_runs_learned_values():
    runs = []
    for seed, z in ((0, 1.0), (3, 5.0)):
        run = _evaluated(seed, 0.8)
        run["overall"]["learned"] = {"z": z}
        run["training"] = {"test_accuracy": 0.5 + seed / 10}
        if seed == 3:  # a grid edge shows per training, beside a pipeline's stage times
            run["stage_seconds"] = {"data": 10, "train": 20, "evaluate": 3, "navigate": 4}
        runs.append({**run, "_folder": f"/runs/s{seed}"})
    table = _script().per_training_table(runs)
    rows = [line for line in table.splitlines() if line.startswith("| s")]
    assert rows == [
        "| s0 | 0 | 0.500 | 0.800 | z 1 | -- | -- | -- | -- |",
        "| s3 | 3 | 0.800 | 0.800 | z 5 | -- | -- | -- | 10 / 20 / 3 / 4 (sum 37) |",
    ]


def test_script_without_runs_leaves_the_readme(tmp_path):
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    out = _script().generated(tmp_path)
    assert out == {tmp_path / "README.md": (ROOT / "README.md").read_text()}


def test_the_paper_block_puts_the_papers_numbers_beside_the_named_cells(tmp_path):
    runs = tmp_path / "docs" / "results" / "runs" / "demo"
    for seed, auroc in ((0, 0.7), (1, 0.9)):
        (runs / f"s{seed}").mkdir(parents=True)
        (runs / f"s{seed}" / "results.json").write_text(json.dumps(_evaluated(seed, auroc)))
    row = {"quantity": "C–O AUROC", "paper": 0.99, "group": "demo", "table": "overall"}
    row |= {"row": {"Estimator": "parce"}, "column": "C–O AUROC"}
    paper = tmp_path / "docs" / "results" / "paper.json"
    paper.write_text(json.dumps({"rows": [row]}))
    (tmp_path / "README.md").write_text(
        "<!-- results:paper:start -->\n<!-- results:paper:end -->\n"
    )
    readme = _script().generated(tmp_path)[tmp_path / "README.md"]
    line = "| C–O AUROC | 0.99 | 0.800 | 0.700–0.900 | 2 | [demo](docs/results/demo.md) |"
    assert line in readme.splitlines()
    paper.write_text(json.dumps({"rows": [row | {"row": {"Estimator": "knn"}}]}))
    with pytest.raises(SystemExit, match="names demo/overall row .*knn.*: 0 rows, not one"):
        _script().generated(tmp_path)


def _images_script():
    return _load("images")


def test_run_pictures_are_copied_with_a_still(tmp_path, monkeypatch):
    import imageio.v3 as iio
    import numpy as np

    images = _images_script()
    monkeypatch.setattr(images, "IMAGES", tmp_path / "images")
    (tmp_path / "images").mkdir()
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.json").write_text("{}")
    (run / "trajectories_astro1.png").write_bytes(b"png")
    (run / "map_astro1.png").write_bytes(b"png")
    frames = np.zeros((5, 8, 12, 3), dtype=np.uint8)
    frames[3, :, 3:6, 0] = 200  # frame 3's map panel (the second quarter) is red
    iio.imwrite(run / f"planning_trajectory_both_{images.GIF_SCENARIO}.gif", frames)
    written = {p.name for p in images.copy_run_pictures(run)}
    assert written == {
        "map_astro1.png",
        "trajectories_astro1.png",
        f"planning_trajectory_both_{images.GIF_SCENARIO}.gif",
        "planning.png",
    }
    still = iio.imread(tmp_path / "images" / "planning.png")
    assert still.shape == (8, 12, 3) and still[:, 3:6, 0].min() >= 190  # the flagged frame


def test_run_pictures_need_a_run_folder(tmp_path):
    with pytest.raises(SystemExit, match="not a run folder"):
        _images_script().copy_run_pictures(tmp_path)


def test_add_run_keeps_the_chosen_sections(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    results = _evaluated(0, 0.7) | {"regional": {"x": 1}}
    (run / "results.json").write_text(json.dumps(results))
    script = _script()
    written = script.add_run("demo", "s0", run, ["overall"], root=tmp_path)
    assert set(json.loads(written.read_text())) == {"status", "config", "overall"}
    with pytest.raises(SystemExit, match="has no \\['navigation'\\]"):
        script.add_run("demo", "s0", run, ["navigation"], root=tmp_path)
    (run / "results.json").write_text(json.dumps(results | {"status": "running"}))
    with pytest.raises(SystemExit, match="finished runs only"):
        script.add_run("demo", "s1", run, None, root=tmp_path)


def test_the_measurement_plan_has_every_committed_run_and_no_other():
    """docs/scripts/measure.py reruns what the results pages show: the same names per group."""
    measure = _load("measure")
    planned = measure.plan(seeds=[0, 1, 2, 3, 4], study_seeds=[0, 3, 4])
    for group in measure.GROUPS:
        committed = {p.name for p in (ROOT / "docs/results/runs" / group).iterdir() if p.is_dir()}
        assert {m.name for m in planned if m.group == group} == committed, group
    runs = measure.runs(planned, measure.GROUPS, Path("/out"), ["profile=quick", "seed=9"])
    served = [m for run in runs for m in run.measurements]
    assert len(served) == len(planned) and len(runs) < len(planned)  # PaRCE's rows reuse runs
    main_job = next(run for run in runs if run.folder == Path("/out/main_job/s0"))
    assert {f"{m.group}/{m.name}" for m in main_job.measurements} >= {
        "overall_estimators/parce_s0",
        "regional_mappers/parce_s0",
        "planners/trajectory_both_s0",
    }
    assert main_job.overrides[-2:] == ("profile=quick", "seed=9")  # --args replace a key
    assert "seed=0" not in main_job.overrides
    with pytest.raises(SystemExit, match="reads the run of main_job/s3, which is not planned"):
        measure.runs(measure.plan([0], [3]), ["planners"], Path("/out"), [])


def _heldout_campaign(out: Path, *args: str) -> list[str]:
    """measure.py over the held-out-trials group of seed 0 into ``out``, ``--args`` ``args``."""
    command = [sys.executable, str(SCRIPTS / "measure.py"), "--out", str(out)]
    return command + ["--groups", "heldout_trials", "--seeds", "0", "--study-seeds", "0", *args]


#: --args of a campaign that drives the baseline in astro1: it trains nothing.
BASELINE_RUN = ("profile=quick", "scenario=astro1", "planner=baseline", "navigation.fit_steps=200")
BASELINE_RUN += ("navigation.gif=false",)


@pytest.mark.integration
def test_a_campaign_runs_then_skips_what_is_complete(tmp_path):
    import subprocess

    command = _heldout_campaign(tmp_path, "--args", *BASELINE_RUN, "trials=1")
    first = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stdout + first.stderr
    assert "[1/1] heldout_trials/trajectory_both_s0: done in" in first.stdout
    run = tmp_path / "heldout_trials" / "trajectory_both_s0"
    results = json.loads((run / "results.json").read_text())
    assert results["status"] == "complete"
    (trial,) = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]
    assert trial["seed"] == 10  # navigation.first_trial=10 of the plan, trials=1 of --args
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "skipped (complete)" in again.stdout, again.stdout


@pytest.mark.integration
@pytest.mark.slow
def test_sigterm_ends_the_campaign_and_its_run_in_one_line(tmp_path):
    import signal
    import subprocess
    import time

    command = _heldout_campaign(tmp_path, "--args", *BASELINE_RUN, "trials=5")
    campaign = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = tmp_path / "heldout_trials" / "trajectory_both_s0"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if (run / "trials.jsonl").is_file() and (run / "trials.jsonl").read_text().strip():
            break
        assert campaign.poll() is None, campaign.communicate()
        time.sleep(0.2)
    campaign.send_signal(signal.SIGTERM)
    stdout, stderr = campaign.communicate(timeout=120)
    assert campaign.returncode == 143, stdout + stderr
    assert stderr.strip() == "measure: terminated. Rerun the same command to go on."
    results = json.loads((run / "results.json").read_text())
    assert results["status"] == "failed" and results["error"] == "Terminated: terminated"


@pytest.mark.integration
def test_a_bad_override_for_every_run_is_one_line_before_any_run(tmp_path):
    import subprocess

    command = _heldout_campaign(tmp_path, "--args", "profile.image_height=50")
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.startswith("measure: error: Image size 50×")
    assert "does not fit" in result.stderr
    assert "(in the run heldout_trials/trajectory_both_s0)" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())  # no run started


def test_a_run_is_done_only_with_a_complete_result_of_the_same_command(tmp_path):
    measure = _load("measure")
    run = measure.Run(tmp_path, ("task=navigate", "trials=1"), [])
    assert not run.done  # an empty folder
    (tmp_path / "results.json").write_text('{"status": "complete"}')
    assert not run.done  # a complete result the campaign did not record
    (tmp_path / measure.COMMAND_FILE).write_text("task=navigate\ntrials=1")
    assert run.done
    assert not measure.Run(tmp_path, ("task=navigate", "trials=2"), []).done
    (tmp_path / "results.json").write_text('{"status": "failed"}')
    assert not run.done
    (tmp_path / "results.json").write_text('{"status": "compl')  # a torn write
    assert not run.done
