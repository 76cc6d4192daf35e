"""Helpers the tests share (not part of the library)."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path


def run_cli(
    *args: str,
    cwd: str | Path | None = None,
    env: dict[str, str] | None = None,
    timeout: float = 900,
) -> subprocess.CompletedProcess:
    """Run ``python -m parce_bench *args`` in a subprocess, as a user would, capturing output."""
    return subprocess.run(
        [sys.executable, "-m", "parce_bench", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@contextlib.contextmanager
def restored_process_state() -> Iterator[None]:
    """Put back, on leaving, the process state a run of the command changes: working
    directory, environment, ``sys.argv``, torch threads, the global random generators,
    logging, warnings, Hydra's run state and joblib's worker processes."""
    import logging
    import os
    import random
    import warnings

    import numpy as np
    import torch
    from hydra.core.hydra_config import HydraConfig

    loggers = [logging.getLogger(), *logging.Logger.manager.loggerDict.values()]
    logger_states = [
        (logger, logger.handlers[:], logger.level, logger.propagate, logger.disabled)
        for logger in loggers
        if isinstance(logger, logging.Logger)
    ]
    cwd, environ, argv = Path.cwd(), dict(os.environ), sys.argv
    threads = torch.get_num_threads()
    rngs = random.getstate(), np.random.get_state(), torch.get_rng_state()
    show, format_ = warnings.showwarning, warnings.formatwarning
    hydra_run = HydraConfig.instance().cfg
    try:
        yield
    finally:
        # joblib keeps a sweep's worker processes for the next sweep; they would run its jobs
        # in this run's working directory and environment
        loky = sys.modules.get("joblib.externals.loky.reusable_executor")
        if loky is not None and loky._executor is not None:
            loky._executor.shutdown(wait=True)
        os.chdir(cwd)
        os.environ.clear()
        os.environ.update(environ)
        sys.argv = argv
        torch.set_num_threads(threads)
        random.setstate(rngs[0])
        np.random.set_state(rngs[1])
        torch.set_rng_state(rngs[2])
        warnings.showwarning, warnings.formatwarning = show, format_
        HydraConfig.instance().cfg = hydra_run
        for logger, handlers, level, propagate, disabled in logger_states:
            for handler in logger.handlers:
                if handler not in handlers:
                    handler.close()  # a run's log file and console handlers
            logger.handlers[:] = handlers
            logger.level, logger.propagate, logger.disabled = level, propagate, disabled


def run_main(
    *args: str,
    cwd: str | Path | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess:
    """Run the command line's entry point (:func:`parce_bench.app.main`) in this process, as
    :func:`run_cli` runs it in a new one, and return the same kind of result.

    For tests of what the command does (its output, exit status and files), not of how a
    process starts or ends (signals, start-up, installed plugins): it skips the seconds a new
    interpreter takes to import torch and Hydra. The process state is put back afterwards
    (:func:`restored_process_state`). An exception that escapes ``main`` is printed to the
    captured stderr with exit status 1, as Python would.
    """
    import io
    import os
    import traceback

    from parce_bench.app import main

    stdout, stderr = io.StringIO(), io.StringIO()
    returncode = 0
    with restored_process_state():
        if cwd is not None:
            os.chdir(cwd)
        if env is not None:
            os.environ.clear()
            os.environ.update(env)
        sys.argv = [sys.argv[0], *map(str, args)]
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                main()
            except SystemExit as exit_:
                if exit_.code is None or isinstance(exit_.code, int):
                    returncode = exit_.code or 0
                else:  # sys.exit("message"), as the interpreter reports it
                    print(exit_.code, file=sys.stderr)
                    returncode = 1
            except Exception:
                traceback.print_exc()
                returncode = 1
    return subprocess.CompletedProcess(
        ["parce_bench", *map(str, args)], returncode, stdout.getvalue(), stderr.getvalue()
    )


def run_python(
    args: list[str], env: dict[str, str], cwd: str | Path, timeout: float = 600
) -> subprocess.CompletedProcess:
    """Run ``python *args`` in a subprocess, capturing output."""
    return subprocess.run(
        [sys.executable, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


def install_example(example: Path, tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """pip-install a copy of an example plugin package into a folder of its own, as a user
    would install a third-party plugin; returns the copy and an environment that sees it."""
    import os
    import shutil

    source = tmp_path / example.name
    shutil.copytree(example, source, ignore=shutil.ignore_patterns("*.egg-info", "build"))
    site = tmp_path / "site"
    pip = ["-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation"]
    install = run_python([*pip, "--target", str(site), str(source)], dict(os.environ), tmp_path)
    assert install.returncode == 0, install.stderr
    return source, {**os.environ, "PYTHONPATH": str(site)}
