"""Generate the docs' results tables from the committed summaries of the reference runs.

    python docs/scripts/results_tables.py          # write docs/results/<group>.md and README blocks
    python docs/scripts/results_tables.py --check  # exit 1 if any of them is out of date
    python docs/scripts/results_tables.py --add main_job s0 <run folder> [--sections ...]

Each folder ``docs/results/runs/<group>/`` holds the ``results.json`` of the runs behind one
set of tables (one per training seed, plus the oracle's) and ``about.md``, which says what
the runs are (commit, commands, machine) and heads the generated page. The tables are laid out by
``task=report``'s code (``parce_bench.report.sweep.comparison_tables``), so a row pooled over
trainings shows their mean, how many and their range. ``docs/results/<group>.md`` gets every
table; the README's block between ``<!-- results:<group>:start -->`` and
``<!-- results:<group>:end -->`` gets the headline tables (:data:`HEADLINE`), and the block
``<!-- results:paper:start -->`` … ``end`` the paper's numbers (``docs/results/paper.json``)
beside the cells of these tables that measure the same thing.
Each page ends with a *per training* table: one row per run, with its seed, its classifier's
test accuracy and what it learned, so that a calibration ending on a grid edge in any one
training shows. ``tests/test_docs_results.py`` checks that both are what this script
writes. ``--add`` copies a finished run's ``results.json`` into a group (only ``--sections``
of it, with its ``status`` and ``config``, when given), then regenerates.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from parce_bench.report.sweep import NoResultsError, collect_runs, comparison_tables
from parce_bench.report.tables import Table
from parce_bench.tasks.pipeline import STAGES

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
#: The paper's numbers and which table cell of ours each compares with.
PAPER = Path("docs") / "results" / "paper.json"
#: The tables a README block shows; docs/results/<group>.md has all of them.
HEADLINE = ("overall", "regional", "overall_novel", "regional_novel", "navigation")


def _block(group: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- results:{group}:start -->\n)(.*?)(<!-- results:{group}:end -->)", re.DOTALL
    )


def _learned_text(section: dict) -> str:
    values = (section or {}).get("learned") or {}
    numbers = {
        k: v for k, v in values.items() if isinstance(v, int | float) and not isinstance(v, bool)
    }
    return "; ".join(f"{key} {value:.3g}" for key, value in sorted(numbers.items())) or "--"


def _pair_auroc(section: dict | None, pair: str) -> str:
    value = ((section or {}).get(pair) or {}).get("auroc")
    return "--" if value is None else f"{value:.3f}"


def _stages_text(stages: dict | None) -> str:
    if not stages:
        return "--"
    parts = " / ".join(f"{stages[k]:.0f}" if k in stages else "--" for k in STAGES)
    return f"{parts} (sum {sum(stages.values()):.0f})"


def per_training_table(runs: list[dict]) -> str:
    """One row per run: seed, test accuracy, learned values, main AUROCs, navigation."""
    rows = []
    for run in sorted(runs, key=lambda r: Path(r["_folder"]).name):
        config = run.get("config") or {}
        training = run.get("training") or {}
        accuracy = training.get("test_accuracy")
        planners = [v for v in (run.get("navigation") or {}).values() if isinstance(v, dict)]
        outcome = "--"  # none, or several planners in one run: the navigation tables have them
        if len(planners) == 1:
            entry = planners[0]
            outcome = f"{100 * entry['success_rate']:.0f} / {100 * entry['collision_rate']:.0f}"
        rows.append(
            [
                Path(run["_folder"]).name,
                str(config.get("seed", "--")),
                "--" if accuracy is None else f"{accuracy:.3f}",
                _pair_auroc(run.get("overall"), "correct_vs_ood"),
                _learned_text(run.get("overall")),
                _pair_auroc(run.get("regional"), "id_vs_unfamiliar"),
                _learned_text(run.get("regional")),
                outcome,
                _stages_text(run.get("stage_seconds")),
            ]
        )
    head = [
        "Run",
        "Seed",
        "Test accuracy",
        "C–O AUROC",
        "Overall learned",
        "ID–U AUROC",
        "Regional learned",
        "Success / collision (%)",
        "Stage wall seconds (data / train / evaluate / navigate)",
    ]
    lines = ["**Per training**", "", "| " + " | ".join(head) + " |"]
    lines.append("|" + "---|" * len(head))
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _cell(tables: dict[str, dict[str, Table]], item: dict) -> tuple[Table, list, list[str]]:
    """The table, row and columns a paper.json row names; a one-line error if it has none."""
    where = f"{item['group']}/{item['table']} row {item['row']}"
    table = tables.get(item["group"], {}).get(item["table"])
    if table is None:
        raise SystemExit(f"{PAPER}: {item['quantity']!r} names {where}, which no run holds.")
    columns = item["column"] if isinstance(item["column"], list) else [item["column"]]
    missing = [c for c in columns if c not in table.columns]
    rows = [
        row
        for row in table.rows
        if all(row[table.columns.index(k)] == v for k, v in item["row"].items())
    ]
    if missing or len(rows) != 1:
        problem = f"no column {missing}" if missing else f"{len(rows)} rows"
        raise SystemExit(f"{PAPER}: {item['quantity']!r} names {where}: {problem}, not one.")
    return table, rows[0], columns


def paper_table(tables: dict[str, dict[str, Table]], root: Path = ROOT) -> str:
    """The paper's numbers beside ours: each row of paper.json with the cell it names, the
    range over trainings where the table has one (``<column> range``) and the page."""
    spec = json.loads((root / PAPER).read_text())
    lines = [
        "| Quantity | Paper | This benchmark | Range over trainings | Trainings | Results |",
        "|---|---|---|---|---|---|",
    ]
    for item in spec["rows"]:
        table, row, columns = _cell(tables, item)
        value = dict(zip(table.columns, row, strict=True))
        paper = item["paper"] if isinstance(item["paper"], list) else [item["paper"]]
        ours = ("--" if value[c] is None else f"{value[c]:.{table.digits}f}" for c in columns)
        spread = (value.get(f"{c} range") or "--" for c in columns)
        cells = [
            item["quantity"],
            " / ".join(f"{v:g}" for v in paper),
            " / ".join(ours),
            " / ".join(spread),
            str(value.get("Trainings") or "--"),
            f"[{item['group']}](docs/results/{item['group']}.md)",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def generated(root: Path = ROOT) -> dict[Path, str]:
    """Path → the text it should hold: each group's page and the README with its blocks."""
    runs_root = root / "docs" / "results" / "runs"
    readme = (root / "README.md").read_text()
    out: dict[Path, str] = {}
    tables_by_group: dict[str, dict[str, Table]] = {}
    groups = sorted(p for p in runs_root.iterdir() if p.is_dir()) if runs_root.is_dir() else []
    for folder in groups:
        group = folder.name
        runs = collect_runs(folder)
        tables = tables_by_group[group] = comparison_tables(runs)
        source = f"docs/results/runs/{group}"
        note = f"<!-- generated by docs/scripts/results_tables.py from {source}; do not edit -->\n"
        about = folder / "about.md"  # the runs' provenance: commit, commands, machine
        page = [f"# Results: {group}\n", note, *([about.read_text()] if about.is_file() else [])]
        page += [table.to_markdown() for table in tables.values()]
        page.append(per_training_table(runs))
        out[root / "docs" / "results" / f"{group}.md"] = "\n".join(page)
        headline = "\n".join(tables[stem].to_markdown() for stem in HEADLINE if stem in tables)
        block = _block(group).search(readme)
        if block:
            readme = readme[: block.start(2)] + headline + "\n" + readme[block.end(2) :]
    block = _block("paper").search(readme)
    if block and (root / PAPER).is_file():
        readme = (
            readme[: block.start(2)] + paper_table(tables_by_group, root) + readme[block.end(2) :]
        )
    out[root / "README.md"] = readme
    return out


