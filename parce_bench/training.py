"""Training of the perception networks, with early stopping, seeds and the artifact cache.

:func:`load_models` is the entry point: it returns the classifier, autoencoder and inpainter
for a profile, a seed and a dataset, training them on first use (with progress bars) and
loading the cached state dicts (``weights_only=True``) afterwards.
"""

from __future__ import annotations

import copy
import hashlib
import json
import logging
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from parce_bench.cache import ArtifactCache, as_cache, atomic_write_json, code_identity
from parce_bench.device import device_key, device_of
from parce_bench.images import to_tensor
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels
from parce_bench.models import Autoencoder, Classifier
from parce_bench.profile import ProfileConfig, as_profile
from parce_bench.segmentation import SegmenterParams, colour_segments, segment_batch
from parce_bench.weights import load_state_dict

log = logging.getLogger("parce_bench")

#: Bump when the architectures or the training recipe change, so old artifacts are rebuilt.
MODELS_VERSION = 2
#: Evaluation batch size of helper passes (no gradients, bounded memory).
EVAL_BATCH = 256


@dataclass
class TrainConfig:
    """How one network is trained.

    Attributes:
        epochs: maximum epochs.
        batch_size: minibatch size.
        patience: stop after this many epochs without a better holdout loss (best is kept).
        learning_rate: Adam's step size (1e-3 in the reference).
        seed: seeds initial weights and batch order.
    """

    epochs: int = 30
    batch_size: int = 64
    patience: int = 4
    learning_rate: float = 1e-3
    seed: int = 0

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.patience < 1:
            raise ValueError(
                "TrainConfig needs epochs, batch_size and patience ≥ 1, got "
                f"{self.epochs}, {self.batch_size}, {self.patience}."
            )
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}.")

    @classmethod
    def from_profile(cls, profile: ProfileConfig, seed: int, epochs: int | None = None):
        """The profile's training sizes (``epochs`` overrides the profile's)."""
        return cls(
            epochs=profile.epochs if epochs is None else epochs,
            batch_size=profile.batch_size,
            patience=profile.patience,
            seed=seed,
        )


Batch = tuple[torch.Tensor, ...]


def _fit(
    net: nn.Module,
    loss_fn: Callable[[nn.Module, Batch], torch.Tensor],
    train_batches: Callable[[np.random.Generator], Iterator[Batch]],
    holdout_batches: Callable[[], Iterator[Batch]],
    config: TrainConfig,
    desc: str,
) -> nn.Module:
    """Adam training with early stopping on the holdout loss, on the device ``net`` is on
    (the batches are moved there).

    Returns the best epoch's net (in eval mode) with its per-epoch losses in ``history_``.
    """
    device = device_of(net)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    rng = np.random.default_rng(config.seed)
    best_loss, best_state, stale, history = float("inf"), None, 0, []
    bar = tqdm(range(config.epochs), desc=desc, unit="epoch")
    for epoch in bar:
        net.train()
        total, count = 0.0, 0
        for batch in train_batches(rng):
            batch = _on(batch, device)
            optimizer.zero_grad()
            loss = loss_fn(net, batch)
            loss.backward()
            optimizer.step()
            total, count = total + loss.item() * len(batch[0]), count + len(batch[0])
        net.eval()
        with torch.no_grad():
            held = [(float(loss_fn(net, _on(b, device))), len(b[0])) for b in holdout_batches()]
        holdout_loss = sum(v * n for v, n in held) / sum(n for _, n in held)
        history.append({"epoch": epoch, "train": total / count, "holdout": holdout_loss})
        bar.set_postfix(train=f"{total / count:.4f}", holdout=f"{holdout_loss:.4f}")
        if holdout_loss < best_loss:
            best_loss, best_state, stale = holdout_loss, copy.deepcopy(net.state_dict()), 0
        else:
            stale += 1
            if stale >= config.patience:
                break
    net.load_state_dict(best_state)
    net.history_ = history
    return net.eval()


def _on(batch: Batch, device: torch.device) -> Batch:
    """``batch`` with every tensor on ``device``."""
    return tuple(tensor.to(device) for tensor in batch)


def _batches(
    arrays: tuple[np.ndarray, ...],
    batch_size: int,
    rng: np.random.Generator | None,
    flip: bool = False,
) -> Iterator[Batch]:
    """Minibatches of aligned arrays (shuffled when ``rng`` is given); images → float tensors.

    ``flip`` mirrors a random half of each training batch left–right (every array with image
    axes alike): the terrain classes do not depend on the side the sun or a crater is on, and
    the mirrored copies double the data the classifier sees without rendering more.
    """
    order = np.arange(len(arrays[0])) if rng is None else rng.permutation(len(arrays[0]))
    for start in range(0, len(order), batch_size):
        index = order[start : start + batch_size]
        batch = [a[index] for a in arrays]
        if flip and rng is not None:
            mirrored = rng.random(len(index)) < 0.5
            batch = [_mirror(a, mirrored) if a.ndim >= 3 else a for a in batch]
        yield tuple(to_tensor(a) if a.ndim == 4 else torch.from_numpy(a) for a in batch)


