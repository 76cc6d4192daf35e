"""Reliability: SIGTERM, torn logs, locked run folders, unwritable folders, code identity in
cache keys, a failing sweep job, orphaned sweep workers, checks made before any work."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import run_main

from parce_bench.app import check_sweep_values, folder_write_error, register_configs
from parce_bench.cache import code_identity
from parce_bench.errors import RunFolderBusyError
from parce_bench.run_folder import LOCK_FILE, RunFolderLock

pytestmark = pytest.mark.integration

NAVIGATE = ["task=navigate", "profile=quick", "torch_threads=1", "navigation.fit_steps=200"]


def _wait_for_trial(log: Path, process: subprocess.Popen, seconds: float = 240) -> None:
    deadline = time.monotonic() + seconds
    while not (log.is_file() and log.read_text().strip()) and time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()[1][-2000:]
        time.sleep(0.2)


@pytest.mark.slow
def test_sigterm_is_one_line_the_folder_says_terminated_and_the_rerun_goes_on(tmp_path):
    run = tmp_path / "run"
    # five trials, so that the signal lands mid-run however long the second run takes below
    # (a quick baseline trial takes seconds, the refusal a second)
    args = [*NAVIGATE, "planner=baseline", "scenario=astro1", "trials=5", f"hydra.run.dir={run}"]
    command = [sys.executable, "-m", "parce_bench", *args]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = run / "trials.jsonl"
    _wait_for_trial(log, process)

    # a second run on the same folder meanwhile is refused, naming the folder and holder
    second = run_main(*args)
    assert second.returncode == 2, second.stderr[-2000:]
    refusal = [line for line in second.stderr.splitlines() if "error" in line]
    assert refusal == [
        f"parce_bench: error: {run} is in use by another parce_bench process "
        f"(pid {process.pid}); wait for it to end, or choose another folder "
        "(hydra.run.dir=<new folder>)."
    ]
    assert "Traceback" not in second.stderr

    process.send_signal(signal.SIGTERM)  # while the second trial drives
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 143, stderr[-2000:]
    assert "parce_bench: terminated. Rerun the same command to go on" in stderr
    assert "Traceback" not in stderr
    results = json.loads((run / "results.json").read_text())
    assert results["status"] == "failed" and results["error"] == "Terminated: terminated"
    kept = len(log.read_text().splitlines())
    assert 1 <= kept < 5

    again = run_main(*args)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"resuming: {kept} of 5 trials done" in again.stdout + again.stderr
    assert len(log.read_text().splitlines()) == 5  # only the missing trials ran
    assert json.loads((run / "results.json").read_text())["status"] == "complete"


def test_a_run_folder_lock_refuses_a_second_holder_and_is_released(tmp_path):
    with RunFolderLock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().strip() == str(os.getpid())
        with pytest.raises(RunFolderBusyError, match=f"{tmp_path} is in use .*pid {os.getpid()}"):
            RunFolderLock(tmp_path).__enter__()  # flock: another descriptor is refused too
    stale = tmp_path / ".results.json.abc123.tmp"  # an atomic write killed by SIGKILL
    stale.write_text("{")
    with RunFolderLock(tmp_path):  # released on exit; the killed run's leftovers go
        assert not stale.exists()


# --- a folder that cannot be written -------------------------------------------------------
def test_a_run_folder_under_a_file_is_refused_in_one_line(tmp_path):
    """Root passes permission bits, so the honest unwritable ancestor for a test run as root
    is a file (the folder cannot be created) or an immutable folder (below)."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    message = folder_write_error(blocker / "run", "hydra.run.dir")
    assert message == (
        f"hydra.run.dir={blocker / 'run'} cannot be created: {blocker} is a file; choose "
        "another folder."
    )
    assert folder_write_error(tmp_path / "new" / "run", "hydra.run.dir") is None


@pytest.fixture
def immutable_folder(tmp_path):
    folder = tmp_path / "frozen"
    folder.mkdir()
    made = subprocess.run(["chattr", "+i", str(folder)], capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"chattr +i does not work here ({made.stderr.strip()})")
    yield folder
    subprocess.run(["chattr", "-i", str(folder)], check=True)


