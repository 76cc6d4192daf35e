"""Typed configuration: the dataclasses behind Hydra's config nodes.

Hydra composes YAML presets and command-line overrides into an OmegaConf tree; the functions
here turn a node into its dataclass, so a wrong type or value fails with a message naming the
key, the value and what is allowed (never a stack trace from deep inside a task).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from parce_bench.models import check_image_size


class ConfigError(ValueError):
    """A config value is missing, of the wrong type, or out of range."""


@dataclass
class ProfileConfig:
    """Sizes that trade fidelity for time (conf/profile/{quick,default,paper}.yaml).

    Attributes:
        image_height, image_width: camera image size (the paper used 240×320).
        id_images: number of in-distribution images generated (split 72/18/10).
        ood_images: number of OOD images (unfamiliar object in view).
        epochs: maximum training epochs of the classifier (early stopping).
        autoencoder_epochs: maximum training epochs of the autoencoder (early stopping); it
            is the slowest network to train, so the default profile caps it lower.
        inpainter_epochs: fine-tuning epochs of the inpainter.
        inpainter_free_holes: share of the inpainter's training holes that are random
            ellipses instead of segment groups (see :func:`parce_bench.training.train_inpainter`).
        batch_size: training batch size.
        patience: early-stopping patience in epochs (on the holdout loss).
        training_threads: torch threads while the networks train, whatever the run's
            ``torch_threads``. Part of the models' cache key: torch splits its float sums
            by thread, so the same seed trained on another thread count gives other
            weights (measured: 1 vs 2 threads differ after one epoch, and the default
            classifier stopped at 15 instead of 19 epochs), and a cached model must not
            depend on whether a run or a one-thread sweep job happened to build it.
        trials: navigation trials per scenario.
        eval_images: cap on test/OOD images used by evaluation (None = all).
    """

    name: str = "default"
    image_height: int = 96
    image_width: int = 128
    id_images: int = 4000
    ood_images: int = 800
    epochs: int = 30
    autoencoder_epochs: int = 30
    inpainter_epochs: int = 10
    inpainter_free_holes: float = 0.5
    batch_size: int = 64
    patience: int = 4
    training_threads: int = 2
    trials: int = 10
    eval_images: int | None = None

    def __post_init__(self) -> None:
        if self.image_height < 32 or self.image_width < 32:
            raise ConfigError(
                f"profile image size {self.image_height}×{self.image_width} is too small; "
                "use at least 32×32."
            )
        try:  # refused now, not after the dataset has been rendered for training to fail
            check_image_size((self.image_height, self.image_width))
        except ValueError as error:
            raise ConfigError(f"profile: {error}") from None
        for key in (
            "id_images",
            "ood_images",
            "epochs",
            "autoencoder_epochs",
            "batch_size",
            "training_threads",
            "trials",
        ):
            if getattr(self, key) < 1:
                raise ConfigError(f"profile.{key} must be ≥ 1, got {getattr(self, key)}.")
        if self.inpainter_epochs < 0 or self.patience < 1:
            raise ConfigError("profile.inpainter_epochs must be ≥ 0 and profile.patience ≥ 1.")
        if not 0.0 <= self.inpainter_free_holes <= 1.0:
            raise ConfigError(
                "profile.inpainter_free_holes is a share of holes and must be in [0, 1], "
                f"got {self.inpainter_free_holes}."
            )


T = TypeVar("T")


def to_dataclass(node: DictConfig | dict[str, Any] | None, cls: type[T], where: str) -> T:
    """Build the dataclass ``cls`` from a config node, refusing unknown keys and bad values.

    Args:
        node: the config node (or dict).
        cls: the dataclass to build.
        where: the node's path in the config, for error messages (e.g. ``"estimator"``).
    """
    data = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
    data = dict(data or {})
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"Unknown key(s) {unknown} in '{where}'; allowed keys: {sorted(known)}.")
    try:
        schema = OmegaConf.structured(cls)
        merged = OmegaConf.merge(schema, data)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as error:
        raise ConfigError(f"Bad value in '{where}': {error}") from error
    except ConfigError:
        raise
    except ValueError as error:  # a range check in the dataclass's __post_init__
        raise ConfigError(f"Bad value in '{where}': {error}") from error


def load_profile(name: str) -> ProfileConfig:
    """A shipped profile preset (``conf/profile/<name>.yaml``) as a :class:`ProfileConfig`."""
    from importlib import resources

    import yaml

    folder = resources.files("parce_bench.conf") / "profile"
    path = folder / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))
        raise ConfigError(f"Unknown profile '{name}'; known profiles: {', '.join(known)}.")
    return to_dataclass(yaml.safe_load(path.read_text()), ProfileConfig, f"profile {name}")
