"""Speed (and optionally quality) of every registered estimator and mapper, side by side.

    python bench/estimators.py --profile default --threads 2            # speed
    python bench/estimators.py --profile default --threads 2 --quality  # + evaluation tables
    python bench/estimators.py --threads 1 --id-images 600 --only parce padim patchcore ...

Speed: latency per frame at batch size 1 (median over ``--frames`` frames) and throughput at
batch size 64 (frames per second, best of ``--repeats``), each also as a ratio to ``softmax``
measured in the same run (mappers also to regional ``parce``), with
``torch.get_num_threads()`` printed beside them, and each plugin's fit time (only the time
to load it when its fit came from the cache). ``--id-images`` renders a smaller dataset of
the profile's image size (and trains its models on it): per-frame times do not depend on the
training set's size, so a speed comparison need not build the 4000-frame default set.

Quality: the evaluation tables (KS, AUROC, FPR@95TPR) of every plugin on the same data and
models. The plugins are fitted with their default parameters (fits are cached like in
``task=evaluate``).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from parce_bench.cache import ArtifactCache, config_hash
from parce_bench.evaluation import (
    OVERALL_PAIRS,
    REGIONAL_PAIRS,
    evaluate_overall,
    evaluate_regional,
    evaluation_splits,
    metrics_table,
    seconds_per_image,
)
from parce_bench.perception import fit_cached
from parce_bench.profile import load_profile
from parce_bench.registry import estimators, mappers
from parce_bench.report.tables import Table
from parce_bench.training import load_models, models_config

THROUGHPUT_BATCH = 64


def throughput(fn, images: np.ndarray, repeats: int) -> float:
    """Frames per second at batch size 64 (best of ``repeats``)."""
    batch = np.resize(images, (THROUGHPUT_BATCH, *images.shape[1:]))
    fn(batch[:2])  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn(batch)
        best = min(best, time.perf_counter() - start)
    return THROUGHPUT_BATCH / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--training-threads",
        type=int,
        help="the profile's training_threads (part of the models' cache key: give the value "
        "a run used to reuse its models)",
    )
    parser.add_argument("--frames", type=int, default=40, help="frames timed at batch 1")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quality", action="store_true", help="also the evaluation tables")
    parser.add_argument("--only", nargs="*", help="plugin names to run (default: all)")
    parser.add_argument(
        "--grouping",
        action="store_true",
        help="regional PaRCE with one pass per segment vs colour groups: quality and speed",
    )
    parser.add_argument(
        "--id-images", type=int, help="ID frames to render instead of the profile's"
    )
    parser.add_argument("--out", type=Path, default=Path("bench_results"))
    args = parser.parse_args()

    torch.set_num_threads(args.threads)
    from parce_bench.data import load_dataset

    profile = load_profile(args.profile)
    if args.training_threads:
        profile = dataclasses.replace(profile, training_threads=args.training_threads)
    if args.id_images:
        profile = dataclasses.replace(
            profile, id_images=args.id_images, ood_images=max(args.id_images // 5, 10)
        )
    cache = ArtifactCache()
    splits = load_dataset(profile, seed=args.seed, cache=cache)
    models = load_models(profile, args.seed, splits, cache)
    key = config_hash(models_config(profile, args.seed, splits))
    test, ood = evaluation_splits(splits, profile.eval_images)
    frames = np.concatenate([test.images[: args.frames // 2], ood.images[: args.frames // 2]])

    quality: dict[str, dict] = {"estimator": {}, "mapper": {}}
    plugins = [("estimator", n) for n in estimators.names()] + [
        ("mapper", n) for n in mappers.names()
    ]
    # softmax and regional parce are the references of the ratios: always measured
    references = (("estimator", "softmax"), ("mapper", "parce"))
    plugins = [p for p in plugins if not args.only or p[1] in args.only or p in references]
    speeds, fit_seconds = {}, {}
    for kind, name in tqdm(plugins, desc="plugins"):
        registry = estimators if kind == "estimator" else mappers
        start = time.perf_counter()
        plugin = fit_cached(registry.create(name), name, models, splits, cache, key)
        fit_seconds[(kind, name)] = time.perf_counter() - start
        fn = plugin.score if kind == "estimator" else plugin.map
        speeds[(kind, name)] = (seconds_per_image(fn, frames), throughput(fn, frames, args.repeats))
        if args.quality:
            if kind == "estimator":
                quality[kind][name] = evaluate_overall(plugin, models.classifier, test, ood)[0]
            else:
                quality[kind][name] = evaluate_regional(plugin, test, ood)[0]

    reference_latency, reference_fps = speeds[("estimator", "softmax")]
    parce_latency = speeds[("mapper", "parce")][0]
    threads = torch.get_num_threads()
    table = Table(
        f"Speed at {profile.image_height}×{profile.image_width}, {threads} torch threads "
        f"(ratios: to softmax and, for mappers, to regional parce, same run; fits on "
        f"{len(splits['train'])} training frames)",
        [
            "Kind",
            "Name",
            "ms/frame (batch 1)",
            "× softmax",
            "× parce map",
            "frames/s (batch 64)",
            "÷ softmax",
            "fit s",
        ],
        digits=2,
    )
    for (kind, name), (latency, fps) in speeds.items():
        to_parce = latency / parce_latency if kind == "mapper" else None
        table.rows.append(
            [
                kind,
                name,
                latency * 1000,
                latency / reference_latency,
                to_parce,
                fps,
                reference_fps / fps,
                fit_seconds[(kind, name)],
            ]
        )
    print(table.to_markdown())
    print(f"torch.get_num_threads() = {threads}")
    table.write(args.out, "speed")
    if args.grouping:
        rows = {}
        for grouping in ("colour", "segment"):
            mapper = mappers.create("parce", grouping=grouping)
            mapper = fit_cached(mapper, "parce", models, splits, cache, key)
            rows[f"parce grouping={grouping}"] = evaluate_regional(mapper, test, ood)[0]
        grouping_table = metrics_table(
            f"Regional PaRCE, passes per frame, {threads} threads", rows, REGIONAL_PAIRS
        )
        grouping_table.write(args.out, "grouping")
        print(grouping_table.to_markdown())
    if args.quality:
        tables = {
            "quality_overall": metrics_table(
                f"Overall competency, {profile.name} profile", quality["estimator"], OVERALL_PAIRS
            ),
            "quality_regional": metrics_table(
                f"Regional competency, {profile.name} profile", quality["mapper"], REGIONAL_PAIRS
            ),
        }
        for stem, quality_table in tables.items():
            quality_table.write(args.out, stem)
            print(quality_table.to_markdown())


if __name__ == "__main__":
    main()
