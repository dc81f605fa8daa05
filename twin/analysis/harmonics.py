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

from typing import TYPE_CHECKING

import numpy as np
from scipy import signal

if TYPE_CHECKING:
    from twin.optics.layout import SceneLayout
    from twin.scene.models import Scene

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


def channel_px_per_mm(
    scene: Scene, channels: list[tuple[int, str]], layout: SceneLayout | None = None
) -> np.ndarray:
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


#: Kurtosis of a mode's coordinate below which it is a steady sinusoid: a sinusoid's is
#: 1.5, a random (Gaussian) response's 3 (Brincker & Ventura 2015, §10.8; Jacobsen,
#: Andersen & Brincker 2007). On 18-channel ambient records a forced 12.5 Hz sinusoid
#: reads 1.50, true modes (ζ 0.3–2 %) 2.2–3.7 (tests/test_credible.py).
HARMONIC_KURTOSIS = 1.8
#: Its envelope must also be steady (the last third's mean over the first third's within
#: these): a lightly damped mode's free decay after a tap has a low kurtosis too, but it
#: decays.
STEADY_ENVELOPE = (0.8, 1.25)


def steady_sinusoid(
    y: np.ndarray, fs_hz: float, frequency_hz: float, damping_ratio: float, shape: np.ndarray
) -> float | None:
    """The kurtosis of a mode's coordinate where it is a steady sinusoid — a harmonic
    excitation (a machine, a traffic-induced periodic force), not a structural mode —
    else None.

    The coordinate is the channels band-passed around the mode (±max(2 %, 4ζ), zero-phase
    Butterworth) and projected on its shape, 5 % cut from either end (the filter's
    transients); it is a sinusoid when its kurtosis is below :data:`HARMONIC_KURTOSIS`
    and its Hilbert envelope neither grows nor decays (:data:`STEADY_ENVELOPE`).

    Parameters
    ----------
    y : (T, C) ndarray
        The channels the mode's shape is over.
    fs_hz : float
        Sample rate.
    frequency_hz, damping_ratio : float
        The mode's.
    shape : (C,) ndarray
        Its (real) shape over ``y``'s channels.

    References
    ----------
    .. [1] R. Brincker and C. Ventura, Introduction to Operational Modal Analysis, Wiley,
       2015, §10.8 (harmonics).
    .. [2] N.-J. Jacobsen, P. Andersen and R. Brincker, "Using EFDD as a robust technique
       for deterministic excitation in operational modal analysis", Proc. IOMAC 2007.
    """
    from scipy import stats

    half = max(0.02, 4 * damping_ratio)
    lo, hi = frequency_hz * (1 - half), frequency_hz * (1 + half)
    phi = np.asarray(shape, float)
    if not 0 < lo < hi < fs_hz / 2 or half > 0.5 or len(y) < 200 or not phi @ phi > 0:
        return None
    sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs_hz, output="sos")
    q = signal.sosfiltfilt(sos, y - y.mean(axis=0), axis=0) @ phi / (phi @ phi)
    q = q[len(q) // 20 : len(q) - len(q) // 20]
    kurt = float(stats.kurtosis(q, fisher=False))
    env = np.abs(signal.hilbert(q))
    third = len(env) // 3
    ratio = env[-third:].mean() / env[:third].mean() if env[:third].mean() > 0 else np.inf
    steady = STEADY_ENVELOPE[0] <= ratio <= STEADY_ENVELOPE[1]
    return kurt if kurt < HARMONIC_KURTOSIS and steady else None


#: Spectral peaks (first singular value of the cross-spectral matrix) this many dB above
#: their surroundings are tested for a steady sinusoid (at most :data:`MAX_PEAKS`).
PEAK_PROMINENCE_DB = 10.0
MAX_PEAKS = 12


def spectral_harmonics(
    y: np.ndarray, fs_hz: float, known_hz: list[float]
) -> list[tuple[float, float, np.ndarray]]:
    """Steady sinusoids the SSI did not give as modes: peaks of the first singular value
    of the channels' cross-spectral matrix (frequency-domain decomposition, Brincker et
    al. 2001; Welch, Hann, 4,096-sample segments) at least 2 % from every ``known_hz``,
    whose coordinate (:func:`steady_sinusoid`, on the peak's singular vector) is a steady
    sinusoid. Each as (frequency, kurtosis, real shape normalised to a largest 1).

    Parameters
    ----------
    y : (T, C) ndarray
        The channels.
    fs_hz : float
        Sample rate.
    known_hz : list of float
        The SSI's modes (a harmonic among them is judged there).
    """
    n = min(4096, len(y))
    if n < 512:
        return []
    step = n // 2
    win = signal.windows.hann(n, sym=False)
    segs = [y[i : i + n] - y[i : i + n].mean(axis=0) for i in range(0, len(y) - n + 1, step)]
    spec = np.stack([np.fft.rfft(win[:, None] * s, axis=0) for s in segs])  # (S, F, C)
    freqs = np.fft.rfftfreq(n, 1 / fs_hz)
    g = np.einsum("sfc,sfd->fcd", spec.conj(), spec)
    vals, vecs = np.linalg.eigh(g)  # ascending: the first singular value is the last
    sv1 = 10 * np.log10(np.maximum(vals[:, -1], 1e-300))
    peaks, props = signal.find_peaks(sv1, prominence=PEAK_PROMINENCE_DB)
    order = np.argsort(props["prominences"])[::-1][:MAX_PEAKS]
    out = []
    for k in sorted(peaks[order]):
        f = float(freqs[k])
        if f <= 0 or any(abs(f / kf - 1) < 0.02 for kf in known_hz):
            continue
        v = vecs[k, :, -1]
        v = (v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))).real
        kurt = steady_sinusoid(y, fs_hz, f, 0.0, v)
        if kurt is not None:
            out.append((f, kurt, v / np.abs(v).max()))
    return out
