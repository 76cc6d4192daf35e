"""Detection metrics between two groups of competency scores.

Convention: the *positive* class is the less competent group (misclassified, OOD, unfamiliar
pixels) and its outlier score is −competency. So a perfect estimator gives every member of
the more competent group a higher competency than every member of the less competent one:
AUROC 1, FPR@95TPR 0, KS distance 1.

* AUROC: :func:`sklearn.metrics.roc_auc_score`.
* FPR@95TPR: from :func:`sklearn.metrics.roc_curve` with every threshold kept
  (``drop_intermediate=False``: the default thins collinear points, which on tied scores can
  drop the first point where TPR ≥ 0.95), the lowest FPR at which TPR ≥ 0.95.
* KS distance: the two-sided two-sample Kolmogorov–Smirnov statistic
  (:func:`scipy.stats.ks_2samp`).

Each pair of groups is computed from its own two samples (the reference code reused one
accumulating metric object across pairs and so mixed them).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import ks_2samp
from sklearn.metrics import roc_auc_score, roc_curve


def _groups(competent: np.ndarray, less_competent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(competent, dtype=np.float64).ravel()
    b = np.asarray(less_competent, dtype=np.float64).ravel()
    for name, group in (("competent", a), ("less competent", b)):
        if group.size == 0:
            raise ValueError(f"The {name} group is empty; a metric needs scores in both groups.")
        if not np.all(np.isfinite(group)):
            raise ValueError(f"The {name} group contains NaN or inf scores.")
    return a, b


def _labels_and_outlier_scores(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    labels = np.concatenate([np.zeros(a.size), np.ones(b.size)])
    return labels, -np.concatenate([a, b])


def ks_distance(competent: np.ndarray, less_competent: np.ndarray) -> float:
    """Two-sided two-sample KS statistic between the groups' score distributions."""
    a, b = _groups(competent, less_competent)
    return float(ks_2samp(a, b, alternative="two-sided").statistic)


def auroc(competent: np.ndarray, less_competent: np.ndarray) -> float:
    """AUROC of detecting the less competent group by low competency (0.5 = chance)."""
    a, b = _groups(competent, less_competent)
    return float(roc_auc_score(*_labels_and_outlier_scores(a, b)))


def fpr_at_tpr(competent: np.ndarray, less_competent: np.ndarray, tpr: float = 0.95) -> float:
    """Lowest false-positive rate at which ``tpr`` of the less competent group is caught."""
    if not 0.0 < tpr <= 1.0:
        raise ValueError(f"tpr must be in (0, 1], got {tpr}.")
    a, b = _groups(competent, less_competent)
    fprs, tprs, _ = roc_curve(*_labels_and_outlier_scores(a, b), drop_intermediate=False)
    return float(fprs[tprs >= tpr].min())


def compare_groups(
    competent: np.ndarray, less_competent: np.ndarray, tpr: float = 0.95
) -> dict[str, float | list[int]]:
    """KS distance, AUROC and FPR@TPR of one pair, plus the group sizes ``n``."""
    a, b = _groups(competent, less_competent)
    return {
        "ks": ks_distance(a, b),
        "auroc": auroc(a, b),
        "fpr95": fpr_at_tpr(a, b, tpr),
        "n": [int(a.size), int(b.size)],
    }


