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
import site
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JOB = ["estimator=parce", "planner=trajectory_both"]
DEFAULT_ARGS = ["profile=quick"]
STAGES = ("data", "train", "evaluate", "navigate")


def baseline_python(commit: str, folder: Path) -> Path:
    """A Python that imports parce_bench from ``commit``: a worktree of it, installed
    editable into a virtual environment that sees this environment's packages."""
    tree, venv = folder / "tree", folder / "venv"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit],
        check=True,
        capture_output=True,
    )
    # no pip of its own: its bundled setuptools would shadow the borrowed one
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    packages = subprocess.run(
        [str(python), "-c", "import site; print(site.getsitepackages()[0])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    # this environment's torch, pybullet, hydra...: nothing is downloaded or built again
    Path(packages, "borrowed.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "-e",
            str(tree),
        ],
        check=True,
    )
    return python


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
    head = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    print(f"job: python -m parce_bench {' '.join(JOB + options.args)}")
    print(f"this checkout {head} vs {options.baseline}; {os.cpu_count()} cores; workdir {workdir}")
    python = baseline_python(options.baseline, workdir / "baseline")
    runs = {}
    jobs = (
        ("baseline", python, options.args),
        ("this", Path(sys.executable), [*options.args, *options.this_args]),
    )
    for name, interpreter, args in jobs:
        (workdir / name).mkdir(exist_ok=True)
        print(f"running {name}: {' '.join(args)}", flush=True)
        runs[name] = run_job(interpreter, args, workdir / name)
    print(f"\n| | {options.baseline} | {head} | ratio |\n|---|---|---|---|")
    for key in (*STAGES, "wall", "peak_mib"):
        before, after = runs["baseline"].get(key), runs["this"].get(key)
        if before is None or after is None:
            continue
        unit = "MiB" if key == "peak_mib" else "s"
        label = "peak memory" if key == "peak_mib" else key
        print(f"| {label} ({unit}) | {before:.0f} | {after:.0f} | {after / before:.2f} |")
    subprocess.run(
        [
            "git",
            "-C",
            str(ROOT),
            "worktree",
            "remove",
            "--force",
            str(workdir / "baseline" / "tree"),
        ],
        check=False,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
