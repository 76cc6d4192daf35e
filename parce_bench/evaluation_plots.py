"""Plots of an evaluation: score distributions per group, example frames with their maps."""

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
