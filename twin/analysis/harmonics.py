"""How large a mode is in the image, to tell a structural mode from a harmonic of the
tracking.

Pixel locking makes a binarised centroid's error a periodic function of where the image
sits on the grid, so a large vibration comes out with small harmonics at 2×, 3×, … its
frequency. Their size is bounded by the tracker's systematic error — a few hundredths to
about a tenth of a pixel (docs/tracking.md, the threshold study: 0.03–0.14 px) — whatever
the vibration's size. A mode at an integer multiple of a stronger one that moves some
marker by more than :data:`MAX_TRACKING_HARMONIC_PX` is therefore a mode of the
structure: the third vertical mode of two equal continuous spans lies at exactly 4× the
first ((2π/π)²), and was dropped as a harmonic before this test.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

#: The largest amplitude (px) a harmonic of the tracking's pixel locking reaches: above
#: the binarised centroid's worst systematic error (0.14 px) with a margin.
MAX_TRACKING_HARMONIC_PX = 0.25
#: Half-width of the band around a mode's frequency its amplitude is read in (relative).
BAND = 0.03


def mode_peak_px(
    y: np.ndarray, fs_hz: float, frequencies_hz: list[float], px_per_unit: np.ndarray
) -> list[float | None]:
    """The largest amplitude (px) any channel reaches in a narrow band around each mode's
    frequency: each channel band-passed (Butterworth, 4th order, zero phase, ±3 %) and its
    peak taken, in pixels through ``px_per_unit`` (NaN for a channel of unknown scale);
    None where no channel has a scale or the band reaches the Nyquist frequency.

    Parameters
    ----------
    y : (T, C) ndarray
        The analysed channels (gaps filled), in their own unit.
    fs_hz : float
        Sample rate.
    frequencies_hz : list of float
        The modes' frequencies.
    px_per_unit : (C,) ndarray
        Pixels per unit of each channel.
    """
    scale = np.asarray(px_per_unit, float)
    known = np.isfinite(scale)
    out: list[float | None] = []
    for f in frequencies_hz:
        lo, hi = f * (1 - BAND), f * (1 + BAND)
        if not known.any() or hi >= fs_hz / 2 or lo <= 0 or len(y) < 30:
            out.append(None)
            continue
        sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs_hz, output="sos")
        band = signal.sosfiltfilt(sos, y[:, known] - y[:, known].mean(axis=0), axis=0)
        out.append(float((np.abs(band).max(axis=0) * np.abs(scale[known])).max()))
    return out


def channel_px_per_mm(scene, channels: list[tuple[int, str]], layout=None) -> np.ndarray:
    """Pixels per millimetre of each (marker, axis) channel: the marker's exact scaling
    factor along that image axis (``layout``, the run's :class:`twin.optics.layout.
    SceneLayout`, computed when not given); NaN for any other channel (torsion, unknown
    markers)."""
    if layout is None:
        from twin.optics.layout import scene_layout

        layout = scene_layout(scene)
    sf = {
        mk.id: {
            "lateral": abs(lm.sf_lateral_projection_mm_per_px),
            "vertical": abs(lm.sf_vertical_projection_mm_per_px),
        }
        for mk, lm in zip(scene.markers, layout.markers, strict=True)
    }
    out = np.full(len(channels), np.nan)
    for j, (marker, axis) in enumerate(channels):
        mm_per_px = sf.get(marker, {}).get(axis)
        if mm_per_px:
            out[j] = 1.0 / mm_per_px
    return out
