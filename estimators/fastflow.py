"""``fastflow`` mapper: FastFlow (Yu et al., "FastFlow: Unsupervised Anomaly Detection and
Localization via 2D Normalizing Flows", 2021) on the classifier's own conv features.

Each chosen conv map of the frozen classifier is standardised per channel (training mean and
standard deviation, in place of the paper's layer norm) and passed through its own 2-D
normalizing flow: ``flow_steps`` affine coupling blocks whose subnets are 3×3 convs (conv →
ReLU → conv), the channel halves alternating between blocks, with the paper's soft clamp of
the log-scale (α·tanh(s/α), α = 2). Trained on ID images by maximum likelihood under a
standard normal. Competency = the per-position log-likelihood of each map (log N(z; 0, I) +
log|det J| at that position, divided by the map's channels so that maps of different width
weigh alike), upsampled to the image and averaged over the maps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from parce_bench.estimators._regional import (
    FEATURE_BATCH,
    feature_pyramid,
    image_batches,
    load_network,
    network_state,
    per_frame,
    seeded,
    to_image,
    train_network,
)
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.params import bounded, one_of

#: The classifier's conv maps (1-based, as the config names them) and their channels.
LAYER_CHANNELS = {1: 32, 2: 64, 3: 64}
#: The soft clamp of the coupling's log-scale (FrEIA's AllInOneBlock default, as FastFlow).
CLAMP = 2.0


class Coupling(nn.Module):
    """Affine coupling: one channel half scales and shifts the other (``flip`` swaps them)."""

    def __init__(self, channels: int, hidden: int, flip: bool) -> None:
        super().__init__()
        self.flip = flip
        self.keep = channels // 2 if not flip else channels - channels // 2
        changed = channels - self.keep
        self.subnet = nn.Sequential(
            nn.Conv2d(self.keep, hidden, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(hidden, 2 * changed, 3, padding=1),
        )
        # start at the identity map: the flow begins as the standardised features
        nn.init.zeros_(self.subnet[-1].weight)
        nn.init.zeros_(self.subnet[-1].bias)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(z, log|det J|)`` with the log-determinant per position ``(B, h, w)``."""
        if self.flip:
            changed, kept = x[:, : x.shape[1] - self.keep], x[:, x.shape[1] - self.keep :]
        else:
            kept, changed = x[:, : self.keep], x[:, self.keep :]
        log_scale, shift = self.subnet(kept).chunk(2, dim=1)
        log_scale = CLAMP * torch.tanh(log_scale / CLAMP)
        changed = changed * torch.exp(log_scale) + shift
        out = torch.cat([changed, kept], dim=1) if self.flip else torch.cat([kept, changed], dim=1)
        return out, log_scale.sum(dim=1)


