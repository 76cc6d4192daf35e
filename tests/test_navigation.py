"""The navigation benchmark on the real simulator: trials, outcomes, results, tables, resume."""

import json
import warnings
from dataclasses import asdict

import numpy as np
import pytest
from helpers import run_main

from parce_bench.cache import MANIFEST, ArtifactCache, file_sha256
from parce_bench.errors import CorruptArtifactError
from parce_bench.navigation.competency import OracleCompetency
from parce_bench.navigation.dynamics import fitted_dynamics
from parce_bench.navigation.episode import run_trial
from parce_bench.navigation.summary import navigation_section, navigation_table, summarize
from parce_bench.navigation.trial_log import TrialLog, TrialResult
from parce_bench.planners.dynamics_fit import collect_driving_data, fit_dynamics
from parce_bench.registry import planners
from parce_bench.sim import make_env

pytestmark = pytest.mark.integration

SCHEMA = {
    "success_rate",
    "timeout_rate",
    "collision_rate",
    "navigation_time",
    "path_length",
    "trials",
    "per_scenario",
}


def _oracle(env):
    """The oracle's competency source: the env's exact unfamiliar-pixel mask."""
    return OracleCompetency(lambda: env.unfamiliar_mask)


def _trial(name, scenario="astro1", seed=0, **env_options):
    env = make_env(scenario, camera_every=None, **env_options)
    source = _oracle(env)
    planner = planners.create(name).setup(
        camera=env.camera,
        competency=source,
        rover_length=env.rover_length,
        rover_width=env.rover_width,
    )
    planner.registry_name = name
    try:
        return run_trial(env, planner, source, scenario, seed)
    finally:
        env.close()


def test_baseline_hits_the_obstacle_and_trajectory_both_with_the_oracle_avoids_it():
    baseline = _trial("baseline")
    assert baseline.collision and len(baseline.collision_points) >= 1  # where it began
    assert baseline.outcome != "success"
    aware = _trial("trajectory_both")
    assert aware.outcome == "success" and not aware.collision
    assert aware.waypoints_reached == 2 and aware.navigation_time < 75.0
    # the trajectory ends at the scenario's goal and the measured length matches it
    end = np.asarray(aware.trajectory[-1])
    assert np.linalg.norm(end - np.array([14.0, 5.0])) < 1.0
    steps = np.diff(np.asarray(aware.trajectory), axis=0)
    assert aware.path_length == pytest.approx(np.linalg.norm(steps, axis=1).sum())
    assert aware.replans >= aware.navigation_time / 2.0 - 1  # replans every cmd_time = 2 s
    assert set(aware.seconds) == {"render", "estimator", "mapper", "planning", "physics"}


def test_dynamics_fit_on_simulator_driving_data():
    env = make_env("habitat1", camera_every=None, image_height=48, image_width=64)
    data = collect_driving_data(env, 300, seed=1)
    env.close()
    assert len(data.states) == len(data.commands) == len(data.next_states) == 300
    assert (data.states[:, 3] < -0.05).any()  # signed: the random commands back up too
    fit = fit_dynamics(data)
    assert 0.05 < fit.alpha <= 1.0 and 0.05 < fit.beta <= 1.0
    assert fit.rmse_v < 0.2 and fit.rmse_position < 0.05


def test_a_hand_edited_dynamics_fit_is_refused_in_plain_words(tmp_path):
    cache = ArtifactCache(tmp_path)

    def make_small_env():
        return make_env("astro1", camera_every=None, image_height=48, image_width=64)

    fit = fitted_dynamics(cache, make_small_env, {"scenario": "astro1"}, steps=40)
    assert 0.0 < fit.alpha <= 1.0
    (folder,) = (tmp_path / "dynamics").glob("[!.]*")  # not the lock file
    fit_file = folder / "fit.json"
    for edit, complaint in [
        ({"alpha": fit.alpha}, "needs exactly the keys"),
        ({**fit.as_dict(), "alpha": "0.3"}, "'alpha' must be a number"),
        ({**fit.as_dict(), "beta": 1.7}, r"'beta' must lie in \(0, 1\]"),
    ]:
        fit_file.write_text(json.dumps(edit))
        # rewrite the manifest's checksum, as a user editing the cache by hand might
        manifest = json.loads((folder / MANIFEST).read_text())
        manifest["files"]["fit.json"] = {
            "size": fit_file.stat().st_size,
            "sha256": file_sha256(fit_file),
        }
        (folder / MANIFEST).write_text(json.dumps(manifest))
        with pytest.raises(
            CorruptArtifactError, match=f"fit.json is not a dynamics fit .*{complaint}"
        ):
            fitted_dynamics(cache, make_small_env, {"scenario": "astro1"}, steps=40)