def _mirror(array: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``array`` (B, H, W[, C]) with the chosen rows flipped left–right."""
    out = array.copy()
    out[rows] = out[rows][:, :, ::-1]
    return out


def _check_trainable(train: ImageSet, holdout: ImageSet) -> None:
    for name, split in (("train", train), ("holdout", holdout)):
        if len(split) == 0:
            raise ValueError(f"The {name} split is empty; training needs images.")
        if np.any(split.labels < 0):
            raise ValueError(f"The {name} split holds OOD images (label -1); use ID images only.")


def train_classifier(
    train: ImageSet,
    holdout: ImageSet,
    config: TrainConfig,
    device: torch.device | None = None,
    architecture: Callable[[int, tuple[int, int]], nn.Module] = Classifier,
) -> nn.Module:
    """Train a classifier on ID images with cross-entropy on its logits, on ``device``
    (default: the CPU).

    ``architecture(num_classes, image_size)`` builds the untrained network, after the
    seed is set; the default is the reference :class:`Classifier`. Another one (a module
    mapping image batches to logits) is trained by the same recipe.
    """
    _check_trainable(train, holdout)
    torch.manual_seed(config.seed)
    net = architecture(len(train.class_names), train.image_size).to(device or "cpu")

    def loss(net: nn.Module, batch: Batch) -> torch.Tensor:
        return F.cross_entropy(net(batch[0]), batch[1])

    arrays, held = (train.images, train.labels), (holdout.images, holdout.labels)
    net = _fit(
        net,
        loss,
        lambda rng: _batches(arrays, config.batch_size, rng, flip=True),
        lambda: _batches(held, EVAL_BATCH, None),
        config,
        f"classifier (seed {config.seed})",
    )
    return net


def train_autoencoder(
    train: ImageSet, holdout: ImageSet, config: TrainConfig, device: torch.device | None = None
) -> Autoencoder:
    """Train an :class:`Autoencoder` (MSE of the reconstruction, input in [0, 1]), on
    ``device`` (default: the CPU)."""
    _check_trainable(train, holdout)
    torch.manual_seed(config.seed)
    net = Autoencoder(train.image_size).to(device or "cpu")

    def loss(net: nn.Module, batch: Batch) -> torch.Tensor:
        return F.mse_loss(net(batch[0]), batch[0])

    net = _fit(
        net,
        loss,
        lambda rng: _batches((train.images,), config.batch_size, rng),
        lambda: _batches((holdout.images,), EVAL_BATCH, None),
        config,
        "autoencoder",
    )
    return net


def _hole_groups(images: np.ndarray, segmenter: SegmenterParams) -> np.ndarray:
    """Each pixel's colour group ``(N, H, W)``: the holes the mapper inpaints together."""
    labels = segment_batch(images, segmenter)
    return np.stack([colour_segments(image_labels)[image_labels] for image_labels in labels])


def _group_holes(groups: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One random colour group per image as its hole → masks ``(N, H, W)`` bool."""
    counts = groups.reshape(len(groups), -1).max(axis=1) + 1
    chosen = (rng.random(len(groups)) * counts).astype(np.int64)
    return groups == chosen[:, None, None]


def ellipse_holes(count: int, height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` random axis-aligned elliptic holes ``(count, height, width)`` bool.

    Centres are uniform over the image; semi-axes are 6–30 % of the height and 4–25 % of
    the width, so a hole is about as large as a segment group and, placed anywhere, often
    straddles the horizon or an edge between terrains — which no Felzenszwalb segment of an
    ID image does. A hole may reach past the border (then only its inside part counts), but
    its centre is always inside, so it is never empty.
    """
    rows, cols = np.mgrid[0:height, 0:width]
    centre_y, centre_x = rng.uniform(0, height, count), rng.uniform(0, width, count)
    axis_y = rng.uniform(0.06, 0.30, count) * height
    axis_x = rng.uniform(0.04, 0.25, count) * width
    dy = (rows[None] - centre_y[:, None, None]) / axis_y[:, None, None]
    dx = (cols[None] - centre_x[:, None, None]) / axis_x[:, None, None]
    return dy**2 + dx**2 <= 1.0


def training_holes(groups: np.ndarray, free_share: float, rng: np.random.Generator) -> np.ndarray:
    """One hole per image ``(N, H, W)``: a random ellipse with chance ``free_share``, else a
    random colour group of its segments (what the mapper inpaints)."""
    holes = _group_holes(groups, rng)
    free = rng.random(len(groups)) < free_share
    holes[free] = ellipse_holes(int(free.sum()), *groups.shape[1:], rng)
    return holes


def train_inpainter(
    autoencoder: Autoencoder,
    train: ImageSet,
    holdout: ImageSet,
    config: TrainConfig,
    segmenter: SegmenterParams,
    free_hole_share: float = 0.5,
) -> Autoencoder:
    """Fine-tune a copy of ``autoencoder`` to fill holes (pixels set to 1.0), on the device
    ``autoencoder`` is on.

    The loss is the squared error over the hole's pixels only — what PaRCE's regional score
    measures (the reference trained on whole-image MSE but scored the hole). Every epoch draws
    a new hole per training image (and mirrors half of them), so the inpainter learns to fill
    any region instead of memorising one hole per image. A hole is, with chance
    ``free_hole_share``, a random ellipse (:func:`ellipse_holes`), else one of the colour
    groups of Felzenszwalb segments that the mapper inpaints together. Segment holes alone
    (``free_hole_share=0``, the reference's recipe) never cross the horizon, so the inpainter
    learns that every hole is ground and fills the silhouette of an obstacle standing against
    the black sky with grey regolith — close to a white astronaut or habitat, which then looks
    familiar. The holdout holes are drawn the same way once and stay fixed, so early stopping
    compares like with like.
    """
    _check_trainable(train, holdout)
    if not 0.0 <= free_hole_share <= 1.0:
        raise ValueError(f"free_hole_share must be in [0, 1], got {free_hole_share}.")
    net = copy.deepcopy(autoencoder)
    # segment once (Felzenszwalb is the slow part); holes are drawn from the groups per epoch
    train_groups = _hole_groups(train.images, segmenter)
    holdout_holes = training_holes(
        _hole_groups(holdout.images, segmenter),
        free_hole_share,
        np.random.default_rng(config.seed),
    )

    def loss(net: nn.Module, batch: Batch) -> torch.Tensor:
        images, holes = batch
        hole = holes.unsqueeze(1)
        output = net(images.masked_fill(hole, 1.0))
        squared = (output - images).pow(2).masked_fill(~hole, 0.0)
        return squared.sum() / (hole.sum() * 3).clamp(min=1)

    def train_batches(rng: np.random.Generator) -> Iterator[Batch]:
        holes = training_holes(train_groups, free_hole_share, rng)
        return _batches((train.images, holes), config.batch_size, rng, flip=True)

    net = _fit(
        net,
        loss,
        train_batches,
        lambda: _batches((holdout.images, holdout_holes), EVAL_BATCH, None),
        config,
        "inpainter",
    )
    return net


# --- helpers used by estimators and evaluation -------------------------------------------
def predict_logits(classifier: nn.Module, images: np.ndarray) -> torch.Tensor:
    """Logits of ``images`` in evaluation batches, on the classifier's device; returned on
    the CPU."""
    device = device_of(classifier)
    batches = _batches((images,), EVAL_BATCH, None)
    with torch.no_grad():
        return torch.cat([classifier(b[0].to(device)).cpu() for b in batches])


def accuracy(classifier: nn.Module, split: ImageSet) -> float:
    """Share of ``split`` the classifier labels correctly."""
    predicted = predict_logits(classifier, split.images).argmax(dim=1).numpy()
    return float(np.mean(predicted == split.labels))


def _untrained_copy(net: nn.Module) -> nn.Module:
    """A copy of ``net`` that reports no training epochs of its own."""
    duplicate = copy.deepcopy(net)
    duplicate.history_ = []
    return duplicate


# --- the cached set of models ------------------------------------------------------------
def data_fingerprint(*splits: ImageSet) -> str:
    """SHA-256 of the images and labels of ``splits``: the data part of the models' cache key."""
    digest = hashlib.sha256()
    for split in splits:
        digest.update(np.ascontiguousarray(split.images).tobytes())
        digest.update(np.ascontiguousarray(split.labels).tobytes())
    return digest.hexdigest()[:16]


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run the block with ``threads`` torch threads, then restore the previous count."""
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


#: The trained networks, in training order (the inpainter starts from the autoencoder); each
#: is cached as an artifact of its own (``model_<name>``), the set as ``models``.
MODEL_NETS = ("classifier", "autoencoder", "inpainter")

#: The modules whose code trains the models (their identity is in the models' cache key).
MODELS_CODE = ("parce_bench.training", "parce_bench.models", "parce_bench.segmentation")


def models_config(
    profile: ProfileConfig,
    seed: int,
    splits: dict[str, ImageSet],
    device: torch.device | None = None,
) -> dict:
    """Exactly what determines the trained models (their cache key), trained on ``device``
    (default: the CPU)."""
    return {
        "version": MODELS_VERSION,
        "seed": seed,
        **asdict(profile.training),
        "segmenter": asdict(SegmenterParams()),
        "class_names": list(splits["train"].class_names),
        "data": data_fingerprint(splits["train"], splits["holdout"]),
        "code": code_identity(*MODELS_CODE),
        **device_key(torch.device(device or "cpu")),
    }


def load_models(
    profile: ProfileConfig | str,
    seed: int,
    splits: dict[str, ImageSet],
    cache: ArtifactCache | str | Path | None = None,
    device: torch.device | str | None = None,
) -> PerceptionModels:
    """Classifier, autoencoder and inpainter for ``splits``: trained once, then cached.

    Args:
        profile: training sizes (epochs, batch size, patience), or a profile's name.
        seed: seeds the weights and batch order.
        splits: at least ``"train"`` and ``"holdout"`` (ID images).
        cache: where artifacts live, or its folder (default: :class:`ArtifactCache` at its
            default root).
        device: where the networks train and are returned (default: the CPU); networks
            trained on a GPU are cached under a key of their own.
    """
    if not isinstance(splits, Mapping):
        raise TypeError(
            "load_models needs splits as a dict of ImageSets by name ({'train': ..., "
            f"'holdout': ...}}, what load_dataset returns), got {type(splits).__name__}."
        )
    missing = {"train", "holdout"} - set(splits)
    if missing:
        raise KeyError(f"load_models needs splits {sorted(missing)}; got {sorted(splits)}.")
    train, holdout = splits["train"], splits["holdout"]
    profile, cache = as_profile(profile), as_cache(cache)
    device = torch.device(device or "cpu")
    config = models_config(profile, seed, splits, device)
    image_size = tuple(train.image_size)

    def empty(name: str) -> nn.Module:
        if name == "classifier":
            return Classifier(len(train.class_names), image_size)
        return Autoencoder(image_size)

    def trainer(name: str) -> Callable[[], nn.Module]:
        if name == "classifier":
            return lambda: train_classifier(
                train, holdout, TrainConfig.from_profile(profile, seed), device
            )
        if name == "autoencoder":
            epochs = profile.autoencoder_epochs
            return lambda: train_autoencoder(
                train, holdout, TrainConfig.from_profile(profile, seed, epochs=epochs), device
            )

        def inpainter() -> nn.Module:
            autoencoder = nets["autoencoder"]  # as loaded from its artifact: one code path
            if profile.inpainter_epochs == 0:
                return _untrained_copy(autoencoder)
            return train_inpainter(
                autoencoder,
                train,
                holdout,
                TrainConfig.from_profile(profile, seed, epochs=profile.inpainter_epochs),
                SegmenterParams(),
                profile.inpainter_free_holes,
            )

        return inpainter

    nets: dict[str, nn.Module] = {}
    report: dict[str, dict[str, float]] = {}
    for name in MODEL_NETS:
        # each network is an artifact of its own: a run killed while training the inpainter
        # keeps the classifier and the autoencoder it had finished

        def build_net(folder: Path, name: str = name) -> None:
            start = time.perf_counter()
            with torch_threads(profile.training_threads):
                net = trainer(name)()
            entry = {"seconds": round(time.perf_counter() - start, 1), "epochs": len(net.history_)}
            log.info("trained %-11s in %6.1f s (%d epochs)", name, *entry.values())
            torch.save(net.state_dict(), folder / f"{name}.pt")
            atomic_write_json(folder / "training.json", entry)

        folder = cache.get_or_build(f"model_{name}", {**config, "net": name}, build_net)
        net = empty(name)
        net.load_state_dict(load_state_dict(folder / f"{name}.pt"))
        nets[name] = net.to(device)
        report[name] = json.loads((folder / "training.json").read_text())

    def build(folder: Path) -> None:  # the set: which networks, their training report
        meta = {
            "image_size": list(image_size),
            "class_names": list(train.class_names),
            "training": report,
        }
        atomic_write_json(folder / "meta.json", meta)

    folder = cache.get_or_build("models", config, build)
    meta = json.loads((folder / "meta.json").read_text())
    classifier, autoencoder, inpainter = (nets[name] for name in MODEL_NETS)
    return PerceptionModels(
        classifier=classifier,
        autoencoder=autoencoder,
        inpainter=inpainter,
        class_names=list(meta["class_names"]),
        image_size=image_size,
    ).eval()
