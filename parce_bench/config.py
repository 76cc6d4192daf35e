"""Typed configuration: the dataclasses behind Hydra's config nodes.

Hydra composes YAML presets and command-line overrides into an OmegaConf tree; the functions
here turn a node into its dataclass, so a wrong type or value fails with a message naming the
key, the value and what is allowed (never a stack trace from deep inside a task).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import resources
from typing import Any, TypeVar

import numpy as np
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from parce_bench.models import check_image_size


class ConfigError(ValueError):
    """A config value is missing, of the wrong type, or out of range."""


def preset_names(group: str) -> list[str]:
    """Names of the YAML presets shipped in ``conf/<group>/``."""
    folder = resources.files("parce_bench.conf") / group
    if not folder.is_dir():
        return []
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def check_field_types(cls: type, values: dict[str, Any], prefix: str) -> None:
    """Refuse values whose type does not match the field's annotation in the dataclass ``cls``.

    ``int`` fields take whole numbers (not ``True``/``False``), ``float`` fields (and
    ``int | float``) numbers, ``bool`` fields booleans, ``str`` fields strings, ``X | None``
    also None (a TypeError otherwise); a NaN or infinite float is a ValueError. Fields of other
    types (lists, tuples, classes, ...) are left to the dataclass's own checks, as is every
    field when the annotations cannot be resolved (e.g. a class local to a function).
    Messages read ``f"{prefix}{field} must be ..."``. Hydra's schema checks the types of
    config nodes; this does the same for dataclasses built in Python.
    """
    try:
        hints = typing.get_type_hints(cls)
    except (NameError, TypeError):
        return
    for key, value in values.items():
        hint = hints.get(key)
        union = typing.get_origin(hint) in (typing.Union, types.UnionType)
        kinds = typing.get_args(hint) if union else (hint,)
        if value is None and type(None) in kinds:
            continue
        is_bool = isinstance(value, bool | np.bool_)
        if bool in kinds:
            ok, wanted = is_bool, "True or False"
        elif float in kinds:
            ok = isinstance(value, numbers.Real) and not is_bool
            if ok and not math.isfinite(value):  # a number, but no usable one
                raise ValueError(f"{prefix}{key} must be a finite number, got {value}.")
            wanted = "a number"
        elif int in kinds:
            ok, wanted = isinstance(value, numbers.Integral) and not is_bool, "a whole number"
        elif str in kinds:
            ok, wanted = isinstance(value, str), "a string"
        else:
            continue
        if not ok:
            none = " (or None)" if type(None) in kinds else ""
            raise TypeError(f"{prefix}{key} must be {wanted}{none}, got {value!r}.")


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
        eval_images: cap (≥ 1) on test/OOD images used by evaluation (None = all).
    """

    # The defaults are conf/profile/default.yaml's values (tests check it): they fill in the
    # keys a profile leaves out, so ProfileConfig() and profile=default are one profile.
    name: str = "default"
    image_height: int = 96
    image_width: int = 128
    id_images: int = 4000
    ood_images: int = 800
    epochs: int = 30
    autoencoder_epochs: int = 16
    inpainter_epochs: int = 10
    inpainter_free_holes: float = 0.5
    batch_size: int = 64
    patience: int = 4
    training_threads: int = 2
    trials: int = 10
    eval_images: int | None = None

    def __post_init__(self) -> None:
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        try:  # a float or a string would fail (or be silently used) much later
            check_field_types(type(self), values, "profile.")
        except (TypeError, ValueError) as error:
            raise ConfigError(str(error)) from None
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
        if self.eval_images is not None and self.eval_images < 1:
            raise ConfigError(
                f"profile.eval_images must be ≥ 1 (or null for all images), got {self.eval_images}."
            )


T = TypeVar("T")


def omegaconf_error_text(error: Exception, where: str = "") -> str:
    """``'<where>.<key>': <what>`` from an OmegaConf error, without the ``full_key:`` /
    ``object_type=`` lines that name our internal node classes."""
    key = ".".join(k for k in (where, str(getattr(error, "full_key", "") or "")) if k)
    what = str(error).splitlines()[0] if str(error) else type(error).__name__
    return f"'{key}': {what}" if key else what


def unknown_keys_message(unknown: list[str], where: str, known: Iterable[str]) -> str:
    """The one wording of an unknown config key, whichever check finds it: ``Unknown key 'kk'
    in 'estimator'; known: k, name.`` (``where`` empty: a top-level key)."""
    names = ", ".join(f"'{name}'" for name in sorted(unknown))
    place = f" in '{where}'" if where else ""
    kind = "top-level key" if not where else "key"
    plural = "s" if len(unknown) > 1 else ""
    listed = ", ".join(sorted(known))
    return f"Unknown {kind}{plural} {names}{place}{'; known: ' + listed if listed else ''}."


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
        raise ConfigError(unknown_keys_message(unknown, where, known))
    try:
        schema = OmegaConf.structured(cls)
        merged = OmegaConf.merge(schema, data)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as error:
        raise ConfigError(f"Bad value in {omegaconf_error_text(error, where)}.") from error
    except ConfigError:
        raise
    except ValueError as error:  # a range check in the dataclass's __post_init__
        raise ConfigError(f"Bad value in '{where}': {error}") from error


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


def load_profile(name: str) -> ProfileConfig:
    """A shipped profile preset (``conf/profile/<name>.yaml``) as a :class:`ProfileConfig`."""
    import yaml

    path = resources.files("parce_bench.conf") / "profile" / f"{name}.yaml"
    if not path.is_file():
        known = preset_names("profile")
        raise ConfigError(f"Unknown profile '{name}'; known profiles: {', '.join(known)}.")
    return to_dataclass(yaml.safe_load(path.read_text()), ProfileConfig, f"profile {name}")