def _fake(planner, scenario, seed, outcome, collision, time_s=50.0, length=30.0):
    return TrialResult(
        planner,
        scenario,
        seed,
        "k",
        outcome,
        collision,
        int(collision),
        time_s,
        length,
        1,
        20,
        2,
        1.0,
    )


def test_summary_schema_rates_and_tables(tmp_path):
    trials = [
        _fake("baseline", "astro1", 0, "success", True, 40.0, 20.0),
        _fake("baseline", "astro1", 1, "timeout", True),
        _fake("baseline", "ladder1", 0, "rollover", False),
        _fake("trajectory_both", "astro1", 0, "success", False, 60.0, 30.0),
    ]
    summary = summarize(trials[:3])
    assert summary["success_rate"] == pytest.approx(1 / 3)
    assert summary["timeout_rate"] == pytest.approx(1 / 3)
    assert summary["rollover_rate"] == pytest.approx(1 / 3)
    assert summary["collision_rate"] == pytest.approx(2 / 3)
    assert summary["navigation_time"] == 40.0 and summary["path_length"] == 20.0  # successes
    section = navigation_section(trials)
    assert set(section) == {"baseline", "trajectory_both"}
    assert set(section["baseline"]) >= SCHEMA
    assert set(section["baseline"]["per_scenario"]) == {"astro1", "ladder1"}
    assert section["baseline"]["per_scenario"]["ladder1"]["navigation_time"] is None
    table = navigation_table(section, "all")
    assert [row[0] for row in table.rows] == ["baseline", "trajectory_both"]
    assert "**100.0**" in table.to_markdown()  # best success rate in bold
    # the paper's table has no rollover column: the title says why a row's rates fall short
    assert table.title == "all (rolled over, neither success nor timeout: baseline 1 of 3)"
    per = navigation_table(section, "ladder1", scenario="ladder1")
    assert [row[0] for row in per.rows] == ["baseline"]
    assert navigation_table(section, "astro1", scenario="astro1").title == "astro1"
    log = TrialLog(tmp_path)
    for trial in trials:
        log.append(trial)
    with open(log.path, "a") as handle:
        handle.write('{"planner": "cut sh')  # a line a killed run left half written
    assert log.read() == trials
    with pytest.warns(UserWarning, match="torn last line"):
        log.append(trials[0])  # the next run's first trial must not join the cut line
    assert log.read() == [*trials, trials[0]]
    rerun = _fake("baseline", "astro1", 0, "timeout", False)  # the same pair logged again
    log.append(rerun)
    wanted = [("astro1", 0), ("ladder1", 0), ("astro1", 5)]
    assert log.latest("k", "baseline", wanted) == [rerun, trials[2]]