def add_run(
    group: str, name: str, run: Path, sections: list[str] | None, root: Path = ROOT
) -> Path:
    """Copy ``run``'s results.json to ``docs/results/runs/<group>/<name>/`` (only
    ``sections``, with ``status`` and ``config``, when given); returns the written file."""
    results = json.loads((run / "results.json").read_text())
    if results.get("status") != "complete":
        raise SystemExit(f"{run} has status {results.get('status')!r}: add finished runs only.")
    if sections:
        missing = [s for s in sections if s not in results]
        if missing:
            raise SystemExit(f"{run}/results.json has no {missing}; it has {sorted(results)}.")
        results = {k: results[k] for k in ("status", "config", *sections)}
    target = root / "docs" / "results" / "runs" / group / name / "results.json"
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    return target


def write_pages(check: bool = False) -> list[Path]:
    """Write every generated page and the README blocks that are out of date (only list
    them when ``check``); returns them."""
    try:
        pages = generated()
    except NoResultsError as error:  # e.g. a group folder with no run added yet
        raise SystemExit(str(error)) from None
    stale = []
    for path, text in pages.items():
        if path.is_file() and path.read_text() == text:
            continue
        stale.append(path.relative_to(ROOT))
        if not check:
            path.write_text(text)
    verb = "out of date" if check else "written"
    for path in stale:
        print(f"{path}: {verb}")
    return stale


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="only report stale files")
    parser.add_argument("--add", nargs=3, metavar=("GROUP", "NAME", "RUN"), help="add a run")
    parser.add_argument("--sections", nargs="*", help="with --add: the sections to keep")
    options = parser.parse_args()
    if options.add:
        group, name, run = options.add
        print(f"{add_run(group, name, Path(run), options.sections).relative_to(ROOT)}: added")
    stale = write_pages(check=options.check)
    return 1 if options.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
