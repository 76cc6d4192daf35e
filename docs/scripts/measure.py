"""Run the measurements behind the results pages, as one resumable campaign.

    python docs/scripts/measure.py --dry-run                  # the plan: every run and command
    python docs/scripts/measure.py --out measure --jobs 2     # run it; rerun the same to go on
    python docs/scripts/measure.py --out measure --add        # ... and add each finished run
    python docs/scripts/measure.py --groups main_job --seeds 0 1 \\
        --args profile.image_height=48 profile.image_width=64

Each measurement is one ``python -m parce_bench`` run into ``<out>/<group>/<name>``, named as
in ``docs/results/runs/<group>/``, so that ``--add`` puts it where the results pages read it
(``results_tables.py --add``) and regenerates them. The groups:

* ``main_job``: the main job per training (``--seeds``), the oracle and the baseline;
* ``overall_estimators``: every registered overall estimator per training (``--seeds``;
  ``ensemble``, which trains four more classifiers, over ``--study-seeds``), and PaRCE with
  its z calibrated on the holdout split;
* ``regional_mappers``, ``planners``, ``mapper_navigation``: every registered mapper and
  planner over ``--study-seeds``, with PaRCE, and the planners on the oracle;
* ``heldout_trials``: trajectory_both on 5 × 20 trials no choice has seen, per study seed.

A measurement whose numbers another one's run already holds (PaRCE's overall and regional
rows are the main job's) adds that run rather than running again. Every run trains and infers
on one thread (``profile.training_threads=1 torch_threads=1``), so its networks and numbers do
not depend on ``--jobs``. The main jobs run first: they build each training's dataset and
networks, which the other runs of that seed load from the cache. Before any run starts, every
run's overrides get the command line's own checks, so a bad ``--args`` is one line and no
run. A run whose folder holds a complete result of the same command is skipped, so the same
command goes on where a stopped campaign ended. Ctrl-C or SIGTERM stops it: the runs in
progress record themselves as terminated and keep their finished trials and cached artifacts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from results_tables import add_run, write_pages  # noqa: E402 (a script beside this one)

#: Overrides of every run: one thread, so that two runs can share a 2-core machine and their
#: networks are the same whatever runs beside them.
ONE_THREAD = ("profile.training_threads=1", "torch_threads=1")
#: Estimators that cost a training each and run on the study seeds only.
COSTLY_ESTIMATORS = ("ensemble",)
#: The file in a run folder that records the command that filled it.
COMMAND_FILE = "measure_command.txt"
GROUPS = (
    "main_job",
    "overall_estimators",
    "regional_mappers",
    "planners",
    "mapper_navigation",
    "heldout_trials",
)


@dataclasses.dataclass(frozen=True)
class Measurement:
    """One row source of a results page: ``docs/results/runs/<group>/<name>``.

    ``overrides`` are the run's command-line overrides; ``sections`` what ``--add`` keeps of
    its results.json (None: all); ``reuses``, ``(group, name)`` of another measurement whose
    run holds these numbers too (this one then runs nothing).
    """

    group: str
    name: str
    overrides: tuple[str, ...] = ()
    sections: tuple[str, ...] | None = None
    reuses: tuple[str, str] | None = None


def plan(seeds: Iterable[int], study_seeds: Iterable[int]) -> list[Measurement]:
    """Every measurement of every group, main jobs first."""
    from parce_bench.registry import estimators, mappers, planners

    seeds, study_seeds = list(seeds), list(study_seeds)
    oracle = ("task=navigate", "navigation.oracle=true")
    out = [
        Measurement(
            "main_job", f"s{s}", ("estimator=parce", "planner=trajectory_both", f"seed={s}")
        )
        for s in seeds
    ]
    out += [
        Measurement("main_job", "oracle", (*oracle, "planner=trajectory_both")),
        Measurement("main_job", "baseline", ("task=navigate", "planner=baseline")),
    ]
    overall = ("overall", "overall_novel")
    for name in (n for n in estimators.names() if n != "none"):
        for s in study_seeds if name in COSTLY_ESTIMATORS else seeds:
            reuses = ("main_job", f"s{s}") if name == "parce" else None
            evaluate = ("task=evaluate", "mapper=none", f"estimator={name}", f"seed={s}")
            out.append(Measurement("overall_estimators", f"{name}_s{s}", evaluate, overall, reuses))
    for s in seeds:
        calibrated = ("task=evaluate", "mapper=none", "estimator=parce")
        calibrated += ("estimator.calibrate_z=true", f"seed={s}")
        out.append(Measurement("overall_estimators", f"parce_calibrated_s{s}", calibrated, overall))
    navigation, oracle_run = ("navigation",), ("main_job", "oracle")
    for name in (n for n in mappers.names() if n != "none"):
        for s in study_seeds:
            reuses = ("main_job", f"s{s}") if name == "parce" else None
            evaluate = ("task=evaluate", "estimator=parce", f"mapper={name}", f"seed={s}")
            regional = ("regional", "regional_novel")
            out.append(Measurement("regional_mappers", f"{name}_s{s}", evaluate, regional, reuses))
            drive = ("task=navigate", "planner=trajectory_both", f"mapper={name}", f"seed={s}")
            out.append(Measurement("mapper_navigation", f"{name}_s{s}", drive, navigation, reuses))
    out.append(Measurement("mapper_navigation", "oracle", sections=navigation, reuses=oracle_run))
    for name in planners.names():
        if name == "baseline":
            out.append(
                Measurement("planners", name, sections=navigation, reuses=("main_job", name))
            )
            continue
        for s in study_seeds:
            reuses = ("main_job", f"s{s}") if name == "trajectory_both" else None
            drive = ("task=navigate", f"planner={name}", f"seed={s}")
            out.append(Measurement("planners", f"{name}_s{s}", drive, navigation, reuses))
        reuses = oracle_run if name == "trajectory_both" else None
        drive = (*oracle, f"planner={name}")
        out.append(Measurement("planners", f"{name}_oracle", drive, navigation, reuses))
    for s in study_seeds:
        drive = ("task=navigate", "planner=trajectory_both", f"seed={s}")
        drive += ("navigation.first_trial=10", "trials=20")
        out.append(Measurement("heldout_trials", f"trajectory_both_s{s}", drive, navigation))
    return out


def with_overrides(overrides: Iterable[str], extra: Iterable[str]) -> tuple[str, ...]:
    """``overrides`` followed by ``extra``, an ``extra`` key replacing the same key's value."""
    extra = list(extra)
    keys = {item.partition("=")[0] for item in extra}
    return (*(o for o in overrides if o.partition("=")[0] not in keys), *extra)