def test_a_torn_last_line_is_dropped_with_a_warning_before_the_next_append(tmp_path):
    log = TrialLog(tmp_path)
    first, second = (
        _fake("baseline", "astro1", 0, "success", False),
        _fake("baseline", "astro1", 1, "timeout", True),
    )
    log.append(first)
    whole = log.path.read_bytes()
    torn = json.dumps(asdict(second)).encode()[:-7]  # killed in mid-write
    log.path.write_bytes(whole + torn)
    with pytest.warns(UserWarning) as caught:
        log.append(second)
    assert len(caught) == 1 and str(log.path) in str(caught[0].message)
    assert "\n" not in str(caught[0].message)  # one line
    assert log.path.read_bytes() == whole + json.dumps(asdict(second)).encode() + b"\n"
    assert log.read() == [first, second]
    # a whole trial that lacks only its newline is kept, without a warning
    log.path.write_bytes(whole.rstrip(b"\n"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log.append(second)
    assert log.read() == [first, second]


def _navigate(folder, *overrides):
    return run_main(
        "task=navigate",
        "profile=quick",
        "torch_threads=1",
        "navigation.fit_steps=200",
        f"hydra.run.dir={folder}",
        *overrides,
    )


@pytest.mark.slow
def test_task_navigate_writes_results_tables_plots_and_resumes(tmp_path):
    run = tmp_path / "run"
    args = ("planner=trajectory_both", "scenario=astro1", "trials=1", "navigation.oracle=true")
    first = _navigate(run, *args)
    assert first.returncode == 0, first.stderr[-2000:]
    results = json.loads((run / "results.json").read_text())
    entry = results["navigation"]["trajectory_both"]
    assert set(entry) >= SCHEMA and entry["trials"] == 1
    assert set(entry["per_scenario"]) == {"astro1"}
    assert entry["thresholds"]["overall"] == 0.8 and entry["thresholds"]["regional"] == 0.8
    assert 0 < entry["dynamics"]["alpha"] <= 1 and entry["dynamics"]["transitions"] > 0
    for stem in ("navigation", "navigation_astro1"):
        for suffix in ("md", "csv", "tex"):
            assert (run / f"{stem}.{suffix}").stat().st_size > 0
    assert (run / "trajectories_astro1.png").stat().st_size > 0
    assert (run / "planning_trajectory_both_astro1.gif").stat().st_size > 0
    assert results["config"]["planner"]["name"] == "trajectory_both"
    lines = (run / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 1

    again = _navigate(run, *args, "trials=2")  # the finished trial is skipped, one more runs
    assert again.returncode == 0, again.stderr[-2000:]
    trials = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]
    assert [t["seed"] for t in trials] == [0, 1]
    assert (
        json.loads((run / "results.json").read_text())["navigation"]["trajectory_both"]["trials"]
        == 2
    )

    # trials 1 and 2: seed 1 is already there, only seed 2 runs
    shifted = _navigate(run, *args, "trials=2", "navigation.first_trial=1", "navigation.gif=false")
    assert shifted.returncode == 0, shifted.stderr[-2000:]
    trials = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]
    assert [t["seed"] for t in trials] == [0, 1, 2]
    section = json.loads((run / "results.json").read_text())["navigation"]["trajectory_both"]
    assert section["trials"] == 2  # seeds 1 and 2: this run's trials, not the whole log

    # the same scenario name with other contents is another trial: driven again, not reused
    edited = _navigate(run, *args, "scenario.time_limit=5", "navigation.gif=false")
    assert edited.returncode == 0, edited.stderr[-2000:]
    trials = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]
    assert [t["seed"] for t in trials] == [0, 1, 2, 0]
    assert trials[-1]["navigation_time"] <= 5.0 < trials[0]["navigation_time"]
    section = json.loads((run / "results.json").read_text())["navigation"]["trajectory_both"]
    assert section["config"]["scenario"]["time_limit"] == 5


def test_a_setup_fingerprints_the_networks_its_competency_reads(models, quick_dataset):
    from parce_bench.navigation.setup import models_fingerprint
    from parce_bench.registry import estimators

    softmax = estimators.create("softmax").fit(
        models, quick_dataset["train"], quick_dataset["holdout"]
    )
    assert models_fingerprint(softmax, None) == models.fingerprint()
    assert models_fingerprint(None, None) is None  # oracle, baseline


@pytest.mark.slow
def test_ctrl_c_is_one_line_and_the_rerun_goes_on(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    run = tmp_path / "run"
    args = ["task=navigate", "profile=quick", "torch_threads=1", "navigation.fit_steps=200"]
    # three trials: the signal goes out right after the first one is logged, and a quick
    # baseline trial takes seconds, so it lands while the second drives
    args += ["planner=baseline", "scenario=astro1", "trials=3", f"hydra.run.dir={run}"]
    command = [sys.executable, "-m", "parce_bench", *args]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = run / "trials.jsonl"
    deadline = time.monotonic() + 240
    while not (log.is_file() and log.read_text().strip()) and time.monotonic() < deadline:
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)  # while the second trial drives
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr[-2000:]
    assert "parce_bench: interrupted. Rerun the same command" in stderr
    assert "Traceback" not in stderr
    results = json.loads((run / "results.json").read_text())
    assert results["status"] == "failed" and results["error"] == "KeyboardInterrupt: interrupted"
    kept = len(log.read_text().splitlines())
    assert 1 <= kept < 3
    again = run_main(*args)
    assert again.returncode == 0, again.stderr[-2000:]
    assert len(log.read_text().splitlines()) == 3  # only the missing trials ran
    assert json.loads((run / "results.json").read_text())["status"] == "complete"


@pytest.mark.slow
def test_bad_navigation_option_is_a_clear_error(tmp_path):
    result = _navigate(tmp_path / "bad", "+navigation.speedup=2", "scenario=astro1")
    assert result.returncode == 2
    assert "speedup" in result.stderr and "Traceback" not in result.stderr
    negative = _navigate(tmp_path / "bad", "navigation.first_trial=-1", "scenario=astro1")
    assert negative.returncode == 2
    assert (
        "navigation.first_trial must be in [0, " in negative.stderr
        and "Traceback" not in negative.stderr
    )


