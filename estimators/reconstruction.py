"""``reconstruction`` mapper: per-pixel autoencoder error, the simplest regional baseline.

Competency = −(squared reconstruction error averaged over channels), average-pooled over a
small window so single noisy pixels do not dominate (not probabilistic).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from parce_bench.data import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.smoothing import smooth_map, smoothing_window


@dataclass
class ReconstructionParams:
    """Attributes: smoothing_kernel: average-pooling window as a fraction of the height
    (0 = none)."""

    smoothing_kernel: float = 0.05

    def __post_init__(self) -> None:
        if not 0 <= self.smoothing_kernel <= 1:
            raise ValueError(f"smoothing_kernel must be in [0, 1], got {self.smoothing_kernel}.")


class ReconstructionMap(RegionalMapper):
    """Negative per-pixel autoencoder error."""

    Params = ReconstructionParams

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        if models is None or models.autoencoder is None:
            raise ValueError(
                "The reconstruction mapper needs PerceptionModels with an autoencoder."
            )

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        error = (self.models_.autoencoder(x) - x).pow(2).mean(dim=1).double()
        if self.params.smoothing_kernel == 0:
            return -error
        kernel = smoothing_window(self.params.smoothing_kernel, error.shape[1])
        return -smooth_map(error.numpy(), kernel, "average", border="inside")
