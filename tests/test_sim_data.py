"""Datasets: exact labels and masks, splits, cache, clustering, your own images, task=data."""

import dataclasses
import json

import numpy as np
import pytest
from helpers import run_main
from PIL import Image
from sklearn.metrics import adjusted_rand_score

from parce_bench.cache import ArtifactCache
from parce_bench.data import dataset_key, load_dataset
from parce_bench.data.clusters import cluster_labelled
from parce_bench.data.folder import read_image_folder
from parce_bench.errors import ConfigError
from parce_bench.sim.dataset import DatasetGenerator, GenerationConfig
from parce_bench.sim.rendering import pixel_classes, pixel_world_points
from parce_bench.sim.terrain import CLASS_INDEX, CLASS_NAMES

pytestmark = pytest.mark.integration


def test_quick_dataset_splits_sizes_balance_and_masks(quick_dataset, quick_profile):
    train, holdout, test, ood = (quick_dataset[s] for s in ("train", "holdout", "test", "ood"))
    n_id = len(train) + len(holdout) + len(test)
    assert n_id == quick_profile.id_images and len(ood) == quick_profile.ood_images
    assert abs(len(train) / n_id - 0.72) < 0.02 and abs(len(holdout) / n_id - 0.18) < 0.02
    for split in (train, holdout, test, ood):
        assert split.class_names == list(CLASS_NAMES)
        assert split.images.shape[1:] == (
            quick_profile.image_height,
            quick_profile.image_width,
            3,
        )
    counts = np.bincount(np.concatenate([train.labels, holdout.labels, test.labels]), minlength=8)
    assert counts.min() > 0 and counts.max() <= 2 * counts.min()
    for split in (train, holdout, test):
        assert split.masks is not None and not split.masks.any()
    assert np.all(ood.labels == -1)
    shares = ood.masks.mean(axis=(1, 2))
    assert shares.min() >= 0.05 and shares.max() < 1.0
    # Masked pixels show the object, not the black sky.
    assert ood.images[ood.masks].max(axis=-1).mean() > 40


@pytest.fixture(scope="module")
def generator():
    config = GenerationConfig(image_height=48, image_width=64, id_images=16, ood_images=6)
    gen = DatasetGenerator(dataclasses.replace(config, train_worlds=1))
    yield gen
    gen.close()


def test_depth_unprojection_lands_on_the_terrain_surface(generator):
    world = generator.worlds[0]
    camera = generator.camera
    position, rotation = world.ground_pose(3.0, -2.0, 0.7)
    frame = world.render(camera, position, rotation)
    ground = frame.segmentation == world.terrain_body
    points = pixel_world_points(frame, camera)[ground]
    surface = world.terrain.height_at(points[:, :2])
    # The heightfield is triangulated, the lookup bilinear: they agree to millimetres.
    assert ground.mean() > 0.3 and np.median(np.abs(points[:, 2] - surface)) < 0.01


def test_labels_are_the_dominant_ground_class(generator):
    images = generator.id_images(progress=False)
    assert len(images) == 16 and set(images.labels) <= set(range(8))
    world = generator.worlds[0]
    # Inside a crater, looking at its floor from its centre: the crater's own class.
    crater = max(world.terrain.craters, key=lambda c: c.radius)
    position, rotation = world.ground_pose(crater.x - 0.45 * crater.radius, crater.y, 0.0)
    frame = world.render(generator.camera, position, rotation)
    classes = pixel_classes(frame, generator.camera, world.terrain, world.terrain_body)
    expected = CLASS_INDEX["dark_crater" if crater.dark else "light_crater"]
    ground = classes[classes >= 0]
    assert np.bincount(ground, minlength=8).argmax() == expected


def test_ood_masks_are_exactly_the_objects_pixels(generator):
    images = generator.ood_images(progress=False)
    assert len(images) == 6 and images.masks.shape == (6, 48, 64)
    assert np.all(images.masks.mean(axis=(1, 2)) >= 0.05)
    assert all(len(world.objects) == 0 for world in generator.worlds)  # objects removed again


