"""Image generation in training worlds: labelled ID images and OOD images with exact masks.

Training worlds are procedural terrains without unfamiliar objects (seeds distinct from the
scenarios'). A camera pose is drawn by picking a ground point of the class that is short of
images and standing a few metres in front of it; the image's label is the class covering most
of the ground pixels (exact, from the class map), and it is kept only when that class covers
at least ``min_dominant_share`` of them and still has room in its quota — so classes come out
balanced. An OOD image places one unfamiliar object in view of a random pose; its mask is the
object's pixels in the segmentation buffer, and it is kept when the object covers at least
``min_object_share`` of the frame.

OOD images show only the main kinds (:data:`~parce_bench.sim.assets.MAIN_KINDS`: astronaut,
habitat, ladder). The held-out kinds (:data:`~parce_bench.sim.assets.NOVEL_KINDS`: lander,
rover) appear only in the separate 'novel' set of :meth:`DatasetGenerator.novel_images`, drawn
from a random stream of its own, so that building it changes no ID or OOD image; nothing is
built, fitted, tuned or calibrated on it.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from parce_bench.camera import DEFAULT_IMAGE_SIZE, CameraModel
from parce_bench.imageset import OOD_LABEL, ImageSet
from parce_bench.sim.assets import (
    MAIN_KINDS,
    NOVEL_KINDS,
    OBJECT_KINDS,
    is_novel,
)
from parce_bench.sim.rendering import RenderConfig, object_mask, pixel_classes
from parce_bench.sim.terrain import CLASS_NAMES, Terrain, TerrainConfig, generate_terrain
from parce_bench.sim.world import PlacedObject, World

#: Bump when generation changes in a way that changes the images (part of the cache key).
#: 2: obstacles are meshes with physical albedos, in poses and types (issue 30).
GENERATOR_VERSION = 2
#: Training-world seeds start here, far from the scenarios' terrain seeds.
TRAIN_WORLD_SEED_BASE = 100_000
#: The novel set's random stream: ``default_rng([seed, NOVEL_STREAM])``, apart from the ID/OOD one.
NOVEL_STREAM = 7_000_001


@dataclass(frozen=True)
class GenerationConfig:
    """What determines a generated dataset.

    Attributes:
        image_height, image_width: image size.
        id_images, ood_images: numbers of images.
        seed: random seed (poses, worlds).
        train_worlds: number of distinct training terrains.
        min_dominant_share: an ID image's label class must cover this share of its ground.
            0.75: an image whose ground is split 55/45 between two classes has no honest
            single label (at 0.55 such images capped test accuracy at 0.84; at 0.75 it is
            0.90 with the same classifier).
        min_object_share: an OOD image's object must cover this share of the frame.
        ood_objects: object kinds for OOD images (registered kinds that are not held out;
            default :data:`~parce_bench.sim.assets.MAIN_KINDS`).
        novel_images: number of images in the held-out 'novel' set (0: none).
        novel_objects: its kinds (held-out kinds only; default
            :data:`~parce_bench.sim.assets.NOVEL_KINDS`).
        view_distance_m: (min, max) distance from the camera to the chosen ground point.
        object_distance_m: (min, max) distance to an OOD object, scaled up for objects
            wider than 4 m (the habitat) so they fit the frame.
        world_margin_m: camera poses stay this far inside the world's border.
        terrain, render: the world's shape and light.
    """

    image_height: int = DEFAULT_IMAGE_SIZE[0]
    image_width: int = DEFAULT_IMAGE_SIZE[1]
    id_images: int = 4000
    ood_images: int = 800
    seed: int = 0
    train_worlds: int = 4
    min_dominant_share: float = 0.75
    min_object_share: float = 0.05
    ood_objects: tuple[str, ...] = MAIN_KINDS
    novel_images: int = 0
    novel_objects: tuple[str, ...] = NOVEL_KINDS
    view_distance_m: tuple[float, float] = (2.0, 5.0)
    object_distance_m: tuple[float, float] = (2.0, 6.0)
    world_margin_m: float = 12.0
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    render: RenderConfig = field(default_factory=RenderConfig)

    def __post_init__(self) -> None:
        unknown = [k for k in (*self.ood_objects, *self.novel_objects) if k not in OBJECT_KINDS]
        if unknown:
            raise ValueError(
                f"Unknown OOD object kind(s) {unknown}; known: {sorted(OBJECT_KINDS)}."
            )
        held_out = [kind for kind in self.ood_objects if is_novel(kind)]
        if held_out:
            raise ValueError(
                f"OOD object kind(s) {held_out} are held out for the novel test set; they go "
                "in novel_objects (DatasetGenerator.novel_images), never in ood_objects."
            )
        main = [kind for kind in self.novel_objects if not is_novel(kind)]
        if main:
            raise ValueError(
                f"novel_objects {main} are not held-out kinds; the novel set holds only kinds "
                "that nothing is built or fitted on (see parce_bench.sim.assets.novel_kinds())."
            )
        if not self.ood_objects or (self.novel_images and not self.novel_objects):
            raise ValueError("ood_objects (and novel_objects when novel_images > 0) are empty.")
        if self.novel_images < 0:
            raise ValueError(f"novel_images must be ≥ 0, got {self.novel_images}.")
        if not 0.0 < self.min_dominant_share <= 1.0 or not 0.0 < self.min_object_share < 1.0:
            raise ValueError("min_dominant_share must be in (0, 1] and min_object_share in (0, 1).")


#: ID candidates drawn ahead per worker process (see :meth:`DatasetGenerator.id_images`).
ID_BATCH_PER_WORKER = 4
#: Seconds between a render worker's looks at whether its parent process still lives.
PARENT_POLL_SECONDS = 1.0


@dataclass(frozen=True)
class View:
    """A camera view to render: the rover ground frame at ``(x, y)`` with heading ``yaw``
    in training world ``world``, with ``placed`` in it (an OOD view) or nothing (an ID view)."""

    world: int
    x: float
    y: float
    yaw: float
    placed: PlacedObject | None = None


@dataclass(frozen=True)
class Placement:
    """The random draws of one OOD candidate, which do not depend on the object's kind:
    the camera pose, then the object's distance factor, bearing factor and heading (deg)."""

    world: int
    x: float
    y: float
    yaw: float
    distance: float
    bearing: float
    heading: float


