"""Procedural lunar terrain: relief, geology, albedo, the ground-truth class map and shadows.

Everything is generated from a seed by this module (no downloaded assets). The world is a
square of ``size_m`` metres centred on the origin. Rasters:

* ``heights``: the physical heightfield (``resolution`` × ``resolution`` vertices), what the
  rover drives on and the renderer draws;
* on the texel grid (``texture_size`` squared): ``class_map``, the in-distribution class of
  every ground cell (the ground truth that labels every camera pixel); ``surface``, the fine
  relief (craters down to 0.3 m and fractal roughness); ``albedo``, the normal albedo;
  ``normals``; ``sunlit``, the share of the sun each texel sees (0 in cast shadow, rocks'
  shadows included); ``texture``, an sRGB top-down view (plots, third-person views).

Rasters are indexed ``[iy, ix]`` with x growing with the column and y with the row, so
``plt.imshow(class_map, origin="lower", extent=terrain.extent)`` draws a top-down map.

Classes (the paper's eight names; what they are here, see ``docs/world.md``):

* ``sunny_*`` / ``gray_*``: the plain's two regolith units of a mare site, the brighter
  (less mature, ejecta-mantled, normal albedo ≈ 0.12) and the darker (mature,
  space-weathered, ≈ 0.08); both lie in the same sunlight. ``*_bumpy``: rougher,
  rock-strewn ground; ``*_smooth``: gentler, with few rocks.
* ``light_crater``: the interior of a fresh class-bearing crater (deep bowl, bright immature
  walls, in part shadowed by its own rim at the low sun); ``dark_crater``: the interior of a
  degraded one (shallow, subdued rim, mature low-albedo floor); ``crater_edge``: the rim band
  of either; ``hill``: the tops of hills.

Craters below the class-bearing size, rocks and roughness pit and strew every class's ground
and keep the class of the ground they lie on.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from parce_bench.sim.craters import (
    Crater,
    HardCorePlacer,
    power_law_expected_count,
    sample_power_law,
    stamp_crater,
)
from parce_bench.sim.photometry import RenderConfig, encode_srgb, lommel_seeliger, sun_direction
from parce_bench.sim.rocks import BURIED_SHARE, FRAGMENT_AXES, Rock, cover_to_density, stamp_rocks

__all__ = [
    "CLASS_INDEX",
    "CLASS_NAMES",
    "Crater",
    "Hill",
    "Rock",
    "Terrain",
    "TerrainConfig",
    "generate_terrain",
    "smooth_noise",
]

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

_PAIRS = ("crater_radius_m", "hill_radius_m", "hill_height_m", "rock_diameter_m")
_SHARES = (
    "dark_crater_share",
    "gray_share",
    "bumpy_share",
    "small_fresh_share",
    "rock_cover_smooth",
    "rock_cover_bumpy",
    "rock_cover_ejecta",
)
_ALBEDOS = (
    "albedo_sunny",
    "albedo_gray",
    "albedo_fresh",
    "albedo_degraded_floor",
    "albedo_hill",
    "rock_albedo",
)


@dataclass(frozen=True)
class TerrainConfig:
    """Shape, geology and albedo of the procedural world (sources: ``docs/world.md``).

    Attributes:
        size_m: side of the square world in metres (centred on the origin).
        resolution: heightfield vertices per side (physics and rendered geometry).
        texture_size: texels per side of the texel-grid rasters (class map, fine relief,
            albedo, shadows).
        craters: number of class-bearing craters; crater_radius_m: (min, max) rim radius of
            those (their sizes follow the crater size law inside this range).
        crater_depth: depth (rim crest to floor) of a fresh crater over its radius
            (0.4 R = 0.2 D, Pike 1977); degraded_crater_depth: the same for a degraded one.
        crater_rim, degraded_crater_rim: rim crest height over the plain, over the radius.
        dark_crater_share: share of the class-bearing craters that are degraded (their
            interiors are ``dark_crater``; the fresh ones' ``light_crater``).
        crater_sfd_exponent: b of the cumulative crater law N(≥D) ∝ D^-b.
        crater_density: K of the smaller craters' law N(≥D) = K D^-b per m² (D in m), from
            crater_min_diameter_m up to the class-bearing size.
        crater_min_diameter_m: smallest crater drawn.
        crater_hard_core: two crater centres keep at least this share of the sum of their
            radii apart (hard-core Poisson process).
        small_fresh_share: share of the smaller craters that are fresh.
        hills: number of hills; hill_radius_m: (min, max) radius; hill_height_m: (min, max).
        patch_m: feature size of the regolith units (sunny/gray) and roughness patches.
        gray_share: approximate share of the plain in the darker unit.
        bumpy_share: approximate share of the plain that is bumpy.
        bump_height_m: RMS height difference over a 1 m baseline of bumpy regolith (fractal
            roughness); smooth_height_m: the same on smooth regolith.
        roughness_hurst: Hurst exponent of the fractal roughness.
        rock_sfd_exponent: b of the cumulative rock law N(≥D) ∝ D^-b.
        rock_diameter_m: (min, max) rock size drawn.
        rock_cover_smooth, rock_cover_bumpy: share of the ground covered by rocks on smooth
            and bumpy regolith; rock_cover_ejecta: extra cover at the rim of a fresh
            class-bearing crater, thinning as (r/R)^-3 out to 3 R.
        rock_route_clearance_m: rocks wider than 0.2 m keep this far from keep-clear points.
        rock_mesh_min_m: rocks this wide or wider are meshes; smaller ones are relief and
            albedo in the texel rasters (a 0.1 m rock is one or two texels; meshes for the
            thousands of them would cost seconds per world).
        albedo_sunny, albedo_gray: normal albedo of the two plain units.
        albedo_fresh: immature regolith of a fresh crater's walls and rim (brightest).
        ejecta_brightening: albedo added by fresh ejecta at the rim, thinning as (r/R)^-3.
        albedo_degraded_floor: the mature floor of a degraded crater.
        albedo_hill: hill material; rock_albedo: rocks and boulders.
        albedo_variation: relative RMS of the albedo's fractal variation (maturity).
        sun_azimuth_deg, sun_elevation_deg: direction of the sun (azimuth counter-clockwise
            from +x).
        clear_radius_m: no crater of 1 m or more, hill or large rock is centred this close
            (less 2 m, plus its own reach) to a keep-clear point (scenario starts,
            waypoints, obstacles), so scenarios stay drivable.
    """

    size_m: float = 80.0
    resolution: int = 161
    texture_size: int = 1024
    craters: int = 14
    crater_radius_m: tuple[float, float] = (4.0, 10.0)
    crater_depth: float = 0.4
    degraded_crater_depth: float = 0.2
    crater_rim: float = 0.08
    degraded_crater_rim: float = 0.02
    dark_crater_share: float = 0.5
    crater_sfd_exponent: float = 2.0
    crater_density: float = 0.0794
    crater_min_diameter_m: float = 0.3
    crater_hard_core: float = 0.5
    small_fresh_share: float = 0.2
    hills: int = 6
    hill_radius_m: tuple[float, float] = (6.0, 10.0)
    hill_height_m: tuple[float, float] = (1.2, 2.5)
    patch_m: float = 14.0
    gray_share: float = 0.45
    bumpy_share: float = 0.5
    bump_height_m: float = 0.05
    smooth_height_m: float = 0.015
    roughness_hurst: float = 0.8
    rock_sfd_exponent: float = 2.5
    rock_diameter_m: tuple[float, float] = (0.1, 1.5)
    rock_cover_smooth: float = 0.002
    rock_cover_bumpy: float = 0.01
    rock_cover_ejecta: float = 0.1
    rock_route_clearance_m: float = 2.5
    rock_mesh_min_m: float = 0.25
    albedo_sunny: float = 0.12
    albedo_gray: float = 0.08
    albedo_fresh: float = 0.18
    ejecta_brightening: float = 0.04
    albedo_degraded_floor: float = 0.08
    albedo_hill: float = 0.16
    rock_albedo: float = 0.2
    albedo_variation: float = 0.06
    sun_azimuth_deg: float = 35.0
    sun_elevation_deg: float = 25.0
    clear_radius_m: float = 4.0

    def __post_init__(self) -> None:
        if self.size_m <= 0:
            raise ValueError(f"terrain size_m must be positive, got {self.size_m}.")
        for name in _PAIRS:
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
        for name in _SHARES:
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"terrain {name} is a share in [0, 1], got {getattr(self, name)}.")
        for name in _ALBEDOS:
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(
                    f"terrain {name} is an albedo in (0, 1), got {getattr(self, name)}."
                )
        for name in (
            "craters",
            "hills",
            "crater_depth",
            "degraded_crater_depth",
            "crater_rim",
            "degraded_crater_rim",
            "crater_density",
            "crater_hard_core",
            "bump_height_m",
            "smooth_height_m",
            "ejecta_brightening",
            "albedo_variation",
            "rock_route_clearance_m",
            "rock_mesh_min_m",
            "clear_radius_m",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"terrain {name} must be ≥ 0, got {getattr(self, name)}.")
        for name in ("crater_sfd_exponent", "rock_sfd_exponent", "crater_min_diameter_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"terrain {name} must be positive, got {getattr(self, name)}.")
        if self.rock_diameter_m[0] <= 0:
            raise ValueError(
                f"terrain rock_diameter_m must start above 0, got {self.rock_diameter_m}."
            )
        if not 0.0 < self.roughness_hurst <= 1.0:
            raise ValueError(
                f"terrain roughness_hurst must be in (0, 1], got {self.roughness_hurst}."
            )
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
        return sun_direction(self.sun_azimuth_deg, self.sun_elevation_deg)

    @property
    def class_crater_diameters(self) -> tuple[float, float]:
        """(min, max) diameter of the class-bearing craters."""
        return 2.0 * self.crater_radius_m[0], 2.0 * self.crater_radius_m[1]

    def crater_shape(self, fresh: bool) -> tuple[float, float]:
        """(depth, rim height) over the *diameter* of a fresh or degraded crater."""
        if fresh:
            return self.crater_depth / 2.0, self.crater_rim / 2.0
        return self.degraded_crater_depth / 2.0, self.degraded_crater_rim / 2.0


@dataclass(frozen=True)
class Hill:
    x: float
    y: float
    radius: float
    height: float


@dataclass
class Terrain:
    """A generated world surface (see the module docstring for the rasters' layout).

    Attributes:
        craters: every crater (class-bearing first, then the smaller ones; see
            :class:`~parce_bench.sim.craters.Crater`); hills; rocks (every rock drawn).
        surface, albedo, normals, sunlit: texel-grid rasters (None only for a Terrain built
            by hand without them; the renderer then falls back to the texture).
    """

    config: TerrainConfig
    seed: int
    heights: np.ndarray
    class_map: np.ndarray
    texture: np.ndarray
    craters: list[Crater] = field(default_factory=list)
    hills: list[Hill] = field(default_factory=list)
    rocks: list[Rock] = field(default_factory=list)
    surface: np.ndarray | None = None
    albedo: np.ndarray | None = None
    normals: np.ndarray | None = None
    sunlit: np.ndarray | None = None
    _pyramid: list[np.ndarray] | None = field(default=None, repr=False, compare=False)

    def shading_pyramid(self) -> list[np.ndarray]:
        """Mip levels of the shading rasters stacked as ``(albedo, sunlit, nx, ny)``: level k
        has ``texture_size / 2^k`` texels a side, each the mean of the 4 below (a heightfield's
        normal has nz > 0, so nx and ny define it)."""
        if self._pyramid is None:
            level = np.dstack([self.albedo, self.sunlit, self.normals[..., :2]])
            level = level.astype(np.float32)
            levels = [level]
            while level.shape[0] >= 32:
                half = level.shape[0] // 2
                level = cv2.resize(level, (half, half), interpolation=cv2.INTER_AREA)
                levels.append(level)
            self._pyramid = levels
        return self._pyramid

    def sample_shading(self, xy: np.ndarray, footprint_m: np.ndarray) -> np.ndarray:
        """``(albedo, sunlit, nx, ny, nz)`` at world points ``(N, 2)``, each averaged over
        about ``footprint_m``: bilinear in the mip level whose texel is nearest that size, so
        a far pixel that covers many texels shows their mean, not one of them (no aliasing
        of small shadows)."""
        levels = self.shading_pyramid()
        level = np.log2(np.maximum(footprint_m, 1e-6) / self.cell_m)
        level = np.clip(np.round(level), 0, len(levels) - 1).astype(np.int64)
        out = np.zeros((len(xy), 5), dtype=np.float32)
        half = self.config.size_m / 2.0
        for k in np.unique(level):
            here = level == k
            raster = levels[k]
            cell = self.config.size_m / raster.shape[0]
            rows = (xy[here, 1] + half) / cell - 0.5
            cols = (xy[here, 0] + half) / cell - 0.5
            out[here, :4] = bilinear(raster, rows, cols)
        # the mean tilt as a unit normal (nz from nx, ny)
        out[:, 4] = np.sqrt(np.clip(1.0 - out[:, 2] ** 2 - out[:, 3] ** 2, 1e-6, 1.0))
        return out

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the world in metres."""
        half = self.config.size_m / 2.0
        return (-half, half, -half, half)

    @property
    def mesh_rocks(self) -> list[Rock]:
        """The rocks drawn as meshes (the World groups them by tiles into links of the terrain
        body)."""
        return [rock for rock in self.rocks if rock.mesh]

    @property
    def cell_m(self) -> float:
        """Side of one texel (m)."""
        return self.config.size_m / self.config.texture_size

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

    def texel_coordinates(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Continuous (row, column) texel coordinates of world points ``(..., 2)``, with
        texel centres on whole numbers (for bilinear lookups)."""
        xy = np.asarray(xy, dtype=np.float64)
        half = self.config.size_m / 2.0
        cell = self.cell_m
        return (xy[..., 1] + half) / cell - 0.5, (xy[..., 0] + half) / cell - 0.5

    def sample(self, raster: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Bilinear lookup of a texel-grid raster ``(T, T)`` or ``(T, T, C)`` at world points."""
        rows, cols = self.texel_coordinates(xy)
        return bilinear(raster, rows, cols)

    def inside(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether world points lie at least ``margin`` metres inside the world's border."""
        xy = np.asarray(xy, dtype=np.float64)
        half = self.config.size_m / 2.0 - margin
        return (np.abs(xy[..., 0]) <= half) & (np.abs(xy[..., 1]) <= half)


def bilinear(raster: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of ``raster[row, col(, channel)]`` at continuous coordinates
    (clamped to the raster's edge).

    A float32 raster of up to 4 channels goes through OpenCV's ``remap`` (per-frame shading:
    fast; its weights are 1/32 of a texel apart); anything else through numpy in float64.
    """
    channels = 1 if raster.ndim == 2 else raster.shape[2]
    if raster.dtype == np.float32 and channels <= 4 and np.size(rows):
        shape, count = np.shape(rows), np.size(rows)
        width = 256  # OpenCV maps are at most 32767 a side: lay the points out in a block
        padded = -(-count // width) * width

        def block(values: np.ndarray) -> np.ndarray:
            flat = np.zeros(padded, dtype=np.float32)
            flat[:count] = np.ravel(values)
            return flat.reshape(-1, width)

        out = cv2.remap(
            raster, block(cols), block(rows), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        out = out.reshape(padded, channels)[:count]
        return out.reshape(shape) if channels == 1 else out.reshape(*shape, channels)
    cells_y, cells_x = raster.shape[:2]
    r = np.clip(rows, 0.0, cells_y - 1.000001)
    c = np.clip(cols, 0.0, cells_x - 1.000001)
    r0, c0 = r.astype(np.int64), c.astype(np.int64)
    fr, fc = r - r0, c - c0
    if raster.ndim == 3:
        fr, fc = fr[..., None], fc[..., None]
    top = raster[r0, c0] * (1 - fc) + raster[r0, c0 + 1] * fc
    bottom = raster[r0 + 1, c0] * (1 - fc) + raster[r0 + 1, c0 + 1] * fc
    return top * (1 - fr) + bottom * fr


def smooth_noise(rng: np.random.Generator, cells: int, feature_cells: float) -> np.ndarray:
    """Zero-mean, unit-variance noise ``(cells, cells)`` with features of ``feature_cells``."""
    coarse_n = max(2, int(np.ceil(cells / feature_cells)))
    coarse = rng.standard_normal((coarse_n, coarse_n)).astype(np.float32)
    field_ = _resize(coarse, cells, cv2.INTER_CUBIC)
    return (field_ - field_.mean()) / (field_.std() + 1e-12)


def fractal_noise(
    rng: np.random.Generator,
    cells: int,
    cell_m: float,
    hurst: float,
    baseline_m: float = 1.0,
    longest_m: float = 2.0,
) -> np.ndarray:
    """Self-affine (fBm) relief ``(cells, cells)`` by spectral synthesis, scaled so that the
    RMS height difference over ``baseline_m`` is 1 (multiply by the wanted RMS deviation).

    The power spectrum falls as ``f^-(2H+2)``: the RMS deviation over a baseline Δ grows as
    ``Δ^H``, the form measured for lunar surface roughness (Helfenstein & Shepard 1999;
    Rosenburg et al. 2011). Wavelengths beyond ``longest_m`` are rolled off: the relief at
    longer scales is the craters' and hills', drawn explicitly.
    """
    fy = np.fft.fftfreq(cells)[:, None]
    fx = np.fft.rfftfreq(cells)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = np.inf  # no mean
    cutoff = cell_m / longest_m  # cycles per cell
    amplitude = f ** -(hurst + 1.0) * (1.0 - np.exp(-((f / cutoff) ** 4)))
    phases = rng.standard_normal((cells, cells // 2 + 1)) + 1j * rng.standard_normal(
        (cells, cells // 2 + 1)
    )
    relief = np.fft.irfft2(amplitude * phases, s=(cells, cells)).astype(np.float32)
    lag = max(1, int(round(baseline_m / cell_m)))
    deviation = float(np.sqrt(np.mean((np.roll(relief, -lag, axis=1) - relief) ** 2)))
    return relief / (deviation + 1e-12)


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
    """Class-bearing craters and hills that do not overlap and avoid the keep-clear points.

    The craters' diameters follow the crater size law inside ``2 × crater_radius_m``; a
    ``dark_crater_share`` of them (rounded) are degraded, the rest fresh.
    """
    half = config.size_m / 2.0
    placed: list[tuple[float, float, float]] = []
    craters: list[Crater] = []
    hills: list[Hill] = []
    d_low, d_high = config.class_crater_diameters
    wanted = [("crater", i) for i in range(config.craters)] + [
        ("hill", i) for i in range(config.hills)
    ]
    for kind, index in wanted:
        for _attempt in range(200):
            if kind == "crater":
                if d_high > d_low:
                    diameter = float(
                        sample_power_law(rng, 1, config.crater_sfd_exponent, d_low, d_high)[0]
                    )
                else:
                    diameter = d_low
                radius = diameter / 2.0
            else:
                radius = float(rng.uniform(*config.hill_radius_m))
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
                craters.append(Crater(float(x), float(y), radius, dark, fresh=not dark))
            else:
                height = float(rng.uniform(*config.hill_height_m))
                hills.append(Hill(float(x), float(y), radius, height))
            break
    return craters, hills


def _small_craters(
    config: TerrainConfig,
    rng: np.random.Generator,
    keep_clear: np.ndarray,
    large: list[Crater],
) -> list[Crater]:
    """Craters below the class-bearing size: a Poisson number from the crater law, placed
    largest first by a hard-core process among themselves and the class-bearing ones."""
    d_min, d_max = config.crater_min_diameter_m, config.class_crater_diameters[0]
    if d_max <= d_min or config.crater_density == 0:
        return []
    b = config.crater_sfd_exponent
    expected = power_law_expected_count(config.crater_density, b, d_min, d_max, config.size_m**2)
    diameters = np.sort(sample_power_law(rng, int(rng.poisson(expected)), b, d_min, d_max))[::-1]
    fresh = rng.uniform(size=diameters.size) < config.small_fresh_share
    placer = HardCorePlacer(config.size_m / 2.0, config.crater_hard_core, keep_clear)
    for crater in large:
        placer.add_existing(crater.x, crater.y, crater.radius)
    craters = []
    for diameter, is_fresh in zip(diameters, fresh, strict=True):
        radius = float(diameter) / 2.0
        # a crater of a metre or more would trap or tip the rover: off the route
        clearance = 1.25 * radius + config.clear_radius_m - 2.0 if diameter >= 1.0 else 0.0
        spot = placer.place(rng, radius, clearance)
        if spot is not None:
            craters.append(Crater(*spot, radius, dark=False, fresh=bool(is_fresh), labelled=False))
    return craters


def _hill_height(x: np.ndarray, y: np.ndarray, hills: list[Hill]) -> np.ndarray:
    """Hills: Gaussian mounds."""
    height = np.zeros_like(x)
    for hill in hills:
        d2 = (x - hill.x) ** 2 + (y - hill.y) ** 2
        height += hill.height * np.exp(-d2 / (2.0 * (hill.radius / 2.0) ** 2))
    return height


def _normals(height: np.ndarray, cell_m: float) -> np.ndarray:
    """Unit surface normals ``(T, T, 3)`` of a height raster."""
    dz_dy, dz_dx = np.gradient(height, cell_m)
    normal = np.stack([-dz_dx, -dz_dy, np.ones_like(height)], axis=-1)
    return (normal / np.linalg.norm(normal, axis=-1, keepdims=True)).astype(np.float32)


def _sunlit(height: np.ndarray, cell_m: float, sun: np.ndarray) -> np.ndarray:
    """Share of the sun each texel sees (1 lit, 0 in cast shadow; texel-wide edges).

    Exact horizon test along the sun's azimuth: the raster is resampled on a grid whose rows
    run towards the sun, and one sweep per row keeps the highest horizon seen so far
    (``H[k] = max(h[k+1], H[k+1]) - Δ tan e``), so every texel is compared with every texel
    between it and the sun.
    """
    cells = height.shape[0]
    d = np.array([sun[0], sun[1]]) / np.hypot(sun[0], sun[1])
    perp = np.array([-d[1], d[0]])
    tan_e = sun[2] / np.hypot(sun[0], sun[1])
    span = int(np.ceil(cells * np.sqrt(2.0))) + 4
    k = np.arange(span, dtype=np.float32) - span / 2.0
    kk, ll = np.meshgrid(k, k, indexing="xy")  # rows: l (across), columns: k (towards sun)
    centre = (cells - 1) / 2.0
    cols = (centre + kk * d[0] + ll * perp[0]).astype(np.float32)
    rows = (centre + kk * d[1] + ll * perp[1]).astype(np.float32)
    rotated = cv2.remap(
        height.astype(np.float32), cols, rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    along = np.ascontiguousarray(rotated.T)  # [k, l]
    horizon = np.full_like(along, -np.inf)
    drop = np.float32(cell_m * tan_e)
    for i in range(span - 2, -1, -1):
        horizon[i] = np.maximum(along[i + 1], horizon[i + 1]) - drop
    lit_rotated = (along >= horizon - 1e-3).astype(np.float32).T  # back to [l, k]
    # back to the texel grid: each texel's (k, l) on the rotated grid
    jj, ii = np.meshgrid(np.arange(cells, dtype=np.float32), np.arange(cells, dtype=np.float32))
    rel_x, rel_y = jj - centre, ii - centre
    k_of = (rel_x * d[0] + rel_y * d[1] + span / 2.0).astype(np.float32)
    l_of = (rel_x * perp[0] + rel_y * perp[1] + span / 2.0).astype(np.float32)
    return cv2.remap(lit_rotated, k_of, l_of, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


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
        box = _window(x, y, hill.x, hill.y, 0.6 * hill.radius)
        inside = np.hypot(x[box] - hill.x, y[box] - hill.y) < 0.6 * hill.radius
        classes[box][inside] = CLASS_INDEX["hill"]
    for crater in craters:
        if not crater.labelled:
            continue
        box = _window(x, y, crater.x, crater.y, 1.25 * crater.radius)
        r = np.hypot(x[box] - crater.x, y[box] - crater.y) / crater.radius
        classes[box][(r >= 0.8) & (r < 1.25)] = CLASS_INDEX["crater_edge"]
        interior = CLASS_INDEX["dark_crater"] if crater.dark else CLASS_INDEX["light_crater"]
        classes[box][r < 0.8] = interior
    return classes


def _window(
    x: np.ndarray, y: np.ndarray, cx: float, cy: float, reach: float
) -> tuple[slice, slice]:
    """The rows and columns of the grid ``x, y`` (from :func:`_grid`) that hold every cell
    within ``reach`` of ``(cx, cy)``, with a cell to spare: a feature's cells are computed
    there alone, with the same values as on the whole grid."""
    columns, rows = x[0], y[:, 0]
    j0, j1 = np.searchsorted(columns, [cx - reach, cx + reach])
    i0, i1 = np.searchsorted(rows, [cy - reach, cy + reach])
    return slice(max(0, i0 - 1), i1 + 1), slice(max(0, j0 - 1), j1 + 1)


def _albedo(
    config: TerrainConfig,
    rng: np.random.Generator,
    x: np.ndarray,
    y: np.ndarray,
    unit: np.ndarray,
    craters: list[Crater],
    hills: list[Hill],
) -> np.ndarray:
    """Normal albedo per texel: the plain's units, hills, fresh and degraded craters.

    Args:
        unit: 0 on the darker unit, 1 on the brighter, a narrow gradational contact between.
    """
    cells = config.texture_size
    albedo = config.albedo_gray + (config.albedo_sunny - config.albedo_gray) * unit
    for hill in hills:
        weight = np.exp(-((x - hill.x) ** 2 + (y - hill.y) ** 2) / (2.0 * (0.6 * hill.radius) ** 2))
        albedo = albedo + (config.albedo_hill - albedo) * weight
    cell_m = config.size_m / cells
    origin = -config.size_m / 2.0
    for crater in craters:
        if not crater.fresh and not crater.labelled:
            continue  # small degraded craters are as mature as the plain
        extent = 3.0 * crater.radius
        j0 = max(0, int((crater.x - extent - origin) / cell_m))
        j1 = min(cells, int((crater.x + extent - origin) / cell_m) + 2)
        i0 = max(0, int((crater.y - extent - origin) / cell_m))
        i1 = min(cells, int((crater.y + extent - origin) / cell_m) + 2)
        if j0 >= j1 or i0 >= i1:
            continue
        window = albedo[i0:i1, j0:j1]
        r = np.hypot(x[i0:i1, j0:j1] - crater.x, y[i0:i1, j0:j1] - crater.y) / crater.radius
        if crater.fresh:
            # immature walls and rim; ejecta brighter than the plain, thinning as r^-3
            ejecta = config.ejecta_brightening * np.clip(np.maximum(r, 1.0) ** -3 - 1 / 27, 0, 1)
            fresh = np.where(r < 1.05, config.albedo_fresh, np.minimum(window + ejecta, 0.2))
            albedo[i0:i1, j0:j1] = fresh
        else:
            # mature fines pond on a degraded floor: darkest toward the centre
            floor = np.clip((0.9 - r) / 0.3, 0.0, 1.0)
            albedo[i0:i1, j0:j1] = window + (config.albedo_degraded_floor - window) * floor
    variation = smooth_noise(rng, cells, 0.5 / cell_m) * 0.5 + smooth_noise(rng, cells, 4.0) * 0.5
    variation /= variation.std() + 1e-12
    return (albedo * (1.0 + config.albedo_variation * variation)).astype(np.float32)


def _rocks(
    config: TerrainConfig,
    rng: np.random.Generator,
    keep_clear: np.ndarray,
    bumpy_weight: np.ndarray,
    craters: list[Crater],
    surface: np.ndarray,
) -> list[Rock]:
    """Rocks from the rock size law, their number per area set by the cover of the ground.

    An inhomogeneous Poisson process by thinning: candidates are drawn at the highest
    density anywhere and kept with the local density's share of it.
    """
    b = config.rock_sfd_exponent
    d_min, d_max = config.rock_diameter_m
    if d_max <= d_min:
        return []
    cells = config.texture_size
    cell_m = config.size_m / cells
    half = config.size_m / 2.0
    per_cover = cover_to_density(1.0, b, d_min, d_max) * (d_min**-b - d_max**-b)  # rocks/m²
    fresh_large = [c for c in craters if c.fresh and c.labelled]
    peak_cover = max(config.rock_cover_smooth, config.rock_cover_bumpy) + (
        config.rock_cover_ejecta if fresh_large else 0.0
    )
    candidates = int(rng.poisson(peak_cover * per_cover * config.size_m**2))
    if candidates == 0:
        return []
    xy = rng.uniform(-half, half, size=(candidates, 2))
    iy = np.clip(((xy[:, 1] + half) / cell_m).astype(int), 0, cells - 1)
    ix = np.clip(((xy[:, 0] + half) / cell_m).astype(int), 0, cells - 1)
    weight = bumpy_weight[iy, ix]
    cover = config.rock_cover_smooth + (config.rock_cover_bumpy - config.rock_cover_smooth) * weight
    for crater in fresh_large:
        r = np.hypot(xy[:, 0] - crater.x, xy[:, 1] - crater.y) / crater.radius
        ejecta = np.where(
            (r >= 0.7) & (r < 3.0), np.clip(np.maximum(r, 1.0) ** -3 - 1 / 27, 0, None), 0.0
        )
        cover = cover + config.rock_cover_ejecta * ejecta
    keep = rng.uniform(size=candidates) < cover / peak_cover
    diameters = sample_power_law(rng, candidates, b, d_min, d_max)
    yaws = rng.uniform(0.0, 360.0, size=candidates)
    seeds = rng.integers(0, 2**31 - 1, size=candidates)
    rocks = []
    for k in np.flatnonzero(keep):
        x, y, diameter = float(xy[k, 0]), float(xy[k, 1]), float(diameters[k])
        if not abs(x) < half - d_max or not abs(y) < half - d_max:
            continue  # one margin for every size: the edge must not thin the large ones
        if diameter > 0.2 and keep_clear.size:
            near = np.min(np.hypot(keep_clear[:, 0] - x, keep_clear[:, 1] - y))
            if near < config.rock_route_clearance_m + diameter / 2.0:
                continue
        c = 0.5 * diameter * FRAGMENT_AXES[2]
        ground = float(surface[iy[k], ix[k]])
        z = ground + c * (1.0 - 2.0 * BURIED_SHARE)  # the lowest 30 % of its height buried
        mesh = diameter >= config.rock_mesh_min_m
        rocks.append(
            Rock(x, y, z, diameter, float(yaws[k]), config.rock_albedo, int(seeds[k]), mesh)
        )
    return rocks


def top_down_texture(
    albedo: np.ndarray, normals: np.ndarray, sunlit: np.ndarray, sun: np.ndarray
) -> np.ndarray:
    """sRGB top-down view (nadir, Lommel–Seeliger, exposure as the camera's default)."""
    render = RenderConfig()
    mu0 = normals @ sun
    radiance = albedo * lommel_seeliger(mu0, normals[..., 2]) * sunlit + albedo * render.fill
    rgb = radiance[..., None] * np.array(render.regolith_tint)
    return encode_srgb(rgb * render.exposure)


def generate_terrain(
    config: TerrainConfig, seed: int, keep_clear: np.ndarray | None = None
) -> Terrain:
    """Generate a world surface deterministically from ``seed``.

    Args:
        config: the world's shape.
        seed: random seed (same seed and config → identical rasters).
        keep_clear: ``(K, 2)`` world points where no crater, hill or large rock may sit.
    """
    rng = np.random.default_rng(seed)
    keep = np.zeros((0, 2)) if keep_clear is None else np.asarray(keep_clear, dtype=float)
    keep = keep.reshape(-1, 2)
    craters, hills = _place_features(config, rng, keep)

    # Plain patches (units and roughness) on a coarse grid, upsampled to both rasters.
    patch_cells = 64
    patch_feature = config.patch_m / (config.size_m / patch_cells)
    shade_noise = smooth_noise(rng, patch_cells, patch_feature)
    rough_noise = smooth_noise(rng, patch_cells, patch_feature)
    gray_cut = np.quantile(shade_noise, config.gray_share)
    bumpy_cut = np.quantile(rough_noise, 1.0 - config.bumpy_share)

    def upsample(field_: np.ndarray, cells: int) -> np.ndarray:
        return _resize(field_, cells, cv2.INTER_LINEAR)

    cells = config.texture_size
    cell_m = config.size_m / cells
    origin = -config.size_m / 2.0
    x, y = _grid(config, cells, centred=True)
    shade_fine = upsample(shade_noise, cells)
    gray = shade_fine < gray_cut
    rough_fine = upsample(rough_noise, cells)
    bumpy = rough_fine > bumpy_cut
    bumpy_weight = np.clip((rough_fine - bumpy_cut) * 4.0 + 0.5, 0.0, 1.0)
    classes = _classes(x, y, craters, hills, gray, bumpy)

    craters = craters + _small_craters(config, rng, keep, craters)

    # Fine relief: fractal roughness (bumpy and smooth amplitudes), hills, craters.
    rms = config.smooth_height_m + (config.bump_height_m - config.smooth_height_m) * bumpy_weight
    surface = fractal_noise(rng, cells, cell_m, config.roughness_hurst) * rms
    surface = surface.astype(np.float64) + _hill_height(x, y, hills)
    for crater in craters:
        depth, rim = config.crater_shape(crater.fresh)
        stamp_crater(surface, origin, cell_m, crater, depth, rim)

    # The contact between the units is gradational over ~0.3 m (the class map's is sharp).
    contact = 0.3 / (patch_feature * config.size_m / patch_cells)
    unit = np.clip(0.5 + (shade_fine - gray_cut) / (2.0 * contact), 0.0, 1.0)
    albedo = _albedo(config, rng, x, y, unit, craters, hills)
    rocks = _rocks(config, rng, keep, bumpy_weight, craters, surface)
    # Rocks below the mesh size are part of the fine relief and albedo; the meshes are drawn
    # by the renderer and only raise the relief the shadows are computed from.
    pebbles = [rock for rock in rocks if not rock.mesh]
    with_pebbles = stamp_rocks(surface, origin, cell_m, pebbles)
    albedo = np.where(with_pebbles > surface + 1e-4, config.rock_albedo, albedo).astype(np.float32)
    surface = with_pebbles

    sun = config.sun_direction
    normals = _normals(surface, cell_m)
    boulders = [rock for rock in rocks if rock.mesh]
    sunlit = _sunlit(stamp_rocks(surface, origin, cell_m, boulders), cell_m, sun)
    texture = top_down_texture(albedo, normals, sunlit, sun)

    # Heightfield vertices: the fine relief low-passed to the vertex spacing (no aliasing).
    n = config.resolution
    step_cells = (config.size_m / (n - 1)) / cell_m
    smoothed = cv2.GaussianBlur(surface.astype(np.float32), (0, 0), sigmaX=max(0.5, step_cells / 2))
    vertex = (np.linspace(-config.size_m / 2, config.size_m / 2, n) - origin) / cell_m - 0.5
    cols, rows = np.meshgrid(vertex, vertex, indexing="xy")
    heights = bilinear(smoothed.astype(np.float64), rows, cols)
    return Terrain(
        config,
        seed,
        heights,
        classes,
        texture,
        craters,
        hills,
        rocks,
        surface.astype(np.float32),
        albedo,
        normals,
        sunlit.astype(np.float32),
    )