def test_an_immutable_run_folder_is_refused(immutable_folder):
    message = folder_write_error(immutable_folder / "run", "hydra.run.dir")
    assert message is not None and f"cannot be written: {immutable_folder} is read-only" in message


@pytest.mark.slow
def test_the_command_refuses_an_unwritable_run_folder_before_hydra(tmp_path, immutable_folder):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for folder in (blocker / "run", immutable_folder / "run"):
        result = run_main("task=data", "profile=quick", f"hydra.run.dir={folder}")
        assert result.returncode == 2, result.stderr[-2000:]
        assert result.stderr.startswith(f"parce_bench: error: hydra.run.dir={folder} cannot be")
        assert len(result.stderr.strip().splitlines()) == 1
        assert "Traceback" not in result.stderr


# --- code identity ---------------------------------------------------------------------------
def _module_at(folder: Path, name: str, text: str):
    import importlib.util

    folder.mkdir()
    path = folder / f"{name}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_code_identity_follows_the_source_text(tmp_path):
    one = _module_at(tmp_path / "a", "plugin_x", "VALUE = 1\n")
    same = _module_at(tmp_path / "b", "plugin_x", "VALUE = 1\n")
    other = _module_at(tmp_path / "c", "plugin_x", "VALUE = 2\n")
    assert code_identity(one) == code_identity(same)
    assert code_identity(one) != code_identity(other)
    before = code_identity(one)
    Path(one.__file__).write_text("VALUE = 3\n")  # edited on disk: another identity
    assert code_identity(one) != before
    # another distribution's module counts by its name and version
    assert code_identity("numpy") == code_identity("numpy")
    assert code_identity("numpy") != code_identity("scipy")


def test_cache_keys_carry_the_code_that_builds_them(quick_profile):
    from parce_bench.data import RENDER_CODE, dataset_key
    from parce_bench.imageset import ImageSet
    from parce_bench.training import MODELS_CODE, models_config

    assert dataset_key(quick_profile, 0)["code"] == code_identity(*RENDER_CODE)
    assert "parce_bench.sim.rendering" in RENDER_CODE
    images = np.zeros((2, 8, 8, 3), np.uint8)
    train = ImageSet(images, np.zeros(2, np.int64), ["a"])
    config = models_config(quick_profile, 0, {"train": train, "holdout": train})
    assert config["code"] == code_identity(*MODELS_CODE)


# --- a sweep job whose fit fails -------------------------------------------------------------
@pytest.mark.slow
def test_a_fit_error_in_one_sweep_job_leaves_the_others_running(tmp_path):
    sweep = tmp_path / "sweep"
    result = run_main(
        "-m",
        "task=evaluate",
        "profile=quick",
        "estimator=none",
        "mapper=padim",
        "mapper.channels=100000,50",
        f"hydra.sweep.dir={sweep}",
        "hydra.launcher.n_jobs=1",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    statuses = {
        p.parent.name: json.loads(p.read_text())["status"] for p in sweep.rglob("results.json")
    }
    common = "estimator=none,{},mapper=padim,profile=quick,task=evaluate"
    bad, good = common.format("mapper.channels=100000"), common.format("mapper.channels=50")
    assert statuses == {bad: "failed", good: "complete"}
    assert "this sweep job failed and is left out of task=report" in result.stderr
    report = run_main("task=report", f"sweep_dir={sweep}")
    assert report.returncode == 0, report.stderr[-2000:]
    assert f"Left out 1 failed job(s): {sweep / bad} (ConfigError: " in report.stderr


# --- orphaned sweep workers --------------------------------------------------------------------
def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in state  # a zombie nobody reaps has ended


@pytest.mark.slow
def test_a_sweep_worker_ends_when_its_parent_dies(tmp_path):
    worker = textwrap.dedent(
        """
        import time
        from parce_bench import tasks
        tasks.PARENT_POLL_SECONDS = 0.1
        tasks.watch_parent()
        print("watching", flush=True)
        time.sleep(120)
        """
    )
    parent = textwrap.dedent(
        f"""
        import subprocess, sys, time
        child = subprocess.Popen([sys.executable, "-c", {worker!r}], stdout=subprocess.PIPE,
                                 text=True)
        assert child.stdout.readline().strip() == "watching"
        print(child.pid, flush=True)
        time.sleep(120)
        """
    )
    process = subprocess.Popen(
        [sys.executable, "-c", parent], stdout=subprocess.PIPE, text=True, cwd=tmp_path
    )
    child = int(process.stdout.readline())
    assert _alive(child)
    process.kill()  # SIGKILL: the parent has no say
    process.wait()
    deadline = time.monotonic() + 15
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(child)


def test_render_workers_end_when_their_parent_dies(tmp_path):
    parent = textwrap.dedent(
        """
        import time
        from parce_bench.sim import dataset
        dataset.PARENT_POLL_SECONDS = 0.1
        config = dataset.GenerationConfig(image_height=24, image_width=32, train_worlds=1)
        generator = dataset.DatasetGenerator(config, workers=2)
        views = [dataset.View(0, 0.0, 0.0, 0.0), dataset.View(0, 1.0, 0.0, 0.0)]
        generator._render(views)
        print(*(p.pid for p in generator._pool._executor._processes.values()), flush=True)
        time.sleep(120)
        """
    )
    process = subprocess.Popen(
        [sys.executable, "-c", parent], stdout=subprocess.PIPE, text=True, cwd=tmp_path
    )
    workers = [int(pid) for pid in process.stdout.readline().split()]
    assert len(workers) == 2 and all(_alive(pid) for pid in workers)
    process.kill()  # SIGKILL: the pool is not shut down
    process.wait()
    deadline = time.monotonic() + 15
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers)


