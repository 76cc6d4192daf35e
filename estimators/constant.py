"""``none``: constant full competency — what a planner without competency awareness sees."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from parce_bench.interfaces import OverallEstimator, RegionalMapper
from parce_bench.params import bounded


@dataclass
class ConstantParams:
    """Attributes: value: the competency every image (pixel) gets, in [0, 1]."""

    value: float = bounded(1.0, ge=0.0, le=1.0)


class ConstantCompetency(OverallEstimator):
    """Every image gets competency ``value`` (no model, no fit)."""

    Params = ConstantParams
    probabilistic: ClassVar[bool] = True
    requires_fit: ClassVar[bool] = False

    def _score(self, x: torch.Tensor) -> torch.Tensor:
        return torch.full((x.shape[0],), self.params.value, dtype=torch.float64, device=x.device)


class ConstantMap(RegionalMapper):
    """Every pixel gets competency ``value`` (no model, no fit)."""

    Params = ConstantParams
    probabilistic: ClassVar[bool] = True
    requires_fit: ClassVar[bool] = False

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        return torch.full(
            (x.shape[0], x.shape[2], x.shape[3]),
            self.params.value,
            dtype=torch.float64,
            device=x.device,
        )
