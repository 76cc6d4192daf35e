"""``reconstruction`` mapper: per-pixel autoencoder error, the simplest regional baseline.

Competency = −(squared reconstruction error averaged over channels), average-pooled over a
small window so single noisy pixels do not dominate (not probabilistic).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.params import bounded
from parce_bench.smoothing import smooth_map, smoothing_window


@dataclass
class ReconstructionParams:
    """Attributes: error_window: the window (a fraction of the image height; 0 = none) the
    squared error is averaged over: part of this baseline's score, so one noisy pixel does not
    decide it; a planner smooths the map it reads on its own."""

    error_window: float = bounded(0.05, ge=0.0, le=1.0)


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
        if self.params.error_window == 0:
            return -error
        kernel = smoothing_window(self.params.error_window, error.shape[1])
        return -smooth_map(error.cpu().numpy(), kernel, "average", border="inside")