def _generated(config: GenerationConfig, workers: int):
    generator = DatasetGenerator(config, workers=workers)
    try:
        sets = generator.id_images(False), generator.ood_images(False)
        state = generator.rng.bit_generator.state
        return (*sets, generator.novel_images(False)), state
    finally:
        generator.close()


def test_the_images_are_the_same_for_any_number_of_render_workers():
    # 4 per class: quotas fill often (each fill rewinds the drawn-ahead ID views), and most
    # OOD candidates are too small to keep (each kept one re-renders the rest as the next kind)
    config = GenerationConfig(
        image_height=24,
        image_width=32,
        id_images=32,
        ood_images=6,
        novel_images=3,
        train_worlds=2,
        seed=5,
    )
    (one, one_state), (three, three_state) = _generated(config, 1), _generated(config, 3)
    for a, b in zip(one, three, strict=True):
        np.testing.assert_array_equal(a.images, b.images)
        np.testing.assert_array_equal(a.labels, b.labels)
        np.testing.assert_array_equal(a.masks, b.masks)
    assert one_state == three_state  # the random stream ends where one-at-a-time leaves it
    assert np.bincount(one[0].labels, minlength=8).tolist() == [4] * 8


def test_render_workers_must_be_a_positive_count():
    with pytest.raises(ValueError, match="workers must be an integer ≥ 1, got 0"):
        DatasetGenerator(GenerationConfig(train_worlds=1), workers=0)


def test_dataset_is_cached_and_keyed_on_its_config(quick_dataset, quick_profile):
    cache = ArtifactCache()
    key = dataset_key(quick_profile, 0)
    folder = cache.get("dataset", key)
    assert folder is not None and cache.manifest(folder)["config"]["source"] == "simulator"
    again = load_dataset(quick_profile, 0, cache, progress=False)
    np.testing.assert_array_equal(again["train"].images, quick_dataset["train"].images)
    bigger = dataclasses.replace(quick_profile, image_height=64)
    assert dataset_key(bigger, 0) != key and dataset_key(quick_profile, 1) != key
    with pytest.raises(ConfigError, match="data_labels must be one of"):
        dataset_key(quick_profile, 0, labels="kmeans")


def test_cluster_labels_follow_the_scene_classes(quick_dataset):
    train = quick_dataset["train"]
    clustered = cluster_labelled(train, 8, seed=0)
    assert clustered.class_names == [f"cluster_{k}" for k in range(8)]
    assert set(np.unique(clustered.labels)) <= set(range(8))
    assert adjusted_rand_score(train.labels, clustered.labels) > 0.1


def test_bring_your_own_image_folder(tmp_path, quick_dataset, quick_profile):
    train, ood = quick_dataset["train"], quick_dataset["ood"]
    for label in (0, 1):
        folder = tmp_path / "ID" / f"class_{label}"
        folder.mkdir(parents=True)
        for i, image in enumerate(train.images[train.labels == label][:10]):
            Image.fromarray(image).save(folder / f"{i}.png")
    (tmp_path / "OOD").mkdir()
    (tmp_path / "OOD_masks").mkdir()
    for i in range(4):
        Image.fromarray(ood.images[i]).save(tmp_path / "OOD" / f"o{i}.png")
        Image.fromarray(ood.masks[i].astype(np.uint8) * 255).save(
            tmp_path / "OOD_masks" / f"o{i}.png"
        )
    splits = load_dataset(quick_profile, 0, data_dir=tmp_path, progress=False)
    assert splits["train"].class_names == ["class_0", "class_1"]
    assert sum(len(splits[s]) for s in ("train", "holdout", "test")) == 20
    np.testing.assert_array_equal(splits["ood"].masks, ood.masks[:4])
    with pytest.raises(ConfigError, match="needs an ID/<class>/ folder"):
        load_dataset(quick_profile, 0, data_dir=tmp_path / "OOD")
    # five images of a class leave its test split empty: one line, not a training error
    for extra in sorted((tmp_path / "ID" / "class_1").iterdir())[5:]:
        extra.unlink()
    with pytest.raises(ConfigError, match="class 'class_1' has 5; every class needs at least 6"):
        load_dataset(quick_profile, 0, data_dir=tmp_path, progress=False)
    # k-means puts a lone white frame in a cluster of its own: the message names the cause
    Image.fromarray(np.full_like(train.images[0], 255)).save(tmp_path / "ID" / "class_1" / "w.png")
    with pytest.raises(ConfigError, match="has 1; .* the classes are k-means clusters"):
        load_dataset(quick_profile, 0, data_dir=tmp_path, labels="clusters", progress=False)


