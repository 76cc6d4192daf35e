"""Tasks of ``python -m parce_bench task=<name>``: one module each, ``run(run, ctx)``
(:data:`parce_bench.run.TASKS`).

``pipeline`` (the default) chains data → train → evaluate → navigate → report.
"""

from __future__ import annotations

import importlib
import logging
import multiprocessing
import os
import random
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

import numpy as np
import torch
from omegaconf import DictConfig

from parce_bench.cache import ArtifactCache
from parce_bench.device import resolve_device
from parce_bench.errors import USER_ERRORS
from parce_bench.run import TASKS, RunConfig, RunContext, load_run_config
from parce_bench.run_folder import RunFolderLock, read_results, update_results

log = logging.getLogger("parce_bench")


def output_dir() -> Path:
    """The Hydra run (or sweep job) folder; the working directory outside Hydra."""
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        return Path(HydraConfig.get().runtime.output_dir)
    return Path.cwd()


def in_sweep() -> bool:
    """Whether this process runs a job of a ``-m`` multirun."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def check_run(run: RunConfig) -> None:
    """The checks that need more than one node or the machine: a navigation's thresholds
    against its estimator and mapper, its sampling bounds against the rover, its dynamics
    scenario (:func:`parce_bench.navigation.setup.check_navigation`), and the device. Every
    task runs it after
    :func:`~parce_bench.run.load_run_config`, and a ``-m`` sweep runs both on each job's
    config before the first job starts (``parce_bench.app``)."""
    resolve_device(run.device)  # device=cuda without CUDA: refused before any work starts
    if run.task in ("navigate", "pipeline"):
        from parce_bench.navigation.setup import check_navigation

        check_navigation(run)


def make_context(run: RunConfig) -> RunContext:
    """Set torch's threads and the seeds; the run folder, the cache, the render workers and
    the device (a one-line error for ``device=cuda`` without CUDA)."""
    cores = os.cpu_count() or 1
    # sweep jobs run one per core: more threads or workers per job would only oversubscribe
    threads = run.torch_threads
    if threads is None:
        threads = 1 if in_sweep() else min(2, cores)
    torch.set_num_threads(threads)
    seed_everything(run.seed)
    workers = run.data_workers
    if workers is None:
        workers = 1 if in_sweep() else cores
    return RunContext(
        output_dir=output_dir(),
        cache=ArtifactCache(),
        data_workers=workers,
        device=resolve_device(run.device),
    )


#: Tasks whose run folder ends with a complete results.json (so a rerun can skip them):
#: all but ``list`` and ``report``, which write none.
RESULT_TASKS = ("data", "train", "evaluate", "navigate", "pipeline")


def data_dir_fingerprint(run: RunConfig) -> str | None:
    """A hash of the ``data_dir`` images' names, sizes and times (None without a data_dir):
    the same config over edited images is another run."""
    if run.data_dir is None:
        return None
    from parce_bench.data.folder import data_dir_fingerprint as fingerprint

    return fingerprint(run.data_dir)


def finished_before(run: RunConfig, folder: Path, fingerprint: str | None) -> bool:
    """Whether ``folder`` holds a complete result of exactly this config (a resumed sweep)
    and of the same ``data_dir`` images (``fingerprint``: :func:`data_dir_fingerprint`)."""
    results = read_results(folder)
    return (
        results.get("status") == "complete"
        and results.get("config") == run.composed
        and results.get("data_dir_fingerprint") == fingerprint
    )


#: Seconds between a sweep job's looks at its parent process (:func:`watch_parent`).
PARENT_POLL_SECONDS = 1.0
#: Seconds a job whose parent died has to record ``failed`` before it is ended outright.
ORPHAN_GRACE_SECONDS = 10.0
_watching: list[int] = []


def watch_parent() -> None:
    """End this process when its parent dies (a sweep's launcher killed with SIGKILL would
    otherwise leave its workers running on): a daemon thread that, once ``os.getppid()``
    changes, sends this process SIGTERM (the job records ``failed (terminated)``), then ends
    it outright if it is still alive after :data:`ORPHAN_GRACE_SECONDS`. Once per process."""
    if _watching:
        return
    parent = os.getppid()
    _watching.append(parent)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_SECONDS)
        print(
            f"parce_bench: the sweep's process {parent} ended; this job ends too.",
            file=sys.stderr,
        )
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(ORPHAN_GRACE_SECONDS)
        os._exit(TERMINATED_EXIT)

    threading.Thread(target=watch, name="parce_bench-parent-watch", daemon=True).start()


class Terminated(KeyboardInterrupt):
    """SIGTERM (a scheduler's time limit, ``kill``, a stopped container): handled like
    Ctrl-C — the run folder says ``failed`` (``Terminated: terminated``), one line on stderr,
    exit code 143 — so the rerun goes on where it stopped."""


#: Exit code of a run ended by SIGTERM (128 + 15, what the shell reports for the signal).
TERMINATED_EXIT = 128 + int(signal.SIGTERM)


#: The interrupt a signal raised, kept until :func:`raise_if_interrupted` raises it again.
#: Python prints and drops an exception raised inside a weakref callback or ``__del__``, so
#: a signal that lands while one runs would otherwise be lost and the job would go on.
_pending: list[KeyboardInterrupt] = []


def raise_if_interrupted() -> None:
    """Raise the interrupt (Ctrl-C or SIGTERM) that arrived during the task, if any: long
    loops call it between steps, so a signal whose exception was dropped still ends them."""
    if _pending:
        raise _pending[0]


def interrupt_behind(error: BaseException) -> BaseException:
    """The interrupt that arrived during the task if ``error`` came after it, else ``error``.

    A library that calls back into Python from C (matplotlib's Agg renderer, PyBullet) may
    replace the interrupt raised in the callback by an error of its own ("Invalid bounding
    box"): the signal, not that error, is what ended the task."""
    if _pending and not isinstance(error, KeyboardInterrupt):
        return _pending[0]
    return error


def _dropped_there(frame: FrameType | None) -> bool:
    """Whether an exception raised in ``frame`` would be printed and dropped by Python (a
    weakref callback, a ``__del__``): there the signal is only kept, for
    :func:`raise_if_interrupted`, instead of printing a traceback for nothing."""
    return frame is not None and (
        frame.f_code.co_name == "__del__" or frame.f_code.co_filename.endswith("weakref.py")
    )


@contextmanager
def sigterm_as_interrupt(before: Callable[[], None] | None = None) -> Iterator[None]:
    """While the task runs, SIGTERM raises :class:`Terminated` and Ctrl-C KeyboardInterrupt
    (in the main thread only: Python delivers signals there), after calling ``before`` (once);
    either is also kept for :func:`raise_if_interrupted`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminated(signum: int, frame: FrameType | None) -> None:
        if before is not None:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM meanwhile
            before()
        _pending.append(Terminated())
        if not _dropped_there(frame):
            raise _pending[-1]

    def interrupted(signum: int, frame: FrameType | None) -> None:
        _pending.append(KeyboardInterrupt())
        if not _dropped_there(frame):
            raise _pending[-1]

    previous_hook = sys.unraisablehook

    def unraisable(info: sys.UnraisableHookArgs) -> None:
        # Python drops an exception raised in a weakref callback or __del__ (any library's,
        # e.g. matplotlib's transforms) and prints its traceback; ours is kept in _pending
        # and raised again by raise_if_interrupted, so its traceback says nothing
        if not any(info.exc_value is kept for kept in _pending):
            previous_hook(info)

    _pending.clear()
    previous = signal.signal(signal.SIGTERM, terminated)
    previous_int = signal.signal(signal.SIGINT, interrupted)
    sys.unraisablehook = unraisable
    try:
        yield
    except Exception as error:
        cause = interrupt_behind(error)
        if cause is error:
            raise
        raise cause from error
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
        sys.unraisablehook = previous_hook
        _pending.clear()


def run_task(cfg: DictConfig) -> object:
    """Check ``cfg`` once, then run its task; user mistakes end the run with one clear
    message and exit code 2; Ctrl-C (130) and SIGTERM (143) with one line, the run folder
    marked ``failed`` so that the rerun goes on.

    In a ``-m`` sweep job, a user error raised after the job started (a value only the fit
    can check) marks that job ``failed`` and returns, so that the other jobs go on;
    ``task=report`` names the failed jobs.
    """
    started: list[bool] = []  # set once results.json says running: a failure is recorded
    try:
        with sigterm_as_interrupt():
            run = load_run_config(cfg)
            check_run(run)
            name = run.task
            ctx = make_context(run)
            if name not in RESULT_TASKS:
                return importlib.import_module(TASKS[name]).run(run, ctx)
            if in_sweep() and multiprocessing.parent_process() is not None:
                watch_parent()  # a launcher's worker (joblib): not a sweep run in-process
            with RunFolderLock(ctx.output_dir):
                return _run_result_task(run, ctx, started)
    except USER_ERRORS as error:
        if started and in_sweep():  # results.json already says failed, with the message
            print(
                f"parce_bench: error: {error} (this sweep job failed and is left out of "
                f"task=report; the other jobs go on: {output_dir()})",
                file=sys.stderr,
            )
            return None
        print(f"parce_bench: error: {error}", file=sys.stderr)
        raise SystemExit(2) from error
    except KeyboardInterrupt as error:
        # Ctrl-C is a user's choice, not a crash: no traceback from inside PyBullet or torch
        terminated = isinstance(error, Terminated)
        what, code = ("terminated", TERMINATED_EXIT) if terminated else ("interrupted", 130)
        print(
            f"parce_bench: {what}. Rerun the same command to go on: cached artifacts and "
            "finished navigation trials are kept.",
            file=sys.stderr,
        )
        raise SystemExit(code) from None


def _run_result_task(run: RunConfig, ctx: RunContext, started: list[bool]) -> object:
    """A task that writes results.json: skipped when the folder holds its complete result,
    else run with the folder saying ``running``, then ``complete`` or ``failed``."""
    name = run.task
    fingerprint = data_dir_fingerprint(run)
    if finished_before(run, ctx.output_dir, fingerprint):
        log.info("Skipping: %s already holds a complete result of this config.", ctx.output_dir)
        return read_results(ctx.output_dir)
    module = importlib.import_module(TASKS[name])
    earlier = read_results(ctx.output_dir)
    if earlier.get("status") == "complete":  # of another config: finished_before
        log.warning(
            "%s holds a complete result of another config; the sections this run "
            "writes replace theirs (each navigation entry keeps its own config).",
            ctx.output_dir,
        )
    # a rerun into the same folder starts over unless the earlier run completed
    # the device as resolved: device=auto says nothing of the machine a result came from
    running: dict[str, object] = {"status": "running", "error": None, "device": str(ctx.device)}
    if fingerprint is not None:
        running["data_dir_fingerprint"] = fingerprint
    update_results(ctx.output_dir, running, run.composed)
    started.append(True)
    try:
        outcome = module.run(run, ctx)
    except (Exception, KeyboardInterrupt) as error:  # the folder must not claim a run
        cause = interrupt_behind(error)
        if isinstance(cause, Terminated):
            reason = "terminated"
        elif isinstance(cause, KeyboardInterrupt):
            reason = "interrupted"
        else:
            reason = str(cause)
        failed = {"status": "failed", "error": f"{type(cause).__name__}: {reason}"}
        update_results(ctx.output_dir, failed, run.composed)
        raise  # sigterm_as_interrupt, around every task, raises the interrupt in its place
    update_results(ctx.output_dir, {"status": "complete"}, run.composed)
    return outcome