@dataclasses.dataclass
class Run:
    """One ``python -m parce_bench`` run of the campaign and the measurements it serves."""

    folder: Path
    overrides: tuple[str, ...]
    measurements: list[Measurement]

    @property
    def command(self) -> list[str]:
        return [
            sys.executable,
            "-m",
            "parce_bench",
            *self.overrides,
            f"hydra.run.dir={self.folder}",
        ]

    @property
    def done(self) -> bool:
        """Whether the folder holds a complete result of this very command."""
        record, results = self.folder / COMMAND_FILE, self.folder / "results.json"
        if not (record.is_file() and results.is_file()):
            return False
        try:
            complete = json.loads(results.read_text()).get("status") == "complete"
        except ValueError:  # not JSON: the run itself says so, in one line, when it reruns
            return False
        return complete and record.read_text().split("\n") == list(self.overrides)


def runs(
    measurements: list[Measurement], groups: Iterable[str], out: Path, extra: Iterable[str]
) -> list[Run]:
    """The runs that ``groups``' measurements need, in order (a reused run counts, whichever
    group it belongs to), each in ``out/<group>/<name>`` of the measurement that owns it."""
    groups = set(groups)
    owned: dict[tuple[str, str], Run] = {}
    for m in measurements:
        if m.reuses is None:
            overrides = with_overrides((*m.overrides, *ONE_THREAD), extra)
            owned[(m.group, m.name)] = Run(out / m.group / m.name, overrides, [])
    for m in (m for m in measurements if m.group in groups):
        owner = m.reuses or (m.group, m.name)
        if owner not in owned:
            raise SystemExit(
                f"{m.group}/{m.name} reads the run of {'/'.join(owner)}, which is not planned: "
                "give --seeds every study seed."
            )
        owned[owner].measurements.append(m)
    return [run for run in owned.values() if run.measurements]


def check_runs(planned: list[Run]) -> str | None:
    """The command line's own check of each run's overrides (names, keys, values), before
    any run starts: a bad ``--args`` would otherwise fail every run in turn. The first
    error, naming the run, or None."""
    from parce_bench.app import check_overrides, check_sweep_values, register_configs

    register_configs()
    for run in planned:
        error = check_overrides(list(run.overrides)) or check_sweep_values(list(run.overrides))
        if error is not None:
            return f"{error} (in the run {run.folder.parent.name}/{run.folder.name})"
    return None


class Stopped(Exception):
    """SIGTERM reached the campaign."""


