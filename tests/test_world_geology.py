"""The world's geology: crater and rock size laws fitted from the world's own lists, the
hard-core placement, fresh and degraded crater shapes, rocks as familiar ground."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from parce_bench.camera import CameraModel
from parce_bench.sim.craters import HardCorePlacer, fit_power_law_exponent, sample_power_law
from parce_bench.sim.rendering import RenderConfig, object_mask, pixel_classes
from parce_bench.sim.terrain import TerrainConfig, generate_terrain
from parce_bench.sim.world import World

pytestmark = pytest.mark.integration

CONFIG = TerrainConfig()


@pytest.fixture(scope="module")
def terrain():
    """A default world without keep-clear points (nothing is refused near a route)."""
    return generate_terrain(CONFIG, seed=3)


def _within(fitted: float, error: float, wanted: float) -> bool:
    return abs(fitted - wanted) < 4.0 * error


def test_the_mle_recovers_a_known_exponent_and_notices_a_wrong_one():
    rng = np.random.default_rng(0)
    sizes = sample_power_law(rng, 3000, 2.0, 0.3, 8.0)
    b, error = fit_power_law_exponent(sizes, 0.3, 8.0)
    assert _within(b, error, 2.0) and error < 0.06
    steeper = sample_power_law(rng, 3000, 2.6, 0.3, 8.0)
    assert not _within(fit_power_law_exponent(steeper, 0.3, 8.0)[0], error, 2.0)


def test_craters_follow_their_size_law(terrain):
    small = np.array([c.diameter for c in terrain.craters if not c.labelled])
    d_min, d_max = CONFIG.crater_min_diameter_m, CONFIG.class_crater_diameters[0]
    expected = CONFIG.crater_density * CONFIG.size_m**2 * (d_min**-2.0 - d_max**-2.0)
    assert abs(len(small) - expected) < 5 * np.sqrt(expected)  # Poisson count, nothing lost
    b, error = fit_power_law_exponent(small, d_min, d_max)
    assert _within(b, error, CONFIG.crater_sfd_exponent), (b, error)
    large = np.array([c.diameter for c in terrain.craters if c.labelled])
    assert len(large) == CONFIG.craters and small.min() >= 0.3 and large.max() <= 20.0
    b, error = fit_power_law_exponent(large, *CONFIG.class_crater_diameters)
    assert _within(b, error, CONFIG.crater_sfd_exponent), (b, error)


def test_rocks_follow_their_size_law_and_crowd_fresh_craters(terrain):
    sizes = np.array([r.diameter for r in terrain.rocks])
    assert len(sizes) > 500
    b, error = fit_power_law_exponent(sizes, *CONFIG.rock_diameter_m)
    assert _within(b, error, CONFIG.rock_sfd_exponent), (b, error)
    xy = np.array([[r.x, r.y] for r in terrain.rocks])
    fresh = [c for c in terrain.craters if c.labelled and c.fresh]

    def regions(points):
        """(on the ejecta 1-2 R of a fresh crater, farther than 3 R from every one)."""
        r = np.min([np.hypot(*(points - [c.x, c.y]).T) / c.radius for c in fresh], axis=0)
        return (r >= 1.0) & (r < 2.0), r > 3.0

    grid = np.linspace(-CONFIG.size_m / 2, CONFIG.size_m / 2, 321)
    cells = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
    ejecta_cells, plain_cells = regions(cells)
    ejecta_rocks, plain_rocks = regions(xy)
    ejecta_density = ejecta_rocks.sum() / ejecta_cells.mean()
    plain_density = plain_rocks.sum() / plain_cells.mean()
    assert ejecta_density > 2.0 * plain_density
    # meshes for the large rocks, relief for the small
    assert all(r.mesh == (r.diameter >= CONFIG.rock_mesh_min_m) for r in terrain.rocks)


def test_craters_keep_their_hard_core(terrain):
    craters = terrain.craters
    xy = np.array([[c.x, c.y] for c in craters])
    radius = np.array([c.radius for c in craters])
    pairs = np.array(sorted(cKDTree(xy).query_pairs(2 * CONFIG.crater_hard_core * radius.max())))
    gap = np.hypot(*(xy[pairs[:, 0]] - xy[pairs[:, 1]]).T)
    floor = CONFIG.crater_hard_core * (radius[pairs[:, 0]] + radius[pairs[:, 1]])
    assert np.all(gap >= floor - 1e-9)


def _profile(terrain, crater):
    """Rim crest above the floor and above the plain 2.5 radii out, both over D."""
    cell = terrain.cell_m
    angles = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    centre = np.array([crater.x, crater.y])

    def height(r):
        return terrain.sample(terrain.surface, centre + r * crater.radius * ring)

    floor = float(np.median(terrain.sample(terrain.surface, centre + cell * ring)))
    crest = float(np.median(height(1.0)))
    plain = float(np.median(height(2.5)))
    d = crater.diameter
    return (crest - floor) / d, (crest - plain) / d


def test_fresh_and_degraded_crater_shapes(terrain):
    labelled = [c for c in terrain.craters if c.labelled]
    fresh = [_profile(terrain, c) for c in labelled if c.fresh]
    degraded = [_profile(terrain, c) for c in labelled if not c.fresh]
    assert fresh and degraded
    # fresh: d/D ≈ 0.2, rim ≈ 0.04 D; degraded: d/D ≈ 0.1, subdued rim (hills may lift some)
    assert np.median([f[0] for f in fresh]) == pytest.approx(0.2, abs=0.02)
    assert np.median([f[1] for f in fresh]) == pytest.approx(0.04 - 0.04 / 2.5**3, abs=0.01)
    assert np.median([g[0] for g in degraded]) == pytest.approx(0.1, abs=0.02)
    assert np.median([g[1] for g in degraded]) < 0.02
    # bright immature fresh walls, mature dark degraded floors
    fresh_albedo = [
        terrain.sample(terrain.albedo, np.array([c.x, c.y])) for c in labelled if c.fresh
    ]
    dark_albedo = [terrain.sample(terrain.albedo, np.array([c.x, c.y])) for c in labelled if c.dark]
    assert np.median(fresh_albedo) > 1.8 * np.median(dark_albedo)


def test_rocks_are_familiar_ground_with_the_class_below_them(terrain):
    world = World(terrain, RenderConfig())
    camera = CameraModel(width=96, height=72)
    try:
        big = max(terrain.mesh_rocks, key=lambda r: r.diameter)
        position, rotation = world.ground_pose(big.x - 3.0, big.y, 0.0)
        frame = world.render(camera, position, rotation)
    finally:
        world.close()
    rock_pixels = (frame.segmentation == world.terrain_body) & (frame.links >= 0)
    assert rock_pixels.sum() > 20
    classes = pixel_classes(frame, camera, terrain, world.terrain_body)
    points = camera.unproject_depth(frame.depth, frame.position, frame.rotation)
    np.testing.assert_array_equal(
        classes[rock_pixels], terrain.class_at(points[rock_pixels][:, :2])
    )
    assert not object_mask(frame, []).any()  # no object body: nothing is unfamiliar


def test_the_near_field_is_finer_than_before():
    # the heightfield the camera sees is 0.5 m between vertices (it was 0.67 m); its shading
    # comes from 7.8 cm texels of the fine relief, so the mesh's facets do not show
    assert CONFIG.size_m / (CONFIG.resolution - 1) <= 0.5
    assert CONFIG.size_m / CONFIG.texture_size <= 0.08


def test_the_hard_core_placer_places_what_checking_every_disc_would():
    """The placer's grid lookup must refuse exactly the candidates a check of every placed
    disc refuses: same random stream, same placements."""
    reaches = np.sort(sample_power_law(np.random.default_rng(1), 600, 2.0, 0.3, 12.0))[::-1] / 2
    keep = np.array([[0.0, 0.0], [5.0, -3.0]])
    placer = HardCorePlacer(20.0, 0.5, keep)
    placer.add_existing(3.0, 4.0, 6.0)  # wider than a grid cell: checked against everyone
    rng, reference_rng = np.random.default_rng(2), np.random.default_rng(2)
    placed = [(3.0, 4.0, 6.0)]
    for reach in reaches:
        spot = placer.place(rng, reach, clearance=1.0)
        expected = None
        for _ in range(30):
            x, y = reference_rng.uniform(-20.0 + reach, 20.0 - reach, size=2)
            if np.hypot(*(keep - [x, y]).T).min() < 1.0:
                continue
            if any(np.hypot(x - px, y - py) < 0.5 * (pr + reach) for px, py, pr in placed):
                continue
            expected = (float(x), float(y))
            placed.append((*expected, reach))
            break
        assert spot == expected
    assert len(placed) > 300
