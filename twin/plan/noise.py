"""The tracking's displacement error from first principles: sensor noise through the image.

Nothing here is fitted to a run. A marker's expected image — the in-focus disk convolved
with the blur-circle pillbox (:mod:`twin.optics.psf`), integrated over each pixel's area
(sub-sampled), over the scene's background — goes through the sensor's shot and read noise
(:class:`twin.render.sensor_model.SensorResponse`), and each tracker's estimator is
linearised about that image:

- **binarised centroid** [Eqs. (3.7)–(3.10)]: pixel i is in the binary image B with
  probability pᵢ = P(DNᵢ > θ) (Gaussian shot + read noise, the read-out's rounding to whole
  DN); the pixels flip independently, so the centroid x̄ = Σxᵢbᵢ / Σbᵢ has the variance
  Σ(xᵢ − x̄)² pᵢ(1 − pᵢ) / (Σpᵢ)² — the edge pixels near θ carry it, and so does any
  background pixel the noise lifts above θ, weighted by its squared distance.
- **pixel locking**: the expected centroid Σxᵢpᵢ / Σpᵢ is not the image's true centre;
  the difference depends on where the image sits on the pixel grid, so a marker moving
  across pixels reads a deterministic error that the record's own motion samples.
- **weighted centroid** Σx(I − b)⁺ / Σ(I − b)⁺: the same linearisation with the variance
  of each clipped pixel value.
- **DIC** (Pan, Xie & Wang 2010, *Appl. Opt.* 49(28) 5501): a subset's translation
  found by least squares has σ_u² = Σ f_x² σᵢ² / (Σ f_x²)² from each image's noise (σᵢ
  the pixel noise, f_x the intensity gradient across the subset). Pan et al. double it
  for two independent images; against one fixed reference frame (the run's ``first``
  reference) the reference's own noise moves every frame's answer by the same amount,
  which the rest position (the mean of the quiet frames) takes out with it — what is left
  is the current frame's σ² and the rest mean's σ²/n (Monte Carlo through the twin's DIC:
  ``tests/test_noise_model.py``).

Units: pixels of the image, electrons and DN of the scene's sensor.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.special import ndtr

from twin.optics.psf import defocused_disk_profile
from twin.render.sensor_model import SensorResponse


def disk_image(
    disk_radius_px: float,
    blur_radius_px: float,
    centre_px: tuple[float, float],
    shape: tuple[int, int],
    *,
    subsamples: int | None = None,
) -> np.ndarray:
    """Pixel-integrated image (disk radiance 1) of a disk blurred by a pillbox.

    Parameters
    ----------
    disk_radius_px, blur_radius_px : float
        In-focus disk and blur-circle radii on the sensor, px.
    centre_px : (float, float)
        (x, y) of the image's centre, pixel centres at integers.
    shape : (int, int)
        (rows, columns) of the window.
    subsamples : int, optional
        Sub-samples across each pixel (default: by the blur, below).

    Returns
    -------
    (rows, columns) ndarray
        Each pixel's mean of the profile over its area: 8 × 8 sub-samples where the blur
        circle is under 2 px across, 4 × 4 under 6 px, else 2 × 2 (the profile is then
        smooth over a pixel).
    """
    n = subsamples or (8 if blur_radius_px < 1.0 else 4 if blur_radius_px < 3.0 else 2)
    o = (np.arange(n) + 0.5) / n - 0.5
    h, w = shape
    cx, cy = centre_px
    out = np.zeros(shape)
    ys = np.arange(h)[:, None] - cy
    xs = np.arange(w)[None, :] - cx
    rc = np.hypot(xs, ys)
    inner = max(disk_radius_px - blur_radius_px - 0.75, 0.0)
    outer = disk_radius_px + blur_radius_px + 0.75
    top = float(defocused_disk_profile(np.zeros(1), disk_radius_px, blur_radius_px)[0])
    out[rc <= inner] = top
    edge = (rc > inner) & (rc < outer)
    ey, ex = np.nonzero(edge)
    dy = ey[:, None, None] - cy + o[None, :, None]
    dx = ex[:, None, None] - cx + o[None, None, :]
    r = np.hypot(dx, dy)
    out[ey, ex] = defocused_disk_profile(r, disk_radius_px, blur_radius_px).mean(axis=(1, 2))
    return out


def exceed_probability(
    mean_e: np.ndarray, sensor: SensorResponse, threshold_dn: float
) -> np.ndarray:
    """P(DN > θ) for pixels with ``mean_e`` expected electrons: the read-out rounds
    e·gain + dark to whole DN, so DN > θ where e exceeds (⌊θ⌋ + ½ − dark)/gain; shot and
    read noise are N(λ, λ + σ_r²)."""
    level_e = (np.floor(threshold_dn) + 0.5 - sensor.dark_level_dn) / sensor.gain_dn_per_e
    lam = np.asarray(mean_e, float)
    return ndtr((lam - level_e) / np.sqrt(lam + sensor.read_noise_e**2))


def pixel_sigma_dn(mean_e: np.ndarray, sensor: SensorResponse) -> np.ndarray:
    """Standard deviation (DN) of a pixel's read-out: shot and read noise, plus the
    rounding to whole DN (1/12 DN²)."""
    lam = np.minimum(np.asarray(mean_e, float), sensor.full_well_e)
    g = sensor.gain_dn_per_e
    return np.sqrt(g**2 * (lam + sensor.read_noise_e**2) + 1 / 12)


@dataclass(frozen=True)
class CentroidStats:
    """A centroid's expected position and random scatter (px) for one image."""

    x_px: float
    y_px: float
    sigma_x_px: float
    sigma_y_px: float


