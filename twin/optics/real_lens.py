"""A real telephoto lens traced by optiland, beside the ideal thin lens.

The prescription is Laikin's f/5.6 telephoto (M. Laikin, *Lens Design*, 4th ed., CRC
Press, 2007, p. 91; optiland ships it as ``optiland.samples.objectives.Telephoto``): a
cemented front doublet, the stop, and a negative rear group — a telephoto ratio of 0.84,
the class of the thesis's Sigma APO 300–800 mm at 410 mm. It is scaled to the scene's
focal length and stopped down to the scene's F-number by its entrance pupil (the same
iris as the real lens: EPD = f/N), and focused by moving the whole lens against the
sensor (unit focusing) so that the focus distance is imaged sharp.

Distances in this module are measured from the entrance pupil, the point a chief ray aims
at — the real lens's centre of projection, where the twin's ideal camera sits. A marker's
image position is the centroid of the rays from it that pass the lens (the intensity
centroid of its defocused PSF on the fixed sensor), so defocus, aberrations and
vignetting move it as a real image would be moved.

optiland is a dependency of twin, imported only when a real lens is asked for.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from twin.errors import TwinError

#: Primary wavelength of the trace (µm): the helium d line, the design's own.
WAVELENGTH_UM = 0.5876
#: Rays per traced spot (a uniform grid over the pupil).
SPOT_RAYS = 24


@contextmanager
def _quiet() -> Iterator[None]:
    """Numba's internal pedantic checks warn while optiland's ray kernels compile; they
    are not the user's business."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module="numba")
        warnings.filterwarnings("ignore", module="optiland")
        warnings.filterwarnings("ignore", message=".*is not in scope")
        yield


def _optiland():
    try:
        from optiland.samples.objectives import Telephoto
    except ImportError:
        raise TwinError(
            "the real lens needs optiland (a twin dependency): pip install optiland"
        ) from None
    return Telephoto


@dataclass(frozen=True)
class LensData:
    """Paraxial data of the traced lens (metres; positions from the first vertex)."""

    focal_length_m: float
    entrance_pupil_m: float  # from the first vertex, positive inwards
    entrance_pupil_diameter_m: float
    total_track_m: float  # first vertex to sensor, when focused
    back_focus_m: float  # last vertex to sensor, when focused


