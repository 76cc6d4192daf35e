"""The three plugin interfaces: overall estimators, regional mappers and planners.

Conventions (stated once, tested in tests/test_interfaces.py):

* Competency: **higher = more competent** (more familiar). Scores of a ``probabilistic``
  plugin are probabilities in [0, 1].
* Parameters live in a dataclass ``Params`` (every field has a default); ``__init__`` only
  stores them, ``fit`` returns ``self``, learned state ends in ``_``, and using a plugin that
  ``requires_fit`` before :meth:`fit` raises :class:`NotFittedError` — scikit-learn style.
* Images are numpy arrays ``(B, H, W, 3)``, uint8 or float in [0, 1] (see
  :mod:`parce_bench.images`). The classifier returns logits; whoever needs probabilities
  applies the softmax.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Self

import numpy as np
import torch

from parce_bench.device import device_of
from parce_bench.errors import (
    ConfigError,
    CorruptArtifactError,
    ImageInputError,
    NonFiniteOutputError,
    NotFittedError,
)
from parce_bench.images import to_tensor
from parce_bench.params import bounded, check_params, with_values
from parce_bench.weights import atomic_torch_save

if TYPE_CHECKING:
    from parce_bench.camera import CameraModel
    from parce_bench.dynamics import Dynamics
    from parce_bench.imageset import ImageSet


@dataclass
class NoParams:
    """Parameters of a plugin that has none."""


@dataclass
class PerceptionModels:
    """The trained networks estimators and mappers are built on.

    Attributes:
        classifier: ``forward(x) -> logits``; ``features(x) -> (B, D)`` penultimate features;
            ``feature_maps(x) -> list[(B, C_i, H_i, W_i)]`` intermediate conv maps.
        autoencoder: ``forward(x) -> reconstruction`` in [0, 1] (sigmoid output).
        inpainter: the autoencoder fine-tuned to fill a masked segment.
        class_names: the in-distribution class names, index = label.
        image_size: (height, width) the models were trained on.
    """

    classifier: torch.nn.Module
    autoencoder: torch.nn.Module | None = None
    inpainter: torch.nn.Module | None = None
    class_names: list[str] = field(default_factory=list)
    image_size: tuple[int, int] | None = None

    def eval(self) -> Self:
        for net in (self.classifier, self.autoencoder, self.inpainter):
            if net is not None:
                net.eval()
        return self

    def to(self, device: torch.device | str) -> Self:
        """Move every network to ``device``; returns ``self``."""
        for net in (self.classifier, self.autoencoder, self.inpainter):
            if net is not None:
                net.to(device)
        return self

    @property
    def device(self) -> torch.device:
        """The device the networks run on (the classifier's): plugins put their inputs and
        learned tensors there."""
        return device_of(self.classifier)

    def fingerprint(self) -> str:
        """A hash of every network's weights: which trained models a saved fit belongs to."""
        digest = hashlib.sha1()
        for net in (self.classifier, self.autoencoder, self.inpainter):
            if net is None:
                digest.update(b"none")
                continue
            for name, tensor in net.state_dict().items():
                digest.update(name.encode())
                digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
        return digest.hexdigest()[:16]


class Plugin(ABC):  # noqa: B024 - abstract through its subclasses
    """Parameter handling, fitted-state checks and save/load shared by all plugin kinds."""

    Params: ClassVar[type] = NoParams
    #: The name the plugin was created under in its registry (set by the run config).
    registry_name: str | None = None
    #: The config group the plugin is chosen in; its parameters are keys under it.
    config_group: ClassVar[str] = "plugin"
    #: Whether :meth:`fit` must run before use.
    requires_fit: ClassVar[bool] = True

    def __init__(self, params: Any | None = None, **overrides: Any) -> None:
        if params is None:
            params = self.Params()
        elif isinstance(params, dict):
            params, overrides = self.Params(), {**params, **overrides}
        elif not isinstance(params, self.Params):
            raise ConfigError(
                f"{type(self).__name__} takes a {self.Params.__name__} (or a dict, or keyword "
                f"arguments), got {type(params).__name__}."
            )
        params = with_values(params, overrides, self.config_group) if overrides else params
        check_params(params, self.config_group)
        self.params = params

    def get_params(self) -> dict[str, Any]:
        """The plugin's parameters as a plain dict."""
        return dataclasses.asdict(self.params)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    # --- fitted state -------------------------------------------------------------------
    @property
    def is_fitted(self) -> bool:
        return (not self.requires_fit) or getattr(self, "fitted_", False)

    def _check_fitted(self) -> None:
        if not self.is_fitted:
            raise NotFittedError(
                f"This {type(self).__name__} is not fitted yet; call .fit(models, train, "
                "holdout) first (or load a fitted one with .load(path, models))."
            )

    def get_state(self) -> dict[str, Any]:
        """Learned state to save: every attribute ending in ``_`` except ``models_``.

        Supported values: tensors, numpy arrays, numbers, strings and lists/dicts of them.
        Plugins holding other things (e.g. extra networks) override this and
        :meth:`set_state`.
        """
        return {
            key: value
            for key, value in vars(self).items()
            if key.endswith("_") and not key.startswith("_") and key != "models_"
        }

    def learned_scalars(self) -> dict[str, float | int | bool | str]:
        """The learned state's single values (e.g. PaRCE's calibrated ``z_`` as ``"z"``).

        Recorded in results.json beside the scores, so a calibrated run says what it chose.
        Arrays of more than one value are left out.
        """
        out: dict[str, float | int | bool | str] = {}
        for key, value in self.get_state().items():
            if key == "fitted_":
                continue
            if isinstance(value, torch.Tensor):
                value = value.detach().cpu().numpy()
            if isinstance(value, np.ndarray | np.generic):
                if value.size != 1:
                    continue
                value = value.item()
            if isinstance(value, bool | int | float | str):
                out[key.rstrip("_")] = value
        return out

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        for key, value in state.items():
            setattr(self, key, value)

    def save(self, path: str | Path) -> Path:
        """Save parameters and learned state (no pickle: loadable with ``weights_only``)."""
        self._check_fitted()
        path = Path(path).expanduser()
        if path.is_dir():
            raise IsADirectoryError(
                f"{path} is a folder; save the plugin to a file, e.g. {path / 'plugin.pt'}."
            )
        models = getattr(self, "models_", None)
        payload = {
            "class": f"{type(self).__module__}:{type(self).__qualname__}",
            "params": self.get_params(),
            "state": _encode(self.get_state()),
            "models": models.fingerprint() if isinstance(models, PerceptionModels) else None,
        }
        atomic_torch_save(payload, path)
        return path

    @classmethod
    def load(cls, path: str | Path, models: PerceptionModels | None = None) -> Self:
        """Load a plugin saved by :meth:`save`; ``models`` are the networks it was fitted on."""

        if cls.requires_fit and not isinstance(models, PerceptionModels):
            raise TypeError(
                f"{cls.__name__}.load(path, models): pass the PerceptionModels it was fitted "
                f"on (got {type(models).__name__})."
            )
        path = Path(path).expanduser()
        if not path.is_file():
            raise FileNotFoundError(f"No saved plugin at {path}.")
        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as error:  # torch's words advise the unsafe weights_only=False
            raise CorruptArtifactError(
                f"Cannot read saved plugin {path}: not a file written by Plugin.save() "
                f"({type(error).__name__}; cut or overwritten?)."
            ) from error
        saved_class = payload.get("class") if isinstance(payload, dict) else None
        expected = f"{cls.__module__}:{cls.__qualname__}"
        if not saved_class:
            raise CorruptArtifactError(f"{path} is not a plugin saved by Plugin.save().")
        if saved_class != expected:
            raise TypeError(f"{path} holds a {saved_class}, not a {expected}.")
        saved_models = payload.get("models")
        other = isinstance(models, PerceptionModels) and saved_models != models.fingerprint()
        if saved_models and other:
            raise ValueError(
                f"{path} was fitted on other models than the ones passed (another seed, "
                "profile or training): load it with the models it was fitted on, or fit "
                "again."
            )
        params, state = payload.get("params"), payload.get("state")
        if not isinstance(params, dict) or not isinstance(state, dict):
            raise CorruptArtifactError(
                f"{path} lacks the parameters or the learned state Plugin.save() writes "
                "(a partial or hand-made file?)."
            )
        plugin = cls(**params)
        plugin.models_ = models
        plugin.set_state(_decode(state))
        return plugin


def _encode(value: Any) -> Any:
    """numpy → tagged tensors so that ``torch.load(weights_only=True)`` can read them back."""
    if isinstance(value, np.ndarray):
        return {"__ndarray__": torch.from_numpy(np.ascontiguousarray(value))}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _encode(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_encode(v) for v in value]
    if isinstance(value, torch.Tensor | int | float | bool | str) or value is None:
        return value
    raise TypeError(
        f"Cannot save a value of type {type(value).__name__}; override get_state/set_state."
    )


def _to_device(value: Any, device: torch.device) -> Any:
    """``value`` with every tensor in it (also inside dicts and lists) on ``device``."""
    if isinstance(value, torch.Tensor):
        return value.to(device)
    if isinstance(value, dict):
        return {key: _to_device(item, device) for key, item in value.items()}
    if isinstance(value, list):
        return [_to_device(item, device) for item in value]
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if set(value) == {"__ndarray__"}:
            return value["__ndarray__"].numpy()
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def check_fit_inputs(
    owner: str, models: PerceptionModels, train: ImageSet, holdout: ImageSet
) -> None:
    """Refuse what ``fit`` cannot use: other than :class:`PerceptionModels` and two
    :class:`~parce_bench.imageset.ImageSet` splits of ID images of the models' size."""
    from parce_bench.imageset import ImageSet

    if not isinstance(models, PerceptionModels):
        raise TypeError(f"{owner}.fit takes PerceptionModels first, got {type(models).__name__}.")
    for split, data in (("train", train), ("holdout", holdout)):
        if not isinstance(data, ImageSet):
            raise TypeError(
                f"{owner}.fit: {split} must be an ImageSet (images, labels, class_names), "
                f"got {type(data).__name__}."
            )
        if len(data) == 0:
            raise ValueError(f"{owner}.fit: the {split} split holds no images.")
        size = tuple(data.images.shape[1:3])
        if models.image_size is not None and size != tuple(models.image_size):
            raise ImageInputError(
                f"{owner}.fit: {split} images are {size[0]}×{size[1]}, but the models were "
                f"trained on {models.image_size[0]}×{models.image_size[1]}."
            )
        classes = len(models.class_names) or len(data.class_names)  # 0: not named
        outside = (data.labels < 0) | ((data.labels >= classes) if classes else False)
        if outside.any():
            known = f"0..{classes - 1}" if classes else "≥ 0"
            raise ValueError(
                f"{owner}.fit: {split} must hold ID images with labels {known}; "
                f"{int(outside.sum())} of {len(data)} labels are outside (OOD images are "
                "labelled -1 and belong in no fit split)."
            )


def check_finite_output(owner: Plugin, values: np.ndarray, what: str) -> None:
    """Raise :class:`NonFiniteOutputError` when ``values`` hold NaN or inf."""
    bad = ~np.isfinite(values)
    if bad.any():
        raise NonFiniteOutputError(
            f"{owner!r} gave NaN or infinite {what} ({int(bad.sum())} of {bad.size} values); "
            "a parameter is likely outside the range where its formula is defined."
        )


class _ImagePlugin(Plugin):
    """Shared by estimators and mappers: fitting on models + data, validated image input."""

    #: Scores are probabilities in [0, 1].
    probabilistic: ClassVar[bool] = False

    def fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> Self:
        """Fit on the training and held-out ID splits; returns ``self``."""
        check_fit_inputs(type(self).__name__, models, train, holdout)
        self.models_ = models
        # models built without image_size still have one: the images they are fitted on
        self._fit_size = tuple(train.images.shape[1:3])
        self._fit(models, train, holdout)
        self.fitted_ = True
        return self

    def _fit(self, models: PerceptionModels, train: ImageSet, holdout: ImageSet) -> None:
        """Learn state from data (override; default: nothing to learn)."""

    @property
    def device(self) -> torch.device:
        """Where the plugin computes: its models' device (the CPU before a fit)."""
        models = getattr(self, "models_", None)
        return models.device if isinstance(models, PerceptionModels) else torch.device("cpu")

    def _tensor(
        self, images: np.ndarray, expected_hw: tuple[int, int] | None = None
    ) -> torch.Tensor:
        """``images`` (validated, of size ``expected_hw`` when given) as a float32
        ``(B, 3, H, W)`` batch on :attr:`device`."""
        return to_tensor(images, expected_hw).to(self.device)

    def _tensors(self, *arrays: np.ndarray) -> tuple[torch.Tensor, ...]:
        """Learned numpy arrays as tensors on :attr:`device` (shared with the arrays on the
        CPU)."""
        return tuple(torch.from_numpy(array).to(self.device) for array in arrays)

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore the learned state, its tensors moved to :attr:`device` (a saved fit is
        read onto the CPU, whatever device it was fitted on)."""
        super().set_state(_to_device(state, self.device))

    def _input(self, images: np.ndarray) -> torch.Tensor:
        self._check_fitted()
        models = getattr(self, "models_", None)
        expected = models.image_size if models is not None else None
        return self._tensor(images, expected or getattr(self, "_fit_size", None))


class OverallEstimator(_ImagePlugin):
    """Image → one competency score. Higher = more competent."""

    config_group: ClassVar[str] = "estimator"

    def score(self, images: np.ndarray) -> np.ndarray:
        """Competency of each image: float64 array ``(B,)``."""
        x = self._input(images)
        with torch.no_grad():
            scores = self._score(x)
        scores = np.asarray(torch.as_tensor(scores).detach().cpu(), dtype=np.float64)
        if scores.shape != (x.shape[0],):
            raise RuntimeError(
                f"{type(self).__name__}._score returned shape {scores.shape}, "
                f"expected ({x.shape[0]},)."
            )
        check_finite_output(self, scores, "scores")
        return scores

    @abstractmethod
    def _score(self, x: torch.Tensor) -> torch.Tensor | np.ndarray:
        """Scores for a validated float32 batch ``(B, 3, H, W)`` in [0, 1]."""


class RegionalMapper(_ImagePlugin):
    """Image → per-pixel competency map. Higher = more familiar."""

    config_group: ClassVar[str] = "mapper"

    def map(self, images: np.ndarray) -> np.ndarray:
        """Competency of each pixel: float64 array ``(B, H, W)``."""
        x = self._input(images)
        with torch.no_grad():
            maps = self._map(x)
        maps = np.asarray(torch.as_tensor(maps).detach().cpu(), dtype=np.float64)
        expected = (x.shape[0], x.shape[2], x.shape[3])
        if maps.shape != expected:
            raise RuntimeError(
                f"{type(self).__name__}._map returned shape {maps.shape}, expected {expected}."
            )
        check_finite_output(self, maps, "competency maps")
        return maps

    @abstractmethod
    def _map(self, x: torch.Tensor) -> torch.Tensor | np.ndarray:
        """Maps for a validated float32 batch ``(B, 3, H, W)`` in [0, 1]."""


# --- planners ---------------------------------------------------------------------------
#: The paper's threshold η for a competency that is a probability (overall and regional).
PAPER_THRESHOLD = 0.8


@dataclass(frozen=True)
class Observation:
    """What a planner sees at a replan: the camera frame and the body's attitude.

    Attributes:
        image: uint8 ``(H, W, 3)`` camera frame.
        body_rotation: the rover body's 3×3 world rotation when the frame was taken (what an
            IMU gives a real rover), or None; ``camera.levelled(body_rotation)`` projects
            through it.
    """

    image: np.ndarray
    body_rotation: np.ndarray | None = None


class CompetencySource(ABC):
    """Where a planner's competency comes from: the overall competency and the regional map
    of an observation. The navigation runner owns the source (a fitted model, or the
    simulator's truth for the oracle), hands it to the planner and reads its timings.

    Attributes:
        seconds: cumulative seconds spent in ``overall`` (``"estimator"``) and ``regional``
            (``"mapper"``).
        probabilistic_overall, probabilistic_regional: whether the values are probabilities
            in [0, 1] (then the paper's 0.8 threshold applies unless calibrated).
    """

    probabilistic_overall: bool = True
    probabilistic_regional: bool = True

    def __init__(self) -> None:
        self.seconds = {"estimator": 0.0, "mapper": 0.0}

    def overall(self, observation: Observation) -> float:
        """The overall competency of the observation's frame (higher = more competent)."""
        start = time.perf_counter()
        value = self._overall(observation)
        self.seconds["estimator"] += time.perf_counter() - start
        return value

    def regional(self, observation: Observation) -> np.ndarray:
        """The raw (unsmoothed) competency map ``(H, W)`` of the observation's frame."""
        start = time.perf_counter()
        value = self._regional(observation)
        self.seconds["mapper"] += time.perf_counter() - start
        return value

    @abstractmethod
    def _overall(self, observation: Observation) -> float: ...

    @abstractmethod
    def _regional(self, observation: Observation) -> np.ndarray: ...


@dataclass(frozen=True)
class Thresholds:
    """The competency values below which a planner calls its competency low."""

    overall: float = PAPER_THRESHOLD
    regional: float = PAPER_THRESHOLD

    def __post_init__(self) -> None:
        for kind in ("overall", "regional"):
            value = getattr(self, kind)
            # a NaN threshold would make every comparison False: competent everywhere
            if isinstance(value, bool) or not isinstance(value, int | float) or value != value:
                raise ConfigError(f"The {kind} threshold must be a finite number, got {value!r}.")


@dataclass
class ThresholdParams:
    """How the runner sets a planner's thresholds (the ``planner.thresholds`` node).

    Attributes:
        overall, regional: a fixed threshold; None = calibrated or the paper's 0.8, as below.
        share: a score without a fixed range (not a probability) gets the threshold that this
            share of holdout ID frames (smoothed pixels) exceed.
        overall_share, regional_share: calibrate that kind at this share even when it is a
            probability, so an operating point carries between trainings as a false-alarm
            rate; None = ``share`` for a non-probabilistic score, the paper's 0.8 for a
            probability.
    """

    overall: float | None = None
    regional: float | None = None
    share: float = bounded(0.95, gt=0.0, lt=1.0)
    overall_share: float | None = bounded(None, gt=0.0, lt=1.0)
    regional_share: float | None = bounded(None, gt=0.0, lt=1.0)


@dataclass
class PlanDiagnostics:
    """What one replan computed, for plots, GIFs and logs (None: not computed).

    Attributes:
        paths: sampled roll-outs ``(N, K + 1, 5)``.
        in_view: paths that stay in the camera's view ``(N,)``.
        overall: the overall competency read.
        competency_map: the smoothed (and mirrored) regional map the rule read ``(H, W)``.
        min_competency: lowest map value under each path's footprint ``(N,)``.
        remembered: paths dropped for crossing remembered low ground ``(N,)``.
        kept: paths the rules kept ``(N,)``.
        detour: extra way round remembered ground of each kept path (m).
        chosen: index of the chosen path.
        turn: direction of a safe manoeuvre's turn (+1 left, −1 right).
        events: what else happened: ``stalled``, ``silent_map``, ``silent_map_cooling``,
            ``backup_blocked``.
    """

    paths: np.ndarray | None = None
    in_view: np.ndarray | None = None
    overall: float | None = None
    competency_map: np.ndarray | None = None
    min_competency: np.ndarray | None = None
    remembered: np.ndarray | None = None
    kept: np.ndarray | None = None
    detour: np.ndarray | None = None
    chosen: int | None = None
    turn: float | None = None
    events: set[str] = field(default_factory=set)


@dataclass
class Plan:
    """What a planner hands the tracker for the next ``cmd_time`` seconds.

    Attributes:
        states: reference states ``(K + 1, 5)`` of [x, y, θ, v, ω], starting at the current state.
        commands: open-loop commands ``(K, 2)`` of [v, ω] that produce ``states``.
        safe_response: True when this is the safe manoeuvre (back up, turn) rather than a path;
            the runner drives its commands open loop instead of tracking ``states``.
        diagnostics: what the replan computed.
    """

    states: np.ndarray
    commands: np.ndarray
    safe_response: bool = False
    diagnostics: PlanDiagnostics = field(default_factory=PlanDiagnostics)


class Planner(Plugin):
    """Observation, state and goal → :class:`Plan`, every ``cmd_time`` seconds.

    The navigation runner calls :meth:`setup` once per scenario, :meth:`reset` at the start
    of each trial and :meth:`plan` at each replan; it tracks a plan's states with an LQR
    tracker built on :attr:`dynamics` and replans after :attr:`cmd_time` seconds.
    """

    config_group: ClassVar[str] = "planner"
    requires_fit: ClassVar[bool] = False
    #: Whether the planner consults the overall competency / the regional map (only what it
    #: reads is fitted and handed over, and only that gets a calibrated threshold).
    uses_overall: ClassVar[bool] = False
    uses_regional: ClassVar[bool] = False

    def setup(
        self,
        *,
        camera: CameraModel,
        competency: CompetencySource | None = None,
        thresholds: Thresholds | None = None,
        dynamics: Dynamics | None = None,
        rover_length: float = 0.99,
        rover_width: float = 0.67,
    ) -> Self:
        """Attach the camera, the competency source and its thresholds, and the vehicle.

        Args:
            camera: the mast camera the frames are taken with.
            competency: where competency comes from (None: a planner that reads none).
            thresholds: below these the competency is low (default: the paper's 0.8).
            dynamics: the vehicle model (default: the planner's own).
            rover_length, rover_width: the rover's footprint in metres.
        """
        if not (rover_length > 0 and rover_width > 0):
            raise ConfigError(
                f"{type(self).__name__}.setup: rover_length and rover_width are metres > 0, "
                f"got {rover_length!r} and {rover_width!r}."
            )
        self.camera_ = camera
        self.competency_ = competency
        self.thresholds_ = thresholds or Thresholds()
        self.rover_length_, self.rover_width_ = rover_length, rover_width
        self.dynamics_ = dynamics
        return self

    @property
    @abstractmethod
    def dynamics(self) -> Dynamics:
        """The vehicle model the plans are rolled out with (the tracker follows it too)."""

    @property
    @abstractmethod
    def cmd_time(self) -> float:
        """Seconds between replans."""

    def reset(self, seed: int) -> Self:
        """Start a new trial (reseed, forget what earlier trials left); returns ``self``."""
        return self

    def smoothed(self, raw_map: np.ndarray) -> np.ndarray:
        """A raw regional map ``(H, W)`` (or a batch) as this planner reads it; thresholds
        are calibrated on the same (default: unchanged)."""
        return raw_map

    @abstractmethod
    def plan(self, observation: Observation, state: np.ndarray, goal: np.ndarray) -> Plan:
        """Plan from the current ``observation``, vehicle ``state`` [x, y, θ, v, ω] and
        ``goal`` (x, y)."""