def test_a_forked_child_does_not_keep_the_run_folder_lock(tmp_path):
    started, report = os.pipe()
    with RunFolderLock(tmp_path):
        child = os.fork()
        if child == 0:  # a render worker, say: outlives the lock's holder for a while
            os.write(report, b"1")  # after the fork handlers ran
            time.sleep(3)
            os._exit(0)
        assert os.read(started, 1) == b"1"
    try:
        with RunFolderLock(tmp_path):  # refused if the child still held the lock
            pass
    finally:
        os.waitpid(child, 0)
        os.close(started)
        os.close(report)


# --- checks made before any work -------------------------------------------------------------
def test_a_waypoint_beyond_the_terrain_is_refused_before_any_work():
    register_configs()
    message = check_sweep_values(
        ["task=navigate", "scenario=astro1", "scenario.waypoints=[[500,0]]"]
    )
    assert message is not None and "scenario 'astro1' reaches 500.0 m" in message
    assert check_sweep_values(["task=navigate", "scenario=astro1"]) is None


def test_tiny_groups_warn_that_their_metrics_are_unreliable():
    from parce_bench.evaluation import MIN_RELIABLE_GROUP, OVERALL_PAIRS, warn_small_groups

    small = {pair: {"n": [40, 1]} for pair in OVERALL_PAIRS}
    with pytest.warns(UserWarning, match="unreliable") as caught:
        warn_small_groups(small, OVERALL_PAIRS)
    assert len(caught) == len(OVERALL_PAIRS)
    big = {pair: {"n": [MIN_RELIABLE_GROUP, 40]} for pair in OVERALL_PAIRS}
    empty = {pair: {"n": [40, 0]} for pair in OVERALL_PAIRS}  # no metric at all: said elsewhere
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_small_groups(big, OVERALL_PAIRS)
        warn_small_groups(empty, OVERALL_PAIRS)