class RealLens:
    """Laikin's telephoto scaled to ``focal_length_m`` at F/``f_number``, focused at
    ``focus_distance_m`` (from the entrance pupil). State: the optiland model."""

    def __init__(self, focal_length_m: float, f_number: float, focus_distance_m: float):
        if not (focal_length_m > 0 and f_number >= 1 and focus_distance_m > 10 * focal_length_m):
            raise TwinError(
                "real lens: needs focal_length_m > 0, f_number ≥ 1 and a focus distance "
                "beyond 10 focal lengths"
            )
        self.focal_length_m = focal_length_m
        self.f_number = f_number
        self.focus_distance_m = focus_distance_m
        telephoto = _optiland()
        with _quiet():
            lens = telephoto()
        lens.updater.scale_system(focal_length_m * 1e3 / float(lens.paraxial.f2()))
        lens.set_aperture(aperture_type="EPD", value=focal_length_m * 1e3 / f_number)
        lens.fields.set_type("object_height")
        self._lens = lens
        self._epl_mm = float(lens.paraxial.EPL())
        self._set_object(focus_distance_m, 1.0)
        lens.updater.image_solve()  # the sensor where the focus distance is sharp (paraxially)
        self._bfd_mm = float(lens.surfaces[-2].thickness)

    def _set_object(self, distance_m: float, max_height_m: float) -> None:
        """Object plane ``distance_m`` in front of the entrance pupil; fields up to
        ``max_height_m`` (optiland normalises heights by the largest field)."""
        lens = self._lens
        lens.updater.set_thickness(distance_m * 1e3 - self._epl_mm, 0)
        lens.fields.fields.clear()
        lens.fields.add(y=0.0)
        lens.fields.add(y=max_height_m * 1e3)

    @cached_property
    def data(self) -> LensData:
        lens = self._lens
        track = float(sum(s.thickness for s in lens.surfaces[1:-1]))
        return LensData(
            focal_length_m=float(lens.paraxial.f2()) * 1e-3,
            entrance_pupil_m=self._epl_mm * 1e-3,
            entrance_pupil_diameter_m=float(lens.paraxial.EPD()) * 1e-3,
            total_track_m=track * 1e-3,
            back_focus_m=self._bfd_mm * 1e-3,
        )

    def spot(
        self, distance_m: float, height_m: float, rays: int = SPOT_RAYS
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where the rays from an object point land on the sensor (m), and their weights
        (0 where vignetted): the point at ``distance_m`` from the entrance pupil,
        ``height_m`` off the axis (in the lens's meridional plane)."""
        self._set_object(distance_m, max(abs(height_m), 1e-6))
        hy = float(np.sign(height_m)) if height_m else 0.0
        with _quiet():
            traced = self._lens.trace(0.0, hy, WAVELENGTH_UM, rays, "uniform")
        y = np.asarray(traced.y, float) * 1e-3
        w = np.asarray(traced.i, float)
        ok = np.isfinite(y) & (w > 0)
        return y[ok], w[ok]

    def image_height_m(self, distance_m: float, height_m: float) -> float:
        """Intensity centroid of the point's image on the sensor (m): where a
        binarised-moment centroid of a uniform marker's blur would sit."""
        y, w = self.spot(distance_m, height_m)
        if not len(y):
            raise TwinError(f"real lens: no ray from {distance_m:g} m, {height_m:g} m passes")
        return float(np.sum(y * w) / np.sum(w))

    def blur_diameter_m(self, distance_m: float, height_m: float = 0.0) -> float:
        """Diameter of the traced spot on the sensor (extreme rays of a dense pupil
        grid), m."""
        y, _ = self.spot(distance_m, height_m, rays=160)
        return float(y.max() - y.min())

    def scaling_factor_mm_per_px(
        self, distance_m: float, height_m: float, pixel_pitch_m: float, step_m: float = 0.010
    ) -> float:
        """mm of object motion per pixel of centroid motion for a ``step_m`` move along
        the image height (the jig's 10 mm), at ``distance_m`` and ``height_m``."""
        y0 = self.image_height_m(distance_m, height_m)
        y1 = self.image_height_m(distance_m, height_m + step_m)
        return step_m * 1e3 / (abs(y1 - y0) / pixel_pitch_m)

    def paraxial_magnification(self, distance_m: float) -> float:
        """optiland's paraxial (first-order) lateral magnification of an object plane
        ``distance_m`` in front of the entrance pupil, imaged on the sensor (negative:
        inverted) — no rays traced, the lens's matrices only."""
        self._set_object(distance_m, 1.0)
        with _quiet():
            return float(np.ravel(self._lens.paraxial.magnification())[0])

    def image_distance_m(self, reference_distance_m: float | None = None) -> float:
        """The pinhole image distance with this lens's image scale: f × SF_ideal / SF_real
        for a point at ``reference_distance_m`` (default: the focus distance) — the same at
        every distance measured from the entrance pupil (paraxially exact)."""
        d = reference_distance_m or self.focus_distance_m
        pitch = 1e-6
        sf = self.scaling_factor_mm_per_px(d, 0.0, pitch)
        return self.focal_length_m * (pitch * d / self.focal_length_m * 1e3) / sf

    def psf_kernel(self, distance_m: float, pixel_pitch_m: float, rays: int = 160) -> np.ndarray:
        """The defocused PSF of an on-axis point at ``distance_m`` on the pixel grid: an
        odd-sized kernel, centred on its centroid, summing to 1. Rays on a uniform pupil
        grid (``rays`` across), binned with a 0.5 px Gaussian (the grid's own aliasing)."""
        self._set_object(distance_m, 1.0)
        with _quiet():
            traced = self._lens.trace(0.0, 0.0, WAVELENGTH_UM, rays, "uniform")
        x = np.asarray(traced.x, float) * 1e-3 / pixel_pitch_m
        y = np.asarray(traced.y, float) * 1e-3 / pixel_pitch_m
        w = np.asarray(traced.i, float)
        ok = np.isfinite(x) & np.isfinite(y) & (w > 0)
        x, y, w = (
            x[ok] - np.average(x[ok], weights=w[ok]),
            y[ok] - np.average(y[ok], weights=w[ok]),
            w[ok],
        )
        half = int(np.ceil(max(np.abs(x).max(), np.abs(y).max()) + 2))
        edges = np.arange(-half - 0.5, half + 1.5)
        kernel, _, _ = np.histogram2d(y, x, bins=(edges, edges), weights=w)
        from scipy.ndimage import gaussian_filter

        kernel = gaussian_filter(kernel, 0.5)
        return kernel / kernel.sum()


@lru_cache(maxsize=16)
def real_lens(focal_length_m: float, f_number: float, focus_distance_m: float) -> RealLens:
    """A :class:`RealLens`, built once per lens setting (tracing it takes ~1 s)."""
    return RealLens(focal_length_m, f_number, focus_distance_m)
