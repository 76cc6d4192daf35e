"""``task=train``: train (or load the cached) classifier, autoencoder and inpainter.

Prints the test accuracy, the number of misclassified test images (the
correct–misclassified pair of the evaluation needs some) and the confusion matrix (which
classes the classifier takes for which), writes them to results.json and plots the matrix
to ``confusion.png``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from parce_bench.evaluation_plots import plot_confusion
from parce_bench.metrics import confusion_matrix
from parce_bench.perception import load_splits_for
from parce_bench.run import RunConfig, RunContext
from parce_bench.run_folder import update_results
from parce_bench.training import load_models, predict_logits


def confusion_text(matrix: np.ndarray, names: list[str]) -> str:
    """The matrix as aligned text: one row per true class, one column per predicted class
    (headed by the classes' numbers, listed with their names in the rows)."""
    width = max(len(str(matrix.max())), len(str(len(names) - 1)))
    label = max(len(name) for name in names) + 5
    head = " " * label + " ".join(f"{j:>{width}}" for j in range(len(names)))
    rows = [
        f"{f'{i} {name}':<{label}}" + " ".join(f"{v:>{width}}" for v in row)
        for i, (name, row) in enumerate(zip(names, matrix, strict=True))
    ]
    return "\n".join(["confusion (rows: true class, columns: predicted class)", head, *rows])


def run(run: RunConfig, ctx: RunContext) -> dict[str, Any]:
    """Train (or load from the cache) the classifier, autoencoder and inpainter."""
    splits = load_splits_for(run, ctx)
    models = load_models(run.profile, run.seed, splits, ctx.cache, ctx.device)
    test = splits["test"]
    predicted = predict_logits(models.classifier, test.images).argmax(dim=1).numpy()
    matrix = confusion_matrix(test.labels, predicted, len(test.class_names))
    correct = int(np.trace(matrix))
    section = {
        "test_accuracy": correct / len(test),
        "misclassified": len(test) - correct,
        "test_images": len(test),
        "confusion": {"classes": list(test.class_names), "counts": matrix.tolist()},
    }
    print(
        f"classifier test accuracy {section['test_accuracy']:.3f} "
        f"({section['misclassified']} of {len(test)} test images misclassified)"
    )
    print(confusion_text(matrix, list(test.class_names)))
    plot_confusion(matrix, list(test.class_names), ctx.output_dir / "confusion.png")
    update_results(ctx.output_dir, {"training": section}, run.composed)
    return section
