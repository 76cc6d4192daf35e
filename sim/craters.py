"""Craters: a size–frequency power law, hard-core Poisson placement, fresh and degraded shapes.

Sizes follow a cumulative power law ``N(≥D) = K D^-b`` (per m², D in m) truncated to
``[d_min, d_max]``; on the lunar maria, craters of 1–100 m are in a steady state with
``b = 2`` (Trask 1966; Moore, Boyce & Hahn 1980; Melosh 1989 §10). Shapes (radial profiles in
units of the crater radius ``R``, heights relative to the pre-impact surface):

* fresh: a parabolic bowl of depth ``d`` below a rim crest ``h_r`` above the plain, ejecta
  thinning as ``(r/R)^-3`` outside the rim (McGetchin, Settle & Head 1973); d/D ≈ 0.2 and
  h_r ≈ 0.04 D (Pike 1977);
* degraded: shallower (d/D ≈ 0.1), a subdued rim, walls rounded by diffusive slope
  degradation (Soderblom 1970; Fassett & Thomson 2014), no bright ejecta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Crater:
    """One crater of the world.

    Attributes:
        x, y: centre (m); radius: rim radius R = D/2 (m).
        dark: its interior is labelled ``dark_crater`` (a degraded crater with a mature,
            space-weathered floor) rather than ``light_crater`` (a fresh crater with bright,
            immature walls and ejecta). Only meaningful for class-bearing craters.
        fresh: fresh (deep, sharp rim, bright ejecta) or degraded profile.
        labelled: a class-bearing crater (its interior and rim carry the crater classes);
            smaller craters pit the plain and keep the class of the ground they lie in.
    """

    x: float
    y: float
    radius: float
    dark: bool
    fresh: bool = True
    labelled: bool = True

    @property
    def diameter(self) -> float:
        return 2.0 * self.radius


def power_law_expected_count(
    density: float, exponent: float, d_min: float, d_max: float, area: float
) -> float:
    """Expected number of craters (or rocks) with ``d_min ≤ D < d_max`` on ``area`` m² for a
    cumulative law ``N(≥D) = density · D^-exponent`` per m² (D in m)."""
    return density * area * (d_min**-exponent - d_max**-exponent)


def sample_power_law(
    rng: np.random.Generator, n: int, exponent: float, d_min: float, d_max: float
) -> np.ndarray:
    """``n`` sizes from the cumulative power law ``N(≥D) ∝ D^-exponent`` truncated to
    ``[d_min, d_max)`` (inverse-transform sampling)."""
    u = rng.uniform(size=n)
    low, high = d_min**-exponent, d_max**-exponent
    return (low - u * (low - high)) ** (-1.0 / exponent)


def fit_power_law_exponent(sizes: np.ndarray, d_min: float, d_max: float) -> tuple[float, float]:
    """Maximum-likelihood exponent ``b`` of a truncated cumulative power law, and its standard
    error from the Fisher information.

    The density of sizes is ``p(D) ∝ D^-(b+1)`` on ``[d_min, d_max)``; the likelihood has one
    maximum, found by bisection on its derivative.
    """
    d = np.asarray(sizes, dtype=np.float64)
    if d.size < 2 or np.any(d < d_min) or np.any(d > d_max):
        raise ValueError(f"need ≥ 2 sizes inside [{d_min}, {d_max}], got {d.size}.")
    mean_log = float(np.mean(np.log(d / d_min)))
    ratio_log = np.log(d_max / d_min)

    def score(b: float) -> float:
        # d/db of the mean log-likelihood: 1/b - mean_log - ratio_log t^b/(1 - t^b), t = dmin/dmax
        t_b = np.exp(-b * ratio_log)
        return 1.0 / b - mean_log - ratio_log * t_b / (1.0 - t_b)

    low, high = 1e-3, 50.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        if score(mid) > 0:
            low = mid
        else:
            high = mid
    b = 0.5 * (low + high)
    t_b = np.exp(-b * ratio_log)
    information = 1.0 / b**2 - ratio_log**2 * t_b / (1.0 - t_b) ** 2
    return b, float(1.0 / np.sqrt(d.size * information))


class HardCorePlacer:
    """Sequential hard-core Poisson placement of discs (a random sequential adsorption).

    A candidate centre is refused when it lies closer than ``hard_core × (r_i + r_j)`` to an
    already placed disc, or closer than ``clearance(r)`` to a keep-clear point. Discs are
    placed largest first, so the small ones fill in around the large ones.

    Thousands of small craters are placed per world, so a candidate is compared only with the
    discs near it: discs of reach up to ``cell_m`` are kept in a grid of ``cell_m`` cells and
    looked up in the cells a conflict could come from; wider ones are compared with every
    candidate. The comparisons, and so the placements, are those of checking every disc.
    """

    def __init__(
        self, half: float, hard_core: float, keep_clear: np.ndarray, cell_m: float = 2.0
    ) -> None:
        self.half = half
        self.hard_core = hard_core
        self.keep_clear = np.asarray(keep_clear, dtype=np.float64).reshape(-1, 2)
        self.cell_m = cell_m
        self._wide: list[tuple[float, float, float]] = []
        self._cells: dict[tuple[int, int], list[tuple[float, float, float]]] = {}

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return int(np.floor(x / self.cell_m)), int(np.floor(y / self.cell_m))

    def _add(self, x: float, y: float, reach: float) -> None:
        if reach > self.cell_m:
            self._wide.append((x, y, reach))
        else:
            self._cells.setdefault(self._cell(x, y), []).append((x, y, reach))

    def _near(self, x: float, y: float, reach: float) -> np.ndarray:
        """``(N, 3)`` placed discs that could be closer than the hard core to ``(x, y)``."""
        search = self.hard_core * (self.cell_m + reach)  # no grid disc reaches further
        (i0, j0), (i1, j1) = self._cell(x - search, y - search), self._cell(x + search, y + search)
        near = list(self._wide)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                near.extend(self._cells.get((i, j), ()))
        return np.array(near).reshape(-1, 3)

    def add_existing(self, x: float, y: float, reach: float) -> None:
        """Register a disc placed elsewhere (a hill, a class-bearing crater)."""
        self._add(x, y, reach)

    def place(
        self,
        rng: np.random.Generator,
        reach: float,
        clearance: float,
        attempts: int = 30,
        inside: float | None = None,
    ) -> tuple[float, float] | None:
        """A centre for a disc of ``reach`` metres, or None after ``attempts`` refusals.

        Args:
            clearance: the centre keeps this far from every keep-clear point (0 = none).
            inside: the centre keeps this far from the world's edge (default: ``reach``).
        """
        margin = reach if inside is None else inside
        for _ in range(attempts):
            x, y = rng.uniform(-self.half + margin, self.half - margin, size=2)
            if clearance > 0 and self.keep_clear.size:
                near = np.hypot(self.keep_clear[:, 0] - x, self.keep_clear[:, 1] - y)
                if near.min() < clearance:
                    continue
            placed = self._near(float(x), float(y), reach)
            if placed.size:
                gap = np.hypot(placed[:, 0] - x, placed[:, 1] - y)
                if np.any(gap < self.hard_core * (placed[:, 2] + reach)):
                    continue
            self._add(float(x), float(y), reach)
            return float(x), float(y)
        return None


def crater_profile(
    r: np.ndarray,
    fresh: bool,
    depth_ratio: float,
    rim_ratio: float,
    radius: float,
    reach: float = 3.0,
) -> np.ndarray:
    """Height change (m) at distance ``r`` (in units of R) from a crater's centre.

    Args:
        fresh: the fresh or the degraded shape (see the module docstring).
        depth_ratio: depth d (rim crest to floor) over the diameter D.
        rim_ratio: rim crest height over the surrounding plain, over D.
        radius: R (m).
        reach: the ejecta end here (in radii); the r^-3 law is shifted to reach 0 there.
    """
    diameter = 2.0 * radius
    depth, rim = depth_ratio * diameter, rim_ratio * diameter
    r = np.asarray(r, dtype=np.float64)
    inside = r < 1.0
    outside_r = np.maximum(r, 1.0)
    if fresh:
        bowl = rim - depth + depth * r**2  # parabolic bowl, crest at r = 1
        # thickness ∝ r^-3 beyond the rim, shifted to end at ``reach`` without a step
        tail = reach**-3.0
        ejecta = rim * np.clip((outside_r**-3.0 - tail) / (1.0 - tail), 0.0, None)
    else:
        # diffusion rounds the bowl: a quartic with zero slope at floor and rim
        bowl = rim - depth * (1.0 - r**2) ** 2
        ejecta = rim * np.exp(-(((outside_r - 1.0) / 0.35) ** 2))
    return np.where(inside, bowl, ejecta)


def stamp_crater(
    heights: np.ndarray,
    origin: float,
    cell_m: float,
    crater: Crater,
    depth_ratio: float,
    rim_ratio: float,
    reach: float = 3.0,
) -> None:
    """Add a crater's profile to a height raster in place, within ``reach`` radii.

    Args:
        heights: raster ``[iy, ix]`` whose cell ``(i, j)`` centre is at
            ``origin + (j + 0.5) cell_m, origin + (i + 0.5) cell_m``.
    """
    cells = heights.shape[0]
    extent = reach * crater.radius
    j0 = max(0, int(np.floor((crater.x - extent - origin) / cell_m)))
    j1 = min(cells, int(np.ceil((crater.x + extent - origin) / cell_m)) + 1)
    i0 = max(0, int(np.floor((crater.y - extent - origin) / cell_m)))
    i1 = min(cells, int(np.ceil((crater.y + extent - origin) / cell_m)) + 1)
    if j0 >= j1 or i0 >= i1:
        return
    xs = origin + (np.arange(j0, j1) + 0.5) * cell_m
    ys = origin + (np.arange(i0, i1) + 0.5) * cell_m
    r = np.hypot(xs[None, :] - crater.x, ys[:, None] - crater.y) / crater.radius
    change = crater_profile(r, crater.fresh, depth_ratio, rim_ratio, crater.radius, reach)
    heights[i0:i1, j0:j1] += np.where(r < reach, change, 0.0)
