"""Profiles: the sizes that trade fidelity for time (``conf/profile/*.yaml``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources

from parce_bench.camera import DEFAULT_IMAGE_SIZE
from parce_bench.config import preset_names, to_dataclass
from parce_bench.errors import ConfigError, UnknownNameError, unknown_name_message
from parce_bench.params import Checked, bounded

#: Total stride of the networks' conv stack (three stride-2 convs): image sides must be
#: multiples of it.
DOWNSAMPLING = 8


def check_image_size(image_size: tuple[int, int]) -> tuple[int, int]:
    """Validate (height, width) for the conv stack; returns it as a tuple of ints."""
    height, width = (int(v) for v in image_size)
    if height % DOWNSAMPLING or width % DOWNSAMPLING or height < DOWNSAMPLING:
        raise ConfigError(
            f"Image size {height}×{width} does not fit the conv stack: height and width must "
            f"be positive multiples of {DOWNSAMPLING}."
        )
    return height, width


@dataclass(frozen=True)
class TrainingSettings:
    """The part of a profile that determines the trained networks (in their cache key)."""

    epochs: int
    autoencoder_epochs: int
    inpainter_epochs: int
    inpainter_free_holes: float
    batch_size: int
    patience: int
    training_threads: int


@dataclass
class ProfileConfig(Checked):
    """Sizes that trade fidelity for time (conf/profile/{quick,default,paper}.yaml).

    Attributes:
        image_height, image_width: camera image size (the paper used 240×320); multiples
            of 8, at least 32.
        id_images: number of in-distribution images generated (split 72/18/10).
        ood_images: number of OOD images (an unfamiliar object in view: astronaut, habitat,
            ladder).
        novel_images: number of images of the held-out 'novel' objects (a lander, a small
            rover): evaluated beside the OOD set, never built, fitted or calibrated on.
        epochs: maximum training epochs of the classifier (early stopping).
        autoencoder_epochs: maximum training epochs of the autoencoder (early stopping).
        inpainter_epochs: fine-tuning epochs of the inpainter.
        inpainter_free_holes: share of the inpainter's training holes that are random
            ellipses instead of segment groups (see :func:`parce_bench.training.train_inpainter`).
        batch_size: training batch size.
        patience: early-stopping patience in epochs (on the holdout loss).
        training_threads: torch threads while the networks train, whatever the run's
            ``torch_threads``. Part of the models' cache key: torch splits its float sums
            by thread, so the same seed trained on another thread count gives other weights.
        trials: navigation trials per scenario.
        eval_images: cap on test/OOD images used by evaluation (None = all).
    """

    where = "profile"

    # conf/profile/default.yaml holds the same values (a test checks it): they fill in the
    # keys a profile leaves out, so ProfileConfig() and profile=default are one profile.
    name: str = "default"
    image_height: int = bounded(DEFAULT_IMAGE_SIZE[0], ge=32, le=4096)
    image_width: int = bounded(DEFAULT_IMAGE_SIZE[1], ge=32, le=4096)
    id_images: int = bounded(4000, ge=1, le=1_000_000)
    ood_images: int = bounded(800, ge=1, le=1_000_000)
    novel_images: int = bounded(200, ge=0, le=1_000_000)
    epochs: int = bounded(30, ge=1, le=10_000)
    autoencoder_epochs: int = bounded(16, ge=1, le=10_000)
    inpainter_epochs: int = bounded(10, ge=0, le=10_000)
    inpainter_free_holes: float = bounded(0.5, ge=0.0, le=1.0)
    batch_size: int = bounded(64, ge=1, le=65_536)
    patience: int = bounded(4, ge=1, le=10_000)
    training_threads: int = bounded(2, ge=1, le=1024)
    trials: int = bounded(10, ge=1, le=100_000)
    eval_images: int | None = bounded(None, ge=1, le=1_000_000)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_image_size((self.image_height, self.image_width))

    @property
    def training(self) -> TrainingSettings:
        """What of this profile determines the trained networks."""
        names = [f.name for f in dataclasses.fields(TrainingSettings)]
        return TrainingSettings(**{name: getattr(self, name) for name in names})


def load_profile(name: str) -> ProfileConfig:
    """A shipped profile preset (``conf/profile/<name>.yaml``) as a :class:`ProfileConfig`."""
    import yaml

    path = resources.files("parce_bench.conf") / "profile" / f"{name}.yaml"
    if not path.is_file():
        raise UnknownNameError(unknown_name_message("profile", name, preset_names("profile")))
    return to_dataclass(yaml.safe_load(path.read_text()), ProfileConfig, "profile")


def as_profile(profile: ProfileConfig | str) -> ProfileConfig:
    """``profile`` itself, or the shipped preset of that name (``"quick"``)."""
    if isinstance(profile, str):
        return load_profile(profile)
    if not isinstance(profile, ProfileConfig):
        raise TypeError(
            f"Expected a ProfileConfig or a profile name such as 'quick', got "
            f"{type(profile).__name__}."
        )
    return profile
