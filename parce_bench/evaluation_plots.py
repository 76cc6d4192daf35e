"""Plots of an evaluation: score distributions per group, example frames with their maps, the
classifier's confusion matrix."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on servers and CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_distributions(groups: dict[str, np.ndarray], title: str, path: str | Path) -> Path:
    """One histogram panel per group (shared bins), like the paper's distribution figures."""
    path = Path(path)
    present = {k: v for k, v in groups.items() if v.size}
    values = np.concatenate(list(present.values()))
    bins = np.linspace(values.min(), values.max() + 1e-12, 41)
    fig, axes = plt.subplots(1, len(present), figsize=(4 * len(present), 3), squeeze=False)
    for ax, (name, scores) in zip(axes[0], present.items(), strict=True):
        ax.hist(scores, bins=bins, color="tab:blue")
        ax.set_title(f"{name} (n={scores.size})")
        ax.set_xlabel("competency")
    axes[0][0].set_ylabel("count")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_examples(
    images: np.ndarray,
    maps: np.ndarray,
    masks: np.ndarray,
    path: str | Path,
    probabilistic: bool,
) -> Path:
    """Rows of frame | competency map | true unfamiliar mask."""
    path = Path(path)
    fig, axes = plt.subplots(len(images), 3, figsize=(9, 2.4 * len(images)), squeeze=False)
    limits = {"vmin": 0.0, "vmax": 1.0} if probabilistic else {}
    for row, (image, cmap, mask) in enumerate(zip(images, maps, masks, strict=True)):
        axes[row][0].imshow(image)
        shown = axes[row][1].imshow(cmap, cmap="RdYlGn", **limits)
        fig.colorbar(shown, ax=axes[row][1], fraction=0.046)
        axes[row][2].imshow(mask, cmap="gray", vmin=0, vmax=1)
        for col, title in enumerate(("frame", "competency map", "unfamiliar (true)")):
            axes[row][col].set_title(title)
            axes[row][col].axis("off")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_confusion(matrix: np.ndarray, names: list[str], path: str | Path) -> Path:
    """The confusion matrix as a heat map, each row normalised to its class's test images."""
    path = Path(path)
    rows = matrix / np.maximum(matrix.sum(axis=1, keepdims=True), 1)
    size = 1.0 + 0.6 * len(names)
    fig, ax = plt.subplots(figsize=(size + 1.5, size))
    image = ax.imshow(rows, cmap="Blues", vmin=0, vmax=1)
    for (i, j), count in np.ndenumerate(matrix):
        colour = "white" if rows[i, j] > 0.5 else "black"
        ax.text(j, i, str(count), ha="center", va="center", color=colour, fontsize=8)
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("predicted class")
    ax.set_ylabel("true class")
    ax.set_title(f"Classifier on the test split: accuracy {np.trace(matrix) / matrix.sum():.3f}")
    fig.colorbar(image, ax=ax, label="share of the true class")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
