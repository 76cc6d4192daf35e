"""Sweep speed-up: the same ``-m`` sweep with one launcher worker and with one per core.

    python bench/sweep.py                        # 6 planners × 5 scenarios × 2 trials, quick
    python bench/sweep.py --sweep planner=baseline,trajectory_both --args profile=quick trials=5
    python bench/sweep.py --paper --cache ~/.cache/parce_bench --no-warm-up --workers 2

First runs the sweep once in a fresh cache, which builds what the jobs need (the dataset,
the networks, the fits, the dynamics fit), so that the two timed sweeps time the jobs
themselves and not a build one of them pays for. Then runs the sweep with
``hydra.launcher.n_jobs=1`` and with ``n_jobs=<cores>`` (each into a folder of its own, on
that warm cache) and prints both wall times and the speed-up. Each job gets one torch
thread either way (the sweep default), so the ratio shows how well jobs run side by side.
The default sweep has the paper benchmark's 30 jobs (every registered planner × every
scenario) on the quick profile, 2 trials each: enough jobs that two workers share them
evenly. Beside each sweep's time it prints where the time went: before the first job
started (the command's start and the pre-check of every job's config, one process), the
jobs, after the last one ended; and the jobs' own seconds added up, which grow when jobs
slow each other down side by side. Their ratio to the sweep's seconds is how many jobs ran at
once on average; the ratio of that between the two sizes is the speed-up the launcher gives
when a job takes as long beside another as alone. Each sweep measures it on itself, so a
change of the machine's speed between two sweeps does not enter it (one within a sweep
does); what it leaves out is a slowdown of jobs side by side, which the jobs' own seconds
and the probe show.

``--paper`` times the paper's benchmark itself: the same 30 jobs with 10 trials each on the
default profile (300 trials).
``--cache`` runs on an existing cache instead of a fresh one (with ``--no-warm-up`` when it
already holds what the jobs need), and ``--workers`` chooses which launcher sizes are timed;
``--repeats N`` times each size N times, in the order A B B A A B ..., and divides the
medians (the machine's speed drifts over minutes). ``--probe`` times a fixed one-thread
workload (convolutions of the classifier's first layer) before and after every sweep and also
prints each sweep's time in units of the probe's, and the speed-up of those: a drift of the
machine's speed between two sweeps then cancels, to the extent that the probe samples it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from baseline_checkout import head_commit

from parce_bench.registry import planners
from parce_bench.sim.scenarios import scenario_names

#: Every registered planner (the paper's six) × every scenario (five): one job each.
PAPER_SWEEP = [f"planner={','.join(planners.names())}", f"scenario={','.join(scenario_names())}"]
DEFAULT_ARGS = ["task=navigate", "profile=quick", "trials=2", "torch_threads=1"]
PAPER_ARGS = ["task=navigate", "estimator=parce", "mapper=parce", "trials=10"]


def parce_bench(args: list[str], env: dict[str, str], log: Path) -> float:
    """Wall seconds of ``python -m parce_bench *args``; exits with the log's path on failure."""
    start = time.perf_counter()
    with open(log, "w") as out:
        code = subprocess.run(
            [sys.executable, "-m", "parce_bench", *args], env=env, stdout=out, stderr=out
        ).returncode
    if code != 0:
        raise SystemExit(f"python -m parce_bench {' '.join(args)} failed: see {log}")
    return time.perf_counter() - start


def probe_seconds(repeats: int = 40) -> float:
    """Wall seconds of a fixed one-thread workload: ``repeats`` forward passes of a 5×5
    convolution (3 → 32 channels, stride 2) over 32 images of 96×128, the classifier's first
    layer."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        images = torch.rand(32, 3, 96, 128, generator=torch.Generator().manual_seed(0))
        conv = torch.nn.Conv2d(3, 32, 5, stride=2, padding=2)
        with torch.no_grad():
            conv(images)  # warm-up
            start = time.perf_counter()
            for _ in range(repeats):
                conv(images)
            return time.perf_counter() - start
    finally:
        torch.set_num_threads(threads)


def job_times(folder: Path, started: float, ended: float) -> tuple[str, float]:
    """Where a sweep's wall time went: before its first job started, between the first job's
    start and the last one's end, after it; and the jobs' own seconds added up (a job starts
    when Hydra writes its ``.hydra/config.yaml`` and ends when its ``results.json`` is last
    written). Side by side, jobs that take more seconds each than alone share the machine's
    memory, caches or clock. Returns that line and the jobs' own seconds."""
    spans = [
        (
            job.joinpath(".hydra", "config.yaml").stat().st_mtime,
            job.joinpath("results.json").stat().st_mtime,
        )
        for job in folder.iterdir()
        if job.joinpath("results.json").is_file()
    ]
    first, last = min(s for s, _ in spans), max(e for _, e in spans)
    own = sum(e - s for s, e in spans)
    return (
        f"{len(spans)} jobs: {first - started:.1f} s before the first, {last - first:.1f} s of "
        f"jobs, {ended - last:.1f} s after the last; the jobs' own seconds add up to {own:.1f} s"
    ), own