# --- the networks as separate artifacts --------------------------------------------------------
def test_each_network_is_its_own_artifact_so_a_killed_training_keeps_the_finished_ones(
    tmp_path, quick_dataset
):
    import dataclasses

    import torch

    from parce_bench.cache import ArtifactCache
    from parce_bench.profile import load_profile
    from parce_bench.training import MODEL_NETS, load_models, models_config

    profile = dataclasses.replace(
        load_profile("quick"), epochs=1, autoencoder_epochs=1, inpainter_epochs=1
    )
    splits = {"train": quick_dataset["train"], "holdout": quick_dataset["holdout"]}
    cache = ArtifactCache(tmp_path / "cache")
    first = load_models(profile, seed=0, splits=splits, cache=cache)
    config = models_config(profile, 0, splits)
    folders = {name: cache.path(f"model_{name}", {**config, "net": name}) for name in MODEL_NETS}
    assert all((folder / "manifest.json").is_file() for folder in folders.values())
    kept = {n: (folders[n] / "manifest.json").stat().st_mtime_ns for n in MODEL_NETS[:2]}
    # as if killed while the inpainter trained: the set and the inpainter are not there
    shutil.rmtree(folders["inpainter"])
    shutil.rmtree(cache.path("models", config))
    again = load_models(profile, seed=0, splits=splits, cache=cache)
    for name in MODEL_NETS[:2]:  # loaded, not trained again
        assert (folders[name] / "manifest.json").stat().st_mtime_ns == kept[name]
    for name in MODEL_NETS:  # the rebuilt inpainter is the one the first build made
        a, b = getattr(first, name).state_dict(), getattr(again, name).state_dict()
        assert all(torch.equal(a[key], b[key]) for key in a), name


@pytest.mark.slow
def test_sigterm_to_a_sweep_marks_its_running_jobs_terminated(tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", *NAVIGATE, "planner=baseline", "scenario=astro1", "trials=3"]
    args += ["navigation.gif=false", "seed=0,1", f"hydra.sweep.dir={sweep}"]
    command = [sys.executable, "-m", "parce_bench", *args]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if any(log.read_text().strip() for log in sweep.rglob("trials.jsonl")):
            break
        assert process.poll() is None, process.communicate()[1][-2000:]
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 143, stderr[-2000:]
    assert "parce_bench: terminated. Rerun the same command to go on: completed sweep" in stderr
    assert "Traceback" not in stderr
    results = [json.loads(p.read_text()) for p in sweep.rglob("results.json")]
    assert results and all(r["error"] == "Terminated: terminated" for r in results)


def test_a_signal_dropped_inside_a_weakref_callback_still_ends_the_task():
    import weakref

    from parce_bench.tasks import Terminated, raise_if_interrupted, sigterm_as_interrupt

    class Thing:
        pass

    def callback(_ref):  # SIGTERM lands while Python runs a weakref callback
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.1)  # the handler runs here; Python drops its exception

    printed = []  # what reaches the hook that prints dropped exceptions' tracebacks
    previous_hook, sys.unraisablehook = sys.unraisablehook, printed.append
    try:
        with sigterm_as_interrupt():
            thing = Thing()
            ref = weakref.ref(thing, callback)
            del thing  # runs the callback: Python drops the handler's Terminated
            assert ref() is None
            with pytest.raises(Terminated):
                raise_if_interrupted()  # ... which the next checkpoint raises again
            Thing.__del__ = lambda self: 1 / 0  # not ours: still printed
            Thing()
    finally:
        sys.unraisablehook = previous_hook
    raise_if_interrupted()  # outside the task nothing is pending
    # no traceback for the kept interrupt (CI printed one from matplotlib's weakref callbacks)
    assert [type(info.exc_value) for info in printed] == [ZeroDivisionError]


def test_a_signal_a_library_replaces_with_its_own_error_still_ends_the_task():
    from parce_bench.tasks import Terminated, sigterm_as_interrupt

    def draw():  # as matplotlib's Agg renderer does when a signal lands in its callback
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.1)  # the handler raises Terminated here
        except Terminated:
            raise ValueError("Invalid bounding box") from None

    with pytest.raises(Terminated) as caught, sigterm_as_interrupt():
        draw()
    assert isinstance(caught.value.__cause__, ValueError)
    with pytest.raises(ValueError), sigterm_as_interrupt():  # no signal: the error stays
        raise ValueError("a real error")


def test_a_signal_in_a_weakref_callback_or_del_is_kept_without_a_traceback():
    import weakref

    from parce_bench.tasks import _dropped_there

    frames = []

    class Dying:
        def __del__(self):
            frames.append(sys._getframe())

    Dying()
    thing = type("Thing", (), {})()
    weakref.finalize(thing, lambda: frames.append(sys._getframe(1)))  # called from weakref.py
    del thing
    assert [_dropped_there(frame) for frame in frames] == [True, True]
    assert not _dropped_there(sys._getframe())
