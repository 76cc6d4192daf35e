"""PaRCE: probabilistic, reconstruction-based competency estimation (overall and regional).

Overall (registry name ``parce``)::

    ρ(X) = p_ĉ · Σ_c p_c · (1 − Φ((ℓ(X) − 2μ_c) / σ_c − z))

with p the classifier's softmax, ℓ the autoencoder's mean squared error over C×H×W, and
(μ_c, σ_c) the mean / std (ddof 0) of ℓ per **true** class on the holdout split. The 2μ_c
centre is the paper's (and the reference code's). z is fixed (by default: Φ⁻¹(0.95), the
paper's N = 95) or, with ``calibrate_z=True``, calibrated as the authors' later code does: a
grid over 0..5 (step 0.05) picks the z whose mean holdout score is closest to the
classifier's holdout accuracy. That rule has no solution when the classifier is
under-confident (its mean max softmax below its accuracy: every z is short of the accuracy
and the grid's end wins, where the score is nearly the max softmax alone), which depends on
the training, so it is not the default.

Regional (mapper ``parce``): each Felzenszwalb segment is inpainted and scored by the same
formula on its hole loss ℓ_s, without the p_ĉ factor; every pixel takes its segment's score.
``class_weights="uniform"`` replaces the frame's softmax p_c by 1/C (not the paper's).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np
import torch

from parce_bench.imageset import ImageSet
from parce_bench.interfaces import OverallEstimator, PerceptionModels, RegionalMapper
from parce_bench.params import bounded, one_of
from parce_bench.segmentation import (
    SegmenterParams,
    colour_segments,
    hole_error,
    masked_passes,
    one_per_segment,
    scaled_pixels,
    segment,
    segment_means,
)

#: Φ⁻¹(0.95): the paper's confidence value N = 95 as a z-score.
Z_95 = 1.6448536269514722
#: The calibration grid of the authors' later code.
Z_GRID = np.round(np.arange(0.0, 5.0 + 1e-9, 0.05), 2)
#: Images per forward pass when fitting (bounded memory).
FIT_BATCH = 128


def parce_probability(
    losses: torch.Tensor, probs: torch.Tensor, mu: torch.Tensor, sigma: torch.Tensor, z: float
) -> torch.Tensor:
    """Σ_c p_c · (1 − Φ((ℓ − 2μ_c)/σ_c − z)) for losses ``(N,)`` and probabilities ``(N, C)``."""
    standard = (losses[:, None] - 2.0 * mu[None, :]) / sigma[None, :] - z
    return (probs * (1.0 - torch.special.ndtr(standard))).sum(dim=1)


def parce_competency(
    losses: torch.Tensor, probs: torch.Tensor, mu: torch.Tensor, sigma: torch.Tensor, z: float
) -> torch.Tensor:
    """The overall score ρ = p_ĉ · :func:`parce_probability` (float64 in [0, 1])."""
    losses, probs = losses.double(), probs.double()
    return probs.max(dim=1).values * parce_probability(losses, probs, mu, sigma, z)


def class_statistics(
    losses: np.ndarray, labels: np.ndarray, class_names: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Per-class mean and std (ddof 0) of ``losses``; every class must occur."""
    mu, sigma = np.empty(len(class_names)), np.empty(len(class_names))
    for c, name in enumerate(class_names):
        own = losses[labels == c]
        if own.size == 0:
            raise ValueError(
                f"The holdout split has no samples of class {c} ('{name}'); PaRCE needs the "
                "loss distribution of every class."
            )
        mu[c], sigma[c] = own.mean(), own.std()
    # a constant loss (one sample) would divide by zero; a tiny floor keeps Φ well defined
    return mu, np.maximum(sigma, 1e-12)


def _require(models: PerceptionModels, net: str, who: str) -> torch.nn.Module:
    found = getattr(models, net, None) if models is not None else None
    if found is None:
        raise ValueError(f"{who} needs PerceptionModels with an {net}; got none.")
    return found


def _softmax(classifier: torch.nn.Module, x: torch.Tensor) -> torch.Tensor:
    return classifier(x).double().softmax(dim=1)


# --- overall ---------------------------------------------------------------------------
@dataclass
class ParceParams:
    """Attributes:
    z: the z-score of the confidence value (Φ⁻¹(0.95) for the paper's N = 95); used as is
        unless ``calibrate_z``.
    calibrate_z: pick z on the holdout split instead, as the authors' later code does: the
        z of the grid 0..5 (step 0.05) whose mean holdout score is closest to the
        classifier's holdout accuracy (warned when it ends on the grid's edge).
    """

    z: float = bounded(Z_95, ge=-100.0, le=100.0)
    calibrate_z: bool = False


