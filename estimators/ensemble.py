"""``ensemble``: deep ensemble of M classifiers (Lakshminarayanan et al.), written here.

pytorch-ood has no deep ensemble. Member 0 is the shared classifier; members 1..M-1 are
trained at fit time with their own seeds on the same training split (early stopping on the
holdout loss). Competency = max of the members' mean softmax.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from parce_bench.imageset import ImageSet
from parce_bench.interfaces import OverallEstimator, PerceptionModels
from parce_bench.models import Classifier
from parce_bench.params import bounded
from parce_bench.training import TrainConfig, train_classifier


@dataclass
class EnsembleParams:
    """Attributes:
    members: M, the number of classifiers (the shared one included).
    epochs, batch_size, patience: training of the extra members.
    seed: seed of member 1 (member m gets seed + m - 1).
    """

    members: int = bounded(5, ge=1, le=100)
    epochs: int = bounded(10, ge=1, le=10_000)
    batch_size: int = bounded(64, ge=1, le=65_536)
    patience: int = bounded(3, ge=1, le=10_000)
    seed: int = bounded(1000, ge=0, lt=2**32)


class EnsembleEstimator(OverallEstimator):
    """Max of the mean softmax of M independently trained classifiers."""

    Params = EnsembleParams
    probabilistic: ClassVar[bool] = True

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        p = self.params
        self.member_states_ = [
            train_classifier(
                train,
                holdout,
                TrainConfig(p.epochs, p.batch_size, p.patience, seed=p.seed + m),
                self.device,
            ).state_dict()
            for m in range(p.members - 1)
        ]
        self._build()

    def _build(self) -> None:
        size = self.models_.image_size
        self._members = [self.models_.classifier]
        for state in self.member_states_:
            member = Classifier(len(self.models_.class_names), size)
            member.load_state_dict(state)
            self._members.append(member.to(self.device).eval())

    def set_state(self, state: dict) -> None:
        super().set_state(state)
        self._build()

    def _score(self, x: torch.Tensor) -> torch.Tensor:
        probs = torch.stack([member(x).double().softmax(dim=1) for member in self._members])
        return probs.mean(dim=0).max(dim=1).values
