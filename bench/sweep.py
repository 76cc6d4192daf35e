"""Sweep speed-up: the same ``-m`` sweep with one launcher worker and with one per core.

    python bench/sweep.py                        # 4 planners × astro1 × 2 trials, quick profile
    python bench/sweep.py --sweep planner=baseline,trajectory_both --args profile=quick trials=5

First runs the sweep once in a fresh cache, which builds what the jobs need (the dataset,
the networks, the fits, the dynamics fit), so that the two timed sweeps time the jobs
themselves and not a build one of them pays for. Then runs the sweep with
``hydra.launcher.n_jobs=1`` and with ``n_jobs=<cores>`` (each into a folder of its own, on
that warm cache) and prints both wall times and the speed-up. Each job gets one torch
thread either way (the sweep default), so the ratio shows how well jobs run side by side.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from baseline_checkout import head_commit

DEFAULT_SWEEP = ["planner=baseline,turning_overall,trajectory_regional,trajectory_both"]
DEFAULT_ARGS = ["task=navigate", "profile=quick", "scenario=astro1", "trials=2", "torch_threads=1"]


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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sweep", nargs="*", default=DEFAULT_SWEEP, help="the swept overrides")
    parser.add_argument("--args", nargs="*", default=DEFAULT_ARGS, help="fixed overrides")
    parser.add_argument("--workdir", type=Path, help="default: a new temporary folder")
    options = parser.parse_args()
    workdir = options.workdir or Path(tempfile.mkdtemp(prefix="parce_bench_sweep_"))
    workdir.mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count() or 1
    env = {**os.environ, "PARCE_BENCH_CACHE": str(workdir / "cache")}
    print(f"{head_commit()}; {cores} cores; workdir {workdir}")
    print(f"sweep: -m {' '.join(options.sweep)} {' '.join(options.args)}")
    seconds = {}
    for name, jobs in (("warm-up", cores), ("1 worker", 1), (f"{cores} workers", cores)):
        folder = workdir / name.replace(" ", "_")
        seconds[name] = parce_bench(
            ["-m", *options.sweep, *options.args, f"hydra.launcher.n_jobs={jobs}"]
            + [f"hydra.sweep.dir={folder}"],
            env,
            folder.with_suffix(".log"),
        )
        print(f"{name}: {seconds[name]:.1f} s", flush=True)
    speed_up = seconds["1 worker"] / seconds[f"{cores} workers"]
    print(f"speed-up 1 → {cores} workers: ×{speed_up:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
