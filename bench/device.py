"""GPU speed: the main job on the CPU and on CUDA, one after the other on one machine.

    python bench/device.py                                  # quick profile
    python bench/device.py --args profile=default
    python bench/device.py --args profile=paper

Runs ``python -m parce_bench estimator=parce planner=trajectory_both <args>`` twice on fresh
caches with this checkout's code: with ``device=cpu``, then with ``device=cuda``, and prints
each stage's seconds, the wall time, the peak resident memory (host memory, not the GPU's)
and the ratios cuda / cpu, with the card's name and torch's thread count. Data generation
and the simulator run on the CPU in both, so only the train, evaluate and navigate stages
can gain. Needs a machine where torch finds CUDA.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import torch
from pipeline import print_ratios, run_job

DEFAULT_ARGS = ["profile=quick"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--args", nargs="*", default=DEFAULT_ARGS, help="the job's overrides")
    parser.add_argument("--workdir", type=Path, help="default: a new temporary folder")
    options = parser.parse_args()
    if not torch.cuda.is_available():
        print("bench/device.py: torch finds no CUDA device on this machine.", file=sys.stderr)
        return 2
    workdir = options.workdir or Path(tempfile.mkdtemp(prefix="parce_bench_device_"))
    card = torch.cuda.get_device_name(0)
    print(f"job: python -m parce_bench estimator=parce planner=trajectory_both {options.args}")
    print(f"card: {card}; {os.cpu_count()} cores; workdir {workdir}")
    runs = {}
    for device in ("cpu", "cuda"):
        folder = workdir / device
        folder.mkdir(parents=True, exist_ok=True)
        print(f"running device={device}", flush=True)
        runs[device] = run_job(Path(sys.executable), [*options.args, f"device={device}"], folder)
    print_ratios(runs["cpu"], runs["cuda"], "cpu", f"cuda ({card})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
