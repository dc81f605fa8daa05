"""Frame sequences: markers moved by their exact motion (fast) or re-rendered (full).

Fast path: each marker's appearance is rendered once at rest (Mitsuba, physically); a
frame then places it at the sub-pixel image position of the marker's true 3-D position,
by linear interpolation — which moves an image's intensity centroid by exactly the shift;
an image sharper than 3 px is rendered 4–8× finer, moved on that grid and integrated over
each pixel (:func:`twin.render.appearance.oversampling`: linear interpolation between whole
pixels would smooth its edge) — or, for printed textures (tracked by DIC), by an exact
Fourier shift that no tracker's interpolation shares, averaged over sub-samples of the
exposure (motion blur). Full path: every frame is rendered by Mitsuba at the sub-exposure
positions (spp shared between them). Both then go through the same sensor model with a
seeded generator per frame, so the same scene and seed give the same frames bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import ModuleType

import numpy as np
from scipy.signal import fftconvolve

from twin.errors import TwinError
from twin.optics.camera import CameraModel
from twin.optics.layout import SceneLayout, scene_layout
from twin.optics.mirrors import unfold_points
from twin.optics.turbulence_field import scene_field
from twin.optics.view import camera_model
from twin.render.appearance import MarkerAppearance, bin_pixels, render_crop
from twin.render.seeds import FULL_FRAME, HAZE, derived_seed, sensor_rng
from twin.render.sensor_model import SensorResponse, compiled
from twin.scene.models import Scene
from twin.structure.truth import GroundTruth

#: Below this image motion during one exposure (px) a marker is drawn once, unblurred.
STILL_PX = 0.05


def fourier_shift(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """``image`` moved by (dx, dy) px exactly for its band-limited content: a phase ramp on
    its 2-D FFT (periodic at the borders, so the crop's dark margin must exceed the shift).

    Parameters
    ----------
    image : (H, W) ndarray
        A crop whose border is background (the appearance's margin).
    dx, dy : float
        Shift right and down, px.

    Returns
    -------
    (H, W) ndarray
        The shifted image, same dtype.
    """
    h, w = image.shape
    spec = np.fft.rfft2(image)
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    ramp = np.exp(-2j * np.pi * (fx * dx + fy * dy))
    return np.fft.irfft2(spec * ramp, s=(h, w)).astype(image.dtype)


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    r = np.eye(3)
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def camera_at(scene: Scene, t_s: float, base: CameraModel | None = None) -> CameraModel:
    """The camera at time t: the scene's pose with its sway (pitch, yaw) applied."""
    cam = base or camera_model(scene)
    pitch_amp, yaw_amp = scene.camera.sway_amplitude_rad
    if pitch_amp == 0 and yaw_amp == 0:
        return cam
    w = 2 * np.pi * scene.camera.sway_frequency_hz * t_s
    delta = _rot(0, pitch_amp * np.sin(w)) @ _rot(1, yaw_amp * np.cos(w))
    return CameraModel(
        cam.position_m,
        delta @ cam.rotation,
        cam.image_distance_m,
        cam.pixel_pitch_m,
        cam.resolution_px,
        cam.distortion,
    )


def sub_exposure_times(scene: Scene, t_frame_s: float, samples: int) -> np.ndarray:
    """Mid-points of ``samples`` equal parts of the exposure starting at ``t_frame_s``."""
    return t_frame_s + (np.arange(samples) + 0.5) / samples * scene.camera.exposure_s


def marker_positions_at(gt: GroundTruth, times_s: np.ndarray) -> np.ndarray:
    """Real marker positions at arbitrary times (linear between samples), (T, M, 3)."""
    t = np.asarray(times_s, float)
    i = np.clip(np.searchsorted(gt.times_s, t) - 1, 0, len(gt.times_s) - 2)
    w = np.clip((t - gt.times_s[i]) / (gt.times_s[i + 1] - gt.times_s[i]), 0.0, 1.0)
    d = gt.marker_displacement_m
    disp = (1 - w)[:, None, None] * d[i] + w[:, None, None] * d[i + 1]
    return gt.marker_rest_m[None] + disp


def linear_shift(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """``image`` moved right by ``dx`` and down by ``dy`` px by separable linear
    interpolation with zeros shifted in: each output pixel is (1 − f)·I(x − i) +
    f·I(x − i − 1) per axis, i and f the whole and fractional parts of the shift — which
    moves the intensity centroid by exactly (dx, dy). This is
    ``scipy.ndimage.shift(image, (dy, dx), order=1, mode="grid-constant")`` (a spline of
    order 1 needs no prefilter), returned as float32; the fast path moves only the window
    the content reaches, in the compiled :func:`_shifted_mean`, which gives the same sums
    (tests/test_render.py)."""
    from scipy.ndimage import shift

    moved = shift(np.asarray(image, np.float64), (dy, dx), order=1, mode="grid-constant")
    return moved.astype(np.float32)


def _shifted_mean(window: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """Mean of :func:`linear_shift` of ``window`` over the (dx, dy) rows of ``shifts``:
    the compiled kernel (:mod:`twin.render.shift_kernels`), else NumPy (the same sums)."""
    shifted_mean = compiled("shifted_mean")
    if shifted_mean is None:  # pragma: no cover - numba is a dependency
        return sum(linear_shift(window, dx, dy) for dx, dy in shifts) / len(shifts)
    image = np.ascontiguousarray(window, np.float32)
    return shifted_mean(image, np.ascontiguousarray(shifts, np.float64))


def _content_box(image: np.ndarray) -> tuple[int, int, int, int]:
    """(row0, col0, row1, col1) of the pixels brighter than zero (the whole crop if none)."""
    rows = np.flatnonzero(image.any(axis=1))
    cols = np.flatnonzero(image.any(axis=0))
    if not len(rows):
        return 0, 0, image.shape[0], image.shape[1]
    return int(rows[0]), int(cols[0]), int(rows[-1]) + 1, int(cols[-1]) + 1


@dataclass
class FrameRenderer:
    """Produces the ROI frames of a scene from its ground truth (``layout``: the scene's
    optical layout, computed here where the caller does not pass it)."""

    scene: Scene
    appearances: list[MarkerAppearance]
    seed: int = 0
    exposure_samples: int = 3
    layout: SceneLayout | None = None

    def __post_init__(self) -> None:
        self.sensor = SensorResponse.from_scene(self.scene)
        self.roi = self.scene.sensor.roi_box
        self.layout = self.layout or scene_layout(self.scene)
        self.camera = self.layout.camera
        self.chains = [list(ch) for ch in self.layout.chains]
        groups: dict[tuple, list[int]] = {}
        for j, ch in enumerate(self.chains):
            groups.setdefault(tuple(m.name for m in ch), []).append(j)
        self._chain_groups = [(np.array(ix), self.chains[ix[0]]) for ix in groups.values()]
        self._content = [_content_box(a.image) for a in self.appearances]
        #: frame_fast's radiance buffer (made on first use) and where it last put light
        self._buffer: np.ndarray | None = None
        self._buffer_boxes: list = []
        #: heat haze: one realisation of the scene's [atmosphere] (None without one)
        self.turbulence = scene_field(self.scene, derived_seed(self.seed, HAZE))

    def turbulence_px(self, times: np.ndarray) -> np.ndarray:
        """Image motion (markers, samples, 2) px from the atmosphere at ``times``."""
        if self.turbulence is None:
            return np.zeros((len(self.scene.markers), len(times), 2))
        return np.transpose(self.turbulence.tilts_rad(times), (1, 0, 2)) * self.camera.focal_px

    def _blank(self) -> np.ndarray:
        _, _, w, h = self.roi
        return np.full((h, w), self.scene.illumination.background_radiance, np.float32)

    def _add(self, frame: np.ndarray, img: np.ndarray, u0: int, v0: int) -> None:
        ru, rv, w, h = self.roi
        x0, y0 = u0 - ru, v0 - rv
        xs, ys = max(x0, 0), max(y0, 0)
        xe, ye = min(x0 + img.shape[1], w), min(y0 + img.shape[0], h)
        if xe > xs and ye > ys:
            frame[ys:ye, xs:xe] += img[ys - y0 : ye - y0, xs - x0 : xe - x0]

    def _scratch(self) -> np.ndarray:
        """The renderer's own radiance buffer, back at the background where the last
        frame drawn into it put light (no 6 MB allocation and page faults per frame)."""
        if self._buffer is None:
            self._buffer = self._blank()
        bg = self.scene.illumination.background_radiance
        for r, c, h, w in self._buffer_boxes:
            self._buffer[max(r, 0) : max(r + h, 0), max(c, 0) : max(c + w, 0)] = bg
        self._buffer_boxes = []
        return self._buffer

    def frame_fast(self, gt: GroundTruth, k: int) -> np.ndarray:
        """Frame k by the fast path, read out (uint8): :meth:`lit_fast` drawn into the
        renderer's own buffer, then :meth:`expose` with the windows it lit."""
        radiance, lit = self.lit_fast(gt, k, reuse=True)
        return self.expose(radiance, k, lit=lit)

    def radiance_fast(self, gt: GroundTruth, k: int, *, reuse: bool = False) -> np.ndarray:
        """Noise-free radiance of frame k by the fast path (:meth:`lit_fast`'s frame)."""
        return self.lit_fast(gt, k, reuse=reuse)[0]

    def lit_fast(
        self, gt: GroundTruth, k: int, *, reuse: bool = False
    ) -> tuple[np.ndarray, list[tuple[int, int, int, int]]]:
        """Noise-free radiance of frame k by the fast path (``reuse``: into the
        renderer's buffer, valid until its next frame) and the windows it put light in,
        (row, column, height, width) in frame pixels (what :meth:`expose` reads out).

        A marker whose image moves less than ``STILL_PX`` during the exposure is placed
        once at its mid-exposure position (for motion that slow the box blur changes
        neither the centroid nor the shape measurably); otherwise the image is averaged
        over ``exposure_samples`` sub-exposure positions.
        """
        times = sub_exposure_times(self.scene, gt.times_s[k], self.exposure_samples)
        pos = marker_positions_at(gt, times)
        frame = self._scratch() if reuse else self._blank()
        virt = np.empty_like(pos)
        for idx, ch in self._chain_groups:  # the markers behind the same mirrors at once
            virt[:, idx] = unfold_points(pos[:, idx], ch)
        uv_all = np.stack(
            [camera_at(self.scene, t, self.camera).project(virt[s]) for s, t in enumerate(times)],
            axis=1,
        )  # (markers, samples, 2)
        uv_all = uv_all + self.turbulence_px(times)
        mid = len(times) // 2
        boxes = []
        add_shifted = compiled("add_shifted_mean")
        for j, app in enumerate(self.appearances):
            uvs = uv_all[j]
            shift = np.abs(uvs - np.asarray(app.rest_uv_px)).max()
            if shift > app.margin_px:
                raise TwinError(
                    f"marker {app.marker_id} moves {shift:.1f} px, beyond its "
                    f"{app.margin_px} px crop margin: render the appearances with a larger "
                    "margin"
                )
            if np.abs(uvs[-1] - uvs[0]).max() < STILL_PX:
                uvs = uvs[mid : mid + 1] if len(uvs) % 2 else uvs.mean(axis=0, keepdims=True)
            # linear interpolation moves a blurred disk's centroid exactly; a printed texture
            # is shifted exactly (band-limited, by its Fourier phase): no interpolation
            # kernel that a tracker could share with the generator (no inverse crime)
            d = uvs - np.asarray(app.rest_uv_px)
            if self.scene.markers[j].kind == "printed":
                acc = sum(fourier_shift(app.image, dx, dy) for dx, dy in d) / len(d)
                r0, c0, r1, c1 = 0, 0, app.image.shape[0], app.image.shape[1]
                self._add(frame, acc, app.crop.u0, app.crop.v0)
            elif app.fine is not None:
                # a sharp image: moved on its finer film and integrated over each pixel
                n = app.oversample
                acc = bin_pixels(_shifted_mean(app.fine, d * n), n)
                r0, c0, r1, c1 = 0, 0, acc.shape[0], acc.shape[1]
                self._add(frame, acc, app.crop.u0, app.crop.v0)
            else:
                # only the window the moved content can reach: its box widened by the motion
                b0, b1, b2, b3 = self._content[j]
                lo, hi = np.floor(d.min(axis=0)).astype(int), np.ceil(d.max(axis=0)).astype(int)
                r0, c0 = max(b0 + min(lo[1], 0) - 1, 0), max(b1 + min(lo[0], 0) - 1, 0)
                r1 = min(b2 + max(hi[1], 0) + 1, app.image.shape[0])
                c1 = min(b3 + max(hi[0], 0) + 1, app.image.shape[1])
                window = app.image[r0:r1, c0:c1]
                if add_shifted is not None and window.dtype == np.float32:
                    top, left = app.crop.v0 + r0 - self.roi[1], app.crop.u0 + c0 - self.roi[0]
                    add_shifted(frame, window, d, top, left)  # straight into the frame
                else:
                    self._add(frame, _shifted_mean(window, d), app.crop.u0 + c0, app.crop.v0 + r0)
            boxes.append(
                (app.crop.v0 + r0 - self.roi[1], app.crop.u0 + c0 - self.roi[0], r1 - r0, c1 - c0)
            )
        if reuse:
            self._buffer_boxes = boxes
        return frame, boxes

    def radiance_full(self, mi: ModuleType, gt: GroundTruth, k: int, *, spp: int) -> np.ndarray:
        """Noise-free radiance of frame k rendered by Mitsuba at every sub-exposure time
        (a pinhole image: a scene with ``lens.distortion`` is refused — the fast path
        places its images)."""
        if self.camera.distorted:
            raise TwinError(
                "lens.distortion: the full path renders through Mitsuba's pinhole thin lens "
                "only; the fast path (the default) places distorted images"
            )
        times = sub_exposure_times(self.scene, gt.times_s[k], self.exposure_samples)
        pos = marker_positions_at(gt, times)
        frame = self._blank()
        per = max(1, spp // len(times))
        haze = self.turbulence_px(times) / self.camera.focal_px  # tilts, rad
        for j, app in enumerate(self.appearances):
            mk = self.scene.markers[j]
            acc = np.zeros_like(app.image)
            for s, t in enumerate(times):
                cam = camera_at(self.scene, t, self.camera)
                virt = unfold_points(pos[s, j], self.chains[j])
                kernel = None
                if hasattr(self.turbulence, "psf"):  # phase screens: the short-exposure PSF
                    kernel, moved = self.turbulence.psf(j, float(t), 1.0 / self.camera.focal_px)
                    haze[j, s] -= moved / self.camera.focal_px  # the kernel moves it that much
                if self.turbulence is not None:  # the apparent (tilted) direction
                    dist = np.linalg.norm(virt - np.asarray(cam.position_m))
                    virt = virt + cam.rotation.T @ np.array([*haze[j, s] * dist, 0.0])
                img = render_crop(
                    mi,
                    self.scene,
                    mk,
                    virt,
                    app.crop,
                    spp=per,
                    seed=derived_seed(self.seed, FULL_FRAME, k, j, s),
                    camera=cam,
                )
                if kernel is not None:
                    img = np.maximum(fftconvolve(img, kernel, mode="same"), 0.0)
                acc += img
            self._add(frame, acc / len(times), app.crop.u0, app.crop.v0)
        return frame

    def expose(
        self,
        radiance: np.ndarray,
        k: int,
        *,
        lit: list[tuple[int, int, int, int]] | None = None,
    ) -> np.ndarray:
        """The sensor's read-out of frame k (its own seeded noise stream). Explicit noise
        is drawn only where light was put: the windows ``lit`` (as :meth:`lit_fast`
        returns them), else the markers' crops; everything else from the background's
        exact distribution."""
        rng = sensor_rng(self.seed, k)
        ru, rv, _, _ = self.roi
        if lit is not None:
            boxes = lit
        else:
            boxes = [
                (a.crop.v0 - rv, a.crop.u0 - ru, a.crop.height, a.crop.width)
                for a in self.appearances
            ]
        return self.sensor.expose(
            radiance,
            self.scene.camera.exposure_s,
            rng,
            background=self.scene.illumination.background_radiance,
            boxes=boxes,
        )

    def frames(
        self,
        gt: GroundTruth,
        indices: range,
        *,
        mode: str = "fast",
        mi: ModuleType | None = None,
        spp: int = 64,
        progress: Callable[[int, int], None] | None = None,
    ) -> Iterator[tuple[int, np.ndarray]]:
        """Yield (frame index, uint8 frame) for ``indices``."""
        for n, k in enumerate(indices):
            if mode == "fast":
                yield k, self.frame_fast(gt, k)
            else:
                yield k, self.expose(self.radiance_full(mi, gt, k, spp=spp), k)
            if progress:
                progress(n + 1, len(indices))