class ParceOverall(OverallEstimator):
    """PaRCE overall competency: a probability in [0, 1] per image (higher = more competent)."""

    Params = ParceParams
    probabilistic: ClassVar[bool] = True

    def _losses_and_probs(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        models = self.models_
        reconstruction = models.autoencoder(x)
        losses = (reconstruction - x).pow(2).mean(dim=(1, 2, 3)).double()
        return losses, _softmax(models.classifier, x)

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        _require(models, "autoencoder", "PaRCE")
        losses, probs = [], []
        with torch.no_grad():
            for start in range(0, len(holdout), FIT_BATCH):
                x = self._tensor(holdout.images[start : start + FIT_BATCH])
                loss, prob = self._losses_and_probs(x)
                losses.append(loss)
                probs.append(prob)
        losses_t, probs_t = torch.cat(losses), torch.cat(probs)
        self.mu_, self.sigma_ = class_statistics(
            losses_t.cpu().numpy(), holdout.labels, models.class_names or holdout.class_names
        )
        self.z_ = self.params.z
        if self.params.calibrate_z:
            accuracy = float((probs_t.argmax(dim=1).cpu().numpy() == holdout.labels).mean())
            mu, sigma = self._tensors(self.mu_, self.sigma_)
            means = [
                float(parce_competency(losses_t, probs_t, mu, sigma, float(z)).mean())
                for z in Z_GRID
            ]
            self.z_ = float(Z_GRID[int(np.argmin(np.abs(np.array(means) - accuracy)))])
            self.holdout_accuracy_ = accuracy  # what z was matched to, recorded with it
            self._warn_if_calibration_failed(stacklevel=4)

    def _warn_if_calibration_failed(self, stacklevel: int) -> None:
        """Warn when the calibrated z ended on the grid's edge (at fit time and on load).

        There the rule could not match the accuracy: at 5 the reconstruction factor is ~1
        everywhere and the score is nearly p_ĉ alone. Warned on load too, because a cached
        fit is loaded silently by every later run.
        """
        if not (self.params.calibrate_z and self.z_ in (Z_GRID[0], Z_GRID[-1])):
            return
        accuracy = getattr(self, "holdout_accuracy_", None)  # absent from older saved fits
        measured = "" if accuracy is None else f" ({accuracy:.3f})"
        why = (
            "the classifier is under-confident (typically under-trained)"
            if self.z_ == Z_GRID[-1]
            else "the classifier is over-confident"
        )
        warnings.warn(
            f"PaRCE's calibrated z hit the end of its grid (z = {self.z_:g}): no z brings the "
            f"mean holdout score to the holdout accuracy{measured}; {why}, so the score is "
            "nearly the max softmax alone. Use the default fixed z (calibrate_z=false, the "
            "paper's 1.645) or a z calibrated on another training of the same setup.",
            stacklevel=stacklevel,  # the caller of fit() / load(), not the wrappers
        )

    def set_state(self, state: dict) -> None:
        super().set_state(state)
        self._warn_if_calibration_failed(stacklevel=4)

    def _score(self, x: torch.Tensor) -> torch.Tensor:
        losses, probs = self._losses_and_probs(x)
        mu, sigma = self._tensors(self.mu_, self.sigma_)
        return parce_competency(losses, probs, mu, sigma, self.z_)


# --- regional --------------------------------------------------------------------------
@dataclass
class ParceRegionalParams(SegmenterParams):
    """Segmenter settings (quoted at 240×320, scaled by area) plus:

    Attributes:
        z: the z-score of the confidence value.
        class_weights: how the per-class terms are weighted. ``"image"`` (the paper's): by
            the classifier's softmax of the whole frame. ``"uniform"``: 1/C each, so a
            segment's score depends on its hole loss only — on an unfamiliar frame the
            classifier's p may point at a class whose hole losses vary widely, which lifts
            every segment of that frame.
        grouping: ``"colour"`` inpaints all mutually non-touching segments in one pass
            (fast); ``"segment"`` gives every segment a pass of its own (the reference).
        pass_batch: inpainting passes per forward call (bounds memory).
        fit_min_segment_pixels: smallest segment (at 240×320, scaled by area) whose hole loss
            enters the holdout statistics; None = ``min_segment_pixels``, one rule for
            fitting and mapping. The reference segments with a small minimum (80) and fits
            on segments of at least 1000 pixels only, so thin parts (ladder legs, an
            astronaut's legs) keep segments of their own at mapping time.
    """

    z: float = bounded(Z_95, ge=-100.0, le=100.0)
    class_weights: str = one_of("image", ("image", "uniform"))
    grouping: str = one_of("colour", ("colour", "segment"))
    pass_batch: int = bounded(256, ge=1, le=1_000_000)
    fit_min_segment_pixels: int | None = bounded(None, ge=1, le=10_000_000)


class ParceRegional(RegionalMapper):
    """PaRCE regional competency map: per-segment probabilities in [0, 1]."""

    Params = ParceRegionalParams
    probabilistic: ClassVar[bool] = True

    @property
    def _segmenter(self) -> SegmenterParams:
        names = {f.name for f in fields(SegmenterParams)}
        return SegmenterParams(**{k: v for k, v in self.get_params().items() if k in names})

    def segment_losses(self, x: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(segment labels ``(H, W)``, hole loss per segment ``(S,)``) of each image.

        One rule for fitting and mapping: the same segments, the same passes, the same loss.
        """
        inpainter = _require(self.models_, "inpainter", "PaRCE regional")
        group = colour_segments if self.params.grouping == "colour" else one_per_segment
        frames = []
        for image in x:
            # Felzenszwalb runs in numpy, on the CPU; its labels go to the image's device
            labels = segment(image.permute(1, 2, 0).cpu().numpy(), self._segmenter)
            labels_t = torch.from_numpy(labels).to(image.device)
            masked, pixel_pass = masked_passes(
                image, labels_t, torch.from_numpy(group(labels)).to(image.device)
            )
            frames.append((image, labels_t, masked, pixel_pass))
        # every pass of every frame through the inpainter together, in bounded chunks
        inputs = torch.cat([masked for _, _, masked, _ in frames])
        outputs = torch.cat([inpainter(chunk) for chunk in inputs.split(self.params.pass_batch)])
        results, start = [], 0
        for image, labels, masked, pixel_pass in frames:
            reconstructions = outputs[start : start + len(masked)]
            start += len(masked)
            errors = hole_error(reconstructions, image, pixel_pass).double()
            results.append((labels, segment_means(errors, labels)))
        return results

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        smallest = self.params.fit_min_segment_pixels
        if smallest is not None:
            smallest = scaled_pixels(smallest, holdout.images.shape[1:3])
        losses, labels = [], []
        with torch.no_grad():
            for start in range(0, len(holdout), FIT_BATCH):
                x = self._tensor(holdout.images[start : start + FIT_BATCH])
                for i, (segments, segment_loss) in enumerate(self.segment_losses(x)):
                    if smallest is not None:
                        segment_loss = segment_loss[torch.bincount(segments.ravel()) >= smallest]
                    losses.append(segment_loss.cpu().numpy())
                    labels.append(np.full(len(segment_loss), holdout.labels[start + i]))
        names = models.class_names or holdout.class_names
        kept = np.concatenate(labels)
        empty = sorted(set(range(len(names))) - set(kept.tolist()))
        if smallest is not None and empty:  # the filter, not the data, left them out
            raise ValueError(
                f"No holdout segment of {[names[c] for c in empty]} has "
                f"fit_min_segment_pixels={self.params.fit_min_segment_pixels} pixels or more "
                f"(at 240×320; {smallest} px in these {holdout.images.shape[1]}×"
                f"{holdout.images.shape[2]} images): lower it, or leave it None."
            )
        self.mu_, self.sigma_ = class_statistics(np.concatenate(losses), kept, names)

    def _map(self, x: torch.Tensor) -> torch.Tensor:
        if self.params.class_weights == "image":
            probs = _softmax(self.models_.classifier, x)
        else:
            classes = len(self.mu_)
            probs = torch.full(
                (len(x), classes), 1.0 / classes, dtype=torch.float64, device=x.device
            )
        mu, sigma = self._tensors(self.mu_, self.sigma_)
        maps = []
        for prob, (labels, losses) in zip(probs, self.segment_losses(x), strict=True):
            scores = parce_probability(
                losses, prob.expand(len(losses), -1), mu, sigma, self.params.z
            )
            maps.append(scores[labels])
        return torch.stack(maps)