class Flow(nn.Module):
    """A stack of coupling blocks with alternating channel split."""

    def __init__(self, channels: int, steps: int, hidden_ratio: float) -> None:
        super().__init__()
        hidden = max(1, int(round(channels * hidden_ratio)))
        self.blocks = nn.ModuleList(Coupling(channels, hidden, i % 2 == 1) for i in range(steps))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Per-position log-likelihood ``(B, h, w)`` under the flow."""
        log_det = x.new_zeros(x.shape[0], *x.shape[2:])
        for block in self.blocks:
            x, step = block(x)
            log_det = log_det + step
        log_normal = -0.5 * x.pow(2).sum(dim=1) - 0.5 * x.shape[1] * math.log(2 * math.pi)
        return log_normal + log_det


@dataclass
class FastflowParams:
    """Attributes:
    layers: which of the classifier's conv maps get a flow ("layer2+layer3": the second and
        third).
    flow_steps: coupling blocks per flow (8 in the paper for ResNet18; 4 here, to fit the fit
        into a few CPU minutes at 96×128 with two maps; at most 64).
    hidden_ratio: subnet width as a multiple of the map's channels (1.0 in the paper).
    epochs: passes over the training images (the paper: 500 over an MVTec category's few
        hundred images; our CPU budget allows 2 over 4000 frames; at most 1000).
    batch_size: images per step (32 in the paper; at most 4096).
    learning_rate: Adam step (0.001 in the paper, weight decay 1e-5).
    blur_sigma: Gaussian blur of the map in pixels at 240×320 (0 = none; the paper none).
    min_steps: at least this many optimizer steps, with more passes over a small training
        set (200: where the ID training loss levels off on the quick profile; the default
        profile's epochs give more; at most 100,000).
    seed: seeds the initialisation and the shuffling.
    """

    # "+"-joined names: a comma would make a Hydra sweep and a bare digit an int
    layers: str = one_of(
        "layer2+layer3",
        (
            "layer1",
            "layer2",
            "layer3",
            "layer1+layer2",
            "layer2+layer3",
            "layer1+layer2+layer3",
        ),
    )
    flow_steps: int = bounded(4, ge=1, le=64)
    hidden_ratio: float = bounded(1.0, gt=0.0, le=16.0)
    epochs: int = bounded(2, ge=1, le=1000)
    batch_size: int = bounded(32, ge=1, le=4096)
    learning_rate: float = bounded(1e-3, gt=0.0, le=10.0)
    blur_sigma: float = bounded(0.0, ge=0.0, le=50.0)
    min_steps: int = bounded(200, ge=0, le=100_000)
    seed: int = bounded(0, ge=0, lt=2**32)


class FastflowMap(RegionalMapper):
    """Per-position log-likelihood of the classifier's conv features under 2-D flows."""

    Params = FastflowParams

    @property
    def _layers(self) -> list[int]:
        return [int(name.removeprefix("layer")) for name in self.params.layers.split("+")]

    def _build(self) -> nn.ModuleList:
        p = self.params
        return nn.ModuleList(
            Flow(LAYER_CHANNELS[layer], p.flow_steps, p.hidden_ratio) for layer in self._layers
        )

    def _standardised(self, x: torch.Tensor) -> list[torch.Tensor]:
        maps = feature_pyramid(self.models_.classifier, x)
        return [
            (maps[layer - 1] - mean[None, :, None, None]) / std[None, :, None, None]
            for layer, mean, std in zip(self._layers, self.mean_, self.std_, strict=True)
        ]

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        p = self.params
        # per-channel mean and standard deviation of each chosen map over the training set
        sums = [
            torch.zeros(LAYER_CHANNELS[layer], dtype=torch.float64, device=self.device)
            for layer in self._layers
        ]
        squares = [torch.zeros_like(s) for s in sums]
        count = [0] * len(sums)
        for _, batch in image_batches(train.images, FEATURE_BATCH, None, self.device):
            maps = feature_pyramid(models.classifier, batch)
            for i, layer in enumerate(self._layers):
                values = maps[layer - 1].double().transpose(0, 1).flatten(1)
                sums[i] += values.sum(1)
                squares[i] += values.pow(2).sum(1)
                count[i] += values.shape[1]
        self.mean_ = [(s / n).float() for s, n in zip(sums, count, strict=True)]
        # a channel that never fires (a dead ReLU) keeps a unit scale rather than 0
        self.std_ = [
            (q / n - (s / n) ** 2).clamp(min=0).sqrt().float().clamp(min=1e-3)
            for s, q, n in zip(sums, squares, count, strict=True)
        ]
        with seeded(p.seed):
            flows = self._build().to(self.device)
        optimizer = torch.optim.Adam(flows.parameters(), lr=p.learning_rate, weight_decay=1e-5)

        def loss(batch: torch.Tensor, index: np.ndarray, rng: np.random.Generator):
            maps = self._standardised(batch)
            # negative log-likelihood per channel and position, averaged (the paper's loss)
            return sum(-(flow(m) / m.shape[1]).mean() for flow, m in zip(flows, maps, strict=True))

        self.history_ = train_network(
            flows,
            train.images,
            loss,
            p,
            optimizer=optimizer,
            desc="fastflow",
        )
        self.flows_ = flows

    def get_state(self) -> dict:
        return {**super().get_state(), "flows_": network_state(self.flows_)}

    def set_state(self, state: dict) -> None:
        state = dict(state)
        weights = state.pop("flows_")
        super().set_state(state)
        self.flows_ = load_network(self._build(), weights, self.device)

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        return per_frame(self._map_frames, x)

    def _map_frames(self, x: torch.Tensor) -> torch.Tensor:
        size = tuple(x.shape[-2:])
        maps = self._standardised(x)
        likelihoods = [
            to_image(flow(m) / m.shape[1], size) for flow, m in zip(self.flows_, maps, strict=True)
        ]
        return to_image((sum(likelihoods) / len(likelihoods)).float(), size, self.params.blur_sigma)