def test_non_probabilistic_scores_get_thresholds_calibrated_on_holdout_id(models, quick_dataset):
    from parce_bench.navigation.thresholds import calibrate_threshold, decide_thresholds
    from parce_bench.registry import estimators, mappers
    from parce_bench.smoothing import smooth_map

    energy = estimators.create("energy").fit(
        models, quick_dataset["train"], quick_dataset["holdout"]
    )
    recon = mappers.create("reconstruction").fit(
        models, quick_dataset["train"], quick_dataset["holdout"]
    )
    assert not energy.probabilistic and not recon.probabilistic
    holdout = quick_dataset["holdout"].images

    def decided(planner, estimator=energy, mapper=recon):
        return decide_thresholds(planner, estimator, mapper, holdout, oracle=False)

    planner = planners.create("trajectory_both", thresholds={"share": 0.9})
    thresholds, used = decided(planner)
    assert (thresholds.overall, thresholds.regional) == (used["overall"], used["regional"])
    scores = energy.score(holdout)
    assert used["overall"] == pytest.approx(calibrate_threshold(scores, 0.9))
    assert np.mean(scores > used["overall"]) == pytest.approx(0.9, abs=0.05)
    assert used["overall_source"] == "calibrated: 90% of holdout ID exceed"
    _, finer = decided(planners.create("trajectory_both", thresholds={"share": 0.998}))
    assert finer["regional_source"] == "calibrated: 99.8% of holdout ID exceed"  # not "100%"
    kernel = int(round(planner.params.smoothing.window * holdout.shape[1])) | 1
    pixels = np.stack([smooth_map(m, kernel) for m in recon.map(holdout)])
    assert used["regional"] == pytest.approx(calibrate_threshold(pixels, 0.9))
    # min pooling: calibrated on min-pooled holdout maps, so lower than on averaged ones
    pooled_min = planners.create(
        "trajectory_both", smoothing={"method": "min"}, thresholds={"share": 0.9}
    )
    low = decided(pooled_min)[1]["regional"]
    pixels_min = np.stack([smooth_map(m, kernel, "min") for m in recon.map(holdout)])
    assert low == pytest.approx(calibrate_threshold(pixels_min, 0.9)) and low < used["regional"]
    # a probabilistic estimator keeps the paper's 0.8; a configured threshold wins
    assert decided(planner, estimators.create("none"))[1]["overall"] == 0.8
    fixed = planners.create("trajectory_both", thresholds={"regional": 0.3})
    assert decided(fixed)[1]["regional_source"] == "configured"
    # a non-probabilistic score may sit anywhere on the real line, its threshold too
    anywhere = planners.create("trajectory_both", thresholds={"overall": -7.5})
    assert decided(anywhere)[1]["overall"] == -7.5


def test_probabilistic_scores_calibrated_at_a_share_when_asked(models, quick_dataset):
    from parce_bench.errors import ConfigError
    from parce_bench.navigation.config import NavigationConfig
    from parce_bench.navigation.thresholds import calibrate_threshold, decide_thresholds
    from parce_bench.registry import estimators, mappers
    from parce_bench.smoothing import smooth_map

    fit = (models, quick_dataset["train"], quick_dataset["holdout"])
    overall, regional = estimators.create("parce").fit(*fit), mappers.create("parce").fit(*fit)
    assert overall.probabilistic and regional.probabilistic
    holdout = quick_dataset["holdout"].images

    def decided(estimator=overall, **thresholds):
        planner = planners.create("trajectory_both", thresholds=thresholds)
        return decide_thresholds(planner, estimator, regional, holdout, oracle=False)[1]

    assert decided()["overall"] == 0.8
    used = decided(overall_share=0.9, regional_share=0.99)
    scores = overall.score(holdout)
    assert used["overall"] == pytest.approx(calibrate_threshold(scores, 0.9))
    assert used["overall"] != 0.8
    assert used["overall_source"] == "calibrated: 90% of holdout ID exceed"
    window = planners.create("trajectory_both").params.smoothing.window
    kernel = int(round(window * holdout.shape[1])) | 1
    pixels = np.stack([smooth_map(m, kernel) for m in regional.map(holdout)])
    assert used["regional"] == pytest.approx(calibrate_threshold(pixels, 0.99))
    assert used["regional_source"] == "calibrated: 99% of holdout ID exceed"
    only_map = decided(regional_share=0.99)
    assert only_map["overall"] == 0.8 and only_map["overall_source"] == "probabilistic"
    assert decided(overall=0.65, overall_share=0.9)["overall"] == 0.65
    # a probability is never above 1: such a gate would flag every frame
    with pytest.raises(ConfigError, match=r"planner.thresholds.overall=1.5 lies outside"):
        decided(overall=1.5)
    for bad in ({"fit_steps": 0}, {"gif_frames": 0}):
        with pytest.raises(ConfigError, match=f"navigation.{next(iter(bad))} must be in"):
            NavigationConfig(**bad)
    with pytest.raises(ConfigError, match=r"planner.thresholds.overall_share must be in \(0, 1\)"):
        planners.create("trajectory_both", thresholds={"overall_share": 1.0})
    # a constant score needs no fit, so no holdout data was loaded to calibrate it on
    with pytest.raises(ConfigError, match="overall_share calibrates on holdout ID data"):
        decided(estimators.create("none"), overall_share=0.9)