class ViewRenderer:
    """The training worlds' PyBullet side: renders :class:`View`\\ s, in this process or in
    a worker's."""

    def __init__(self, config: GenerationConfig, terrains: list[Terrain]) -> None:
        self.config = config
        self.camera = CameraModel(width=config.image_width, height=config.image_height)
        self.worlds = [World(terrain, config.render) for terrain in terrains]

    def render(self, view: View) -> tuple[np.ndarray, Any]:
        """An ID view's image and dominant ground class (None if no class dominates enough),
        or an OOD view's image and its object's exact mask."""
        world = self.worlds[view.world]
        position, rotation = world.ground_pose(view.x, view.y, view.yaw)
        if view.placed is None:
            return self._labelled(world, position, rotation)
        body = world.add_object(view.placed)
        try:
            frame = world.render(self.camera, position, rotation)
        finally:
            world.remove_object(body)
        return frame.rgb, object_mask(frame, [body])

    def _labelled(self, world: World, position, rotation) -> tuple[np.ndarray, int | None]:
        frame = world.render(self.camera, position, rotation)
        classes = pixel_classes(frame, self.camera, world.terrain, world.terrain_body)
        ground = classes[classes >= 0]
        if ground.size < 0.3 * classes.size:
            return frame.rgb, None
        counts = np.bincount(ground, minlength=len(CLASS_NAMES))
        label = int(np.argmax(counts))
        dominant = counts[label] >= self.config.min_dominant_share * ground.size
        return frame.rgb, label if dominant else None

    def close(self) -> None:
        for world in self.worlds:
            world.close()


