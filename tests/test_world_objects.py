"""Obstacles: meshes, exact masks, footprints, deterministic poses, the held-out novel set."""

import dataclasses

import numpy as np
import pybullet as p
import pytest
from pybullet_utils.bullet_client import BulletClient

from parce_bench.camera import CameraModel
from parce_bench.sim import assets
from parce_bench.sim import meshes as m
from parce_bench.sim.dataset import DatasetGenerator, GenerationConfig
from parce_bench.sim.rendering import RenderConfig, render_frame
from parce_bench.sim.world import World

pytestmark = pytest.mark.integration

ALL_VARIANTS = [(k, v) for k, spec in assets.OBJECT_KINDS.items() for v in spec.variants]


def _signed_volume(mesh: m.Mesh) -> float:
    """Divergence theorem over the triangles: positive for a closed, outward-wound mesh."""
    a, b, c = (mesh.vertices[mesh.indices[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@pytest.mark.parametrize(
    ("mesh", "volume"),
    [
        (m.cylinder(0.5, 2.0, 32), np.pi * 0.25 * 2.0),
        (m.capsule(0.2, 1.0, 32), np.pi * 0.04 * 0.6 + 4 / 3 * np.pi * 0.008),
        (m.ellipsoid((0.3, 0.2, 0.5), 32), 4 / 3 * np.pi * 0.3 * 0.2 * 0.5),
        (m.frustum(0.5, 0.25, 1.0, 32), np.pi / 3 * (0.25 + 0.125 + 0.0625)),
        (m.box((0.1, 0.2, 0.3)), 8 * 0.1 * 0.2 * 0.3),
        (m.rounded_box((0.3, 0.2, 0.1), 0.05, 4), None),
        (m.tube([(0, 0, 0), (0, 0, 1.0)], 0.1, 32), np.pi * 0.01),
    ],
)
def test_meshes_are_closed_outward_and_smooth(mesh, volume):
    # Every triangle is wound counter-clockwise seen from outside: its face normal agrees
    # with its vertices' normals, and none is a sliver.
    a, b, c = (mesh.vertices[mesh.indices[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)
    assert np.linalg.norm(face, axis=1).min() > 0
    assert np.all(np.einsum("ij,ij->i", face, mesh.normals[mesh.indices].mean(axis=1)) > 0)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-12)
    if volume is not None:  # closed: the enclosed volume is the shape's, to faceting
        assert _signed_volume(mesh) == pytest.approx(volume, rel=0.03)
    else:
        low, high = mesh.bounds()
        np.testing.assert_allclose(high, [0.3, 0.2, 0.1], atol=1e-12)
        np.testing.assert_allclose(low, [-0.3, -0.2, -0.1], atol=1e-12)


def test_a_mirrored_mesh_stays_outward():
    mesh = m.ellipsoid((0.3, 0.2, 0.5)).transformed(scale=(1.0, -1.0, 1.0))
    assert _signed_volume(mesh) > 0


@pytest.fixture(scope="module")
def flat_scene():
    """A plain ground plane in its own client, and a 96×128 camera on it (four times the
    default's pixels, so that the smallest variant covers enough of them to check)."""
    client = BulletClient(connection_mode=p.DIRECT)
    ground = client.createMultiBody(0, client.createCollisionShape(p.GEOM_PLANE))
    client.changeVisualShape(ground, -1, rgbaColor=[0.12, 0.12, 0.12, 1], textureUniqueId=-1)
    camera = CameraModel(width=128, height=96)
    yield client, ground, camera
    client.disconnect()


def _frame(client, camera):
    sun = np.array([0.5, 0.3, 0.8]) / np.linalg.norm([0.5, 0.3, 0.8])
    return render_frame(client, camera, np.zeros(3), np.eye(3), sun, RenderConfig())


@pytest.mark.parametrize(("kind", "variant"), ALL_VARIANTS)
def test_each_object_mask_is_exactly_its_pixels(flat_scene, kind, variant):
    client, ground, camera = flat_scene
    before = _frame(client, camera)
    model = assets.object_model(kind, variant)
    distance = 2.5 + 1.2 * float(np.max(model.high - model.low))
    body = assets.spawn_object(client, kind, (distance, 0.3, 0.0), 200.0, variant=variant)
    try:
        after = _frame(client, camera)
        # Every drawn shape is a part in its material: TinyRenderer would draw a link that has
        # only a collision shape as a white (albedo 1) copy of it.
        drawn = client.getVisualShapeData(body)
        colours = {tuple(round(c, 4) for c in shape[7]) for shape in drawn}
        materials = {tuple(round(c, 4) for c in mat.rgba) for mat, _ in model.visuals}
        assert len(drawn) == len(model.links) and colours <= materials
    finally:
        client.removeBody(body)
    mask = after.segmentation == body
    # One body: every pixel shows the ground, the sky or this object, nothing else.
    assert set(np.unique(after.segmentation)) <= {-1, ground, body}
    assert mask.sum() >= 50, f"{kind}/{variant} covers only {mask.sum()} px"
    # The object's pixels are exactly those where something came in front of the empty
    # scene: no ground pixel in the mask, no object pixel outside it.
    occluded = after.depth < before.depth
    np.testing.assert_array_equal(mask, occluded)
    assert not np.any(mask & (before.segmentation == ground) & ~occluded)


@pytest.mark.parametrize(("kind", "variant"), ALL_VARIANTS)
def test_footprint_holds_every_vertex(kind, variant):
    x, y, yaw, scale = 3.0, -2.0, 37.0, 1.3
    corners = assets.footprint(kind, x, y, yaw, scale, variant=variant)
    vertices = np.concatenate(
        [mesh.vertices for _, mesh in assets.object_model(kind, variant).visuals]
    )
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    world = scale * vertices[:, :2] @ np.array([[c, s], [-s, c]]) + [x, y]
    # In the footprint's own frame (its first edge along the heading) the points lie inside.
    origin, along, across = corners[0], corners[1] - corners[0], corners[3] - corners[0]
    u = (world - origin) @ along / (along @ along)
    v = (world - origin) @ across / (across @ across)
    assert u.min() > -1e-9 and u.max() < 1 + 1e-9 and v.min() > -1e-9 and v.max() < 1 + 1e-9
    # ... and it is tight: some vertex touches each side.
    assert min(u.min(), v.min()) < 1e-6 and max(u.max(), v.max()) > 1 - 1e-6
    assert vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # standing on the ground


def test_object_sizes_follow_their_sources():
    height = {(k, v): float(assets.object_model(k, v).high[2]) for k, v in ALL_VARIANTS}
    standing = assets.object_model("astronaut", "standing")
    assert 1.75 < standing.high[2] < 1.9  # 1.76 m stature in boots and helmet
    assert float(assets.object_model("astronaut", "kneeling").high[2]) < 1.5
    habitat = assets.object_model("habitat")
    assert np.ptp([habitat.low[1], habitat.high[1]]) == pytest.approx(6.1, abs=0.05)
    # The hull comes down below a Husky's deck (0.39 m): a rover cannot drive under it.
    assert assets.HabitatDimensions().clearance < 0.39
    assert 1.8 < height[("ladder", "a_frame_6ft")] < 1.9
    assert 1.8 < height[("lander", "default")] < 2.1  # Peregrine class, ~1.9 m
    assert 2.3 < height[("rover", "default")] < 2.5  # VIPER mast, 2.4 m


def test_triangle_budget_keeps_rendering_cheap():
    # The terrain heightfield alone is 2 × 127² ≈ 32 000 triangles.
    counts = {(k, v): assets.object_model(k, v).triangle_count for k, v in ALL_VARIANTS}
    assert max(counts.values()) <= 5000, counts


def test_poses_are_deterministic_distinct_and_seeded_per_placement():
    a = assets.object_model("astronaut", "walking")
    assets._cached_model.cache_clear()  # built again from scratch
    b = assets.object_model("astronaut", "walking")
    for (_, mesh_a), (_, mesh_b) in zip(a.visuals, b.visuals, strict=True):
        np.testing.assert_array_equal(mesh_a.vertices, mesh_b.vertices)
    poses = [assets.object_model("astronaut", pose) for pose in assets.ASTRONAUT_POSES]
    tops = {round(float(model.high[2]), 3) for model in poses}
    extents = {tuple(np.round(model.high - model.low, 3)) for model in poses}
    assert len(extents) == len(poses) and len(tops) >= 2
    # The placement picks the variant: the same numbers, the same pose, however computed.
    assert assets.placement_variant("astronaut", 0.1 + 0.2, 1.0, 90.0) == (
        assets.placement_variant("astronaut", 0.3, 1.0, 90.0)
    )
    rng = np.random.default_rng(0)
    drawn = [
        assets.placement_variant("astronaut", *rng.uniform(-20, 20, 2), 0.0) for _ in range(200)
    ]
    assert set(drawn) == set(assets.ASTRONAUT_POSES)
    assert set(assets.placement_variant("ladder", x, 0.0, 180.0) for x in range(40)) == set(
        assets.LADDER_TYPES
    )


def test_a_placement_renders_the_same_in_two_clients():
    frames = []
    for _ in range(2):
        client = BulletClient(connection_mode=p.DIRECT)
        client.createMultiBody(0, client.createCollisionShape(p.GEOM_PLANE))
        assets.spawn_object(client, "astronaut", (3.0, 0.2, 0.0), 150.0)
        frames.append(_frame(client, CameraModel(width=64, height=48)))
        client.disconnect()
    np.testing.assert_array_equal(frames[0].rgb, frames[1].rgb)
    np.testing.assert_array_equal(frames[0].segmentation, frames[1].segmentation)


def test_bodies_reuse_their_shapes_so_spawning_does_not_leak(monkeypatch):
    client = BulletClient(connection_mode=p.DIRECT)  # fresh: no shapes cached yet
    made = []
    create = client.createVisualShape

    def counting(*args, **kwargs):
        made.append(kwargs.get("rgbaColor"))
        return create(*args, **kwargs)

    monkeypatch.setitem(client.__dict__, "createVisualShape", counting)
    first = assets.spawn_object(client, "habitat", (20.0, 0.0, 0.0), 0.0)
    assert len(made) == len(assets.object_model("habitat").links)  # one per link
    client.removeBody(first)
    again = assets.spawn_object(client, "habitat", (20.0, 0.0, 0.0), 0.0)
    assert len(made) == len(assets.object_model("habitat").links)  # none new
    assert len(client.getVisualShapeData(again)) == len(made)
    client.removeBody(again)
    assets.spawn_object(client, "habitat", (20.0, 0.0, 0.0), 0.0, scale=1.5)
    assert len(made) == 2 * len(assets.object_model("habitat").links)  # a new size: new shapes
    client.disconnect()


def test_materials_are_physical_albedos():
    for material in assets.MATERIALS.values():
        assert material.source and all(0.0 <= a <= 1.0 for a in material.albedo)
    suit = np.mean(assets.MATERIALS["eva_suit"].albedo)
    assert suit == pytest.approx(0.85)  # Ortho-fabric, several times the regolith's 0.07–0.2
    gold = assets.MATERIALS["gold_visor"].albedo
    assert gold[0] > gold[1] > gold[2]  # gold reflects red, absorbs blue
    assert max(assets.MATERIALS["solar_cell"].albedo) <= 0.12


def test_third_party_kinds_of_primitive_parts_still_register(flat_scene):
    client, _, camera = flat_scene
    parts = [assets.Part("sphere", (0.5,), (0.0, 0.0, 0.5), assets.GRAY)]
    assets.register_object("rock_pile_test", lambda: parts)
    try:
        assert np.ptp(assets.footprint("rock_pile_test", 0, 0, 0), axis=0) == pytest.approx(1.0)
        body = assets.spawn_object(client, "rock_pile_test", (4.0, 0.0, 0.0), 0.0)
        assert (_frame(client, camera).segmentation == body).sum() > 20
        client.removeBody(body)
        assets.register_object("odd_test", lambda v: parts, variants=("a",), novel=True)
        assert "odd_test" in assets.novel_kinds() and assets.is_novel("odd_test")
        with pytest.raises(ValueError, match="held out for the novel test set"):
            GenerationConfig(ood_objects=("astronaut", "odd_test"))
    finally:
        assets.OBJECT_KINDS.pop("rock_pile_test", None)
        assets.OBJECT_KINDS.pop("odd_test", None)
    with pytest.raises(ValueError, match="Unknown object kind 'rock_pile_test'|rock_pile_test"):
        assets.object_parts("rock_pile_test")


def test_render_objects_draws_every_kind_with_its_mask():
    views = assets.render_objects(variants=1, height=48, width=64)
    assert [v.kind for v in views] == [*assets.MAIN_KINDS, *assets.NOVEL_KINDS]
    for view in views:
        assert view.rgb.shape == (48, 64, 3) and view.rgb.dtype == np.uint8
        assert 0.01 < view.mask.mean() < 0.9
    astronaut = views[0]
    # Suit fabric (0.85) against regolith (0.12) under the same sun: clearly brighter.
    suit = np.median(astronaut.rgb[astronaut.mask].mean(axis=-1))
    ground = np.median(astronaut.rgb[~astronaut.mask & (astronaut.rgb.max(axis=-1) > 0)].mean(-1))
    assert suit > 1.5 * ground
    named = assets.render_objects(["astronaut", "ladder"], ["kneeling", "tripod_8ft"], 48, 64)
    assert [(v.kind, v.variant) for v in named] == [
        ("astronaut", "kneeling"),
        ("ladder", "tripod_8ft"),
    ]


# --- the held-out novel set -----------------------------------------------------------------
def test_novel_kinds_are_kept_out_of_ood_configs():
    config = GenerationConfig()
    assert config.ood_objects == assets.MAIN_KINDS
    assert not set(config.ood_objects) & set(assets.novel_kinds())
    assert set(assets.NOVEL_KINDS) <= set(assets.novel_kinds()) and len(assets.NOVEL_KINDS) >= 2
    with pytest.raises(ValueError, match="held out for the novel test set"):
        GenerationConfig(ood_objects=("astronaut", "lander"))
    with pytest.raises(ValueError, match="not held-out kinds"):
        GenerationConfig(novel_objects=("rover", "habitat"))


@pytest.fixture(scope="module")
def spied_generator():
    """A tiny generator whose worlds record the kind of every object they are given."""
    config = GenerationConfig(image_height=48, image_width=64, id_images=16, ood_images=6)
    generator = DatasetGenerator(dataclasses.replace(config, train_worlds=1))
    added: list[tuple[str, str]] = []  # (phase, kind)
    phase = {"now": None}
    original = World.add_object

    def spy(world, placed):
        added.append((phase["now"], placed.kind))
        return original(world, placed)

    for world in generator.worlds:
        world.add_object = spy.__get__(world)
    yield generator, added, phase
    generator.close()


def test_no_novel_kind_in_id_or_default_ood_images(spied_generator):
    generator, added, phase = spied_generator
    phase["now"] = "id"
    generator.id_images(progress=False)
    phase["now"] = "ood"
    ood = generator.ood_images(progress=False)
    assert not [kind for when, kind in added if when == "id"]  # ID worlds hold no object
    ood_kinds = {kind for when, kind in added if when == "ood"}
    assert ood_kinds == set(assets.MAIN_KINDS)  # 6 images: two of each kind
    assert not ood_kinds & set(assets.novel_kinds())
    assert len(ood) == 6 and ood.masks.any(axis=(1, 2)).all()


def test_novel_images_hold_only_novel_kinds_and_leave_the_id_stream_alone(spied_generator):
    generator, added, phase = spied_generator
    state = generator.rng.bit_generator.state
    phase["now"] = "novel"
    novel = generator.novel_images(progress=False, count=4)
    assert generator.rng.bit_generator.state == state  # its own random stream
    kinds = [kind for when, kind in added if when == "novel"]
    assert set(kinds) == set(assets.NOVEL_KINDS)
    assert len(novel) == 4 and np.all(novel.labels == -1)
    assert np.all(novel.masks.mean(axis=(1, 2)) >= generator.config.min_object_share)
    again = generator.novel_images(progress=False, count=4)
    np.testing.assert_array_equal(again.images, novel.images)
    assert all(len(world.objects) == 0 for world in generator.worlds)


@pytest.mark.parametrize("kind", assets.NOVEL_KINDS)
def test_novel_kinds_are_solid_to_the_rover(kind):
    import parce_bench.sim as sim
    from parce_bench.sim.scenarios import Scenario
    from parce_bench.sim.world import PlacedObject

    scenario = Scenario(
        name=f"bump_{kind}",
        start=(0.0, 0.0, 0.0),
        waypoints=((10.0, 0.0),),
        obstacles=(PlacedObject(kind, 3.5, 0.0, 30.0),),
        terrain_seed=3,
    )
    env = sim.make_env(scenario, camera_every=1000, image_height=48, image_width=64)
    env.reset(seed=0)
    hits = [env.step((0.6, 0.0))[4]["collision"] for _ in range(80)]
    env.close()
    assert any(hits), f"driving into the {kind} never touched it"