def test_the_runner_drives_any_planner_through_its_interface():
    """A new competency rule on the sampling planner, and a planner written from scratch
    against the Planner interface alone: the runner drives both."""
    from parce_bench.dynamics import Dynamics
    from parce_bench.interfaces import Plan, Planner
    from parce_bench.planners.base import SamplingPlanner

    class NeverDrives(SamplingPlanner):
        """A new competency rule: no path is ever allowed, so every replan backs off."""

        def allowed_paths(self, observation, state, paths, in_view, found):
            return None

    class StandStill(Planner):
        """Stops and stays: zero commands, driven open loop."""

        dynamics = Dynamics()
        cmd_time = 2.0

        def plan(self, observation, state, goal):
            return Plan(np.tile(state, (21, 1)), np.zeros((20, 2)), safe_response=True)

    env = make_env("astro1", camera_every=None, image_height=48, image_width=64)
    try:
        source = _oracle(env)
        planner = NeverDrives().setup(camera=env.camera, competency=source)
        result = run_trial(env, planner, source, "astro1", seed=0)
        assert result.planner == "NeverDrives" and result.outcome == "timeout"
        assert result.safe_responses == result.replans > 10
        still = run_trial(env, StandStill().setup(camera=env.camera), None, "astro1", seed=0)
        assert still.outcome == "timeout" and still.path_length < 0.5
        assert still.safe_responses == still.replans
        assert still.replans == pytest.approx(75.0 / 2.0, abs=1)
    finally:
        env.close()


def test_a_planner_fits_only_the_competency_it_reads(tmp_path, models):
    """turning_overall reads no map: its mapper is not fitted — a PaDiM asking for more
    channels than the network has, which fails its fit, goes unnoticed — and is None, so the
    run neither records it nor keys its trials on it; a regional planner leaves the estimator
    out likewise, and trajectory_both fits both (and so meets the PaDiM's error)."""
    from hydra import compose, initialize_config_module

    from parce_bench.app import register_configs
    from parce_bench.cache import ArtifactCache
    from parce_bench.errors import ConfigError
    from parce_bench.navigation.setup import fitted_perception
    from parce_bench.run import RunContext, load_run_config

    register_configs()
    ctx = RunContext(output_dir=tmp_path, cache=ArtifactCache())
    base = ["task=navigate", "profile=quick", "estimator=knn", "mapper=padim"]

    def parts(planner: str, *extra: str) -> tuple:
        with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
            run = load_run_config(
                compose("config", overrides=[*base, f"planner={planner}", *extra])
            )
        return fitted_perception(run, ctx, run.planner.make())

    estimator, mapper, _ = parts("turning_overall", "mapper.channels=100000")
    assert mapper is None and estimator.fitted_
    estimator, mapper, _ = parts("trajectory_regional", "estimator.k=100000")
    assert estimator is None and mapper.fitted_
    with pytest.raises(ConfigError, match="channels=100000 exceeds"):
        parts("trajectory_both", "mapper.channels=100000")