class RenderPool:
    """Worker processes, each with a :class:`ViewRenderer` of the same terrains.

    Forked, so that they share the terrains and the object kinds registered at run time
    without pickling them, and import nothing again (a script without a ``__main__`` guard
    works); the parent's file locks are not kept by them (:mod:`parce_bench.file_locks`).
    """

    def __init__(self, config: GenerationConfig, terrains: list[Terrain], workers: int) -> None:
        self._executor = ProcessPoolExecutor(
            workers,
            mp_context=multiprocessing.get_context("fork"),
            initializer=_start_worker,
            initargs=(config, terrains, os.getpid()),
        )

    @staticmethod
    def available() -> bool:
        """Whether this platform forks (not Windows): elsewhere rendering stays in one process."""
        return "fork" in multiprocessing.get_all_start_methods()

    def render(self, views: list[View]) -> list[tuple[np.ndarray, Any]]:
        """The views' renders, in order."""
        return list(self._executor.map(_render_in_worker, views))

    def close(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)


_worker: list[ViewRenderer] = []  # a worker process's renderer


def _start_worker(config: GenerationConfig, terrains: list[Terrain], parent: int) -> None:
    # Ctrl-C reaches the whole process group: the parent handles it and ends the pool; the
    # parent's SIGTERM handler (record the run as failed) is not the worker's to run
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker.append(ViewRenderer(config, terrains))

    def exit_with_parent() -> None:  # a parent killed by SIGKILL cannot end its pool
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=exit_with_parent, name="parent-watch", daemon=True).start()


def _render_in_worker(view: View) -> tuple[np.ndarray, Any]:
    return _worker[0].render(view)