class Runner:
    """Runs a campaign's runs, and ends the ones in progress when the campaign is stopped."""

    def __init__(self, add: bool) -> None:
        self.add = add
        self.stopping = False
        self._live: set[subprocess.Popen] = set()
        self._lock = threading.Lock()

    def execute(self, run: Run) -> str:
        """Run ``run`` unless it is done, then add its measurements when ``add``; returns
        what happened: ``skipped (complete)``, ``done in <s> s`` or ``FAILED ...``."""
        if run.done:
            outcome = "skipped (complete)"
        elif self.stopping:
            return "not started (stopping)"
        else:
            run.folder.mkdir(parents=True, exist_ok=True)
            log = run.folder.with_suffix(".log")
            start = time.monotonic()
            with log.open("w") as output:
                process = subprocess.Popen(run.command, stdout=output, stderr=subprocess.STDOUT)
                with self._lock:
                    self._live.add(process)
                code = process.wait()
                with self._lock:
                    self._live.discard(process)
            if code != 0:
                return f"FAILED (exit {code}); see {log}"
            (run.folder / COMMAND_FILE).write_text("\n".join(run.overrides))
            outcome = f"done in {time.monotonic() - start:.0f} s"
        if self.add:
            for m in run.measurements:
                add_run(m.group, m.name, run.folder, list(m.sections) if m.sections else None)
        return outcome

    def terminate(self) -> None:
        """Start no more runs and pass SIGTERM on to those in progress, which record
        themselves as terminated (their finished trials and artifacts are kept)."""
        self.stopping = True
        with self._lock:
            for process in self._live:
                process.send_signal(signal.SIGTERM)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, help="the campaign's folder (needed to run)")
    parser.add_argument("--groups", nargs="+", choices=GROUPS, default=list(GROUPS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--study-seeds", nargs="+", type=int, default=[0, 3, 4])
    parser.add_argument("--args", nargs="*", default=[], help="overrides for every run")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time (one thread each)")
    parser.add_argument("--add", action="store_true", help="add finished runs to docs/results")
    parser.add_argument("--dry-run", action="store_true", help="print the plan and stop")
    options = parser.parse_args()
    if options.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {options.jobs}")
    if options.out is None and not options.dry_run:
        parser.error("--out FOLDER is needed to run the campaign (or give --dry-run)")
    out = (options.out or Path("<out>")).absolute()
    planned = runs(plan(options.seeds, options.study_seeds), options.groups, out, options.args)
    error = check_runs(planned)
    if error is not None:
        print(f"measure: error: {error}", file=sys.stderr)
        return 2
    if options.dry_run:
        for run in planned:
            served = ", ".join(f"{m.group}/{m.name}" for m in run.measurements)
            state = " (complete)" if run.done else ""
            print(f"{run.folder}{state}: {' '.join(run.overrides)}\n    for {served}")
        print(f"{len(planned)} runs for {sum(len(r.measurements) for r in planned)} rows")
        return 0
    runner = Runner(options.add)

    def stop(*_: object) -> None:
        runner.terminate()
        raise Stopped

    signal.signal(signal.SIGTERM, stop)
    failed, start = [], time.monotonic()
    # the main jobs first: the other runs of a seed load the networks they train
    phases = [[r for r in planned if r.folder.parent.name == "main_job"]]
    phases.append([r for r in planned if r not in phases[0]])
    count = 0
    pool = ThreadPoolExecutor(options.jobs)
    try:
        for phase in phases:
            futures = {pool.submit(runner.execute, run): run for run in phase}
            for future, run in futures.items():
                outcome = future.result()
                count += 1
                label = run.folder.relative_to(out)
                print(f"[{count}/{len(planned)}] {label}: {outcome}", flush=True)
                if outcome.startswith("FAILED"):
                    failed.append(label)
    except (KeyboardInterrupt, Stopped) as error:
        runner.stopping = True  # Ctrl-C reached the runs from the terminal already
        pool.shutdown(wait=True, cancel_futures=True)
        verb = "terminated" if isinstance(error, Stopped) else "interrupted"
        print(f"measure: {verb}. Rerun the same command to go on.", file=sys.stderr)
        return 143 if isinstance(error, Stopped) else 130
    pool.shutdown()
    if options.add:
        write_pages()
    minutes = (time.monotonic() - start) / 60
    print(f"{len(planned) - len(failed)} of {len(planned)} runs complete in {minutes:.1f} min")
    if failed:
        print(f"failed: {', '.join(map(str, failed))}; rerun the same command to retry them")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
