"""Procedural lunar terrain: heights, the ground-truth class map and the surface texture.

Everything is generated from a seed by this module (no downloaded assets). The world is a
square of ``size_m`` metres centred on the origin. Three rasters describe it:

* ``heights``: the physical heightfield (``resolution`` × ``resolution`` samples), what the
  rover drives on;
* ``class_map``: the in-distribution class of every ground cell (``texture_size`` squared),
  the ground truth that labels every camera pixel;
* ``texture``: the RGB surface colour on the same grid as the class map.

Rasters are indexed ``[iy, ix]`` with x growing with the column and y with the row, so
``plt.imshow(class_map, origin="lower", extent=terrain.extent)`` draws a top-down map.

Classes (the paper's): sunlit or shadowed ("gray") regolith, each smooth or bumpy; craters
whose interior is sunlit ("light") or in shadow ("dark"); the raised crater edge (rim); hills.
Bumpy regolith is rough in the heightfield and strewn with rocks in the texture; shadowed areas
are darker, bluer and flatter in contrast; craters and hills are shaded by a low sun.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

CLASS_NAMES: tuple[str, ...] = (
    "sunny_smooth",
    "gray_smooth",
    "sunny_bumpy",
    "gray_bumpy",
    "light_crater",
    "dark_crater",
    "crater_edge",
    "hill",
)
CLASS_INDEX = {name: index for index, name in enumerate(CLASS_NAMES)}


@dataclass(frozen=True)
class TerrainConfig:
    """Shape of the procedural world.

    Attributes:
        size_m: side of the square world in metres (centred on the origin).
        resolution: heightfield samples per side (physics and rendering geometry).
        texture_size: texels per side of the texture and the class map.
        craters: number of craters; crater_radius_m: (min, max) rim radius.
        crater_depth: depth of a crater bowl as a fraction of its radius.
        dark_crater_share: fraction of craters whose interior lies in shadow.
        hills: number of hills; hill_radius_m: (min, max) radius; hill_height_m: (min, max).
        patch_m: feature size of the sunlit/shadowed and smooth/bumpy patches.
        gray_share: approximate fraction of the plain that lies in shadow.
        bumpy_share: approximate fraction of the plain that is bumpy.
        bump_height_m: amplitude of the heightfield roughness of bumpy regolith.
        sun_azimuth_deg, sun_elevation_deg: direction of the low sun (texture shading and
            the renderer's light; azimuth counter-clockwise from +x).
        clear_radius_m: no crater or hill is centred this close to a keep-clear point
            (scenario starts, waypoints and obstacles), so scenarios stay drivable.
    """

    size_m: float = 80.0
    resolution: int = 121
    texture_size: int = 1024
    craters: int = 14
    crater_radius_m: tuple[float, float] = (4.0, 8.0)
    crater_depth: float = 0.14
    dark_crater_share: float = 0.5
    hills: int = 6
    hill_radius_m: tuple[float, float] = (6.0, 10.0)
    hill_height_m: tuple[float, float] = (1.2, 2.5)
    patch_m: float = 14.0
    gray_share: float = 0.45
    bumpy_share: float = 0.5
    bump_height_m: float = 0.05
    sun_azimuth_deg: float = 35.0
    sun_elevation_deg: float = 25.0
    clear_radius_m: float = 4.0

    def __post_init__(self) -> None:
        if self.size_m <= 0:
            raise ValueError(f"terrain size_m must be positive, got {self.size_m}.")
        for name in ("crater_radius_m", "hill_radius_m", "hill_height_m"):
            pair = getattr(self, name)
            if (
                not isinstance(pair, tuple | list)
                or len(pair) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in pair)
                or not 0 <= pair[0] <= pair[1]
            ):
                raise ValueError(
                    f"terrain {name} must be a (min, max) pair, 0 ≤ min ≤ max, got {pair!r}."
                )
            object.__setattr__(self, name, tuple(pair))  # a YAML list; the config is hashed
        widest = max(self.crater_radius_m[1], self.hill_radius_m[1])
        if widest >= self.size_m / 2:
            raise ValueError(
                f"terrain size_m={self.size_m} leaves no room for a feature of radius {widest} m "
                "(crater_radius_m, hill_radius_m): make the world larger or the features smaller."
            )
        for name in ("dark_crater_share", "gray_share", "bumpy_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"terrain {name} is a share in [0, 1], got {getattr(self, name)}.")
        for name in ("craters", "hills", "crater_depth", "bump_height_m", "clear_radius_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"terrain {name} must be ≥ 0, got {getattr(self, name)}.")
        if self.patch_m <= 0:
            raise ValueError(f"terrain patch_m must be positive, got {self.patch_m}.")
        if self.resolution < 16 or self.texture_size < 64:
            raise ValueError(
                f"terrain resolution ({self.resolution}) must be ≥ 16 and texture_size "
                f"({self.texture_size}) ≥ 64."
            )
        if not 0.0 < self.sun_elevation_deg < 90.0:
            raise ValueError(f"sun_elevation_deg must be in (0, 90), got {self.sun_elevation_deg}.")

    @property
    def sun_direction(self) -> np.ndarray:
        """Unit vector pointing from the ground towards the sun."""
        az, el = np.radians(self.sun_azimuth_deg), np.radians(self.sun_elevation_deg)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


@dataclass(frozen=True)
class Crater:
    x: float
    y: float
    radius: float
    dark: bool


@dataclass(frozen=True)
class Hill:
    x: float
    y: float
    radius: float
    height: float


@dataclass
class Terrain:
    """A generated world surface (see the module docstring for the rasters' layout)."""

    config: TerrainConfig
    seed: int
    heights: np.ndarray
    class_map: np.ndarray
    texture: np.ndarray
    craters: list[Crater] = field(default_factory=list)
    hills: list[Hill] = field(default_factory=list)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the world in metres."""
        half = self.config.size_m / 2.0
        return (-half, half, -half, half)

    def _cell(self, xy: np.ndarray, cells: int) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=np.float64)
        half = self.config.size_m / 2.0
        scale = cells / self.config.size_m
        ix = np.clip(((xy[..., 0] + half) * scale).astype(np.int64), 0, cells - 1)
        iy = np.clip(((xy[..., 1] + half) * scale).astype(np.int64), 0, cells - 1)
        return iy, ix

    def class_at(self, xy: np.ndarray) -> np.ndarray:
        """Class index of world points ``(..., 2)``; points off the map take the border's."""
        iy, ix = self._cell(xy, self.config.texture_size)
        return self.class_map[iy, ix]

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Terrain height at world points ``(..., 2)``, bilinear in the heightfield."""
        xy = np.asarray(xy, dtype=np.float64)
        n, half = self.config.resolution, self.config.size_m / 2.0
        step = self.config.size_m / (n - 1)
        fx = np.clip((xy[..., 0] + half) / step, 0, n - 1 - 1e-9)
        fy = np.clip((xy[..., 1] + half) / step, 0, n - 1 - 1e-9)
        return ndimage.map_coordinates(self.heights, [fy.ravel(), fx.ravel()], order=1).reshape(
            fx.shape
        )

    def inside(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether world points lie at least ``margin`` metres inside the world's border."""
        xy = np.asarray(xy, dtype=np.float64)
        half = self.config.size_m / 2.0 - margin
        return (np.abs(xy[..., 0]) <= half) & (np.abs(xy[..., 1]) <= half)


def smooth_noise(rng: np.random.Generator, cells: int, feature_cells: float) -> np.ndarray:
    """Zero-mean, unit-variance noise ``(cells, cells)`` with features of ``feature_cells``."""
    coarse_n = max(2, int(np.ceil(cells / feature_cells)))
    coarse = rng.standard_normal((coarse_n, coarse_n)).astype(np.float32)
    field_ = _resize(coarse, cells, cv2.INTER_CUBIC)
    return (field_ - field_.mean()) / (field_.std() + 1e-12)


def _resize(raster: np.ndarray, cells: int, interpolation: int) -> np.ndarray:
    """Resample a square raster to ``cells`` × ``cells`` (OpenCV: fast on large rasters)."""
    return cv2.resize(raster.astype(np.float32), (cells, cells), interpolation=interpolation)


def _grid(config: TerrainConfig, cells: int, centred: bool) -> tuple[np.ndarray, np.ndarray]:
    """World x, y of a raster's cells: cell centres, or vertices when not ``centred``."""
    half = config.size_m / 2.0
    if centred:
        coords = -half + (np.arange(cells) + 0.5) * config.size_m / cells
    else:
        coords = np.linspace(-half, half, cells)
    return np.meshgrid(coords, coords, indexing="xy")  # [iy, ix]


def _place_features(
    config: TerrainConfig, rng: np.random.Generator, keep_clear: np.ndarray
) -> tuple[list[Crater], list[Hill]]:
    """Random craters and hills that do not overlap much and avoid the keep-clear points."""
    half = config.size_m / 2.0
    placed: list[tuple[float, float, float]] = []
    craters: list[Crater] = []
    hills: list[Hill] = []
    wanted = [("crater", i) for i in range(config.craters)] + [
        ("hill", i) for i in range(config.hills)
    ]
    for kind, index in wanted:
        low, high = config.crater_radius_m if kind == "crater" else config.hill_radius_m
        for _attempt in range(200):
            radius = float(rng.uniform(low, high))
            x, y = rng.uniform(-half + radius, half - radius, size=2)
            reach = radius * (1.25 if kind == "crater" else 1.0)
            if (
                keep_clear.size
                and np.min(np.hypot(keep_clear[:, 0] - x, keep_clear[:, 1] - y))
                < reach + config.clear_radius_m - 2.0
            ):
                continue
            if any(np.hypot(px - x, py - y) < reach + pr for px, py, pr in placed):
                continue
            placed.append((x, y, reach))
            if kind == "crater":
                dark = index < round(config.dark_crater_share * config.craters)
                craters.append(Crater(float(x), float(y), radius, dark))
            else:
                height = float(rng.uniform(*config.hill_height_m))
                hills.append(Hill(float(x), float(y), radius, height))
            break
    return craters, hills


def _macro_height(
    x: np.ndarray, y: np.ndarray, craters: list[Crater], hills: list[Hill], depth: float
) -> np.ndarray:
    """Hills (Gaussian mounds) plus craters (parabolic bowls with a raised rim)."""
    height = np.zeros_like(x)
    for hill in hills:
        d2 = (x - hill.x) ** 2 + (y - hill.y) ** 2
        height += hill.height * np.exp(-d2 / (2.0 * (hill.radius / 2.0) ** 2))
    for crater in craters:
        r = np.hypot(x - crater.x, y - crater.y) / crater.radius
        bowl = np.where(r < 1.0, depth * crater.radius * (r**2 - 1.0), 0.0)
        rim = 0.25 * depth * crater.radius * np.exp(-(((r - 1.0) / 0.18) ** 2))
        height += bowl + rim
    return height


def _hillshade(height: np.ndarray, cell_m: float, sun: np.ndarray) -> np.ndarray:
    """Lambertian shading (0..1) of a height raster lit from ``sun``."""
    dz_dy, dz_dx = np.gradient(height, cell_m)
    normal = np.stack([-dz_dx, -dz_dy, np.ones_like(height)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    return np.clip(normal @ sun, 0.0, 1.0)


def _classes(
    x: np.ndarray,
    y: np.ndarray,
    craters: list[Crater],
    hills: list[Hill],
    gray: np.ndarray,
    bumpy: np.ndarray,
) -> np.ndarray:
    """Class map: plain classes first, then hills, crater edges and crater interiors on top."""
    classes = np.where(
        gray,
        np.where(bumpy, CLASS_INDEX["gray_bumpy"], CLASS_INDEX["gray_smooth"]),
        np.where(bumpy, CLASS_INDEX["sunny_bumpy"], CLASS_INDEX["sunny_smooth"]),
    ).astype(np.uint8)
    for hill in hills:
        inside = np.hypot(x - hill.x, y - hill.y) < 0.6 * hill.radius
        classes[inside] = CLASS_INDEX["hill"]
    for crater in craters:
        r = np.hypot(x - crater.x, y - crater.y) / crater.radius
        classes[(r >= 0.8) & (r < 1.25)] = CLASS_INDEX["crater_edge"]
        interior = CLASS_INDEX["dark_crater"] if crater.dark else CLASS_INDEX["light_crater"]
        classes[r < 0.8] = interior
    return classes


def _texture(
    config: TerrainConfig,
    rng: np.random.Generator,
    macro: np.ndarray,
    classes: np.ndarray,
    bumpy_weight: np.ndarray,
) -> np.ndarray:
    """Surface colour: regolith albedo × low-sun shading, rocks on bumpy ground and rims."""
    cells = config.texture_size
    cell_m = config.size_m / cells
    sun = config.sun_direction
    fine = 0.6 * smooth_noise(rng, cells, 0.6 / cell_m) + 0.4 * smooth_noise(rng, cells, 2.5)
    albedo = 0.58 + 0.05 * fine

    # Small-scale relief: bumpy regolith is pitted and rocky; smooth regolith nearly flat.
    relief = smooth_noise(rng, cells, 0.35 / cell_m) * 0.04 + smooth_noise(rng, cells, 3.0) * 0.01
    relief = relief * (0.15 + 0.85 * bumpy_weight)
    rims = classes == CLASS_INDEX["crater_edge"]
    rock_field = smooth_noise(rng, cells, 0.15 / cell_m)
    rock_threshold = np.where(rims, 1.4, np.where(bumpy_weight > 0.5, 1.8, 3.2))
    rocks = rock_field > rock_threshold
    relief = relief + 0.03 * np.clip(rock_field - rock_threshold, 0, None) * rocks
    shade = _hillshade(macro + relief, cell_m, sun)
    flat_shade = float(sun[2])
    brightness = albedo * (0.25 + 0.95 * shade / flat_shade)
    brightness = np.where(rocks, brightness * 1.15, brightness)

    light_crater = classes == CLASS_INDEX["light_crater"]
    dark_crater = classes == CLASS_INDEX["dark_crater"]
    gray = np.isin(classes, [CLASS_INDEX["gray_smooth"], CLASS_INDEX["gray_bumpy"]])
    brightness = np.where(light_crater, brightness * 1.12, brightness)
    brightness = np.where(rims, brightness * 1.08, brightness)
    # Shadowed ground is lit only by earthshine/scatter: dark, with little relief contrast.
    brightness = np.where(gray, 0.30 + 0.35 * (brightness - 0.58), brightness)
    brightness = np.where(dark_crater, 0.12 + 0.2 * (brightness - 0.58), brightness)
    tint_sun = np.array([1.0, 0.97, 0.92])
    tint_shadow = np.array([0.88, 0.92, 1.0])
    shadowed = (gray | dark_crater)[..., None]
    rgb = brightness[..., None] * np.where(shadowed, tint_shadow, tint_sun)
    return (np.clip(rgb, 0.0, 1.0) * 255).astype(np.uint8)


def generate_terrain(
    config: TerrainConfig, seed: int, keep_clear: np.ndarray | None = None
) -> Terrain:
    """Generate a world surface deterministically from ``seed``.

    Args:
        config: the world's shape.
        seed: random seed (same seed and config → identical rasters).
        keep_clear: ``(K, 2)`` world points where no crater or hill may sit.
    """
    rng = np.random.default_rng(seed)
    keep = np.zeros((0, 2)) if keep_clear is None else np.asarray(keep_clear, dtype=float)
    craters, hills = _place_features(config, rng, keep.reshape(-1, 2))

    # Plain patches (sunlit/shadowed, smooth/bumpy) on a coarse grid, upsampled to both rasters.
    patch_cells = 64
    patch_feature = config.patch_m / (config.size_m / patch_cells)
    shade_noise = smooth_noise(rng, patch_cells, patch_feature)
    rough_noise = smooth_noise(rng, patch_cells, patch_feature)
    gray_cut = np.quantile(shade_noise, config.gray_share)
    bumpy_cut = np.quantile(rough_noise, 1.0 - config.bumpy_share)

    def upsample(field_: np.ndarray, cells: int) -> np.ndarray:
        return _resize(field_, cells, cv2.INTER_LINEAR)

    # Texture-resolution rasters.
    cells = config.texture_size
    x, y = _grid(config, cells, centred=True)
    gray = upsample(shade_noise, cells) < gray_cut
    rough_fine = upsample(rough_noise, cells)
    bumpy = rough_fine > bumpy_cut
    bumpy_weight = np.clip((rough_fine - bumpy_cut) * 4.0 + 0.5, 0.0, 1.0)
    macro_fine = _macro_height(x, y, craters, hills, config.crater_depth)
    classes = _classes(x, y, craters, hills, gray, bumpy)
    texture = _texture(config, rng, macro_fine, classes, bumpy_weight)

    # Heightfield-resolution physical surface: macro relief plus roughness on bumpy regolith.
    n = config.resolution
    hx, hy = _grid(config, n, centred=False)
    bump_weight = np.clip((upsample(rough_noise, n) - bumpy_cut) * 4.0 + 0.5, 0.0, 1.0)
    bumps = smooth_noise(rng, n, 1.5) * config.bump_height_m * (0.1 + 0.9 * bump_weight)
    heights = _macro_height(hx, hy, craters, hills, config.crater_depth) + bumps
    return Terrain(config, seed, heights, classes, texture, craters, hills)
