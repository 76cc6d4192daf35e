"""First-run speed: the main job's stage times and peak memory, this checkout against a baseline.

    python bench/pipeline.py                                   # quick profile, against 27701ba
    python bench/pipeline.py --baseline 27701ba --args profile=default

Runs ``python -m parce_bench estimator=parce planner=trajectory_both <args>`` twice on fresh
caches, one after the other on this machine: once with the code of ``--baseline`` (a git
worktree of that commit in a virtual environment of its own, which borrows this one's
installed packages) and once with this checkout's. Prints each stage's seconds (from
``results.json``'s ``stage_seconds``), the wall time and the peak resident memory of each
run, and the ratios this / baseline. Both runs get the same ``--args``, so a thread count
given there (``torch_threads=1 profile.training_threads=1``) holds for both; ``--this-args``
go to this checkout's run only (keys the baseline does not know, e.g. ``data_workers=1``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from baseline_checkout import baseline_checkout, head_commit

JOB = ["estimator=parce", "planner=trajectory_both"]
DEFAULT_ARGS = ["profile=quick"]
STAGES = ("data", "train", "evaluate", "navigate")


def run_job(python: Path, args: list[str], folder: Path) -> dict:
    """One main job on a fresh cache: stage seconds, wall seconds, peak RSS (MiB)."""
    env = {**os.environ, "PARCE_BENCH_CACHE": str(folder / "cache")}
    command = [str(python), "-m", "parce_bench", *JOB, *args, f"hydra.run.dir={folder / 'run'}"]
    start = time.perf_counter()
    with open(folder / "job.log", "w") as log:
        process = subprocess.Popen(command, env=env, cwd=folder, stdout=log, stderr=log)
        _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"the job in {folder} failed: see {folder / 'job.log'}")
    results = json.loads((folder / "run" / "results.json").read_text())
    # ru_maxrss is in KiB on Linux: the largest of the job and the processes it waited for
    return {**results["stage_seconds"], "wall": wall, "peak_mib": usage.ru_maxrss / 1024}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", default="27701ba", help="the commit to compare with")
    parser.add_argument("--args", nargs="*", default=DEFAULT_ARGS, help="the job's overrides")
    parser.add_argument(
        "--this-args", nargs="*", default=[], help="more overrides for this checkout's run only"
    )
    parser.add_argument("--workdir", type=Path, help="default: a new temporary folder")
    options = parser.parse_args()
    workdir = options.workdir or Path(tempfile.mkdtemp(prefix="parce_bench_pipeline_"))
    workdir.mkdir(parents=True, exist_ok=True)
    head = head_commit()
    print(f"job: python -m parce_bench {' '.join(JOB + options.args)}")
    print(f"this checkout {head} vs {options.baseline}; {os.cpu_count()} cores; workdir {workdir}")
    runs = {}
    with baseline_checkout(options.baseline, workdir / "baseline") as python:
        jobs = (
            ("baseline", python, options.args),
            ("this", Path(sys.executable), [*options.args, *options.this_args]),
        )
        for name, interpreter, args in jobs:
            (workdir / name).mkdir(exist_ok=True)
            print(f"running {name}: {' '.join(args)}", flush=True)
            runs[name] = run_job(interpreter, args, workdir / name)
    print_ratios(runs["baseline"], runs["this"], options.baseline, head)
    return 0


def print_ratios(before: dict, after: dict, before_name: str, after_name: str) -> None:
    """A markdown table of two :func:`run_job` results: stage seconds, wall, peak memory and
    the ratios ``after / before``."""
    print(f"\n| | {before_name} | {after_name} | ratio |\n|---|---|---|---|")
    for key in (*STAGES, "wall", "peak_mib"):
        first, second = before.get(key), after.get(key)
        if first is None or second is None:
            continue
        unit = "MiB" if key == "peak_mib" else "s"
        label = "peak memory" if key == "peak_mib" else key
        print(f"| {label} ({unit}) | {first:.0f} | {second:.0f} | {second / first:.2f} |")


if __name__ == "__main__":
    sys.exit(main())
