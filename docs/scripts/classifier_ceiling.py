r"""Is the terrain classes' accuracy limit in the images or in the classifier?

    python docs/scripts/classifier_ceiling.py --seeds 0 3 4 [--profile default] \
        [--image-size 96x128] [--id-images 8000] [--threads 2] [--cache <folder>] \
        [--probe-patience 10]

For each seed, on the profile's dataset (built through the cache), trains the reference
classifier as the main job does (``TrainConfig.from_profile``, ``profile.training_threads``
threads, so its accuracy is the main job's) and, on the same splits with the same recipe, a
deeper probe network (:class:`ProbeNet`: six 3×3 convolutions with batch normalisation,
global average pooling). Prints both networks' train and test accuracy and the probe's
confusion matrix. If the probe also stops well below the issue's 0.90, the images do not
carry the classes apart; if it reaches it, the reference classifier is the limit.

Only ID images are read; the OOD and novel sets are neither loaded into training nor used to
choose anything (see docs/experiments/classifier_confusion.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import torch
from torch import nn

from parce_bench.data import load_dataset
from parce_bench.errors import USER_ERRORS
from parce_bench.metrics import confusion_matrix
from parce_bench.models import Classifier
from parce_bench.profile import load_profile
from parce_bench.tasks.train import confusion_text
from parce_bench.training import (
    TrainConfig,
    accuracy,
    predict_logits,
    torch_threads,
    train_classifier,
)


class ProbeNet(nn.Module):
    """Three blocks of two 3×3 conv + batch norm + ReLU, each ending in 2×2 max pooling
    (32, 64, 128 channels), then global average pooling, dropout and a linear head."""

    def __init__(self, num_classes: int, image_size: tuple[int, int]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = 3
        for width in (32, 64, 128):
            for _ in range(2):
                layers += [
                    nn.Conv2d(channels, width, 3, padding=1),
                    nn.BatchNorm2d(width),
                    nn.ReLU(),
                ]
                channels = width
            layers.append(nn.MaxPool2d(2))
        self.body = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(1), nn.Flatten())
        self.head = nn.Sequential(nn.Dropout(0.3), nn.Linear(channels, num_classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x))


def measure(profile, seed: int, cache, threads: int, probe_patience: int | None = None) -> dict:
    """Train accuracy, test accuracy, epochs and seconds of both networks for one seed, and
    the probe's test confusion matrix. ``probe_patience`` replaces the profile's early-stopping
    patience for the probe (and allows it as many epochs again)."""
    splits = load_dataset(profile, seed, cache, workers=threads)
    train, holdout, test = splits["train"], splits["holdout"], splits["test"]
    row: dict = {"seed": seed, "test_images": len(test)}
    for name, architecture, train_threads in (
        ("reference", Classifier, profile.training_threads),
        ("probe", ProbeNet, threads),
    ):
        config = TrainConfig.from_profile(profile, seed)
        if name == "probe" and probe_patience is not None:
            config = dataclasses.replace(
                config, patience=probe_patience, epochs=config.epochs + probe_patience
            )
        start = time.perf_counter()
        with torch_threads(train_threads):
            net = train_classifier(train, holdout, config, architecture=architecture)
        row[name] = {
            "train": accuracy(net, train),
            "test": accuracy(net, test),
            "epochs": len(net.history_),
            "seconds": round(time.perf_counter() - start, 1),
        }
        if name == "probe":
            predicted = predict_logits(net, test.images).argmax(dim=1).numpy()
            row["confusion"] = confusion_matrix(test.labels, predicted, len(test.class_names))
            row["class_names"] = list(test.class_names)
    return row


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--profile", default="default", help="quick, default or paper")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--image-size", help="HxW instead of the profile's, e.g. 96x128")
    parser.add_argument("--id-images", type=int, help="ID images instead of the profile's")
    parser.add_argument("--threads", type=int, default=2, help="render workers, probe threads")
    parser.add_argument("--cache", help="artifact cache folder (default: $PARCE_BENCH_CACHE)")
    parser.add_argument(
        "--probe-patience",
        type=int,
        help="the probe's early-stopping patience (default: the profile's), with as many "
        "more epochs",
    )
    args = parser.parse_args(argv)
    changes = {} if args.id_images is None else {"id_images": args.id_images}
    if args.image_size:
        size = args.image_size.lower().split("x")
        if len(size) != 2 or not all(v.isdigit() for v in size):
            parser.error(f"--image-size takes HxW, e.g. 96x128; got {args.image_size!r}")
        changes.update(image_height=int(size[0]), image_width=int(size[1]))
    try:  # user mistakes (an unknown profile, a bad size or count) end in one line
        return _run(dataclasses.replace(load_profile(args.profile), **changes), args)
    except USER_ERRORS as error:
        parser.error(str(error))


def _run(profile, args: argparse.Namespace) -> list[dict]:
    """Measure every seed of ``args`` on ``profile`` and print the rows and a summary."""
    print(
        f"profile {profile.name} ({profile.image_height}×{profile.image_width}), "
        f"{profile.id_images} ID images; torch {torch.__version__}, reference classifier on "
        f"{profile.training_threads} thread(s), probe on {args.threads}"
    )
    rows = []
    for seed in args.seeds:
        row = measure(profile, seed, args.cache, args.threads, args.probe_patience)
        rows.append(row)
        for name in ("reference", "probe"):
            r = row[name]
            print(
                f"seed {seed} {name:<9} train {r['train']:.3f} test {r['test']:.3f} "
                f"({r['epochs']} epochs, {r['seconds']} s)"
            )
        print(confusion_text(row["confusion"], row["class_names"]))
    for name in ("reference", "probe"):
        tests = [row[name]["test"] for row in rows]
        print(f"{name}: test accuracy {min(tests):.3f}–{max(tests):.3f}, mean {np.mean(tests):.3f}")
    return rows


if __name__ == "__main__":
    main()