@pytest.mark.slow
def test_the_baseline_builds_no_dataset_or_model(tmp_path, quick_profile):
    """It consults no competency, so `task=navigate planner=baseline` trains nothing; the
    dynamics are fitted on `navigation.fit_scenario` (astro1), not on the run's scenario."""
    import os

    cache = tmp_path / "cache"
    result = run_main(
        "task=navigate",
        "planner=baseline",
        "profile=quick",
        "scenario=ladder2",
        "trials=1",
        "navigation.fit_steps=200",
        "navigation.gif=false",
        "navigation.plots=false",
        f"hydra.run.dir={tmp_path / 'run'}",
        env={**os.environ, "PARCE_BENCH_CACHE": str(cache)},
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert sorted(p.name for p in cache.iterdir()) == ["dynamics"]  # no dataset, no models
    entry = json.loads((tmp_path / "run" / "results.json").read_text())["navigation"]["baseline"]
    assert entry["trials"] == 1 and entry["estimator"] is None and entry["mapper"] is None
    assert entry["config"]["planner"]["name"] == "baseline"  # its own setup, for the report
    assert entry["config"]["navigation"]["fit_steps"] == 200
    size = {"image_height": quick_profile.image_height, "image_width": quick_profile.image_width}
    env = make_env("astro1", camera_every=None, **size)
    try:
        on_astro1 = fit_dynamics(collect_driving_data(env, 200, seed=0))
    finally:
        env.close()
    assert entry["dynamics"] == on_astro1.as_dict()


def test_a_rerun_of_another_config_into_a_finished_folder_warns(tmp_path, monkeypatch, caplog):
    from hydra import compose, initialize_config_module

    from parce_bench.app import register_configs
    from parce_bench.tasks import run_task

    monkeypatch.chdir(tmp_path)  # outside Hydra the run folder is the working directory
    register_configs()
    base = ["task=navigate", "planner=baseline", "profile=quick", "scenario=astro1", "trials=1"]
    base += ["navigation.fit_steps=200", "navigation.gif=false", "navigation.plots=false"]
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        first = compose("config", overrides=base)
        second = compose("config", overrides=[*base, "navigation.first_trial=1"])
    run_task(first)
    with caplog.at_level("INFO", logger="parce_bench"):
        run_task(first)  # the same config: skipped, nothing replaced
        assert "Skipping" in caplog.text and "another config" not in caplog.text
        run_task(second)
    assert "holds a complete result of another config" in caplog.text
    trials = [json.loads(line) for line in (tmp_path / "trials.jsonl").read_text().splitlines()]
    assert sorted(t["seed"] for t in trials) == [0, 1]  # both runs' trials kept


def _planning_frame(camera, competency_map, chosen, safe=False):
    """A replan whose five sampled paths fan out ahead of the rover, up to 6 m."""
    from parce_bench.interfaces import Plan, PlanDiagnostics
    from parce_bench.navigation.episode import PlanningFrame

    reach = np.linspace(0.0, 6.0, 13)
    paths = np.zeros((5, 13, 5))
    for i, lateral in enumerate(np.linspace(-0.4, 0.4, 5)):
        paths[i, :, 0], paths[i, :, 1] = reach, lateral * reach
    diagnostics = PlanDiagnostics(
        paths=paths,
        in_view=np.ones(5, dtype=bool),
        min_competency=np.linspace(0.0, 1.0, 5),
        kept=np.array([False, True, True, True, False]),
        chosen=chosen,
    )
    plan = Plan(paths[chosen or 0], np.zeros((12, 2)), safe_response=safe, diagnostics=diagnostics)
    image = np.full((camera.height, camera.width, 3), 120, dtype=np.uint8)
    return PlanningFrame(image, competency_map, plan, np.zeros(5))


def test_planning_gif_has_a_frame_per_replan_with_its_chosen_path(tmp_path):
    import imageio.v2 as imageio

    from parce_bench.camera import CameraModel
    from parce_bench.navigation.plots import write_planning_gif

    camera = CameraModel(width=64, height=48)
    frames = [
        _planning_frame(camera, np.full((48, 64), 0.5), chosen=2),
        _planning_frame(camera, None, chosen=None, safe=True),
    ]
    path = write_planning_gif(tmp_path / "planning.gif", frames, camera)
    images = imageio.mimread(path)
    assert len(images) == 2 and images[0].shape == images[1].shape
    # the chosen path is drawn green in the last panel of the first frame only
    last_panel = [image[:, 3 * image.shape[1] // 4 :, :3].astype(int) for image in images]
    green = [((p[..., 1] > 100) & (p[..., 0] < 80) & (p[..., 2] < 80)).sum() for p in last_panel]
    assert green[0] > 20 and green[1] == 0
    with pytest.raises(ValueError, match="at least one frame"):
        write_planning_gif(tmp_path / "none.gif", [], camera)
