"""``task=evaluate estimator=<name> mapper=<name>``: the paper's overall and regional tables.

Writes ``results.json`` (sections ``overall`` and ``regional``; keys in the README's Design
section), the tables as ``overall.{md,csv,tex}`` / ``regional.{md,csv,tex}``, and plots:
score distributions per group and example OOD frames with their competency map beside the
true mask.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from omegaconf import DictConfig

from parce_bench.evaluation import (
    OVERALL_PAIRS,
    REGIONAL_PAIRS,
    EvaluationConfig,
    evaluate_overall,
    evaluate_regional,
    evaluation_splits,
    metrics_table,
)
from parce_bench.evaluation_plots import plot_distributions, plot_examples
from parce_bench.perception import Perception, prepare_perception
from parce_bench.results import update_results
from parce_bench.tasks import RunContext

#: OOD frames shown in the examples plot.
EXAMPLE_FRAMES = 4


def evaluate(cfg: DictConfig, ctx: RunContext, perception: Perception) -> dict[str, Any]:
    """Evaluate ``perception``'s estimator and mapper; write results, tables and plots."""
    test, ood = evaluation_splits(perception.splits, ctx.profile.eval_images)
    config = EvaluationConfig()
    overall, overall_groups = evaluate_overall(
        perception.estimator, perception.models.classifier, test, ood, config
    )
    regional, regional_groups, ood_maps = evaluate_regional(perception.mapper, test, ood, config)
    overall["estimator"], regional["mapper"] = cfg.estimator.name, cfg.mapper.name
    out = ctx.output_dir
    update_results(out, {"overall": overall, "regional": regional}, cfg)

    tables = {
        "overall": metrics_table(
            f"Overall competency: {cfg.estimator.name}",
            {cfg.estimator.name: overall},
            OVERALL_PAIRS,
        ),
        "regional": metrics_table(
            f"Regional competency: {cfg.mapper.name}",
            {cfg.mapper.name: regional},
            REGIONAL_PAIRS,
        ),
    }
    for stem, table in tables.items():
        table.write(out, stem)
        print(table.to_markdown())

    plot_distributions(
        overall_groups, f"Overall competency ({cfg.estimator.name})", out / "overall_scores.png"
    )
    # pixel groups are large; a fixed-seed sample draws the same histogram shape
    rng = np.random.default_rng(0)
    sampled = {
        k: v if v.size <= 200_000 else rng.choice(v, 200_000, replace=False)
        for k, v in regional_groups.items()
    }
    plot_distributions(
        sampled, f"Regional competency ({cfg.mapper.name})", out / "regional_scores.png"
    )
    shown = slice(0, EXAMPLE_FRAMES)
    plot_examples(
        ood.images[shown],
        ood_maps[shown],
        ood.masks[shown],
        out / "regional_examples.png",
        perception.mapper.probabilistic,
    )
    return {"overall": overall, "regional": regional}


def run(cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
    """Fit the chosen estimator and mapper (cached) and evaluate them; see the module."""
    return evaluate(cfg, ctx, prepare_perception(cfg, ctx))