def launcher_sizes(text: str) -> list[int]:
    """``"1,2"`` → ``[1, 2]``."""
    return [int(n) for n in text.split(",")]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sweep", nargs="*", default=PAPER_SWEEP, help="the swept overrides")
    parser.add_argument("--args", nargs="*", default=DEFAULT_ARGS, help="fixed overrides")
    parser.add_argument(
        "--paper", action="store_true", help="the 300-trial benchmark (replaces --sweep, --args)"
    )
    parser.add_argument("--workdir", type=Path, help="default: a new temporary folder")
    parser.add_argument("--cache", type=Path, help="artifact cache; default: <workdir>/cache")
    parser.add_argument(
        "--no-warm-up", action="store_true", help="the cache already holds what the jobs need"
    )
    cores = os.cpu_count() or 1
    parser.add_argument(
        "--workers",
        type=launcher_sizes,
        default=[1, cores],
        help=f"launcher sizes to time, comma-separated (default 1,{cores})",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="time each size this many times, A B B A ... (the machine's speed drifts); "
        "the speed-up divides the medians",
    )
    parser.add_argument(
        "--probe",
        action="store_true",
        help="time a fixed workload around every sweep and print the times in its units too",
    )
    options = parser.parse_args()
    if options.repeats < 1 or min(options.workers) < 1:
        parser.error(f"--repeats and --workers need ≥ 1, got {options.repeats}, {options.workers}")
    if options.paper:
        options.sweep, options.args = PAPER_SWEEP, PAPER_ARGS
    workdir = options.workdir or Path(tempfile.mkdtemp(prefix="parce_bench_sweep_"))
    workdir.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PARCE_BENCH_CACHE": str(options.cache or workdir / "cache")}
    print(f"{head_commit()}; {cores} cores; workdir {workdir}; cache {env['PARCE_BENCH_CACHE']}")
    print(f"sweep: -m {' '.join(options.sweep)} {' '.join(options.args)}")
    sizes = [(f"{n} worker{'s' * (n > 1)}", n) for n in options.workers]
    runs = [] if options.no_warm_up else [("warm-up", cores, "warm-up")]
    for repeat in range(options.repeats):  # A B B A ..., so a steady drift hits both alike
        runs += [
            (name, n, name if options.repeats == 1 else f"{name} #{repeat + 1}")
            for name, n in (sizes if repeat % 2 == 0 else sizes[::-1])
        ]
    seconds: dict[str, list[float]] = {}
    in_probes: dict[str, list[float]] = {}
    at_once: dict[str, list[float]] = {}  # the jobs' own seconds over the sweep's
    probe = probe_seconds() if options.probe else None
    for name, jobs, label in runs:
        folder = workdir / label.replace(" ", "_").replace("#", "")  # a new folder: no job skipped
        started = time.time()
        took = parce_bench(
            ["-m", *options.sweep, *options.args, f"hydra.launcher.n_jobs={jobs}"]
            + [f"hydra.sweep.dir={folder}"],
            env,
            folder.with_suffix(".log"),
        )
        seconds.setdefault(name, []).append(took)
        split, own = job_times(folder, started, time.time())
        at_once.setdefault(name, []).append(own / took)
        line = f"{label}: {took:.1f} s ({split}, {own / took:.2f} at once on average)"
        if probe is not None:
            after = probe_seconds()
            units = took / ((probe + after) / 2)
            in_probes.setdefault(name, []).append(units)
            line += f", probe {probe:.2f} → {after:.2f} s, {units:.0f} probes"
            probe = after
        print(line, flush=True)
    one_name, many_name = "1 worker", f"{cores} workers"
    if {one_name, many_name} <= set(seconds):
        medians = f" (medians of {options.repeats})" if options.repeats > 1 else ""
        for what, values in (("", seconds), (" in probe units", in_probes)):
            if values:
                one, many = (statistics.median(values[k]) for k in (one_name, many_name))
                print(f"speed-up 1 → {cores} workers{what}: ×{one / many:.2f}{medians}")
        one, many = (statistics.median(at_once[k]) for k in (one_name, many_name))
        print(f"speed-up 1 → {cores} workers from the jobs at once: ×{many / one:.2f}{medians}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