def aupro(
    scores_outlier: np.ndarray,
    masks: np.ndarray,
    max_fpr: float = 0.3,
    normal: np.ndarray | None = None,
) -> float:
    """Normalised area under the per-region-overlap curve up to ``max_fpr`` (AUPRO, Bergmann
    et al., "The MVTec Anomaly Detection Dataset", IJCV 2021).

    Each connected region of ``masks`` (8-connected, per image) is one ground-truth region.
    At a threshold t, a pixel is flagged when its outlier score is ≥ t; the per-region overlap
    (PRO) is the mean over regions of the share of the region's pixels flagged (every region
    weighs the same, whatever its size), and the false-positive rate is the share of normal
    pixels flagged. The PRO–FPR curve over all thresholds, from (0, 0), is integrated by the
    trapezoid rule up to ``max_fpr`` (interpolated there) and divided by ``max_fpr``: 1 is
    perfect, a random score gives about ``max_fpr / 2``.

    Args:
        scores_outlier: outlier scores ``(B, H, W)`` (higher = more anomalous: −competency).
        masks: the unfamiliar pixels, bool ``(B, H, W)``.
        max_fpr: the FPR the integral stops at, in (0, 1] (0.3 as in MVTec AD).
        normal: the pixels whose false positives count, bool ``(B, H, W)``; default: every
            pixel outside ``masks`` (pass e.g. ID frames' pixels only to leave out the
            familiar pixels of OOD frames).

    Raises:
        ValueError: shapes that differ, no region, no normal pixel, or non-finite scores.
    """
    from scipy.ndimage import label

    scores = np.asarray(scores_outlier, dtype=np.float64)
    masks = np.asarray(masks, dtype=bool)
    normal = ~masks if normal is None else np.asarray(normal, dtype=bool)
    if not 0.0 < max_fpr <= 1.0:
        raise ValueError(f"max_fpr must be in (0, 1], got {max_fpr}.")
    if scores.ndim != 3 or scores.shape != masks.shape or normal.shape != masks.shape:
        raise ValueError(
            f"aupro needs scores, masks (and normal) of one shape (B, H, W); got "
            f"{scores.shape}, {masks.shape} and {normal.shape}."
        )
    if (normal & masks).any():
        raise ValueError("aupro: a pixel cannot be both normal and in an unfamiliar region.")
    if not np.all(np.isfinite(scores)):
        raise ValueError("aupro: the scores contain NaN or inf.")
    # region index of each unfamiliar pixel, numbered across images (0 = none)
    regions = np.zeros(masks.shape, dtype=np.int64)
    count = 0
    for i in range(len(masks)):
        labelled, found = label(masks[i], structure=np.ones((3, 3)))
        regions[i] = np.where(labelled > 0, labelled + count, 0)
        count += found
    if count == 0:
        raise ValueError("aupro needs at least one unfamiliar region.")
    if not normal.any():
        raise ValueError("aupro needs at least one normal pixel.")
    sizes = np.bincount(regions.ravel(), minlength=count + 1)
    # each pixel's step of the curve when it is flagged: 1/(regions × its region's size)
    # for an unfamiliar one, 1/(normal pixels) for a normal one, 0 for one that counts as
    # neither
    region_of = regions.ravel()
    pro_step = np.where(region_of > 0, 1.0 / (count * sizes[region_of].clip(min=1)), 0.0)
    fpr_step = normal.ravel() / normal.sum()
    order = np.argsort(-scores.ravel(), kind="stable")
    ordered = scores.ravel()[order]
    pro, fpr = np.cumsum(pro_step[order]), np.cumsum(fpr_step[order])
    # pixels with equal scores are flagged together: one point per distinct threshold
    last = np.r_[ordered[1:] != ordered[:-1], True]
    pro, fpr = np.r_[0.0, pro[last]], np.r_[0.0, fpr[last]]
    fpr = np.minimum(fpr, 1.0)  # cumulative rounding can step past 1
    # the curve up to max_fpr, closed by its linear interpolation at max_fpr (fpr never
    # falls, so the points within are a prefix; the first beyond ends the last segment)
    within = int(np.searchsorted(fpr, max_fpr, side="right"))
    x, y = fpr[:within], pro[:within]
    if within < len(fpr):
        share = (max_fpr - x[-1]) / (fpr[within] - x[-1])
        x, y = np.r_[x, max_fpr], np.r_[y, y[-1] + share * (pro[within] - y[-1])]
    return float(np.trapezoid(y, x) / max_fpr)


def confusion_matrix(labels: np.ndarray, predicted: np.ndarray, classes: int) -> np.ndarray:
    """``(classes, classes)`` counts: row = true class, column = predicted class."""
    labels, predicted = np.asarray(labels), np.asarray(predicted)
    if labels.shape != predicted.shape:
        raise ValueError(f"labels {labels.shape} and predictions {predicted.shape} differ.")
    outside = (labels < 0) | (labels >= classes) | (predicted < 0) | (predicted >= classes)
    if outside.any():
        raise ValueError(f"class indices must lie in [0, {classes}); some do not.")
    flat = np.bincount(labels * classes + predicted, minlength=classes * classes)
    return flat.reshape(classes, classes)
