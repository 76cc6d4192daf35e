"""Overall baselines from pytorch-ood, behind one adapter.

:class:`PytorchOODEstimator` turns any pytorch-ood detector into an
:class:`~parce_bench.interfaces.OverallEstimator`: it feeds the detector what it expects
(logits, penultimate features, or images for methods that run the network themselves),
and negates its outlier score (pytorch-ood: larger = more OOD) into competency (higher = more
competent). Each baseline below is a parameter dataclass plus a detector factory.

Saving: the adapter stores the representation it was fitted on (train or holdout logits /
features and labels) and refits the detector on load — every wrapped detector is
deterministic given its inputs, and this needs no pickle of the detector's internals
(k-NN, for one, holds a scikit-learn index).

Bugs of the reference code avoided here: logits (not probabilities) go to logit-based
detectors; temperature is fitted on holdout logits; DICE's ``p`` is a fraction (0.7 = 70th
percentile); k-NN's k is configurable (reference: 1); KL-matching is negated like every other
score; MC dropout runs on a copy of the classifier, so the shared model is never switched to
training mode.
"""

from __future__ import annotations

import copy
from abc import abstractmethod
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, ClassVar

import torch

from parce_bench.imageset import ImageSet
from parce_bench.interfaces import OverallEstimator, PerceptionModels
from parce_bench.params import bounded

if TYPE_CHECKING:
    from pytorch_ood.api import Detector


def _detectors() -> ModuleType:
    """pytorch-ood's detectors, imported on first use: pytorch-ood imports torchvision and
    torch._dynamo (about 2 s), which listing the plugins or checking a config never needs."""
    import pytorch_ood.detector

    return pytorch_ood.detector


#: Images per forward pass when extracting the fitting representation.
FIT_BATCH = 256


def _require(condition: bool, message: str) -> None:
    """A parameter range check: refused here, not deep inside pytorch-ood at the first score."""
    if not condition:
        raise ValueError(message)


class PytorchOODEstimator(OverallEstimator):
    """Adapter: a pytorch-ood detector as an overall estimator (competency = −outlier score).

    Subclasses set :attr:`inputs`, optionally :attr:`api` and :attr:`fit_split`, and
    implement :meth:`make_detector`.
    """

    #: What the detector is fed: ``"logits"``, ``"features"`` (penultimate) or ``"images"``.
    inputs: ClassVar[str] = "logits"
    #: pytorch-ood method suffix (``fit_<api>`` / ``predict_<api>``); defaults to ``inputs``.
    api: ClassVar[str | None] = None
    #: Which ID split the detector is fitted on.
    fit_split: ClassVar[str] = "train"
    #: For detectors that amplify float32 noise (or mix rows, see OpenMax): compute the
    #: representation with a float64 copy of the classifier and score one row at a time, so
    #: an image's score does not depend on the batch it comes in.
    precise: ClassVar[bool] = False
    #: Whether the detector keeps statistics per class (then every class must be in its split).
    per_class: ClassVar[bool] = False
    #: Whether the detector is fitted on CPU tensors whatever the device (its index is a
    #: numpy library's).
    fits_on_cpu: ClassVar[bool] = False

    @abstractmethod
    def make_detector(self, models: PerceptionModels) -> Detector:
        """A fresh, unfitted pytorch-ood detector for ``models``."""

    def _represent(self, x: torch.Tensor) -> torch.Tensor:
        if self.inputs == "images":
            return x
        if self.precise:
            if getattr(self, "_classifier64", None) is None:
                self._classifier64 = copy.deepcopy(self.models_.classifier).double()
            classifier, x = self._classifier64, x.double()
        else:
            classifier = self.models_.classifier
        out = classifier(x) if self.inputs == "logits" else classifier.features(x)
        return out.float()

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        self.fit_inputs_, self.fit_labels_ = None, None
        split = train if self.fit_split == "train" else holdout
        if self.per_class:  # pytorch-ood would fail with an empty AssertionError
            names = models.class_names or split.class_names
            missing = sorted(set(range(len(names))) - set(split.labels.tolist()))
            _require(
                not missing,
                f"{type(self).__name__} keeps statistics per class, but the {self.fit_split} "
                f"split has no images of {[names[c] for c in missing]}.",
            )
        if self.inputs != "images":
            with torch.no_grad():
                self.fit_inputs_ = torch.cat(
                    [
                        self._represent(self._tensor(split.images[start : start + FIT_BATCH]))
                        for start in range(0, len(split), FIT_BATCH)
                    ]
                )
            self.fit_labels_ = torch.from_numpy(split.labels).to(self.device)
        self._build()

    def _build(self) -> None:
        # a private attribute (no trailing _): rebuilt from the saved state, never saved itself
        self._detector = self.make_detector(self.models_)
        if self.fit_inputs_ is not None and self._detector.requires_fit:
            inputs, labels = self.fit_inputs_, self.fit_labels_
            if self.fits_on_cpu:
                inputs, labels = inputs.cpu(), labels.cpu()
            getattr(self._detector, f"fit_{self.api or self.inputs}")(inputs, labels)

    def set_state(self, state: dict) -> None:
        super().set_state(state)
        self._build()

    def _outlier_scores(self, x: torch.Tensor) -> torch.Tensor:
        if self.inputs == "images":
            return self._detector.predict(x)
        predict = getattr(self._detector, f"predict_{self.api or self.inputs}")
        rep = self._represent(x)
        if self.precise:
            return torch.cat([predict(row[None]) for row in rep])
        return predict(rep)

    def _score(self, x: torch.Tensor) -> torch.Tensor:
        return -self._outlier_scores(x).double()


