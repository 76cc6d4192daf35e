"""``stfpm`` mapper: Student–Teacher Feature Pyramid Matching (Wang et al., "Student-Teacher
Feature Pyramid Matching for Anomaly Detection", BMVC 2021) with the classifier as teacher.

The teacher is the frozen classifier; its three conv maps are the pyramid. The student has
the same conv stack layout, randomly initialised (seeded), and learns on ID training images to
reproduce the teacher's maps: loss = Σ_layers mean over positions of ½‖t̂ − ŝ‖² with t̂, ŝ the
channel-normalised features (= 1 − cosine similarity). Competency = −Σ_layers (1 − cos) maps,
each upsampled to the image (the paper multiplies the layers' maps; a sum keeps a layer that
agrees perfectly from zeroing the others), then Gaussian-blurred (σ = 4 px at 240×320).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from parce_bench.estimators._regional import (
    MAX_BLUR_SIGMA,
    feature_pyramid,
    load_network,
    network_state,
    seeded,
    to_image,
    train_network,
)
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.models import _conv_stack
from parce_bench.params import bounded


@dataclass
class StfpmParams:
    """Attributes:
    epochs: passes over the training images (the paper: 100 over an MVTec category's few
        hundred images, ~25,000 image steps; 5 over our 4000 frames, 20,000, fits a few CPU
        minutes at 96×128; at most 1000).
    batch_size: images per step (32 in the paper; at most 4096).
    learning_rate: SGD step (0.4 in the paper, for a ResNet with batch norm; our student has
        none and takes Adam at 1e-3, see docs/regional_baselines.md).
    blur_sigma: Gaussian blur of the map in pixels at 240×320 (0 = none).
    min_steps: at least this many optimizer steps, with more passes over a small training
        set (200: where the ID training loss levels off on the quick profile; the default
        profile's epochs give more; at most 100,000).
    seed: seeds the student's initialisation and the shuffling.
    """

    epochs: int = bounded(5, ge=1, le=1000)
    batch_size: int = bounded(32, ge=1, le=4096)
    learning_rate: float = bounded(1e-3, gt=0.0, le=10.0)
    blur_sigma: float = bounded(4.0, ge=0.0, le=MAX_BLUR_SIGMA)
    min_steps: int = bounded(200, ge=0, le=100_000)
    seed: int = bounded(0, ge=0, lt=2**32)


class Student(nn.Module):
    """The classifier's conv stack layout; ``forward`` returns its three maps after ReLU."""

    def __init__(self) -> None:
        super().__init__()
        self.convs = _conv_stack()

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        maps = []
        for layer in self.convs:
            x = layer(x)
            if isinstance(layer, nn.ReLU):
                maps.append(x)
        return maps


def cosine_distances(
    teacher: list[torch.Tensor], student: list[torch.Tensor]
) -> list[torch.Tensor]:
    """Per-layer maps ``(B, h, w)`` of 1 − cosine similarity over channels."""
    pairs = zip(teacher, student, strict=True)
    return [1 - F.cosine_similarity(t, s, dim=1, eps=1e-6) for t, s in pairs]


class StfpmMap(RegionalMapper):
    """Negative student–teacher feature discrepancy (Σ over layers of 1 − cosine)."""

    Params = StfpmParams

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        p = self.params
        with seeded(p.seed):
            student = Student().to(self.device)
        optimizer = torch.optim.Adam(student.parameters(), lr=p.learning_rate)

        def loss(batch: torch.Tensor, index: np.ndarray, rng: np.random.Generator):
            teacher = feature_pyramid(models.classifier, batch)
            return sum(d.mean() for d in cosine_distances(teacher, student(batch)))

        self.history_ = train_network(
            student,
            train.images,
            loss,
            p,
            optimizer=optimizer,
            desc="stfpm student",
        )
        self.student_ = student

    def get_state(self) -> dict:
        return {**super().get_state(), "student_": network_state(self.student_)}

    def set_state(self, state: dict) -> None:
        state = dict(state)
        self.student_ = load_network(Student(), state.pop("student_"), self.device)
        super().set_state(state)

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        teacher = feature_pyramid(self.models_.classifier, x)
        size = tuple(x.shape[-2:])
        distance = sum(to_image(d, size) for d in cosine_distances(teacher, self.student_(x)))
        return -to_image(distance.float(), size, self.params.blur_sigma)
