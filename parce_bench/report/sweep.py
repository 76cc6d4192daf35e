"""Comparison tables from a multirun folder: one row per estimator, per mapper, per planner.

Each sweep job leaves a ``results.json`` (keys in docs/results-format.md) in its folder.
:func:`collect_runs` finds them, and :func:`comparison_tables` lays them out like the paper's
tables: overall estimators (KS / AUROC / FPR@95TPR for the three pairs, plus time), regional
mappers (two pixel pairs), and navigation (success, timeout, collision, time, path length) per
estimator × mapper × planner. Jobs with the same row label (plugin names plus the parameters
that differ from the defaults) are averaged, whatever else differs between them (seed,
profile, trial seeds; navigation weighted by trials). A navigation row pooled over several
trainings (seeds, or profiles that train differently) also shows how many and the lowest and
highest success and collision rate among them: one trained model's tuned operating point need
not carry over to the next (README, *Across trainings*).
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from parce_bench.errors import UnknownNameError
from parce_bench.evaluation import OVERALL_PAIRS, PAIR_LABELS, REGIONAL_PAIRS
from parce_bench.navigation.summary import NAV_BEST
from parce_bench.registry import REGISTRIES
from parce_bench.report.tables import Table
from parce_bench.run_folder import RESULTS_FILE, read_results

NAV_KEYS = tuple(NAV_BEST)


log = logging.getLogger("parce_bench")

#: Profile fields that do not change the trained models (navigation and evaluation only).
NOT_TRAINING_FIELDS = ("name", "trials", "eval_images")


class NoResultsError(FileNotFoundError):
    """A folder holds no results.json to report on."""


def collect_runs(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """Every ``results.json`` under ``sweep_dir`` (recursively), with its folder."""
    sweep_dir = Path(sweep_dir)
    if sweep_dir.exists() and not sweep_dir.is_dir():
        raise NoResultsError(f"sweep_dir {sweep_dir} is a file; give the folder of the runs.")
    if not sweep_dir.is_dir():
        raise NoResultsError(f"sweep_dir {sweep_dir} does not exist.")
    runs, failed, unfinished = [], [], []
    for path in sorted(sweep_dir.rglob(RESULTS_FILE)):
        # a corrupt file is named, never skipped silently
        data = read_results(path.parent, hint="delete that job's folder or rerun the job.")
        if data.get("status") == "failed":  # a job that ended with an error holds no result
            failed.append(f"{path.parent} ({data.get('error', 'no message')})")
            continue
        if data.get("status") == "running":  # still running, or killed: no whole result
            unfinished.append(str(path.parent))
            continue
        data["_folder"] = str(path.parent)
        runs.append(data)
    if failed:
        log.warning("Left out %d failed job(s): %s", len(failed), "; ".join(failed))
    if unfinished:
        log.warning(
            "Left out %d unfinished job(s) (still running, or killed; rerun the sweep to "
            "finish them): %s",
            len(unfinished),
            "; ".join(unfinished),
        )
    if not runs and (failed or unfinished):
        raise NoResultsError(
            f"No finished job under {sweep_dir} to report: {len(unfinished)} still running "
            f"(or killed) and {len(failed)} failed. Wait for the sweep, or rerun it to finish "
            "the killed jobs."
        )
    if not runs:
        raise NoResultsError(
            f"No {RESULTS_FILE} under {sweep_dir}: nothing to report. Run a sweep first, e.g. "
            "`python -m parce_bench -m estimator=parce,softmax planner=baseline,trajectory_both`."
        )
    return runs


def plugin_label(kind: str, node: dict[str, Any] | None) -> str:
    """``name`` plus the parameters that differ from the plugin's defaults, e.g. ``knn(k=10)``."""
    if not node:
        return "(not recorded)"  # a hand-made or partial result; "none" is a plugin
    name = str(node.get("name", "?"))
    try:
        defaults = dataclasses.asdict(REGISTRIES[kind].get(name).Params())
    except UnknownNameError:
        defaults = {}
    changed = [f"{k}={v}" for k, v in sorted(node.items()) if k != "name" and defaults.get(k) != v]
    return f"{name}({', '.join(changed)})" if changed else name