# --- logit-based -----------------------------------------------------------------------
class MaxSoftmaxEstimator(PytorchOODEstimator):
    """Maximum softmax probability (Hendrycks & Gimpel)."""

    probabilistic: ClassVar[bool] = True  # the max softmax is a probability

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().MaxSoftmax(None)


class TemperatureEstimator(PytorchOODEstimator):
    """Max softmax after temperature scaling; the temperature is fitted on holdout logits."""

    fit_split: ClassVar[str] = "holdout"
    probabilistic: ClassVar[bool] = True

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().TemperatureScaling(None)


class EntropyEstimator(PytorchOODEstimator):
    """Negative entropy of the softmax."""

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().Entropy(None)


@dataclass
class EnergyParams:
    """Attributes: temperature: the energy's temperature T."""

    temperature: float = bounded(1.0, gt=0.0, le=1e6)


class EnergyEstimator(PytorchOODEstimator):
    """Negative free energy −E(x) = T · logsumexp(logits / T)."""

    Params = EnergyParams

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().EnergyBased(None, t=self.params.temperature)


class KLMatchingEstimator(PytorchOODEstimator):
    """Negative KL divergence to the closest typical (holdout) posterior."""

    per_class: ClassVar[bool] = True

    fit_split: ClassVar[str] = "holdout"

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().KLMatching(None)


@dataclass
class OpenMaxParams:
    """Attributes:
    tailsize: Weibull tail length.
    alpha: top classes revised. pytorch-ood 0.4.0 measures distances only to the centres of
        classes that are some batch image's top class, so only alpha = 1 (the default) is
        exact; larger values revise the other top classes with distance 0.
    """

    tailsize: int = bounded(25, ge=1, le=100_000)
    alpha: int = bounded(1, ge=1, le=1000)


class OpenMaxEstimator(PytorchOODEstimator):
    """Negative OpenMax probability of the unknown class."""

    per_class: ClassVar[bool] = True

    Params = OpenMaxParams
    precise: ClassVar[bool] = True

    def make_detector(self, models: PerceptionModels) -> Detector:
        alpha = min(self.params.alpha, len(models.class_names))
        return _detectors().OpenMax(None, tailsize=self.params.tailsize, alpha=alpha)


# --- feature-based ---------------------------------------------------------------------
class MahalanobisEstimator(PytorchOODEstimator):
    """Negative Mahalanobis distance to the closest class mean of penultimate features."""

    per_class: ClassVar[bool] = True

    inputs: ClassVar[str] = "features"
    precise: ClassVar[bool] = True

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().Mahalanobis(None)


@dataclass
class KNNParams:
    """Attributes: k: the neighbour whose distance is the score (reference code: 1)."""

    k: int = bounded(50, ge=1, le=1_000_000)