def _moments(weight: np.ndarray, var: np.ndarray) -> CentroidStats:
    """Centroid Σxw/Σw of independent pixel values with means ``weight`` and variances
    ``var``, linearised: Var = Σ(x − x̄)² var / (Σw)²."""
    h, w = weight.shape
    total = weight.sum()
    if total < 0.5:  # not one pixel's worth: the marker is lost
        return CentroidStats(np.nan, np.nan, np.inf, np.inf)
    xs, ys = np.arange(w), np.arange(h)
    x = float(weight.sum(axis=0) @ xs / total)
    y = float(weight.sum(axis=1) @ ys / total)
    vx = float(var.sum(axis=0) @ (xs - x) ** 2) / total**2
    vy = float(var.sum(axis=1) @ (ys - y) ** 2) / total**2
    return CentroidStats(x, y, np.sqrt(vx), np.sqrt(vy))


def binary_centroid_stats(
    mean_e: np.ndarray, sensor: SensorResponse, threshold_dn: float
) -> CentroidStats:
    """Expected binarised centroid and its scatter [Eqs. (3.7)–(3.10)] of a window whose
    pixels expect ``mean_e`` electrons: bᵢ ~ Bernoulli(pᵢ), independent."""
    p = exceed_probability(mean_e, sensor, threshold_dn)
    return _moments(p, p * (1 - p))


def _clipped_moments(mu: np.ndarray, sigma: np.ndarray, b: float) -> tuple[np.ndarray, ...]:
    """Mean and variance of (X − b)⁺ for X ~ N(μ, σ²)."""
    z = (mu - b) / sigma
    phi = np.exp(-0.5 * z**2) / np.sqrt(2 * np.pi)
    cdf = ndtr(z)
    m1 = (mu - b) * cdf + sigma * phi
    m2 = ((mu - b) ** 2 + sigma**2) * cdf + (mu - b) * sigma * phi
    return m1, np.maximum(m2 - m1**2, 0.0)


def weighted_centroid_stats(
    mean_e: np.ndarray, sensor: SensorResponse, background_dn: float
) -> CentroidStats:
    """Expected weighted centroid Σx(I − b)⁺/Σ(I − b)⁺ and its scatter for pixels that
    expect ``mean_e`` electrons (each read-out Gaussian in DN)."""
    mu = np.minimum(
        np.asarray(mean_e, float) * sensor.gain_dn_per_e + sensor.dark_level_dn,
        sensor.saturation_dn,
    )
    m1, var = _clipped_moments(mu, pixel_sigma_dn(mean_e, sensor), background_dn)
    return _moments(m1, var)


