"""``draem`` mapper: DRAEM (Zavrtanik et al., "DRAEM – A discriminatively trained
reconstruction embedding for surface anomaly detection", ICCV 2021), small enough for a CPU.

Two networks trained together on ID images with synthetic anomalies:

* the reconstructive sub-network — the project's :class:`~parce_bench.models.Autoencoder`
  layout, initialised from the trained ``models.autoencoder`` weights (``init="autoencoder"``,
  the default: it already reconstructs ID frames, so the short CPU training only has to teach
  it to remove anomalies) or from a seeded random initialisation (``init="scratch"``) — learns
  to map an image with a synthetic anomaly back to the clean image (L2 + SSIM loss);
* the discriminative sub-network — a three-level U-Net with batch norm — sees the augmented
  image and its reconstruction side by side and segments the anomaly (focal loss, γ = 2).

Synthetic anomalies as in the paper: a Perlin noise map at a random lattice scale,
thresholded at 0.5, is the mask; inside it a texture is blended in with a random opacity
(I_a = (1 − M)·I + (1 − β)·M·A + β·M·I, β ~ U[0, 0.8]); half the training images get none.
The paper's textures come from the DTD texture dataset; here (no external data) they are
*other training images* of the batch with three random photometric augmentations (gamma,
per-channel gain, solarize, posterize, invert), or smooth colour noise, with equal chance.
Competency = −(the discriminative network's anomaly probability) per pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from parce_bench.estimators._regional import (
    load_network,
    network_state,
    seeded,
    train_network,
)
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels, RegionalMapper
from parce_bench.models import Autoencoder
from parce_bench.params import bounded, one_of

#: Share of training images left without a synthetic anomaly (the paper's 0.5).
CLEAN_SHARE = 0.5
#: Largest texture opacity β (the paper draws β ~ U[0, 0.8]).
MAX_BETA = 0.8
#: Focal loss exponent (the paper's γ = 2).
FOCAL_GAMMA = 2.0


def perlin_noise(height: int, width: int, cells: tuple[int, int], rng: np.random.Generator):
    """2-D Perlin gradient noise ``(height, width)`` in about [−0.7, 0.7] with ``cells``
    (rows, columns) lattice cells across the image."""
    ry, rx = cells
    angles = rng.uniform(0, 2 * np.pi, (ry + 1, rx + 1))
    gradients = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    y = np.linspace(0, ry, height, endpoint=False)[:, None] * np.ones((1, width))
    x = np.linspace(0, rx, width, endpoint=False)[None, :] * np.ones((height, 1))
    y0, x0 = y.astype(int), x.astype(int)
    fy, fx = y - y0, x - x0

    def corner(dy: int, dx: int) -> np.ndarray:
        g = gradients[y0 + dy, x0 + dx]
        return g[..., 0] * (fy - dy) + g[..., 1] * (fx - dx)

    def fade(t: np.ndarray) -> np.ndarray:
        return 6 * t**5 - 15 * t**4 + 10 * t**3

    uy, ux = fade(fy), fade(fx)
    top = corner(0, 0) * (1 - ux) + corner(0, 1) * ux
    bottom = corner(1, 0) * (1 - ux) + corner(1, 1) * ux
    return top * (1 - uy) + bottom * uy


def perlin_mask(height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    """A binary anomaly mask: Perlin noise at a random scale (2^k cells per side, k in 0..3,
    the paper's 2^[0, 6) at 256×256 scaled to our smaller frames) above 0.5 of its range."""
    while True:
        cells = (2 ** int(rng.integers(0, 4)), 2 ** int(rng.integers(0, 4)))
        noise = perlin_noise(height, width, cells, rng)
        mask = noise > 0.5 * np.abs(noise).max()
        if mask.any():
            return mask


def _augment_texture(texture: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Three of five photometric changes (the paper's imgaug set, without the ones needing
    PIL), so the texture of another ID frame looks unlike any ID frame."""
    changes = rng.choice(5, 3, replace=False)
    for change in changes:
        if change == 0:  # gamma contrast
            texture = texture ** rng.uniform(0.5, 2.0)
        elif change == 1:  # per-channel gain: shifts hue and saturation of grey terrain
            texture = np.clip(texture * rng.uniform(0.3, 1.7, 3), 0, 1)
        elif change == 2:  # solarize
            threshold = rng.uniform(0.3, 0.9)
            texture = np.where(texture > threshold, 1 - texture, texture)
        elif change == 3:  # posterize to 2–4 bits
            levels = 2 ** int(rng.integers(2, 5))
            texture = np.floor(texture * levels) / levels
        else:  # invert
            texture = 1 - texture
    return texture


def _colour_noise(height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    """Smooth random colour noise: a coarse random colour grid, bilinearly upsampled."""
    coarse = torch.from_numpy(rng.random((1, 3, 4, 6), dtype=np.float32))
    fine = F.interpolate(coarse, size=(height, width), mode="bilinear", align_corners=False)
    return fine[0].permute(1, 2, 0).numpy()


def synthetic_anomalies(
    images: np.ndarray, source: str, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``(augmented, masks)``: float images ``(B, H, W, 3)`` in [0, 1] with synthetic
    anomalies and their masks ``(B, H, W)``; ``images`` are float in [0, 1]."""
    b, h, w, _ = images.shape
    augmented, masks = images.copy(), np.zeros((b, h, w), dtype=np.float32)
    for i in range(b):
        if rng.random() < CLEAN_SHARE:
            continue
        mask = perlin_mask(h, w, rng)
        use_image = source == "images" or (source == "both" and rng.random() < 0.5)
        if use_image and b > 1:
            other = (i + 1 + int(rng.integers(b - 1))) % b  # another frame of the batch
            texture = _augment_texture(images[other], rng)
        else:
            texture = _colour_noise(h, w, rng)
        beta = rng.uniform(0, MAX_BETA)
        blended = (1 - beta) * texture + beta * images[i]
        augmented[i] = np.where(mask[..., None], blended, images[i])
        masks[i] = mask
    return augmented, masks


def _double_conv(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(),
    )


class Discriminator(nn.Module):
    """A three-level U-Net: (image, reconstruction) → 2 logits (normal, anomalous) per pixel.

    The paper's has six levels from 64 channels; three from ``base`` channels fit our frames
    (the coarsest level is 1/4 of the image) and a CPU.
    """

    def __init__(self, base: int) -> None:
        super().__init__()
        self.enc1 = _double_conv(6, base)
        self.enc2 = _double_conv(base, 2 * base)
        self.enc3 = _double_conv(2 * base, 4 * base)
        self.up2 = nn.ConvTranspose2d(4 * base, 2 * base, 2, stride=2)
        self.dec2 = _double_conv(4 * base, 2 * base)
        self.up1 = nn.ConvTranspose2d(2 * base, base, 2, stride=2)
        self.dec1 = _double_conv(2 * base, base)
        self.out = nn.Conv2d(base, 2, 1)

    def forward(self, image: torch.Tensor, reconstruction: torch.Tensor) -> torch.Tensor:
        first = self.enc1(torch.cat([image, reconstruction], dim=1))
        second = self.enc2(F.max_pool2d(first, 2))
        third = self.enc3(F.max_pool2d(second, 2))
        second = self.dec2(torch.cat([self.up2(third), second], dim=1))
        first = self.dec1(torch.cat([self.up1(second), first], dim=1))
        return self.out(first)


def ssim(a: torch.Tensor, b: torch.Tensor, window: int = 11, sigma: float = 1.5) -> torch.Tensor:
    """Mean structural similarity of two image batches in [0, 1] (Gaussian window, as the
    paper's SSIM loss)."""
    coords = torch.arange(window, dtype=a.dtype, device=a.device) - window // 2
    g = torch.exp(-(coords**2) / (2 * sigma**2))
    g = (g / g.sum())[:, None] * (g / g.sum())[None, :]
    kernel = g.expand(a.shape[1], 1, window, window).contiguous()

    def blur(x: torch.Tensor) -> torch.Tensor:
        x = F.pad(x, [window // 2] * 4, mode="reflect")
        return F.conv2d(x, kernel, groups=a.shape[1])

    mu_a, mu_b = blur(a), blur(b)
    var_a = blur(a * a) - mu_a**2
    var_b = blur(b * b) - mu_b**2
    cov = blur(a * b) - mu_a * mu_b
    c1, c2 = 0.01**2, 0.03**2
    value = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / (
        (mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2)
    )
    return value.mean()


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Focal loss (γ = 2) of 2-class logits ``(B, 2, H, W)`` against a 0/1 mask ``(B, H, W)``."""
    log_p = F.log_softmax(logits, dim=1).gather(1, target.long()[:, None]).squeeze(1)
    return (-((1 - log_p.exp()) ** FOCAL_GAMMA) * log_p).mean()


@dataclass
class DraemParams:
    """Attributes:
    init: the reconstructive network starts from the trained autoencoder ("autoencoder") or
        from a seeded random initialisation ("scratch").
    texture_source: what fills a synthetic anomaly: other training images ("images"),
        colour noise ("noise"), or either with equal chance ("both").
    base_channels: width of the U-Net's first level (64 in the paper; at most 512).
    epochs: passes over the training images (the paper: 700 over an MVTec category's few
        hundred images; our CPU budget allows 2 over 4000 frames; at most 1000).
    batch_size: images per step (8 in the paper; 16 here, faster on a CPU; at most 4096).
    learning_rate: Adam step for both networks (1e-4 in the paper).
    min_steps: at least this many optimizer steps, with more passes over a small training
        set (200: where the ID training loss levels off on the quick profile; the default
        profile's epochs give more; at most 100,000).
    seed: seeds the initialisation, the synthetic anomalies and the shuffling.
    """

    init: str = one_of("autoencoder", ("autoencoder", "scratch"))
    texture_source: str = one_of("both", ("both", "images", "noise"))
    base_channels: int = bounded(8, ge=1, le=512)
    epochs: int = bounded(2, ge=1, le=1000)
    batch_size: int = bounded(16, ge=2, le=4096)
    learning_rate: float = bounded(1e-4, gt=0.0, le=10.0)
    min_steps: int = bounded(200, ge=0, le=100_000)
    seed: int = bounded(0, ge=0, lt=2**32)


class DraemMap(RegionalMapper):
    """Negative per-pixel anomaly probability of a discriminative network trained on
    synthetic anomalies beside a reconstructive one."""

    Params = DraemParams

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        p = self.params
        size = tuple(train.images.shape[1:3])
        with seeded(p.seed):
            reconstructive = Autoencoder(size).to(self.device)
            discriminative = Discriminator(p.base_channels).to(self.device)
        if p.init == "autoencoder":
            if models.autoencoder is None:
                raise ValueError(
                    "draem init='autoencoder' needs PerceptionModels with an autoencoder "
                    "(or set init='scratch')."
                )
            reconstructive.load_state_dict(models.autoencoder.state_dict())
        both = nn.ModuleList([reconstructive, discriminative])
        optimizer = torch.optim.Adam(both.parameters(), lr=p.learning_rate)

        def loss(batch: torch.Tensor, index: np.ndarray, rng: np.random.Generator):
            # the synthetic anomalies are drawn in numpy, on the CPU
            clean = batch.permute(0, 2, 3, 1).cpu().numpy()
            augmented, masks = synthetic_anomalies(clean, p.texture_source, rng)
            augmented = torch.from_numpy(augmented).permute(0, 3, 1, 2).contiguous()
            augmented, masks = augmented.to(batch.device), torch.from_numpy(masks).to(batch.device)
            reconstruction = reconstructive(augmented)
            reconstruction_loss = F.mse_loss(reconstruction, batch) + (
                1 - ssim(reconstruction, batch)
            )
            logits = discriminative(augmented, reconstruction)
            return reconstruction_loss + focal_loss(logits, masks)

        self.history_ = train_network(
            both,
            train.images,
            loss,
            p,
            optimizer=optimizer,
            desc="draem",
            min_batch=2,  # batch norm cannot train on one image (a last short batch)
        )
        self.reconstructive_, self.discriminative_ = reconstructive, discriminative
        self.image_size_ = np.array(size)  # the autoencoder's layout depends on it

    def get_state(self) -> dict:
        return {
            **super().get_state(),
            "reconstructive_": network_state(self.reconstructive_),
            "discriminative_": network_state(self.discriminative_),
        }

    def set_state(self, state: dict) -> None:
        state = dict(state)
        size = tuple(int(v) for v in state["image_size_"])
        self.reconstructive_ = load_network(
            Autoencoder(size), state.pop("reconstructive_"), self.device
        )
        self.discriminative_ = load_network(
            Discriminator(self.params.base_channels), state.pop("discriminative_"), self.device
        )
        super().set_state(state)

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        reconstruction = self.reconstructive_(x)
        probability = torch.softmax(self.discriminative_(x, reconstruction), dim=1)[:, 1]
        return -probability.double()
