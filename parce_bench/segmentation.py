"""Felzenszwalb segments and the masks the inpainter fills, shared by training and PaRCE.

Segment sizes are given at the paper's image size (240×320) and scaled by image area, so the
same settings mean the same thing at 48×64, 96×128 or 240×320. The minimum segment size is
enforced by the segmentation itself (Felzenszwalb merges smaller components into a
neighbour), so fitting and mapping apply the very same rule — the reference code excluded
small segments only when fitting.

Segments that do not touch each other are inpainted in the same pass: a greedy colouring of
the segment adjacency graph groups them, so a frame needs one inpainting pass per colour
instead of one per segment (default dataset, 96×128: 3.75 colours vs 14.3 segments on
average, at most 5 vs 26).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from skimage.segmentation import felzenszwalb

from parce_bench.params import bounded

#: The image area (240×320) at which the reference settings were chosen.
REFERENCE_AREA = 240 * 320


@dataclass
class SegmenterParams:
    """Felzenszwalb settings, quoted at 240×320 and scaled by image area.

    Attributes:
        scale: Felzenszwalb's ``scale`` (larger = bigger segments); 750 in the reference.
        sigma: Gaussian pre-smoothing width in pixels.
        min_segment_pixels: smallest segment kept; smaller ones are merged into a neighbour.
            1000 in the reference (which applied it only when fitting).
    """

    scale: float = bounded(750.0, gt=0.0, le=1e7)
    sigma: float = bounded(0.5, ge=0.0, le=50.0)
    min_segment_pixels: int = bounded(1000, ge=1, le=10_000_000)


def segment(image: np.ndarray, params: SegmenterParams) -> np.ndarray:
    """Segment one image ``(H, W, 3)`` (uint8 or float in [0, 1]) → labels ``(H, W)`` int64.

    Labels are 0..S-1.
    """
    if image.dtype == np.uint8:  # one scale for both input types: same segments either way
        image = image.astype(np.float32) / 255.0
    factor = image.shape[0] * image.shape[1] / REFERENCE_AREA
    labels = felzenszwalb(
        image,
        scale=params.scale * factor,
        sigma=params.sigma,
        min_size=scaled_pixels(params.min_segment_pixels, image.shape[:2]),
    )
    return labels.astype(np.int64)


def scaled_pixels(pixels_at_reference: int, image_size: tuple[int, int]) -> int:
    """A pixel count quoted at 240×320, scaled to an image of ``image_size`` (at least 1)."""
    return max(1, round(pixels_at_reference * image_size[0] * image_size[1] / REFERENCE_AREA))


def segment_batch(images: np.ndarray, params: SegmenterParams) -> np.ndarray:
    """Segment a batch ``(B, H, W, 3)`` → ``(B, H, W)`` labels (each image from 0)."""
    return np.stack([segment(image, params) for image in images])


def colour_segments(labels: np.ndarray) -> np.ndarray:
    """Greedy colouring of the segment adjacency graph (4-neighbourhood).

    Returns ``colours[s]`` for each segment id ``s``: touching segments never share a colour,
    so all segments of one colour can be masked and inpainted in the same pass.
    """
    count = int(labels.max()) + 1
    pairs = np.concatenate(
        [
            np.stack([labels[:, 1:].ravel(), labels[:, :-1].ravel()], axis=1),
            np.stack([labels[1:, :].ravel(), labels[:-1, :].ravel()], axis=1),
        ]
    )
    pairs = np.unique(pairs[pairs[:, 0] != pairs[:, 1]], axis=0)
    neighbours: list[set[int]] = [set() for _ in range(count)]
    for a, b in pairs:
        neighbours[a].add(int(b))
        neighbours[b].add(int(a))
    colours = np.full(count, -1, dtype=np.int64)
    for s in sorted(range(count), key=lambda s: -len(neighbours[s])):  # busiest first
        taken = {colours[n] for n in neighbours[s]}
        colours[s] = next(c for c in range(count) if c not in taken)
    return colours


def one_per_segment(labels: np.ndarray) -> np.ndarray:
    """The exact reference grouping: every segment in a pass of its own."""
    return np.arange(int(labels.max()) + 1, dtype=np.int64)


def masked_passes(
    image: torch.Tensor, labels: torch.Tensor, groups: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Inpainter inputs for one frame: one copy per group with its segments filled with 1.0.

    Args:
        image: ``(3, H, W)`` in [0, 1].
        labels: ``(H, W)`` segment ids.
        groups: ``(S,)`` group (pass) of each segment.

    Returns:
        ``(P, 3, H, W)`` masked copies and the ``(H, W)`` pass index of every pixel.
    """
    pixel_pass = groups[labels]
    passes = int(groups.max()) + 1
    steps = torch.arange(passes, device=pixel_pass.device)
    holes = pixel_pass.unsqueeze(0) == steps.view(-1, 1, 1)  # (P, H, W)
    masked = image.unsqueeze(0).expand(passes, -1, -1, -1).clone()
    masked.masked_fill_(holes.unsqueeze(1), 1.0)
    return masked, pixel_pass


def hole_error(
    reconstructions: torch.Tensor, image: torch.Tensor, pixel_pass: torch.Tensor
) -> torch.Tensor:
    """Per-pixel squared error (mean over channels) of each pixel's own pass → ``(H, W)``."""
    errors = (reconstructions - image.unsqueeze(0)).pow(2).mean(dim=1)  # (P, H, W)
    return errors.gather(0, pixel_pass.unsqueeze(0)).squeeze(0)


def segment_means(values: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Mean of ``values (H, W)`` over each segment of ``labels (H, W)`` → ``(S,)``."""
    flat = labels.reshape(-1)
    count = int(flat.max()) + 1
    sums = values.new_zeros(count).scatter_add_(0, flat, values.reshape(-1))
    sizes = torch.bincount(flat, minlength=count).to(values.dtype)
    return sums / sizes