def _mean(values: list[float]) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def image_size(config: dict[str, Any]) -> str | None:
    """A run's image size as "96×128" (from its profile), or None when it has none."""
    profile = config.get("profile") or {}
    height, width = profile.get("image_height"), profile.get("image_width")
    return f"{height}×{width}" if height and width else None


def _by_size(size: str) -> tuple[int, ...]:
    """Sort key of an :func:`image_size` label: smaller images first ("" when not shown)."""
    return tuple(int(v) for v in size.split("×")) if size else ()


def _sizes_differ(configs: list[dict[str, Any]]) -> bool:
    """Whether the runs of one table were made at more than one image size: then each size
    gets rows of its own (an "Images" column), since a size is another benchmark."""
    return len({image_size(config) for config in configs}) > 1


def _metric_table(
    runs: list[dict[str, Any]], section: str, kind: str, pairs: dict[str, Any], title: str
) -> Table | None:
    present = [run for run in runs if section in run]
    by_size = _sizes_differ([run.get("config", {}) for run in present])
    grouped: dict[tuple[str, str], list[tuple[dict[str, Any], str | None]]] = defaultdict(list)
    for run in present:
        config = run.get("config", {})
        key = (plugin_label(kind, config.get(kind)), image_size(config) if by_size else "")
        grouped[key].append((run[section], training_key(config)))
    if not grouped:
        return None
    columns = [kind.capitalize(), *(["Images"] if by_size else []), "Time (s)"]
    best = {"Time (s)": "min"}
    metrics = [("ks", "KS", "max"), ("auroc", "AUROC", "max"), ("fpr95", "FPR95", "min")]
    # regional sections: MVTec AD's region metric, and the AUROC of the unfamiliar pixels'
    # ground-level band alone (runs of older code lack it; the column shows where any has it)
    for key, name in (("aupro", "AUPRO"), ("ground_auroc", "ground AUROC")):
        found = (key in s.get(pair, {}) for g in grouped.values() for s, _ in g for pair in pairs)
        if any(found):
            metrics.append((key, name, "max"))
    for pair in pairs:
        for _, metric, direction in metrics:
            column = f"{PAIR_LABELS[pair]} {metric}"
            columns.append(column)
            best[column] = direction
    columns += ["Trainings", *(f"{PAIR_LABELS[pair]} AUROC range" for pair in pairs), "Learned"]
    rows = []
    for (label, size), entries in sorted(
        grouped.items(), key=lambda i: (i[0][0], _by_size(i[0][1]))
    ):
        sections = [s for s, _ in entries]
        by_training = _by_training(entries)
        row: list[Any] = [label, *([size] if by_size else [])]
        row.append(_mean([s.get("seconds_per_image") for s in sections]))
        for pair in pairs:
            for key, _, _ in metrics:
                row.append(_mean([_metric(group, pair, key) for group in by_training]))
        row.append(len(by_training))
        for pair in pairs:
            row.append(_value_range([_metric(group, pair, "auroc") for group in by_training]))
        row.append(_learned_ranges(sections))
        rows.append(row)
    return Table(title=title, columns=columns, rows=rows, best=best)


def _by_training(entries: list[tuple[dict[str, Any], str | None]]) -> list[list[dict[str, Any]]]:
    """The entries grouped by the trained models they came from, one group per training."""
    groups: dict[str | None, list[dict[str, Any]]] = defaultdict(list)
    for entry, training in entries:
        groups[training].append(entry)
    return list(groups.values())


def _metric(sections: list[dict[str, Any]], pair: str, key: str) -> float | None:
    """The mean of one metric over the runs of one training (reruns of it count once)."""
    return _mean([section.get(pair, {}).get(key) for section in sections])


