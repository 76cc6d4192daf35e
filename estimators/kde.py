"""``kde`` mapper: Regional KDE — a Gaussian kernel density of per-patch feature vectors.

The paper's "Region-Based Kernel Density Estimation" baseline (anomalib's RKDE: region
proposals of a pretrained Faster R-CNN, their ROI features, PCA and a Gaussian KDE) without a
pretrained detector: the regions are the cells of the feature grid. On the classifier's own
conv features: the second and third conv maps, the third
upsampled to the second's resolution and concatenated (128 channels at 1/4 of the image),
give one feature vector per patch. A seeded subsample of training patches is reduced by PCA
and a Gaussian KDE is fitted on it, its kernel covariance the data covariance times the
squared bandwidth factor (Scott's rule, n^(−1/(d+4)), as ``scipy.stats.gaussian_kde``, or a
fixed factor). Competency = log density of each patch, upsampled to the image and blurred.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from parce_bench.estimators._regional import (
    FEATURE_BATCH,
    MAX_BLUR_SIGMA,
    feature_pyramid,
    image_batches,
    per_frame,
    to_image,
)
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.params import bounded

#: Samples compared at once in the log-sum-exp (bounds the (patches × samples) block).
CHUNK = 8192


@dataclass
class KdeParams:
    """Attributes:
    samples: training patches the density is fitted on, drawn with ``seed`` (all when the
        training set has fewer; at most 200,000: every map compares each patch with each).
    components: PCA dimensions kept (at most the 128 patch-feature channels).
    bandwidth: kernel bandwidth factor; 0 = Scott's rule n^(−1/(d+4)).
    blur_sigma: Gaussian blur of the map in pixels at 240×320 (0 = none).
    seed: seeds the subsample.
    """

    samples: int = bounded(5_000, ge=2, le=200_000)
    components: int = bounded(16, ge=1, le=128)
    bandwidth: float = bounded(0.0, ge=0.0, le=100.0)
    blur_sigma: float = bounded(4.0, ge=0.0, le=MAX_BLUR_SIGMA)
    seed: int = bounded(0, ge=0, lt=2**32)


class KdeMap(RegionalMapper):
    """Log density of each patch's PCA-reduced feature vector under a Gaussian KDE of
    training patches."""

    Params = KdeParams

    def _patches(self, x: torch.Tensor) -> torch.Tensor:
        """Patch feature vectors ``(B, 128, h, w)`` at 1/4 of the image."""
        _, second, third = feature_pyramid(self.models_.classifier, x)
        third = F.interpolate(third, size=second.shape[-2:], mode="bilinear", align_corners=False)
        return torch.cat([second, third], dim=1)

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        p = self.params
        rng = np.random.default_rng(p.seed)
        pool = torch.cat(
            [
                self._patches(batch).permute(0, 2, 3, 1).flatten(0, 2)
                for _, batch in image_batches(train.images, FEATURE_BATCH, None, self.device)
            ]
        ).double()
        if p.components > pool.shape[1]:
            raise ValueError(
                f"kde components={p.components} exceeds the {pool.shape[1]} feature channels."
            )
        if len(pool) > p.samples:
            drawn = np.sort(rng.choice(len(pool), p.samples, replace=False))
            pool = pool[torch.from_numpy(drawn).to(pool.device)]
        mean = pool.mean(dim=0)
        # PCA by the eigenvectors of the covariance (float64: small eigenvalues stay exact)
        eigenvalues, eigenvectors = torch.linalg.eigh(torch.cov((pool - mean).T))
        order = torch.argsort(eigenvalues, descending=True)[: p.components]
        variances = eigenvalues[order].clamp(min=1e-12)
        n, d = len(pool), p.components
        factor = p.bandwidth if p.bandwidth > 0 else n ** (-1.0 / (d + 4))
        # whitened by the kernel's standard deviations: the kernel becomes N(0, I)
        scale = eigenvectors[:, order] / (variances.sqrt() * factor)
        # fitted in float64 (small eigenvalues stay exact), mapped in float32: a frame is
        # mapped on its own (per_frame), so its score does not depend on the batch
        self.mean_ = mean.float()
        self.projection_ = scale.float()
        self.samples_ = ((pool - mean) @ scale).float()
        # log of the kernel's normalising constant and of 1/n, added to every density
        self.log_norm_ = float(
            -0.5 * d * math.log(2 * math.pi)
            - torch.log(variances.sqrt() * factor).sum().item()
            - math.log(n)
        )
        self.bandwidth_ = float(factor)

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        return per_frame(self._map_frames, x)

    def _map_frames(self, x: torch.Tensor) -> torch.Tensor:
        patches = self._patches(x)
        b, c, h, w = patches.shape
        z = (patches.permute(0, 2, 3, 1).reshape(-1, c) - self.mean_) @ self.projection_
        parts = []
        for start in range(0, len(self.samples_), CHUNK):
            chunk = self.samples_[start : start + CHUNK]
            # −½‖z − s‖² = z·s − ½‖s‖² − ½‖z‖²: one fused matrix product per chunk, ½‖z‖²
            # added once after the sum (in float32, a tenth of the time of float64
            # differences on this CPU)
            exponent = torch.addmm(-0.5 * chunk.pow(2).sum(1)[None], z, chunk.T)
            parts.append(torch.logsumexp(exponent, dim=1))
        log_density = (
            torch.logsumexp(torch.stack(parts, dim=1), dim=1)
            - 0.5 * z.pow(2).sum(1)
            + self.log_norm_
        )
        return to_image(log_density.view(b, 1, h, w), tuple(x.shape[-2:]), self.params.blur_sigma)
