"""``task=data`` — build (or load) the dataset, print a summary, write preview grids.

Writes into the run folder: ``preview_<class>.png`` (a grid of each class's training images),
``preview_ood.png`` / ``preview_novel.png`` (OOD and held-out novel images with their
unfamiliar-pixel masks tinted red),
``map_<scenario>.png`` (top-down map of each chosen scenario) and the summary under ``data``
in ``results.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from parce_bench.data import dataset_from_config
from parce_bench.data.splits import OUTLIER_SPLITS, summarize
from parce_bench.imageset import ImageSet
from parce_bench.run import RunConfig, RunContext
from parce_bench.run_folder import update_results

if TYPE_CHECKING:
    from parce_bench.sim.scenarios import Scenario

GRID_COLUMNS = 6
GRID_ROWS = 4


def image_grid(images: np.ndarray, columns: int = GRID_COLUMNS, scale: int = 2) -> Image.Image:
    """Tile uint8 images ``(N, H, W, 3)`` into one picture, ``columns`` wide."""
    n, h, w, _ = images.shape
    rows = -(-n // columns)
    canvas = np.zeros((rows * (h + 2), columns * (w + 2), 3), dtype=np.uint8)
    for i, image in enumerate(images):
        r, c = divmod(i, columns)
        canvas[r * (h + 2) + 1 : r * (h + 2) + 1 + h, c * (w + 2) + 1 : c * (w + 2) + 1 + w] = image
    picture = Image.fromarray(canvas)
    return picture.resize((picture.width * scale, picture.height * scale), Image.NEAREST)


def overlay_masks(images: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """Images with masked pixels blended towards red."""
    tinted = images.astype(np.float32)
    red = np.array([255.0, 0.0, 0.0])
    tinted[masks] = 0.45 * tinted[masks] + 0.55 * red
    return tinted.astype(np.uint8)


def write_previews(splits: dict[str, ImageSet], folder: Path) -> list[Path]:
    """One grid per class (training images) and one of OOD images with masks overlaid."""
    folder.mkdir(parents=True, exist_ok=True)
    count = GRID_COLUMNS * GRID_ROWS
    written = []
    train = splits["train"]
    for label, name in enumerate(train.class_names):
        images = train.images[train.labels == label][:count]
        if len(images):
            path = folder / f"preview_{name}.png"
            image_grid(images).save(path)
            written.append(path)
    for name in OUTLIER_SPLITS:
        outliers = splits.get(name)
        if outliers is None or not len(outliers):
            continue
        images = outliers.images[:count]
        if outliers.masks is not None:
            images = np.concatenate([images, overlay_masks(images, outliers.masks[:count])])
        path = folder / f"preview_{name}.png"
        image_grid(images).save(path)
        written.append(path)
    return written


def write_scenario_maps(scenarios: list[Scenario], folder: Path) -> list[Path]:
    """A top-down map (terrain classes, obstacles, route) of every scenario."""
    from parce_bench.sim.env import SimConfig, scenario_terrain
    from parce_bench.sim.maps import save_scenario_map

    terrain_config = SimConfig().terrain
    return [
        save_scenario_map(scenario_terrain(terrain_config, s), s, folder / f"map_{s.name}.png")
        for s in scenarios
    ]


def format_summary(summary: dict) -> str:
    names = summary["class_names"]
    splits = summary["splits"]
    id_splits = [s for s in ("train", "holdout", "test") if s in splits]
    lines = [f"{'class':<16}" + "".join(f"{s:>9}" for s in id_splits)]
    for name in names:
        lines.append(
            f"{name:<16}" + "".join(f"{splits[s]['per_class'][name]:>9}" for s in id_splits)
        )
    lines.append(f"{'total':<16}" + "".join(f"{splits[s]['images']:>9}" for s in id_splits))
    ood = splits.get("ood", {})
    share = ood.get("unfamiliar_pixel_share")
    share_text = "unknown (no masks)" if share is None else f"{100 * share:.1f}%"
    lines.append(f"OOD images: {ood.get('images', 0)}, unfamiliar pixel share: {share_text}")
    if "novel" in splits:
        novel = splits["novel"]
        lines.append(
            f"held-out novel images: {novel['images']} (evaluated only), unfamiliar pixel share: "
            f"{100 * novel.get('unfamiliar_pixel_share', 0.0):.1f}%"
        )
    return "\n".join(lines)


def run(run: RunConfig, ctx: RunContext) -> dict[str, ImageSet]:
    """Render (or load from the cache) the dataset; write previews and results.json ``data``."""
    splits = dataset_from_config(run, ctx.cache, ctx.data_workers)
    summary = summarize(splits)
    print(format_summary(summary))
    previews = write_previews(splits, ctx.output_dir)
    if run.scenario is not None:
        previews += write_scenario_maps(run.scenario, ctx.output_dir)
    print(f"Previews: {', '.join(p.name for p in previews)} in {ctx.output_dir}")
    update_results(ctx.output_dir, {"data": summary}, run.composed)
    return splits