def dic_sigma_px(mean_e: np.ndarray, sensor: SensorResponse) -> tuple[float, float]:
    """(σ_u, σ_v) of a subset's displacement from one noisy image of ``mean_e`` (Pan, Xie
    & Wang 2010): √(Σ f_x² σᵢ²) / Σ f_x² per axis, the gradients f_x, f_y of the expected
    image in DN by central differences (a second noisy image adds its own, in quadrature)."""
    f = np.asarray(mean_e, float) * sensor.gain_dn_per_e
    s2 = pixel_sigma_dn(mean_e, sensor)[1:-1, 1:-1] ** 2
    fx = (f[1:-1, 2:] - f[1:-1, :-2]) / 2
    fy = (f[2:, 1:-1] - f[:-2, 1:-1]) / 2
    out = []
    for g in (fx, fy):
        energy = float((g**2).sum())
        out.append(np.sqrt(float((g**2 * s2).sum())) / energy if energy > 0 else np.inf)
    return out[0], out[1]


@dataclass(frozen=True)
class TrackingNoise:
    """A marker's expected displacement error along (lateral, vertical), px: the random
    scatter (this frame's and the rest position's) and the pixel locking over the
    record's motion, with its image where the scene puts it on the pixel grid;
    ``total_px`` adds them in quadrature. ``expected_px`` is the total's root mean square
    over the image's sub-pixel placements and ``range_px`` its smallest and largest
    there (None where not placement-bound: DIC): what the same set-up reads when where its
    image falls on the grid is not known to a pixel (in the field)."""

    random_px: tuple[float, float]
    locking_px: tuple[float, float]
    range_px: tuple[tuple[float, float], tuple[float, float]] | None = None
    expected_px: tuple[float, float] | None = None

    @property
    def total_px(self) -> tuple[float, float]:
        r, k = self.random_px, self.locking_px
        return float(np.hypot(r[0], k[0])), float(np.hypot(r[1], k[1]))

    @property
    def field_px(self) -> tuple[float, float]:
        """``expected_px`` where placement-bound, else ``total_px``."""
        return self.total_px if self.expected_px is None else self.expected_px


@dataclass(frozen=True)
class MarkerImage:
    """What the sensor expects of one marker in its tracking window (electrons)."""

    disk_radius_px: float
    blur_radius_px: float
    peak_e: float  # the in-focus disk's level
    background_e: float
    centre_px: tuple[float, float]  # at rest, in window pixels
    shape: tuple[int, int]  # the window (rows, columns)

    def at(self, dx_px: float = 0.0, dy_px: float = 0.0) -> np.ndarray:
        """Expected electrons per window pixel with the image moved by (dx, dy)."""
        cx, cy = self.centre_px
        prof = disk_image(
            self.disk_radius_px, self.blur_radius_px, (cx + dx_px, cy + dy_px), self.shape
        )
        return self.background_e + (self.peak_e - self.background_e) * prof


#: Sub-pixel placements of the image that the field expectation averages over (a 3 × 3
#: grid of the pixel, its centre the scene's own placement): where an image sits on the
#: grid is not known before the field, and it decides which edge pixels lie near θ.
PLACEMENTS = np.array([-1 / 3, 0.0, 1 / 3])
#: Instants of the record whose image motion agrees to this (px) are evaluated once.
SAME_PLACE_PX = 0.005
#: Instants (evenly taken from those given) for each of the other placements: the field
#: figure is a mean over placements, smoother than the scene's own placement's.
FIELD_INSTANTS = 24