def test_too_few_images_for_the_split_are_refused_before_rendering(tmp_path, quick_profile):
    few = dataclasses.replace(quick_profile, id_images=6 * len(CLASS_NAMES) - 1)
    with pytest.raises(ConfigError, match=rf"id_images={few.id_images} gives 5 images per terrain"):
        load_dataset(few, 0, ArtifactCache(tmp_path), progress=False)
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_task_data_prints_summary_and_writes_previews(tmp_path, quick_dataset):
    result = run_main(
        "task=data",
        "profile=quick",
        f"hydra.run.dir={tmp_path}",
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "unfamiliar pixel share" in result.stdout and "dark_crater" in result.stdout
    previews = {p.name for p in tmp_path.glob("preview_*.png")}
    assert previews == {f"preview_{n}.png" for n in CLASS_NAMES} | {
        "preview_ood.png",
        "preview_novel.png",
    }
    maps = {p.name for p in tmp_path.glob("map_*.png")}
    assert maps == {f"map_{n}.png" for n in ("astro1", "astro2", "habitat1", "ladder1", "ladder2")}
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["status"] == "complete" and results["error"] is None
    assert results["data"]["splits"]["ood"]["images"] == len(quick_dataset["ood"])


def _image_folder(root, ood_mask=True):
    """A tiny ImageFolder-style data_dir of noise images: ID/a, OOD and OOD_masks."""
    rng = np.random.default_rng(0)
    for sub in ("ID/a", "OOD", "OOD_masks"):
        (root / sub).mkdir(parents=True)
    for i in range(3):
        Image.fromarray(rng.integers(0, 255, (48, 64, 3), np.uint8)).save(root / f"ID/a/{i}.png")
    Image.fromarray(rng.integers(0, 255, (48, 64, 3), np.uint8)).save(root / "OOD/o.png")
    Image.fromarray(np.full((48, 64), 255, np.uint8)).save(root / "OOD_masks/o.png")
    return root


@pytest.mark.slow
def test_evaluate_on_own_images_without_masks_leaves_out_only_the_regional_part(tmp_path):
    rng = np.random.default_rng(0)
    data_dir = tmp_path / "data"
    for sub, count, shade in [("ID/dark", 8, 60), ("ID/light", 8, 190), ("OOD", 3, 120)]:
        (data_dir / sub).mkdir(parents=True)
        for i in range(count):
            noise = rng.integers(-30, 30, (48, 64, 3))
            image = np.clip(shade + noise, 0, 255).astype(np.uint8)
            Image.fromarray(image).save(data_dir / sub / f"{i}.png")
    command = [
        "task=evaluate",
        "profile=quick",
        "estimator=softmax",
        "mapper=parce",
        f"data_dir={data_dir}",
        f"hydra.run.dir={tmp_path / 'run'}",
    ]
    result = run_main(*command, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"data_dir={data_dir} has no OOD_masks/" in result.stderr
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    assert results["status"] == "complete" and "regional" not in results
    assert results["overall"]["correct_vs_ood"]["auroc"] is not None
    assert (tmp_path / "run" / "overall.md").is_file()
    assert not (tmp_path / "run" / "regional.md").exists()
    assert results["data_dir_fingerprint"]
    # the same command over the same images is skipped; over edited images it runs again
    again = run_main(*command, cwd=tmp_path)
    assert again.returncode == 0 and "already holds a complete result" in again.stdout
    Image.fromarray(np.full((48, 64, 3), 70, np.uint8)).save(data_dir / "ID/dark/new.png")
    edited = run_main(*command, cwd=tmp_path)
    assert edited.returncode == 0, edited.stderr[-2000:]
    assert "already holds a complete result" not in edited.stdout + edited.stderr
    rerun = json.loads((tmp_path / "run" / "results.json").read_text())
    assert rerun["data_dir_fingerprint"] != results["data_dir_fingerprint"]


def test_an_image_folder_skips_clutter_and_refuses_empty_classes_and_deep_images(
    tmp_path, quick_profile
):
    data_dir = _image_folder(tmp_path / "data")
    rng = np.random.default_rng(1)
    for clutter in ("ID/.ipynb_checkpoints", "ID/a/.ipynb_checkpoints", "OOD/__MACOSX"):
        (data_dir / clutter).mkdir()
        image = rng.integers(0, 255, (48, 64, 3), np.uint8)
        Image.fromarray(image).save(data_dir / clutter / "copy-checkpoint.png")
    id_all, ood = read_image_folder(data_dir, quick_profile)
    assert id_all.class_names == ["a"] and len(id_all) == 3 and len(ood) == 1
    (data_dir / "ID/b").mkdir()
    with pytest.raises(ConfigError, match="ID/b has no images .*remove the folder or add at"):
        read_image_folder(data_dir, quick_profile)
    (data_dir / "ID/b").rmdir()
    # 16 bits per channel: Pillow's RGB conversion would clip it at 255 without a word
    Image.fromarray(np.full((48, 64), 40000, np.uint16)).save(data_dir / "ID/a/deep.png")
    with pytest.raises(ConfigError, match="deep.png is a I;16 image; only 8-bit images"):
        read_image_folder(data_dir, quick_profile)


@pytest.mark.parametrize("damage", ["truncated", "not_an_image"])
@pytest.mark.parametrize("file", ["ID/a/1.png", "OOD/o.png", "OOD_masks/o.png"])
def test_an_unreadable_user_image_is_a_config_error_naming_it(
    tmp_path, quick_profile, file, damage
):
    data_dir = _image_folder(tmp_path / "data")
    path = data_dir / file
    text = path.read_bytes()
    path.write_bytes(text[: len(text) // 2] if damage == "truncated" else b"not an image")
    cache = ArtifactCache(tmp_path / "cache")
    with pytest.raises(ConfigError, match=f"Cannot read image {path}: .*Replace or remove it"):
        load_dataset(quick_profile, 0, cache, data_dir=data_dir, progress=False)


@pytest.mark.slow
def test_task_data_with_an_unreadable_image_is_one_clear_line(tmp_path):
    data_dir = _image_folder(tmp_path / "data")
    (data_dir / "ID/a/1.png").write_bytes(b"not an image")
    result = run_main("task=data", "profile=quick", f"data_dir={data_dir}", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert result.stderr.startswith(f"parce_bench: error: Cannot read image {data_dir}/ID/a/1.png")


@pytest.mark.parametrize("seed", [-1, 2**32, 1.5, "3", True])
def test_a_bad_seed_is_refused_before_building(tmp_path, quick_profile, seed):
    cache = ArtifactCache(tmp_path)
    with pytest.raises(ConfigError, match=r"seed must be a whole number in \[0, 2\*\*32\)"):
        load_dataset(quick_profile, seed, cache, progress=False)
    assert not any(tmp_path.iterdir())


def test_the_loaders_take_a_profile_name_and_a_cache_folder(quick_dataset, models):
    import os

    from parce_bench.training import load_models

    folder = os.environ["PARCE_BENCH_CACHE"]  # the session's cache: both are built already
    splits = load_dataset("quick", 0, folder, progress=False)
    np.testing.assert_array_equal(splits["train"].images, quick_dataset["train"].images)
    assert load_models("quick", 0, splits, folder).fingerprint() == models.fingerprint()
    with pytest.raises(TypeError, match="a ProfileConfig or a profile name such as 'quick'"):
        load_dataset(3, 0)
    with pytest.raises(TypeError, match="splits as a dict of ImageSets by name"):
        load_models("quick", 0, [splits["train"], splits["holdout"]])


def test_a_data_dir_hydra_read_as_a_number_is_the_folder_of_that_name(tmp_path, monkeypatch):
    from parce_bench.data import check_data_options

    (tmp_path / "2026" / "ID").mkdir(parents=True)
    monkeypatch.chdir(tmp_path)
    assert check_data_options(2026, "simulator") == tmp_path / "2026"
    assert check_data_options(None, "clusters") is None
