"""The Hydra app: composition from plugin dataclasses, task=list, unknown names, bad values."""

import dataclasses
import json
import os
import re
from importlib import resources

import pytest
import yaml
from helpers import run_main
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from parce_bench import app, config
from parce_bench.app import (
    MAX_JOB_DIR_BYTES,
    check_overrides,
    check_sweep_values,
    cli_warning,
    is_multirun,
    job_dir_name,
    no_output_overrides,
    register_configs,
)
from parce_bench.config import to_dataclass
from parce_bench.errors import ConfigError, UnknownNameError
from parce_bench.profile import ProfileConfig, load_profile
from parce_bench.registry import REGISTRIES
from parce_bench.run import load_run_config
from parce_bench.tasks import check_run

pytestmark = pytest.mark.integration


@pytest.mark.slow
def test_task_list_prints_every_registered_name(tmp_path):
    result = run_main("task=list", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = set(result.stdout.splitlines())
    for kind, registry in REGISTRIES.items():
        for name in registry.names():
            assert f"{kind} {name}" in lines
    assert {"profile quick", "profile default", "task pipeline"} <= lines
    assert list(tmp_path.iterdir()) == []  # a listing leaves no Hydra outputs/ folder behind


@pytest.mark.slow
def test_task_list_output_settings_go_right_after_the_task_and_only_when_needed(tmp_path):
    position, extra = no_output_overrides(["estimator=knn", "task=list", "--cfg", "job"])
    assert position == 2 and "hydra.run.dir=." in extra  # before the flag: one run of overrides
    assert no_output_overrides(["++task='list'"])[1]
    assert no_output_overrides(["task=list", "task=pipeline"]) == (0, [])
    assert no_output_overrides(["task=list", "hydra/job_logging=default"]) == (0, [])
    assert no_output_overrides(["task=list", "--multi"]) == (0, [])
    assert "hydra/job_logging=stdout" in no_output_overrides(["task=report", "sweep_dir=x"])[1]
    assert no_output_overrides(["task=evaluate"]) == (0, [])
    assert is_multirun(["-m"]) and is_multirun(["hydra.mode=MULTIRUN"]) and not is_multirun(["--"])
    result = run_main("task=list", "--cfg", "job", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "task: list" in result.stdout and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_unknown_name_fails_with_known_names(tmp_path):
    result = run_main("task=list", "estimator=nonee", cwd=tmp_path)
    assert result.returncode == 2
    assert "Unknown estimator 'nonee'" in result.stderr
    assert "Did you mean 'none'" in result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.slow
def test_unknown_name_in_a_sweep_fails_before_any_job(tmp_path):
    result = run_main("-m", "task=list", "estimator=none,bogus", cwd=tmp_path)
    assert result.returncode == 2 and "Unknown estimator 'bogus'" in result.stderr
    assert not (tmp_path / "multirun").exists()


def test_unknown_task_and_profile():
    assert "Unknown task 'lst'" in check_overrides(["task=lst"])
    assert "Did you mean 'quick'" in check_overrides(["profile=quik"])
    assert check_overrides(["task=list", "estimator=none", "hydra.verbose=true"]) is None


def test_plugin_nodes_come_from_parameter_dataclasses():
    register_configs()
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        cfg = compose("config", overrides=["estimator=none", "estimator.value=0.25"])
        assert cfg.estimator.name == "none" and cfg.estimator.value == 0.25
        with pytest.raises(ConfigCompositionException, match="estimator.value=notanumber"):
            compose("config", overrides=["estimator.value=notanumber"])
        with pytest.raises(
            ConfigCompositionException, match="Could not override 'estimator.nokey'"
        ):
            compose("config", overrides=["estimator.nokey=1"])


def test_planner_preset_equals_its_options_on_the_command_line():
    """conf/planner/trajectory_both_tuned.yaml: the registered planner plus option values."""
    register_configs()
    options = [
        "planner=trajectory_both",
        "planner.mirror.enabled=true",
        "planner.mirror.needs_top=true",
        "planner.footprint.lookahead=1.5",
        "planner.safety.stall_recovery=true",
        "planner.silent_map.respond=true",
        "planner.thresholds.overall=0.65",
    ]
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        preset = compose("config", overrides=["planner=trajectory_both_tuned"]).planner
        explicit = compose("config", overrides=options).planner
        plain = compose("config", overrides=["planner=trajectory_both"]).planner
        overridden = compose(
            "config", overrides=["planner=trajectory_both_tuned", "planner.footprint.lookahead=2"]
        ).planner
    assert preset == explicit and preset != plain
    assert preset.name == "trajectory_both"
    assert overridden.footprint.lookahead == 2.0  # the command line still wins
    assert check_overrides(["planner=trajectory_both_tuned"]) is None
    assert "Did you mean 'trajectory_both_tuned'" in check_overrides(
        ["planner=trajectory_both_tuner"]
    )


def test_an_out_of_range_plugin_value_is_a_config_error_naming_it():
    register_configs()
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        cfg = compose("config", overrides=["planner.footprint.lookahead=-1"])
    with pytest.raises(ConfigError, match=r"planner.footprint.lookahead must be in \[0, 50\]"):
        load_run_config(cfg)


def test_profiles_validate():
    register_configs()
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        for name in ("quick", "default", "paper"):
            cfg = compose("config", overrides=[f"profile={name}"])
            profile = to_dataclass(cfg.profile, ProfileConfig, "profile")
            assert profile.name == name
    with pytest.raises(ConfigError, match=r"profile.image_height must be in \[32, 4096\], got 8"):
        to_dataclass({"image_height": 8}, ProfileConfig, "profile")
    with pytest.raises(ConfigError, match="50×128 does not fit the conv stack"):
        # before any rendering
        to_dataclass({"image_height": 50, "image_width": 128}, ProfileConfig, "profile")
    with pytest.raises(ConfigError, match="Unknown key"):
        to_dataclass(OmegaConf.create({"epoch": 3}), ProfileConfig, "profile")
    with pytest.raises(ConfigError, match="Bad value"):
        to_dataclass({"epochs": "many"}, ProfileConfig, "profile")


@pytest.mark.slow
def test_bad_config_value_is_one_clear_line(tmp_path):
    result = run_main("task=list", "torch_threads=0", cwd=tmp_path)
    assert result.returncode == 2 and "torch_threads must be" in result.stderr
    assert "Traceback" not in result.stderr
    # the command line prints what this check returns (in-process: no start-up per case)
    register_configs()
    for task, value, message in [
        ("list", "seed=-1", "seed must be in [0, 4294967296), got -1."),
        ("list", "seed=abc", "Bad value in 'seed': Value 'abc'"),
        ("navigate", "trials=abc", "Bad value in 'trials': Value 'abc'"),  # no model built
        ("list", "torch_threads=100", "torch_threads must be ≤ "),  # cores × 4 at most
        ("data", "data_workers=0", "data_workers must be in [1, 1024], got 0."),
    ]:
        error = check_sweep_values([f"task={task}", value])
        assert error is not None and message in error, (value, error)


@pytest.mark.slow
def test_misspelled_keys_wrong_types_and_bad_thresholds_fail_before_any_work(tmp_path):
    """Hydra's multi-line refusals (naming our internal node classes) become one line, and a
    navigation's threshold settings are checked before any data or model is built."""
    register_configs()
    for args, message in [
        (["trails=3"], "Unknown top-level key 'trails'; known: data_dir,"),
        (["estimator=knn", "estimator.kk=3"], "Unknown key 'kk' in 'estimator'; known: k, name."),
        (["estimator=knn", "estimator.k=abc"], "Bad value in 'estimator.k': Value 'abc'"),
        (["navigation.fit_steps=abc"], "Bad value in 'navigation.fit_steps': Value 'abc'"),
        (["seed=5", "seed.x=1"], "Bad value in 'seed'"),  # a number has no keys
        (["task=navigate", "planner.thresholds.overall=1.5"], "lies outside [0, 1]"),
        (
            ["task=navigate", "estimator=none", "planner.thresholds.overall_share=0.9"],
            "unfitted Constant",
        ),
        (["data_dir=[a,b]"], "Bad value in 'data_dir': Cannot convert 'list' to string"),
        ([f"data_dir={tmp_path}"], f"data_dir {tmp_path} needs an ID/<class>/ folder"),
        (
            ["data_labels=kmeans"],
            "data_labels must be one of 'simulator', 'clusters', got 'kmeans'",
        ),
        (["task=report", "sweep_dir=[a]"], "Bad value in 'sweep_dir': Cannot convert 'list'"),
    ]:
        error = check_sweep_values(args)
        assert error is not None and message in error, (args, error)
        assert "\n" not in error and "object_type" not in error and "sweep job" not in error
    swept = check_sweep_values(["-m", "estimator=knn", "estimator.kk=3,4"])
    assert "Unknown key 'kk'" in swept and "no job was started" in swept
    assert check_sweep_values(["task=navigate", "estimator=none"]) is None  # nothing to refuse
    cache = tmp_path / "cache"
    args = ("task=navigate", "profile=quick", "scenario=astro1", "planner.thresholds.overall=1.5")
    result = run_main(*args, cwd=tmp_path, env={**os.environ, "PARCE_BENCH_CACHE": str(cache)})
    assert result.returncode == 2 and "lies outside [0, 1]" in result.stderr
    assert not cache.exists()  # refused before a dataset or model was built


@pytest.mark.slow
def test_null_groups_unknown_top_level_keys_and_stray_nodes_are_one_clear_line(tmp_path):
    for args, message in [
        (("estimator=null",), "estimator=null: choose one of"),
        (("+trails=3",), "Unknown top-level key 'trails'; known: data_dir, data_labels,"),
        (("estimator=odin", "estimator.eps=inf"), "eps must be a finite number, got inf"),
    ]:
        result = run_main("task=list", *args, cwd=tmp_path)
        assert result.returncode == 2 and message in result.stderr, (args, result.stderr)
        assert "Traceback" not in result.stderr
    assert "scenario=null: choose one of all, astro1" in check_overrides(["scenario=null"])
    assert "interval() is for sweepers that sample" in check_overrides(
        ["estimator.k=interval(1,3)"]
    )
    assert "matches no estimator; known:" in check_overrides(["estimator=glob(zz*)"])
    assert check_overrides(["estimator=glob(kn*)"]) is None  # knn
    assert "estimator= needs a name: choose one of dice" in check_overrides(["estimator="])
    (tmp_path / "a_file").write_text("")
    for key in ("hydra.run.dir", "hydra.sweep.dir"):
        assert "is a file; choose a folder" in check_overrides([f"{key}={tmp_path / 'a_file'}"])
    listed = check_overrides(["scenario=[astro1,habitat1]"])
    assert "choose one name" in listed and "scenario.names=[astro1,habitat1] (one run)" in listed
    register_configs()
    with initialize_config_module(config_module="parce_bench.conf", version_base="1.3"):
        for override, message in [
            ("+navigation.speedup=2", r"Unknown key 'speedup' in 'navigation'; known: fir"),
            ("planner.sampling.n_paths=0", r"planner.sampling.n_paths must be in \[1, 100000\]"),
            (
                "planner.sampling.v_max=1.0",
                r"v_max=1 m/s .* within the rover's commands: speed -0.4 to",
            ),
            ("planner.sampling.omega_max=0.5", r"omega_max=0.5 rad/s must lie within"),
            ("navigation.fit_scenario=astro3", "Unknown scenario 'astro3'"),
            ("scenario.names=[]", "scenario.names must be a non-empty list"),
            ("scenario.names=astro1", "non-empty list of names.*got 'astro1'"),
            ("scenario.names=[astro1,astro1]", r"lists \['astro1'\] more than once"),
        ]:
            with pytest.raises(ConfigError, match=message):
                check_run(load_run_config(compose("config", overrides=[override])))
        check_run(load_run_config(compose("config")))  # the defaults pass


@pytest.mark.slow
def test_a_bad_value_in_a_sweep_fails_before_any_job(tmp_path):
    result = run_main(
        "-m", "task=list", "estimator=knn", "estimator.k=3,0", "hydra.sweep.dir=sweep", cwd=tmp_path
    )
    assert result.returncode == 2, result.stderr
    assert "estimator.k must be in [1, 1000000], got 0" in result.stderr
    assert "no job was started" in result.stderr
    assert not (tmp_path / "sweep").exists()  # the good job did not run either


@pytest.mark.slow
def test_a_run_that_fails_is_marked_failed(tmp_path):
    """A value only the fit can check (PaDiM's channels against the network's) fails after
    the run folder was started: results.json must not go on saying "running"."""
    run = tmp_path / "run"
    result = run_main(
        "task=evaluate",
        "profile=quick",
        "estimator=none",
        "mapper=padim",
        "mapper.channels=100000",
        f"hydra.run.dir={run}",
        cwd=tmp_path,
    )
    assert result.returncode == 2 and "padim channels=100000 exceeds" in result.stderr
    assert "Traceback" not in result.stderr
    results = json.loads((run / "results.json").read_text())
    assert results["status"] == "failed" and "exceeds" in results["error"]
    fixed = run_main(
        "task=evaluate",
        "profile=quick",
        "estimator=none",
        "mapper=none",
        f"hydra.run.dir={run}",
        cwd=tmp_path,
    )
    assert fixed.returncode == 0, fixed.stderr[-2000:]
    results = json.loads((run / "results.json").read_text())
    assert results["status"] == "complete" and results["error"] is None  # not the old one


@pytest.mark.slow
def test_joblib_sweep_runs_every_job(tmp_path):
    result = run_main(
        "-m",
        "task=list",
        "estimator=none",
        "estimator.value=0.5,1.0",
        "hydra.sweep.dir=sweep",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    jobs = sorted(p.name for p in (tmp_path / "sweep").iterdir() if p.is_dir())
    assert jobs == [
        "estimator.value=0.5,estimator=none,task=list",
        "estimator.value=1.0,estimator=none,task=list",
    ]


@pytest.mark.slow
def test_a_sweep_job_with_many_overrides_gets_a_short_stable_folder(tmp_path):
    """Hydra names a job's folder by its overrides (as Hydra prints them: True, not true);
    past 255 bytes the file system refuses the name."""
    overrides = [f"planner.{key}" for key in LONG_PLANNER_OVERRIDES]
    result = run_main("-m", "task=list", *overrides, "hydra.sweep.dir=sweep", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    (job,) = [p.name for p in (tmp_path / "sweep").iterdir() if p.is_dir()]
    full = ",".join(sorted([*overrides, "task=list"]))
    assert len(full) > 255 and len(job.encode()) <= MAX_JOB_DIR_BYTES
    assert job == job_dir_name(full) and job.startswith("planner.")
    assert job_dir_name("estimator=knn,task=list") == "estimator=knn,task=list"


LONG_PLANNER_OVERRIDES = (
    "mirror.enabled=True",
    "footprint.lookahead=1.5",
    "safety.stall_recovery=True",
    "silent_map.respond=True",
    "memory.detour_weight=2.0",
    "memory.range=7.0",
    "memory.replans=10",
    "smoothing.window=0.1",
    "footprint.front_distance=2.0",
    "thresholds.overall=0.7",
)


@pytest.mark.slow
def test_cluster_launcher_presets_compose(tmp_path):
    slurm = run_main("hydra/launcher=parce_slurm", "--cfg", "hydra", cwd=tmp_path)
    assert slurm.returncode == 0, slurm.stderr
    assert "submitit_slurm" in slurm.stdout or "SlurmLauncher" in slurm.stdout
    assert "cpus_per_task: 2" in slurm.stdout


@pytest.mark.slow
def test_report_on_a_folder_without_results(tmp_path):
    result = run_main("task=report", f"sweep_dir={tmp_path}", cwd=tmp_path)
    assert result.returncode == 2 and "No results.json" in result.stderr
    result = run_main("task=report", cwd=tmp_path)
    assert result.returncode == 2 and "needs sweep_dir" in result.stderr
    assert not (tmp_path / "outputs").exists()  # a report writes into its sweep folder only
    (tmp_path / "job").mkdir()
    (tmp_path / "job" / "results.json").write_text('{"status": "failed", "error": "OSError"}')
    result = run_main("task=report", f"sweep_dir={tmp_path}", cwd=tmp_path)
    assert result.returncode == 2 and "Left out 1 failed job(s)" in result.stderr
    assert "Left out" not in result.stdout  # stdout is for the table


def test_profile_defaults_are_the_default_preset():
    """ProfileConfig's defaults fill keys a profile leaves out: they are default.yaml's."""
    preset = yaml.safe_load(
        (resources.files("parce_bench.conf") / "profile/default.yaml").read_text()
    )
    defaults = dataclasses.asdict(ProfileConfig())
    assert {key: defaults[key] for key in preset} == preset
    assert load_profile("default") == ProfileConfig()


@pytest.mark.parametrize("name", ["quick", "default", "paper"])
def test_a_profile_lists_only_what_it_changes_and_takes_any_plain_override(name):
    """Defaults are written once (ProfileConfig); the schema gives every profile every key."""
    preset = yaml.safe_load(
        (resources.files("parce_bench.conf") / f"profile/{name}.yaml").read_text()
    )
    defaults = dataclasses.asdict(ProfileConfig())
    repeated = {k for k, v in preset.items() if k != "name" and defaults[k] == v}
    assert not repeated, f"{name}.yaml repeats the defaults of {sorted(repeated)}"
    register_configs()
    with initialize_config_module("parce_bench.conf", version_base="1.3"):
        cfg = compose("config", overrides=[f"profile={name}", "profile.inpainter_free_holes=0.25"])
    assert to_dataclass(cfg.profile, ProfileConfig, "profile").inpainter_free_holes == 0.25
    assert load_run_config(cfg).profile == to_dataclass(cfg.profile, ProfileConfig, "profile")


def test_top_level_defaults_are_written_once_in_the_run_config():
    """config.yaml holds the defaults list and Hydra's settings only; the composed defaults
    are RunConfig's, and the navigation node is NavigationConfig's."""
    from parce_bench.navigation.config import NavigationConfig
    from parce_bench.run import RunConfig

    config = yaml.safe_load((resources.files("parce_bench.conf") / "config.yaml").read_text())
    assert set(config) == {"defaults", "hydra"}
    register_configs()
    with initialize_config_module("parce_bench.conf", version_base="1.3"):
        run = load_run_config(compose("config"))
    assert run.navigation == NavigationConfig()
    assert (run.task, run.seed, run.trials) == (RunConfig.task, 0, None)
    assert run.planner.name == "trajectory_both" and run.estimator.name == "parce"
    assert [scenario.name for scenario in run.scenario][:2] == ["astro1", "astro2"]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("epochs", 2.5, "profile.epochs must be a whole number, got 2.5."),
        ("image_height", "96", "profile.image_height must be a whole number, got '96'."),
        ("trials", True, "profile.trials must be a whole number, got True."),
        ("inpainter_free_holes", "half", "profile.inpainter_free_holes must be a number"),
        ("name", 3, "profile.name must be a string, got 3."),
        ("eval_images", 0, "profile.eval_images must be in [1, 1000000], got 0."),
        ("eval_images", -5, "profile.eval_images must be in [1, 1000000], got -5."),
    ],
)
def test_profile_fields_are_checked_by_type_and_range(field, value, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        ProfileConfig(**{field: value})
    assert ProfileConfig(eval_images=1).eval_images == 1
    assert ProfileConfig(inpainter_free_holes=1).inpainter_free_holes == 1


@pytest.mark.slow
def test_eval_images_out_of_range_on_the_command_line_is_one_clear_line(tmp_path):
    result = run_main("task=list", "profile=quick", "profile.eval_images=0", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "profile.eval_images must be in [1, 1000000], got 0." in result.stderr


def test_preset_names_are_listed_in_one_place():
    assert app.preset_names is config.preset_names  # the app's checks and load_profile's
    assert config.preset_names("profile") == ["default", "paper", "quick"]
    assert config.preset_names("no_such_group") == []
    with pytest.raises(UnknownNameError, match="Known profiles: default, paper, quick."):
        load_profile("quik")


def test_a_sweep_check_covers_every_value_at_the_cost_of_a_sum():
    jobs = app.sweep_jobs_to_check(
        {
            "estimator": ["knn", "energy"],
            "mapper": ["parce"],
            "seed": ["0", "1", "2"],
            "trials": ["1", "2"],
        }
    )
    assert len(jobs) == 2 + 2 + 1  # 2 group combinations, then 2 more seeds and 1 more trials
    assert ["estimator=energy", "mapper=parce", "seed=0", "trials=1"] in jobs
    assert {o for job in jobs for o in job} == {
        "estimator=knn",
        "estimator=energy",
        "mapper=parce",
        "seed=0",
        "seed=1",
        "seed=2",
        "trials=1",
        "trials=2",
    }


def test_a_sweep_beyond_the_checked_jobs_says_what_goes_unchecked(monkeypatch):
    register_configs()
    monkeypatch.setattr(app, "MAX_CHECKED_JOBS", 1)
    sweep = ["-m", "estimator=knn,softmax", "planner.thresholds.overall=1.5"]
    with pytest.warns(UserWarning, match="has 2 job configs to check; the first 1 are checked"):
        assert check_sweep_values(sweep) is None  # softmax's bad threshold is the job's to find
    monkeypatch.setattr(app, "MAX_CHECKED_JOBS", 64)
    assert "lies outside [0, 1]" in check_sweep_values(sweep)


@pytest.mark.slow
def test_sweeps_the_check_cannot_compose_are_left_to_hydra(tmp_path):
    """A glob and a value that needs the running job (``${hydra:job.num}``) still run."""
    result = run_main(
        "-m",
        "task=list",
        "estimator=glob(kn*)",
        "navigation.first_trial=${hydra:job.num}",
        "hydra.sweep.dir=sweep",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "sweep").iterdir() if p.is_dir())[0].startswith(
        "estimator=knn"
    )


def test_the_command_line_shows_a_warning_as_one_line():

    text = cli_warning(UserWarning("Rebuilding corrupt dataset"), UserWarning, "c.py", 9, "x()")
    assert text == "parce_bench: warning: Rebuilding corrupt dataset\n"  # no source line


def test_the_command_line_shows_each_warning_once(capsys):
    show = app.OncePerRun()
    for message in ("z hit the end", "z hit the end", "another"):
        show(UserWarning(message), UserWarning, "c.py", 9)
    assert capsys.readouterr().err == (
        "parce_bench: warning: z hit the end\nparce_bench: warning: another\n"
    )


def test_render_workers_default_to_one_per_core_outside_a_sweep(tmp_path, monkeypatch):
    import torch

    from parce_bench.run import RunConfig
    from parce_bench.tasks import make_context

    monkeypatch.chdir(tmp_path)  # make_context's run folder outside Hydra: the working dir
    threads = torch.get_num_threads()  # make_context sets them for the task
    try:
        assert make_context(RunConfig()).data_workers == (os.cpu_count() or 1)
        assert make_context(RunConfig(data_workers=3)).data_workers == 3
    finally:
        torch.set_num_threads(threads)
