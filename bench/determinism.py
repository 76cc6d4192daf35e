"""Determinism bench: is a run bitwise repeatable, and how far do numbers move with the kernels?

    python bench/determinism.py                       # quick profile
    python bench/determinism.py --args profile=default estimator=parce mapper=parce

Runs ``python -m parce_bench task=evaluate <args>`` three times, each on a fresh cache (data,
training and fitting rebuilt): twice with ``profile.training_threads=1`` and once with 2.
The first pair shows whether the same machine and thread count give identical results (the
keys that differ, timing aside: none expected). The third run changes only how torch splits
its kernels' work, which changes the order of floating-point sums as another CPU's kernels
do; its differences from the first run are printed per metric, as a stand-in for the spread
across machines (which one machine cannot measure).

    python bench/determinism.py --baseline 9c8c2b7     # does this checkout change results?

With ``--baseline COMMIT`` it instead runs the job once at that commit and once here (each
on a fresh cache, one training thread) and lists every value that differs: none when a
change leaves the CPU's results as they were.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from baseline_checkout import baseline_checkout, head_commit

from parce_bench.chaos import differences

DEFAULT_ARGS = ["profile=quick", "estimator=parce", "mapper=parce", "torch_threads=1"]


def _run(args: list[str], folder: Path, python: str | Path = sys.executable) -> dict:
    env = {**os.environ, "PARCE_BENCH_CACHE": str(folder / "cache")}
    command = [str(python), "-m", "parce_bench", "task=evaluate", *args]
    command.append(f"hydra.run.dir={folder / 'run'}")
    result = subprocess.run(command, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"run in {folder} failed:\n{result.stderr[-3000:]}")
    return json.loads((folder / "run" / "results.json").read_text())


def _value(results: dict, path: str):
    for key in path.split("."):
        results = results[key]
    return results


def _against_baseline(commit: str, args: list[str], workdir: Path) -> int:
    """The job at ``commit`` and here; prints the values that differ (timing aside)."""
    args = [*args, "profile.training_threads=1"]
    with baseline_checkout(commit, workdir / "checkout") as python:
        print(f"run at {commit}: fresh cache", flush=True)
        before = _run(args, workdir / "baseline", python)
    print(f"run at {head_commit()} (this checkout, with its uncommitted changes): fresh cache")
    after = _run(args, workdir / "here")
    moved = [d for d in differences(before, after) if not d.startswith("config")]
    print(f"{commit} vs this checkout: {len(moved)} values differ {moved[:10]}")
    return 1 if moved else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--args", nargs="*", default=DEFAULT_ARGS, help="the job's overrides")
    parser.add_argument("--workdir", type=Path, help="default: a new temporary folder")
    parser.add_argument("--baseline", help="compare with this commit instead (same job)")
    options = parser.parse_args()
    workdir = options.workdir or Path(tempfile.mkdtemp(prefix="parce_bench_determinism_"))
    print(f"job: python -m parce_bench task=evaluate {' '.join(options.args)}\nworkdir: {workdir}")
    if options.baseline:
        return _against_baseline(options.baseline, options.args, workdir)
    runs = {}
    for name, threads in (("first", 1), ("again", 1), ("two_threads", 2)):
        print(f"run {name}: profile.training_threads={threads}, fresh cache", flush=True)
        args = [*options.args, f"profile.training_threads={threads}"]
        runs[name] = _run(args, workdir / name)

    same = [d for d in differences(runs["first"], runs["again"]) if not d.startswith("config")]
    print(f"same machine, same threads: {len(same)} values differ {same[:10]}")
    moved = [
        d for d in differences(runs["first"], runs["two_threads"]) if not d.startswith("config")
    ]
    print(f"1 vs 2 training threads: {len(moved)} values differ")
    for path in moved:
        a, b = _value(runs["first"], path), _value(runs["two_threads"], path)
        if isinstance(a, int | float) and isinstance(b, int | float):
            print(f"  {path}: {a:.4f} -> {b:.4f} ({b - a:+.4f})")
    return 1 if same else 0


if __name__ == "__main__":
    sys.exit(main())
