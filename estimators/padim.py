"""``padim`` mapper: PaDiM (Defard et al.) on the classifier's own conv features.

The three conv maps are resized to the first map's resolution and concatenated; a seeded
random subset of channels is kept. Each feature position gets a Gaussian whose mean and
covariance are accumulated batch by batch (sums of x and of x xᵀ in float64), so fitting
never holds all embeddings. Competency = −Mahalanobis distance, upsampled to the image and
Gaussian-blurred (σ = 4 px at 240×320, scaled with the height) as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from parce_bench.estimators._regional import to_image
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.params import bounded

FIT_BATCH = 128


#: Widest map blur (σ in pixels at 240×320): its kernel, 4σ each side, must fit in the image.
MAX_BLUR_SIGMA = 50.0


@dataclass
class PadimParams:
    """Attributes:
    channels: size of the random channel subset (at most the 160 conv channels).
    seed: seeds the channel subset.
    regularization: ε added to each covariance's diagonal (0.01 in PaDiM).
    blur_sigma: Gaussian blur of the map in pixels at 240×320 (0 = none).
    """

    channels: int = bounded(50, ge=1, le=100_000)
    seed: int = bounded(0, ge=0, lt=2**32)
    regularization: float = bounded(0.01, gt=0.0, le=1e6)
    # the blur kernel's half-width 4σ must fit in the image
    blur_sigma: float = bounded(4.0, ge=0.0, le=MAX_BLUR_SIGMA)


class PadimMap(RegionalMapper):
    """Negative per-position Mahalanobis distance of conv embeddings."""

    Params = PadimParams

    def _embed(self, x: torch.Tensor) -> torch.Tensor:
        maps = self.models_.classifier.feature_maps(x)
        size = maps[0].shape[-2:]
        stacked = torch.cat(
            [maps[0]] + [F.interpolate(m, size=size, mode="nearest") for m in maps[1:]], dim=1
        )
        (channels,) = self._tensors(self.channels_)
        return stacked[:, channels]  # (B, d, h, w)

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        probe = models.classifier.feature_maps(self._tensor(train.images[:1]))
        available = sum(m.shape[1] for m in probe)
        if self.params.channels > available:
            raise ValueError(
                f"padim channels={self.params.channels} exceeds the {available} conv channels."
            )
        rng = np.random.default_rng(self.params.seed)
        self.channels_ = np.sort(rng.choice(available, self.params.channels, replace=False))
        total, outer, count = None, None, 0
        with torch.no_grad():
            for start in range(0, len(train), FIT_BATCH):
                emb = self._embed(self._tensor(train.images[start : start + FIT_BATCH]))
                emb = emb.flatten(2).permute(2, 0, 1).double()  # (P, B, d)
                if total is None:
                    total = emb.new_zeros(emb.shape[0], emb.shape[2])
                    outer = emb.new_zeros(emb.shape[0], emb.shape[2], emb.shape[2])
                total += emb.sum(dim=1)
                outer += emb.transpose(1, 2) @ emb
                count += emb.shape[1]
        if count < 2:
            raise ValueError("padim needs at least 2 training images.")
        mean = total / count
        cov = (outer - count * mean.unsqueeze(2) * mean.unsqueeze(1)) / (count - 1)
        identity = torch.eye(cov.shape[1], dtype=cov.dtype, device=cov.device)
        cov += self.params.regularization * identity
        self.mean_ = mean.float().cpu().numpy()
        self.precision_ = torch.linalg.inv(cov).float().cpu().numpy()

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        emb = self._embed(x)
        h, w = emb.shape[-2:]
        mean, precision = self._tensors(self.mean_, self.precision_)
        diff = emb.flatten(2).permute(2, 0, 1) - mean.unsqueeze(1)  # (P, B, d)
        squared = ((diff @ precision) * diff).sum(dim=2).clamp(min=0)
        distance = squared.sqrt().T.reshape(-1, 1, h, w)
        return -to_image(distance, tuple(x.shape[-2:]), self.params.blur_sigma)