def _value_range(values: list[float | None], digits: int = 3) -> str | None:
    """ "0.812–0.954" over several values; None for fewer than two."""
    known = [v for v in values if v is not None]
    if len(known) < 2:
        return None
    return f"{min(known):.{digits}f}–{max(known):.{digits}f}"


def _learned_ranges(sections: list[dict[str, Any]]) -> str | None:
    """The learned scalars a plugin recorded (``learned``), as ``z 0.45–5`` over the runs
    (one value when they agree), so a calibration that ends on a grid edge shows."""
    learned: dict[str, list[float]] = defaultdict(list)
    for section in sections:
        for key, value in (section.get("learned") or {}).items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                learned[key].append(float(value))
    parts = []
    for key, values in sorted(learned.items()):
        low, high = min(values), max(values)
        parts.append(f"{key} {low:.3g}" if low == high else f"{key} {low:.3g}–{high:.3g}")
    return "; ".join(parts) or None


def _trials(entry: dict[str, Any]) -> int:
    """An entry's trial count (one for a hand-written entry without it): its weight in a
    pooled row and its share of the row's Trials column alike."""
    return int(entry.get("trials", 1))


def _weighted(entries: list[dict[str, Any]], key: str) -> float | None:
    pairs = [(e.get(key), _trials(e)) for e in entries if e.get(key) is not None]
    if not pairs:
        return None
    weights = np.array([w for _, w in pairs], dtype=float)
    return float(np.average([v for v, _ in pairs], weights=weights))


#: Estimator or mapper label of a planner that did not read it (both for the baseline).
NO_COMPETENCY = "—"


def did_not_read(result: dict[str, Any], kind: str) -> bool:
    """Whether a navigation result's planner read no ``kind`` (estimator / mapper): the runner
    records it as null then (older results without the key count as reading it)."""
    return kind in result and result[kind] is None


def consulted_no_competency(result: dict[str, Any]) -> bool:
    """Whether a navigation result's planner read neither estimator nor mapper."""
    return did_not_read(result, "estimator") and did_not_read(result, "mapper")


def _navigation_key(
    config: dict[str, Any], planner: str, result: dict[str, Any]
) -> tuple[str, str, str]:
    """(estimator, mapper, planner) labels of a navigation result.

    Oracle runs take competency from the simulator's mask, whatever estimator and mapper the
    config names, and what a planner does not read (the map for ``turning_overall``, both for
    the baseline) is ``—``; the planner label shows its parameters that differ from the
    defaults.
    """
    node = config.get("planner") or {}
    planner_label = plugin_label("planner", node) if node.get("name") == planner else planner
    if (config.get("navigation") or {}).get("oracle"):
        return "oracle", "oracle", planner_label
    estimator, mapper = (
        NO_COMPETENCY if did_not_read(result, kind) else plugin_label(kind, config.get(kind))
        for kind in ("estimator", "mapper")
    )
    return estimator, mapper, planner_label


def training_key(config: dict[str, Any]) -> str | None:
    """Which trained models a run's competency came from: its seed, its data and the profile's
    training fields, as a string; None for oracle runs, which use no trained model."""
    if (config.get("navigation") or {}).get("oracle"):
        return None
    profile = {
        k: v for k, v in (config.get("profile") or {}).items() if k not in NOT_TRAINING_FIELDS
    }
    data = {k: config.get(k) for k in ("seed", "data_dir", "data_labels")}
    return json.dumps({**data, "profile": profile}, sort_keys=True, default=str)


def _across_trainings(
    entries: list[tuple[dict[str, Any], str | None]],
) -> list[int | str | None]:
    """[trainings, success range, collision range] of one row; the ranges in % ("62–88") only
    when the row pools more than one training."""
    by_training: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for entry, training in entries:
        if training is not None:
            by_training[training].append(entry)
    if len(by_training) < 2:
        return [len(by_training) or None, None, None]
    ranges: list[int | str | None] = [len(by_training)]
    for key in ("success_rate", "collision_rate"):
        rates = [_weighted(group, key) for group in by_training.values()]
        known = [r for r in rates if r is not None]
        ranges.append(f"{100 * min(known):.0f}–{100 * max(known):.0f}" if known else None)
    return ranges


