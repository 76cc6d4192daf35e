"""``reverse_distillation`` mapper: Reverse Distillation (Deng & Li, "Anomaly Detection via
Reverse Distillation from One-Class Embedding", CVPR 2022) with the classifier as teacher.

The frozen classifier (teacher) gives three conv maps (1/2, 1/4, 1/8 of the image). The
one-class bottleneck embedding (OCBE) fuses them: strided convs bring the first two to the
third's resolution (multi-scale feature fusion), a strided conv block squeezes the
concatenation into a compact embedding at 1/16 (one-class embedding). A decoder (the student)
mirrors the teacher with transposed convs and must reconstruct each teacher map from that
embedding only; OCBE and decoder train together on ID images with loss Σ_layers mean
(1 − cosine similarity). Competency = −Σ_layers (1 − cos) maps, upsampled to the image and
Gaussian-blurred (σ = 4 px at 240×320, as in the paper).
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
from parce_bench.params import bounded

#: The teacher's channels (the classifier's conv stack: 32, 64, 64).
TEACHER_CHANNELS = (32, 64, 64)


def _block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    """3×3 conv → batch norm → ReLU (the paper's ResNet blocks, one conv deep)."""
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(),
    )


def _up(c_in: int, c_out: int) -> nn.Sequential:
    """Transposed conv doubling the resolution → batch norm → ReLU, then a 3×3 block."""
    return nn.Sequential(
        nn.ConvTranspose2d(c_in, c_out, 2, stride=2, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(),
        _block(c_out, c_out),
    )


class OneClassBottleneck(nn.Module):
    """Multi-scale feature fusion of the teacher's maps, then a one-class embedding at half
    the third map's resolution."""

    def __init__(self, embedding: int) -> None:
        super().__init__()
        c1, c2, c3 = TEACHER_CHANNELS
        self.down1 = nn.Sequential(_block(c1, c3, stride=2), _block(c3, c3, stride=2))
        self.down2 = _block(c2, c3, stride=2)
        self.embed = nn.Sequential(
            _block(3 * c3, embedding, stride=2), _block(embedding, embedding)
        )

    def forward(self, maps: list[torch.Tensor]) -> torch.Tensor:
        first, second, third = maps
        return self.embed(torch.cat([self.down1(first), self.down2(second), third], dim=1))


class Decoder(nn.Module):
    """The student: from the embedding back up to each teacher map's shape (deepest first)."""

    def __init__(self, embedding: int) -> None:
        super().__init__()
        c1, c2, c3 = TEACHER_CHANNELS
        self.up3, self.up2, self.up1 = _up(embedding, c3), _up(c3, c2), _up(c2, c1)
        # a final 1×1 conv without ReLU: the cosine compares directions, which a ReLU
        # output could only reach in the positive orthant
        self.out1, self.out2, self.out3 = (nn.Conv2d(c, c, 1) for c in (c1, c2, c3))

    def forward(self, code: torch.Tensor, sizes: list[torch.Size]) -> list[torch.Tensor]:
        """Reconstructions of the teacher maps, whose (h, w) are ``sizes`` (first to third)."""
        third = _fit_size(self.up3(code), sizes[2])
        second = _fit_size(self.up2(third), sizes[1])
        first = _fit_size(self.up1(second), sizes[0])
        return [self.out1(first), self.out2(second), self.out3(third)]


def _fit_size(x: torch.Tensor, size: torch.Size) -> torch.Tensor:
    """``x`` resized to ``size`` where a stride-2 round trip lost a row or column (an image
    side that is a multiple of 8 but not of 16)."""
    if tuple(x.shape[-2:]) == tuple(size):
        return x
    return F.interpolate(x, size=tuple(size), mode="bilinear", align_corners=False)


class Student(nn.Module):
    """OCBE + decoder: teacher maps → their reconstructions."""

    def __init__(self, embedding: int) -> None:
        super().__init__()
        self.bottleneck = OneClassBottleneck(embedding)
        self.decoder = Decoder(embedding)

    def forward(self, maps: list[torch.Tensor]) -> list[torch.Tensor]:
        return self.decoder(self.bottleneck(maps), [m.shape[-2:] for m in maps])


@dataclass
class ReverseDistillationParams:
    """Attributes:
    embedding: channels of the one-class embedding (the paper: 2048 for a WideResNet whose
        last map has 1024; twice our last map's 64 → 128; at most 4096).
    epochs: passes over the training images (the paper: 200 over an MVTec category's few
        hundred images, ~50,000 image steps; 3 over our 4000 frames, 12,000, is what fits a
        few CPU minutes at 96×128; at most 1000).
    batch_size: images per step (16 in the paper; 32 here, fewer and larger steps being
        faster on a CPU; at most 4096).
    learning_rate: Adam step (0.005 in the paper, betas (0.5, 0.999)).
    blur_sigma: Gaussian blur of the map in pixels at 240×320 (0 = none).
    min_steps: at least this many optimizer steps, with more passes over a small training
        set (200: where the ID training loss levels off on the quick profile; the default
        profile's epochs give more; at most 100,000).
    seed: seeds the initialisation and the shuffling.
    """

    embedding: int = bounded(128, ge=1, le=4096)
    epochs: int = bounded(3, ge=1, le=1000)
    batch_size: int = bounded(32, ge=2, le=4096)
    learning_rate: float = bounded(0.005, gt=0.0, le=10.0)
    blur_sigma: float = bounded(4.0, ge=0.0, le=MAX_BLUR_SIGMA)
    min_steps: int = bounded(200, ge=0, le=100_000)
    seed: int = bounded(0, ge=0, lt=2**32)


def _distances(teacher: list[torch.Tensor], student: list[torch.Tensor]) -> list[torch.Tensor]:
    """Per-layer maps ``(B, h, w)`` of 1 − cosine similarity over channels."""
    pairs = zip(teacher, student, strict=True)
    return [1 - F.cosine_similarity(t, s, dim=1, eps=1e-6) for t, s in pairs]


class ReverseDistillationMap(RegionalMapper):
    """Negative discrepancy between the teacher's maps and their reconstruction from a
    one-class embedding."""

    Params = ReverseDistillationParams

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        p = self.params
        if len(train) < 2:
            raise ValueError("reverse_distillation needs at least 2 training images.")
        with seeded(p.seed):
            student = Student(p.embedding).to(self.device)
        optimizer = torch.optim.Adam(student.parameters(), lr=p.learning_rate, betas=(0.5, 0.999))

        def loss(batch: torch.Tensor, index: np.ndarray, rng: np.random.Generator):
            teacher = feature_pyramid(models.classifier, batch)
            return sum(d.mean() for d in _distances(teacher, student(teacher)))

        self.history_ = train_network(
            student,
            train.images,
            loss,
            p,
            optimizer=optimizer,
            desc="reverse distillation",
            min_batch=2,  # batch norm cannot train on one image (a last short batch)
        )
        self.student_ = student

    def get_state(self) -> dict:
        return {**super().get_state(), "student_": network_state(self.student_)}

    def set_state(self, state: dict) -> None:
        state = dict(state)
        student = Student(self.params.embedding)
        self.student_ = load_network(student, state.pop("student_"), self.device)
        super().set_state(state)

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        teacher = feature_pyramid(self.models_.classifier, x)
        size = tuple(x.shape[-2:])
        distance = sum(to_image(d, size) for d in _distances(teacher, self.student_(teacher)))
        return -to_image(distance.float(), size, self.params.blur_sigma)