class KNNEstimator(PytorchOODEstimator):
    """Negative distance to the k-th nearest normalised training feature (Sun et al.)."""

    Params = KNNParams
    inputs: ClassVar[str] = "features"
    fits_on_cpu: ClassVar[bool] = True  # pytorch-ood's k-NN index is scikit-learn's

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().KNN(None, k=self.params.k)


@dataclass
class DICEParams:
    """Attributes: p: fraction in [0, 1) of the weakest weight contributions dropped."""

    p: float = bounded(0.7, ge=0.0, lt=1.0)


class DICEEstimator(PytorchOODEstimator):
    """DICE: energy of a sparsified last layer."""

    Params = DICEParams
    inputs: ClassVar[str] = "features"

    def make_detector(self, models: PerceptionModels) -> Detector:
        head = models.classifier.head
        return _detectors().DICE(None, w=head.weight, b=head.bias, p=self.params.p)


@dataclass
class ViMParams:
    """Attributes: d: dimension of the principal subspace (< feature width)."""

    d: int = bounded(64, ge=1, le=100_000)


class ViMEstimator(PytorchOODEstimator):
    """ViM: virtual logit from the feature residual beyond the principal subspace."""

    Params = ViMParams
    inputs: ClassVar[str] = "features"
    precise: ClassVar[bool] = True

    def make_detector(self, models: PerceptionModels) -> Detector:
        head = models.classifier.head
        width = head.weight.shape[1]  # pytorch-ood would shrink d with only a log warning
        _require(
            self.params.d < width,
            f"vim's d = {self.params.d} must be below the feature width {width}.",
        )
        return _detectors().ViM(None, d=self.params.d, w=head.weight, b=head.bias)


@dataclass
class ReActParams:
    """Attributes: percentile: activation percentile (fraction) where features are clipped."""

    percentile: float = bounded(0.9, gt=0.0, le=1.0)


class ReActEstimator(PytorchOODEstimator):
    """ReAct: energy of the logits after clipping the penultimate activations."""

    Params = ReActParams
    inputs: ClassVar[str] = "features"
    api: ClassVar[str] = "feature_maps"  # pytorch-ood's ReAct clips any activation tensor

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().ReAct(
            None, head=models.classifier.head, percentile=self.params.percentile
        )


# --- methods that run the network themselves -------------------------------------------
@dataclass
class ODINParams:
    """Attributes: temperature: softmax temperature; eps: input perturbation step."""

    temperature: float = bounded(1000.0, gt=0.0, le=1e6)
    eps: float = bounded(0.0014, ge=0.0, le=1.0)


class ODINEstimator(PytorchOODEstimator):
    """ODIN: max softmax at temperature T of an input nudged against the gradient."""

    Params = ODINParams
    inputs: ClassVar[str] = "images"

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().ODIN(
            models.classifier, eps=self.params.eps, temperature=self.params.temperature
        )

    def _outlier_scores(self, x: torch.Tensor) -> torch.Tensor:
        with torch.enable_grad():  # score() runs under no_grad; ODIN needs input gradients
            return self._detector.predict(x)


@dataclass
class MCDropoutParams:
    """Attributes: samples: stochastic forward passes; seed: seeds the dropout masks."""

    samples: int = bounded(30, ge=1, le=10_000)
    seed: int = bounded(0, ge=0, lt=2**32)


class MCDropoutEstimator(PytorchOODEstimator):
    """Monte Carlo dropout: max of the mean softmax over dropout samples.

    Runs on a private copy of the classifier (pytorch-ood switches its model to training
    mode). Each image gets the same seeded masks whatever batch it comes in, so scores are
    deterministic and batch independent.
    """

    Params = MCDropoutParams
    inputs: ClassVar[str] = "images"
    probabilistic: ClassVar[bool] = True

    def make_detector(self, models: PerceptionModels) -> Detector:
        return _detectors().MCD(
            copy.deepcopy(models.classifier), samples=self.params.samples, mode="mean"
        )

    def _outlier_scores(self, x: torch.Tensor) -> torch.Tensor:
        scores = []
        for image in x:
            with torch.random.fork_rng():
                torch.manual_seed(self.params.seed)
                scores.append(self._detector.predict(image[None]))
        return torch.cat(scores)