def _navigation_table(runs: list[dict[str, Any]], scenario: str | None) -> Table | None:
    present = [run for run in runs if run.get("navigation")]
    by_size = _sizes_differ([run.get("config", {}) for run in present])
    grouped: dict[tuple[str, ...], list[tuple[dict[str, Any], str | None]]] = defaultdict(list)
    for run in present:
        for planner, result in run.get("navigation", {}).items():
            if not isinstance(result, dict):
                continue
            # an entry's own setup wins: a folder may hold planners run one after another
            # (older results have none and take the folder's config)
            config = {**run.get("config", {}), **(result.get("config") or {})}
            entry = result if scenario is None else result.get("per_scenario", {}).get(scenario)
            if entry:
                trained = None if consulted_no_competency(result) else training_key(config)
                size = image_size(config) if by_size else ""
                grouped[(*_navigation_key(config, planner, result), size)].append((entry, trained))
    if not grouped:
        return None
    columns = [
        "Estimator",
        "Mapper",
        "Planner",
        *(["Images"] if by_size else []),
        "Success",
        "Timeout",
        "Collision",
        "Time (s)",
        "Path (m)",
        "Trials",
        "Trainings",
        "Success range",
        "Collision range",
    ]
    first = 4 if by_size else 3
    best = dict(zip(columns[first : first + 5], NAV_BEST.values(), strict=True))
    rows = []
    order = sorted(grouped.items(), key=lambda item: (item[0][:3], _by_size(item[0][3])))
    for (estimator, mapper, planner, size), pairs in order:
        entries = [entry for entry, _ in pairs]
        rows.append(
            [
                estimator,
                mapper,
                planner,
                *([size] if by_size else []),
                *[_percent(_weighted(entries, key), key) for key in NAV_KEYS],
                sum(_trials(e) for e in entries),
                *_across_trainings(pairs),
            ]
        )
    title = "Navigation, all scenarios" if scenario is None else f"Navigation, {scenario}"
    return Table(title=title, columns=columns, rows=rows, best=best, digits=1)


def _percent(value: float | None, key: str) -> float | None:
    """Rates in %, as in the per-run navigation table; times and lengths as they are."""
    return 100 * value if value is not None and key.endswith("_rate") else value


#: results.json section (= table stem), plugin kind, pairs and title of each metric table; the
#: novel set's sections hold the same metrics with the held-out objects as the OOD group.
METRIC_TABLES = (
    ("overall", "estimator", OVERALL_PAIRS, "Overall competency estimators"),
    ("regional", "mapper", REGIONAL_PAIRS, "Regional competency mappers"),
    (
        "overall_novel",
        "estimator",
        OVERALL_PAIRS,
        "Overall competency estimators, held-out novel objects as OOD",
    ),
    ("regional_novel", "mapper", REGIONAL_PAIRS, "Regional competency mappers, novel objects"),
)


def comparison_tables(runs: list[dict[str, Any]]) -> dict[str, Table]:
    """Table stem → table, for every section present in the runs."""
    tables: dict[str, Table] = {}
    for stem, kind, pairs, title in METRIC_TABLES:
        table = _metric_table(runs, stem, kind, pairs, title)
        if table:
            tables[stem] = table
    navigation = _navigation_table(runs, None)
    if navigation:
        tables["navigation"] = navigation
        scenarios = sorted(
            {
                s
                for run in runs
                for r in run.get("navigation", {}).values()
                if isinstance(r, dict)
                for s in r.get("per_scenario", {})
            }
        )
        for scenario in scenarios:
            table = _navigation_table(runs, scenario)
            if table:
                tables[f"navigation_{scenario}"] = table
    return tables