class DatasetGenerator:
    """Renders ID and OOD images from the training worlds of a :class:`GenerationConfig`.

    ``workers`` > 1 renders in that many worker processes (:class:`RenderPool`, each with its
    own PyBullet worlds) while this process draws the camera poses from the one random
    stream, so the images are the same for any number of workers (see :meth:`id_images`).
    """

    def __init__(self, config: GenerationConfig, workers: int = 1) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer ≥ 1, got {workers!r}.")
        self.config = config
        self.workers = workers if RenderPool.available() else 1
        self.camera = CameraModel(width=config.image_width, height=config.image_height)
        self.rng = np.random.default_rng(config.seed)
        self.terrains = [
            generate_terrain(config.terrain, TRAIN_WORLD_SEED_BASE + 1000 * config.seed + k)
            for k in range(config.train_worlds)
        ]
        # Ground cells of every class, per world, inside the margin: where to aim the camera.
        self._cells = [self._class_cells(terrain) for terrain in self.terrains]
        self._renderer: ViewRenderer | None = None
        self._pool: RenderPool | None = None

    @property
    def worlds(self) -> list[World]:
        """This process's PyBullet worlds (built on first use), one per terrain."""
        return self._local_renderer().worlds

    def _local_renderer(self) -> ViewRenderer:
        if self._renderer is None:
            self._renderer = ViewRenderer(self.config, self.terrains)
        return self._renderer

    def _class_cells(self, terrain: Terrain) -> list[np.ndarray]:
        cells = terrain.config.texture_size
        step = terrain.config.size_m / cells
        coords = terrain.extent[0] + (np.arange(cells) + 0.5) * step
        xs, ys = np.meshgrid(coords, coords)
        inside = terrain.inside(np.stack([xs, ys], axis=-1), self.config.world_margin_m)
        return [
            np.stack([xs[m], ys[m]], axis=-1)
            for m in (inside & (terrain.class_map == c) for c in range(len(CLASS_NAMES)))
        ]

    def close(self) -> None:
        """End the worker processes and disconnect this process's worlds (safe to call twice)."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _render(self, views: list[View]) -> list[tuple[np.ndarray, Any]]:
        """Render ``views`` in order, in the worker processes when there are any."""
        if self.workers > 1 and len(views) > 1 and self._pool is None:
            self._pool = RenderPool(self.config, self.terrains, self.workers)
        if self._pool is not None:
            return self._pool.render(views)
        renderer = self._local_renderer()
        return [renderer.render(view) for view in views]

    # --- ID -----------------------------------------------------------------------------------
    def id_images(self, progress: bool = True) -> ImageSet:
        """``id_images`` labelled images, classes balanced by quota.

        Each candidate view is drawn for a class that is short of images, rendered, and kept
        when its dominant class still has room. With workers, a batch of candidates is drawn
        ahead for the classes short *now* and rendered together; when an accepted image fills
        a class's quota the later candidates were drawn for the wrong classes, so the random
        stream is rewound to just after the filling one and they are drawn again. The kept
        images are thereby exactly those of one-at-a-time generation.
        """
        cfg = self.config
        n_classes = len(CLASS_NAMES)
        quota = np.full(n_classes, cfg.id_images // n_classes)
        quota[: cfg.id_images % n_classes] += 1
        counts = np.zeros(n_classes, dtype=int)
        images, labels = [], []
        attempts, max_attempts = 0, 40 * cfg.id_images
        # fills of a quota rewind the batch, so a few renders per fill are drawn in vain
        batch = 1 if self.workers == 1 else ID_BATCH_PER_WORKER * self.workers
        with tqdm(total=cfg.id_images, desc="ID images", disable=not progress) as bar:
            while counts.sum() < cfg.id_images:
                short = np.flatnonzero(counts < quota)
                drafts = [self._id_candidate(short) for _ in range(batch)]
                views = [view for view, _ in drafts if view is not None]
                rendered = iter(self._render(views))
                for view, state_after in drafts:
                    attempts += 1
                    if attempts > max_attempts:
                        raise RuntimeError(
                            f"Could not fill the class quotas after {max_attempts} renders "
                            f"(have {dict(zip(CLASS_NAMES, counts.tolist(), strict=True))}); "
                            "lower min_dominant_share or make the rare classes' regions larger."
                        )
                    if view is None:
                        continue
                    rgb, label = next(rendered)
                    if label is None or counts[label] >= quota[label]:
                        continue
                    images.append(rgb)
                    labels.append(label)
                    counts[label] += 1
                    bar.update(1)
                    if counts[label] == quota[label]:  # the short classes change: redraw
                        self.rng.bit_generator.state = state_after
                        break
        masks = np.zeros((len(images), cfg.image_height, cfg.image_width), dtype=bool)
        return ImageSet(np.stack(images), np.array(labels), list(CLASS_NAMES), masks)

    def _id_candidate(self, short: np.ndarray) -> tuple[View | None, dict]:
        """A view aimed at ground of a class in ``short`` (None when the chosen world has no
        such ground), and the random stream's state after drawing it."""
        cfg = self.config
        wanted = int(self.rng.choice(short))
        k = int(self.rng.integers(len(self.terrains)))
        cells = self._cells[k][wanted]
        if len(cells) == 0:
            return None, self.rng.bit_generator.state
        target = cells[self.rng.integers(len(cells))]
        distance = self.rng.uniform(*cfg.view_distance_m)
        yaw = self.rng.uniform(-np.pi, np.pi)
        x, y = target - distance * np.array([np.cos(yaw), np.sin(yaw)])
        return View(k, float(x), float(y), float(yaw)), self.rng.bit_generator.state

    # --- OOD ----------------------------------------------------------------------------------
    def ood_images(self, progress: bool = True) -> ImageSet:
        """``ood_images`` images each showing one unfamiliar object, with its exact mask."""
        cfg = self.config
        return self._object_images(
            cfg.ood_objects, cfg.ood_images, self.rng, "OOD images", progress
        )

    def novel_images(self, progress: bool = True, count: int | None = None) -> ImageSet:
        """The held-out 'novel' set: ``novel_images`` (or ``count``) images, one held-out
        object each (``novel_objects``), with exact masks; labels are ``OOD_LABEL``.

        Drawn from its own random stream (:data:`NOVEL_STREAM`), so it is the same whether or
        not the ID and OOD images were made first, and making it changes none of theirs.
        """
        cfg = self.config
        count = cfg.novel_images if count is None else count
        rng = np.random.default_rng([cfg.seed, NOVEL_STREAM])
        return self._object_images(cfg.novel_objects, count, rng, "novel images", progress)

    def _object_images(
        self, kinds: tuple[str, ...], count: int, rng: np.random.Generator, desc: str, progress
    ) -> ImageSet:
        """``count`` images, the kinds in turn, each kept when its object covers enough.

        A candidate's random draws do not depend on its kind, which is the turn's: with
        workers, the next candidates are rendered together as the current kind (right when
        the ones before them are rejected, the usual case); after an accepted one, the rest
        are rendered again as the next kind. The images are those of one-at-a-time generation.
        """
        cfg = self.config
        images, masks = [], []
        attempts, max_attempts = 0, 40 * count
        drafts: list[tuple[Placement, dict]] = []  # drawn (with the state before), undecided
        with tqdm(total=count, desc=desc, disable=not progress) as bar:
            while len(images) < count:
                kind = kinds[len(images) % len(kinds)]
                while len(drafts) < self.workers:
                    state_before = rng.bit_generator.state
                    drafts.append((self._placement(rng), state_before))
                views = [self._object_view(placement, kind) for placement, _ in drafts]
                decided = 0
                for rgb, mask in self._render(views):
                    decided += 1
                    attempts += 1
                    if attempts > max_attempts:
                        raise RuntimeError(
                            f"Only {len(images)} of {count} {desc} after "
                            f"{max_attempts} renders; lower min_object_share."
                        )
                    if mask.mean() < cfg.min_object_share:
                        continue
                    images.append(rgb)
                    masks.append(mask)
                    bar.update(1)
                    break  # the next image is of the next kind
                drafts = drafts[decided:]
        if drafts:  # drawn ahead but not needed: leave the stream where one-at-a-time would
            rng.bit_generator.state = drafts[0][1]
        shape = (0, cfg.image_height, cfg.image_width)
        labels = np.full(len(images), OOD_LABEL)
        return ImageSet(
            np.stack(images) if images else np.zeros((*shape, 3), np.uint8),
            labels,
            list(CLASS_NAMES),
            np.stack(masks) if masks else np.zeros(shape, bool),
        )

    def _placement(self, rng: np.random.Generator) -> Placement:
        half = self.terrains[0].config.size_m / 2.0 - self.config.world_margin_m
        world = int(rng.integers(len(self.terrains)))
        x, y = rng.uniform(-half, half, size=2)
        yaw = rng.uniform(-np.pi, np.pi)
        distance = rng.uniform(*self.config.object_distance_m)
        bearing = rng.uniform(-0.4, 0.4)
        heading = rng.uniform(0, 360)
        return Placement(world, float(x), float(y), float(yaw), distance, bearing, heading)

    def _object_view(self, placement: Placement, kind: str) -> View:
        """The view of ``placement`` with an object of ``kind`` in it."""
        size = float(np.ptp(PlacedObject(kind, 0.0, 0.0).footprint(), axis=0).max())
        # wider objects (the habitat) stand farther off so that they fit the frame
        distance = max(1.0, size / 4.0) * placement.distance
        # somewhere across the horizontal field of view, facing any way
        bearing = np.radians(placement.bearing * self.camera.fov_x_deg)
        ox = placement.x + distance * np.cos(placement.yaw + bearing)
        oy = placement.y + distance * np.sin(placement.yaw + bearing)
        # the object's variant (pose, type) follows from this placement (assets.placement_variant)
        placed = PlacedObject(kind, float(ox), float(oy), float(placement.heading))
        return View(placement.world, placement.x, placement.y, placement.yaw, placed)
