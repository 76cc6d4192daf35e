"""Pieces shared by the feature-based regional baselines (patchcore, stfpm,
reverse_distillation, fastflow, draem, kde): the classifier's feature pyramid, map upsampling
and blur, seeded training loops and saving networks as state dicts.

Private to ``estimators/`` (the underscore): each baseline stays one file with one class and
its parameters; what they all need is written once here instead of six times.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from parce_bench.device import device_of
from parce_bench.images import to_tensor

#: Images per forward pass when a fit only reads features (no gradients).
FEATURE_BATCH = 128
#: Widest map blur (σ in pixels at 240×320): its kernel, 4σ each side, must fit in the image.
MAX_BLUR_SIGMA = 50.0


def feature_pyramid(classifier: nn.Module, x: torch.Tensor) -> list[torch.Tensor]:
    """The classifier's three conv maps (1/2, 1/4, 1/8 of the image), without gradients:
    the backbone is frozen in every baseline (it is the teacher, or the feature extractor)."""
    with torch.no_grad():
        return [m.detach() for m in classifier.feature_maps(x)]


def to_image(score: torch.Tensor, size: tuple[int, int], blur_sigma: float = 0.0) -> torch.Tensor:
    """A score map ``(B, 1, h, w)`` (or ``(B, h, w)``) bilinearly upsampled to the image and
    Gaussian-blurred with σ = ``blur_sigma`` pixels at 240×320, scaled with the image height
    (the papers blur at their resolution; the same blur covers the same share of our frame).
    Returns ``(B, H, W)`` float64."""
    if score.ndim == 3:
        score = score.unsqueeze(1)
    if tuple(score.shape[-2:]) != tuple(size):
        score = F.interpolate(score, size=size, mode="bilinear", align_corners=False)
    sigma = blur_sigma * size[0] / 240
    if sigma > 0:
        # imported on use: torchvision's import brings torch._dynamo, ~2 s of every start
        from torchvision.transforms.functional import gaussian_blur

        kernel = 2 * int(4 * sigma + 0.5) + 1
        score = gaussian_blur(score, [kernel, kernel], [sigma, sigma])
    return score.squeeze(1).double()


def image_batches(
    images: np.ndarray,
    batch_size: int,
    rng: np.random.Generator | None,
    device: torch.device | str = "cpu",
) -> Iterator[tuple[np.ndarray, torch.Tensor]]:
    """Minibatches ``(indices, float tensor on device)`` of uint8 images, shuffled when
    ``rng`` is given."""
    order = np.arange(len(images)) if rng is None else rng.permutation(len(images))
    for start in range(0, len(order), batch_size):
        index = order[start : start + batch_size]
        yield index, to_tensor(images[index]).to(device)


def train_network(
    net: nn.Module,
    images: np.ndarray,
    loss_fn: Callable[[torch.Tensor, np.ndarray, np.random.Generator], torch.Tensor],
    schedule: Any,
    *,
    optimizer: torch.optim.Optimizer,
    desc: str,
    min_batch: int = 1,
) -> list[float]:
    """Train ``net`` over ``images`` (uint8) as ``schedule`` (the method's parameters) says:
    ``epochs`` of ``batch_size`` shuffled by a generator seeded with ``seed``, and at least
    ``min_steps`` optimizer steps, so that a small training set gets more passes (the
    defaults' epochs are sized for the 4000-frame default profile; over the quick profile's
    few hundred frames they would leave a network near its initialisation).
    ``loss_fn(batch, indices, rng)`` returns the loss of one minibatch; a last batch smaller
    than ``min_batch`` is skipped (batch norm needs two). Returns the mean training loss of
    each epoch and leaves ``net`` in eval mode. The batches go to the device ``net`` is on.

    Deterministic on one thread: the shuffle and every random draw of ``loss_fn`` come from
    ``rng``, and the caller seeds torch (initialisation) inside :func:`seeded`.
    """
    batch_size = schedule.batch_size
    rng = np.random.default_rng(schedule.seed)
    history = []
    full, rest = divmod(len(images), batch_size)
    steps_per_epoch = max(full + int(rest >= min_batch), 1)
    epochs = max(schedule.epochs, -(-schedule.min_steps // steps_per_epoch))
    bar = tqdm(range(epochs), desc=desc, unit="epoch", leave=False)
    for _ in bar:
        net.train()
        total, count = 0.0, 0
        for index, batch in image_batches(images, batch_size, rng, device_of(net)):
            if len(index) < min_batch:
                continue
            optimizer.zero_grad()
            loss = loss_fn(batch, index, rng)
            if not torch.isfinite(loss):
                raise FloatingPointError(
                    f"{desc}: the training loss became {loss.item()} (a learning rate too high "
                    "for this data?)."
                )
            loss.backward()
            optimizer.step()
            total, count = total + loss.item() * len(index), count + len(index)
        history.append(total / max(count, 1))
        bar.set_postfix(loss=f"{history[-1]:.4f}")
    net.eval()
    return history


@contextmanager
def seeded(seed: int) -> Iterator[None]:
    """A context in which torch's global generator is seeded with ``seed`` and restored
    afterwards, so a fit neither depends on nor disturbs the caller's random state."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


def load_network(
    net: nn.Module, weights: dict[str, torch.Tensor], device: torch.device | str = "cpu"
) -> nn.Module:
    """``net`` with ``weights`` (a state dict as :meth:`Plugin.get_state` saved it), on
    ``device``, in eval."""
    net.load_state_dict(weights)
    return net.to(device).eval()


def network_state(net: nn.Module) -> dict[str, torch.Tensor]:
    """A network's state dict as plain cloned tensors (``weights_only`` loadable)."""
    return {key: value.detach().clone() for key, value in net.state_dict().items()}


def per_frame(fn: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """``fn`` on each frame of ``x`` alone, concatenated.

    Float32 convolutions pick their algorithm by batch size, so a frame's features differ in
    the last digits between a batch of one and a larger batch; scores that magnify such
    differences (a density in whitened coordinates, a flow's log-likelihood) would then
    depend on the batch. Frame by frame, a map is the same however it is batched (and a
    navigating robot maps one frame at a time anyway).
    """
    return torch.cat([fn(x[i : i + 1]) for i in range(x.shape[0])])