def centroid_noise(
    image: MarkerImage,
    sensor: SensorResponse,
    motion_px: np.ndarray,
    *,
    method: str = "binary",
    threshold_dn: float = 10.0,
    rest_frames: int = 1,
    placements: np.ndarray = PLACEMENTS,
) -> TrackingNoise:
    """Displacement error of a binarised (or weighted) centroid over a record.

    Parameters
    ----------
    image : MarkerImage
        The marker's expected image at rest in its window, where the scene puts it.
    sensor : SensorResponse
        Shot and read noise, gain, dark level.
    motion_px : (S, 2) ndarray
        The record's image motion along (u, v) at instants spread over it, px.
    method : {"binary", "weighted"}
        Binarised moments [Eqs. (3.7)–(3.10)] or the weighted centroid above θ.
    threshold_dn : float
        θ.
    rest_frames : int
        Frames averaged for the rest position (their mean's scatter adds to every frame's).
    placements : (P,) ndarray
        Sub-pixel offsets of the rest image along each axis for the field expectation and
        range (P² placements; an offset 0 is the scene's own placement).

    Returns
    -------
    TrackingNoise
        Per axis, mean squares over the motion's instants: random σ² + σ_rest²/n, and the
        locking (expected centroid − its rest value − the motion)², at the scene's own
        placement; the total's root mean square and extremes over the placements.
    """
    motion = np.ascontiguousarray(motion_px, float).reshape(-1, 2)
    offsets = np.ascontiguousarray(placements, float)
    return _centroid_noise(
        image, sensor, motion.tobytes(), method, float(threshold_dn), int(rest_frames),
        offsets.tobytes(),
    )  # fmt: skip


@lru_cache(maxsize=4096)
def _centroid_noise(
    image: MarkerImage,
    sensor: SensorResponse,
    motion_bytes: bytes,
    method: str,
    threshold_dn: float,
    rest_frames: int,
    placement_bytes: bytes,
) -> TrackingNoise:
    """:func:`centroid_noise`, remembered: the planner asks for the same marker's figures
    again and again (``twin plan --place`` for each layout it compares and each search it
    makes; a ``TrackingNoise`` is immutable, so sharing it is safe)."""
    motion_px = np.frombuffer(motion_bytes).reshape(-1, 2)
    placements = np.frombuffer(placement_bytes)

    def stats(dx: float, dy: float) -> CentroidStats:
        e = image.at(dx, dy)
        if method == "binary":
            return binary_centroid_stats(e, sensor, threshold_dn)
        return weighted_centroid_stats(e, sensor, threshold_dn)

    def instants(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The distinct places of ``m`` and their weights (the quiet part of a record, at
        one place, counted once)."""
        if SAME_PLACE_PX > 0:
            m = np.round(m / SAME_PLACE_PX) * SAME_PLACE_PX
        m, count = np.unique(m, axis=0, return_counts=True)
        return m, count / count.sum()

    given = np.asarray(motion_px, float).reshape(-1, 2)
    pick = np.linspace(0, len(given) - 1, min(FIELD_INSTANTS, len(given))).round().astype(int)
    whole, fewer = instants(given), instants(given[pick])

    def at(ox: float, oy: float) -> tuple[np.ndarray, np.ndarray]:
        """(random², locking²) per axis, mean over the record, rest image at (ox, oy)."""
        rest = stats(ox, oy)
        own = np.array([rest.sigma_x_px, rest.sigma_y_px]) ** 2 / max(rest_frames, 1)
        var, lock = np.zeros(2), np.zeros(2)
        motion, weights = whole if ox == oy == 0 else fewer
        for (du, dv), w in zip(motion, weights, strict=True):
            st = rest if du == dv == 0 else stats(ox + du, oy + dv)
            var += w * (np.array([st.sigma_x_px, st.sigma_y_px]) ** 2 + own)
            lock += w * np.array([st.x_px - rest.x_px - du, st.y_px - rest.y_px - dv]) ** 2
        return var, lock

    grid = [(float(ox), float(oy)) for ox in placements for oy in placements]
    each = {g: at(*g) for g in grid}
    var, lock = each[(0.0, 0.0)] if (0.0, 0.0) in each else at(0.0, 0.0)
    totals = np.sqrt(np.array([v + k for v, k in each.values()]))
    spread = tuple((float(totals[:, a].min()), float(totals[:, a].max())) for a in (0, 1))
    field = np.sqrt(np.mean(totals**2, axis=0))
    return TrackingNoise(
        (float(np.sqrt(var[0])), float(np.sqrt(var[1]))),
        (float(np.sqrt(lock[0])), float(np.sqrt(lock[1]))),
        spread,
        (float(field[0]), float(field[1])),
    )
