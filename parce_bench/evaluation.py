"""The paper's evaluation of an overall estimator and a regional mapper (its appendix tables).

Overall: test images are split into correctly classified (C) and misclassified (M) ones; OOD
images (O) form the third group; each pair C–M, C–O, M–O gets KS distance, AUROC and
FPR@95TPR from :func:`parce_bench.metrics.compare_groups` (positive = the less competent
group), each from its own two samples. Regional: all pixels of ID test images vs unfamiliar
pixels of OOD images, and familiar vs unfamiliar pixels of OOD images, with the simulator's
exact masks (never the estimator's own segments); both regional pairs also get the AUROC of
the unfamiliar pixels' ground-level band alone (:func:`ground_band`), the part a planner
projects onto the ground to place an obstacle. Time: seconds per image at batch size 1,
median, with the torch thread count beside it.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from parce_bench.errors import ConfigError
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import OverallEstimator, RegionalMapper
from parce_bench.metrics import aupro, auroc, compare_groups
from parce_bench.report.tables import Table
from parce_bench.training import predict_logits

OVERALL_PAIRS = {
    "correct_vs_misclassified": ("correct", "misclassified"),
    "correct_vs_ood": ("correct", "ood"),
    "misclassified_vs_ood": ("misclassified", "ood"),
}
REGIONAL_PAIRS = {
    "id_vs_unfamiliar": ("id", "unfamiliar"),
    "familiar_vs_unfamiliar": ("familiar", "unfamiliar"),
}
PAIR_LABELS = {
    "correct_vs_misclassified": "C–M",
    "correct_vs_ood": "C–O",
    "misclassified_vs_ood": "M–O",
    "id_vs_unfamiliar": "ID–U",
    "familiar_vs_unfamiliar": "F–U",
}


#: Share of an object's height in the image, counted up from its lowest pixel in each column,
#: that :func:`ground_band` takes as the object's ground-level part.
GROUND_BAND_SHARE = 0.25


def ground_band(masks: np.ndarray, share: float = GROUND_BAND_SHARE) -> np.ndarray:
    """The ground-level part of each image's unfamiliar pixels, ``(N, H, W)`` bool.

    In every column, the unfamiliar pixels within ``share`` of the object's height (the
    rows its pixels span in that image; at least one row) above the column's lowest
    unfamiliar pixel: where the object stands on the ground, whose image rows a planner
    projects onto the ground plane to place it. An image with several objects counts
    their joint height.
    """
    masks = np.asarray(masks, dtype=bool)
    h = masks.shape[1]
    rows_hit = masks.any(axis=2)  # (N, H)
    top = rows_hit.argmax(axis=1)
    bottom = h - 1 - rows_hit[:, ::-1].argmax(axis=1)
    reach = np.maximum(1, np.ceil(share * (bottom - top + 1)))  # rows per image
    lowest = h - 1 - masks[:, ::-1, :].argmax(axis=1)  # (N, W); masked off below if empty
    rows = np.arange(h)[None, :, None]
    return masks & (rows > lowest[:, None, :] - reach[:, None, None])


@dataclass
class EvaluationConfig:
    """Attributes:
    batch_size: images per call when computing scores and maps.
    timing_images: images timed one by one for the seconds-per-image median.
    """

    batch_size: int = 64
    timing_images: int = 50


def compare_or_empty(competent: np.ndarray, less_competent: np.ndarray) -> dict[str, Any]:
    """:func:`compare_groups`, or None metrics when a group is empty (e.g. no misclassified)."""
    if competent.size == 0 or less_competent.size == 0:
        return {
            "ks": None,
            "auroc": None,
            "fpr95": None,
            "n": [int(competent.size), int(less_competent.size)],
        }
    return compare_groups(competent, less_competent)


#: Fewer scores than this in a pair's group make its KS, AUROC and FPR@95 unreliable.
MIN_RELIABLE_GROUP = 10


def warn_small_groups(section: dict[str, Any], pairs: dict[str, tuple[str, str]]) -> None:
    """Warn (one line per pair) where a pair's group holds fewer than
    :data:`MIN_RELIABLE_GROUP` scores, e.g. ``profile.eval_images=1``: its metrics are
    computed, but say little."""
    for pair, (a, b) in pairs.items():
        sizes = section[pair]["n"]
        small = [
            f"{g} {n}" for g, n in zip((a, b), sizes, strict=True) if 0 < n < MIN_RELIABLE_GROUP
        ]
        if small:
            warnings.warn(
                f"{pair}: only {', '.join(small)} score(s), fewer than {MIN_RELIABLE_GROUP}; "
                "its KS, AUROC and FPR@95 are unreliable (raise profile.eval_images).",
                stacklevel=2,
            )


def batched(fn: Callable[[np.ndarray], np.ndarray], images: np.ndarray, size: int) -> np.ndarray:
    """``fn`` over ``images`` in chunks of ``size``, concatenated."""
    return np.concatenate([fn(images[i : i + size]) for i in range(0, len(images), size)])


def seconds_per_image(fn: Callable[[np.ndarray], np.ndarray], images: np.ndarray) -> float:
    """Median wall time of ``fn`` on one image at a time (batch size 1)."""
    fn(images[:1])  # warm-up: first-call allocations are not the steady state
    times = []
    for image in images:
        start = time.perf_counter()
        fn(image[None])
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def evaluation_splits(splits: dict[str, ImageSet], limit: int | None) -> tuple[ImageSet, ImageSet]:
    """The test and OOD splits evaluation reads: the first ``limit`` images of each (None = all;
    the profile's ``eval_images``)."""
    test, ood = splits["test"], splits["ood"]
    if len(ood) == 0:
        raise ConfigError(
            "The dataset has no OOD images to evaluate on (a data_dir needs an OOD/ folder)."
        )
    if limit is None:
        return test, ood
    return test.subset(slice(0, limit)), ood.subset(slice(0, limit))


def evaluate_overall(
    estimator: OverallEstimator,
    classifier: torch.nn.Module,
    test: ImageSet,
    ood: ImageSet,
    config: EvaluationConfig | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The overall section of results.json and the scores of each group."""
    config = config or EvaluationConfig()
    predicted = predict_logits(classifier, test.images).argmax(dim=1).numpy()
    correct = predicted == test.labels
    id_scores = batched(estimator.score, test.images, config.batch_size)
    groups = {
        "correct": id_scores[correct],
        "misclassified": id_scores[~correct],
        "ood": batched(estimator.score, ood.images, config.batch_size),
    }
    section = _section(estimator, estimator.score, groups, OVERALL_PAIRS, test, ood, config)
    section["accuracy"] = float(correct.mean())
    section["misclassified"] = int((~correct).sum())
    return section, groups


def evaluate_regional(
    mapper: RegionalMapper,
    test: ImageSet,
    ood: ImageSet,
    config: EvaluationConfig | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray], np.ndarray]:
    """The regional section of results.json, the pixel scores of each group and OOD maps."""
    config = config or EvaluationConfig()
    if ood.masks is None:
        raise ValueError("Regional evaluation needs the OOD split's unfamiliar-pixel masks.")
    id_maps = batched(mapper.map, test.images, config.batch_size)
    ood_maps = batched(mapper.map, ood.images, config.batch_size)
    groups = {
        "id": id_maps.ravel(),
        "familiar": ood_maps[~ood.masks],
        "unfamiliar": ood_maps[ood.masks],
    }
    section = _section(mapper, mapper.map, groups, REGIONAL_PAIRS, test, ood, config)
    # AUPRO (MVTec AD) of each pair: the unfamiliar regions against the pair's normal pixels
    if ood.masks.any():
        no_mask = np.zeros(id_maps.shape, dtype=bool)
        section["id_vs_unfamiliar"]["aupro"] = aupro(
            -np.concatenate([id_maps, ood_maps]),
            np.concatenate([no_mask, ood.masks]),
            normal=np.concatenate([~no_mask, np.zeros_like(ood.masks)]),
        )
        section["familiar_vs_unfamiliar"]["aupro"] = aupro(-ood_maps, ood.masks)
        ground = ood_maps[ground_band(ood.masks)]
        for pair, (normal, _) in REGIONAL_PAIRS.items():
            if groups[normal].size:
                section[pair]["ground_auroc"] = auroc(groups[normal], ground)
    return section, groups, ood_maps


def _section(
    plugin: OverallEstimator | RegionalMapper,
    score: Callable[[np.ndarray], np.ndarray],
    groups: dict[str, np.ndarray],
    pairs: dict[str, tuple[str, str]],
    test: ImageSet,
    ood: ImageSet,
    config: EvaluationConfig,
) -> dict[str, Any]:
    """Metrics of each pair of groups, batch-1 latency of ``score``, threads, learned values."""
    section: dict[str, Any] = {
        pair: compare_or_empty(groups[a], groups[b]) for pair, (a, b) in pairs.items()
    }
    warn_small_groups(section, pairs)
    timed = np.concatenate([test.images, ood.images])[: config.timing_images]
    section["seconds_per_image"] = seconds_per_image(score, timed)
    section["threads"] = torch.get_num_threads()
    section["learned"] = plugin.learned_scalars()
    return section


def metrics_table(title: str, rows: dict[str, dict[str, Any]], pairs: dict[str, Any]) -> Table:
    """One row per method: KS, AUROC, FPR@95TPR for each pair, then time and threads."""
    columns = ["Method"]
    best = {}
    for pair in pairs:
        label = PAIR_LABELS[pair]
        columns += [f"{label} KS", f"{label} AUROC", f"{label} FPR95"]
        best.update({f"{label} KS": "max", f"{label} AUROC": "max", f"{label} FPR95": "min"})
    columns += ["s/image", "threads"]
    table = Table(title, columns, best=best)
    for name, section in rows.items():
        row: list[Any] = [name]
        for pair in pairs:
            row += [section[pair]["ks"], section[pair]["auroc"], section[pair]["fpr95"]]
        row += [section["seconds_per_image"], section["threads"]]
        table.rows.append(row)
    return table
