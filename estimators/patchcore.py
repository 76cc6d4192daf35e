"""``patchcore`` mapper: PatchCore (Roth et al., "Towards Total Recall in Industrial Anomaly
Detection", CVPR 2022) on the classifier's own conv features.

Patch features: the classifier's second and third conv maps, each locally averaged over a
3×3 neighbourhood (the paper's local aggregation, patch size 3), the third upsampled to the
second's resolution and concatenated (128 channels at 1/4 of the image). The memory bank is
a greedy coreset (k-center greedy on a seeded Gaussian random projection) of a seeded random
pool of training patches. Competency = −distance to the nearest memory patch, upsampled to
the image and Gaussian-blurred (σ = 4 px at 240×320, as in the paper).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from parce_bench.estimators._regional import (
    FEATURE_BATCH,
    MAX_BLUR_SIGMA,
    feature_pyramid,
    image_batches,
    to_image,
)
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.params import bounded


@dataclass
class PatchcoreParams:
    """Attributes:
    pool_patches: training patches drawn (seeded) before the coreset is chosen; all of them
        when the training set has fewer (at most 1,000,000: the greedy search holds the pool
        in memory and visits it once per memory patch).
    coreset_ratio: share of the pool kept as the memory bank (0.1 in the paper).
    projection_dim: dimension of the random projection the coreset search runs in (128 in
        the paper; at most 4096).
    blur_sigma: Gaussian blur of the map in pixels at 240×320 (4 in the paper; 0 = none).
    seed: seeds the patch pool, the projection and the coreset's first centre.
    """

    pool_patches: int = bounded(20_000, ge=1, le=1_000_000)
    coreset_ratio: float = bounded(0.1, gt=0.0, le=1.0)
    projection_dim: int = bounded(128, ge=1, le=4096)
    blur_sigma: float = bounded(4.0, ge=0.0, le=MAX_BLUR_SIGMA)
    seed: int = bounded(0, ge=0, lt=2**32)


def greedy_coreset(features: torch.Tensor, size: int, first: int) -> np.ndarray:
    """Indices of a k-center greedy coreset of ``features`` (N, d): start at ``first``, then
    repeatedly add the point farthest from the chosen ones (the paper's Algorithm 1)."""
    chosen = np.empty(size, dtype=np.int64)
    chosen[0] = first
    nearest = torch.linalg.vector_norm(features - features[first], dim=1)
    for i in tqdm(range(1, size), desc="patchcore coreset", leave=False, mininterval=1.0):
        chosen[i] = int(torch.argmax(nearest))
        distance = torch.linalg.vector_norm(features - features[chosen[i]], dim=1)
        nearest = torch.minimum(nearest, distance)
    return chosen


class PatchcoreMap(RegionalMapper):
    """Negative distance of each patch feature to its nearest neighbour in a coreset memory
    bank of training patches."""

    Params = PatchcoreParams

    def _patches(self, x: torch.Tensor) -> torch.Tensor:
        """Locally aggregated patch features ``(B, 128, h, w)`` at 1/4 of the image."""
        _, second, third = feature_pyramid(self.models_.classifier, x)
        # 3×3 neighbourhood average with the border replicated: the paper's aggregation
        # (adaptive average pooling over a patch) without shrinking the map
        second = F.avg_pool2d(F.pad(second, (1, 1, 1, 1), mode="replicate"), 3, stride=1)
        third = F.avg_pool2d(F.pad(third, (1, 1, 1, 1), mode="replicate"), 3, stride=1)
        third = F.interpolate(third, size=second.shape[-2:], mode="bilinear", align_corners=False)
        return torch.cat([second, third], dim=1)

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        p = self.params
        rng = np.random.default_rng(p.seed)
        pool = []
        # draw the pool image batch by image batch: all training patches never sit in memory
        for _, batch in image_batches(train.images, FEATURE_BATCH, None, self.device):
            patches = self._patches(batch).permute(0, 2, 3, 1).flatten(0, 2)
            pool.append(patches)
        patches = torch.cat(pool)
        if len(patches) > p.pool_patches:
            drawn = rng.choice(len(patches), p.pool_patches, replace=False)
            patches = patches[torch.from_numpy(np.sort(drawn)).to(patches.device)]
        size = max(1, int(round(p.coreset_ratio * len(patches))))
        # Johnson–Lindenstrauss projection: distances roughly kept, the search made cheaper
        generator = torch.Generator().manual_seed(p.seed)
        projection = torch.randn(patches.shape[1], p.projection_dim, generator=generator)
        projection = projection.to(patches.device)  # drawn on the CPU: the same on any device
        projected = patches @ (projection / np.sqrt(p.projection_dim))
        chosen = greedy_coreset(projected, size, int(rng.integers(len(patches))))
        self.memory_ = patches[torch.from_numpy(chosen).to(patches.device)].contiguous()

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        patches = self._patches(x)
        b, d, h, w = patches.shape
        flat = patches.permute(0, 2, 3, 1).reshape(-1, d)
        # the nearest neighbour by ‖m‖² − 2 a·m (one matrix product; ‖a‖² does not change
        # the argmin), then its distance from the difference itself: the expanded square
        # loses digits near 0, and its square root would magnify them
        nearest = (self.memory_.pow(2).sum(1)[None] - 2 * flat @ self.memory_.T).argmin(dim=1)
        distance = torch.linalg.vector_norm(flat - self.memory_[nearest], dim=1)
        distance = distance.view(b, 1, h, w)
        return -to_image(distance, tuple(x.shape[-2:]), self.params.blur_sigma)
