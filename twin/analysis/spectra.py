"""Spectra, peak picking and half-power damping (thesis §2.3.2, §2.4.3.4, Eq. (2.12))."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks, get_window


def amplitude_spectrum(
    x: np.ndarray,
    fs_hz: float,
    *,
    start: int = 0,
    length: int | None = None,
    window: str = "hann",
    zero_pad: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of a window of samples (e.g. 1,024 from t = 2.5 s).

    Parameters
    ----------
    x : (N,) or (N, channels) array
        Signal(s); NaN samples are replaced by the window's mean (gaps from lost markers).
    start, length : int
        The analysed window ``x[start:start + length]`` (default: to the end).
    window : str
        Any ``scipy.signal.get_window`` name ("boxcar" for none).
    zero_pad : int
        Transform length as a multiple of the window length.

    Returns
    -------
    freqs_hz, amplitude : ndarray
        Frequencies and |X(f)| (amplitude-corrected for the window).
    """
    seg = np.asarray(x, float)[start : None if length is None else start + length]
    if seg.ndim == 1:
        seg = seg[:, None]
    n = seg.shape[0]
    if n < 8:
        raise ValueError("need at least 8 samples for a spectrum")
    mean = np.nanmean(seg, axis=0)
    seg = np.where(np.isnan(seg), mean, seg) - mean
    w = get_window(window, n)
    nfft = n * max(1, int(zero_pad))
    spec = np.abs(np.fft.rfft(seg * w[:, None], n=nfft, axis=0)) * 2 / w.sum()
    freqs = np.fft.rfftfreq(nfft, 1 / fs_hz)
    return freqs, spec.squeeze()


@dataclass(frozen=True)
class Peak:
    """A spectral peak and its half-power damping ratio."""

    frequency_hz: float
    amplitude: float
    damping_ratio: float


def half_power_damping(freqs_hz: np.ndarray, amplitude: np.ndarray, index: int) -> float:
    """Damping ratio of a spectral peak by the half-power bandwidth, Eq. (2.12).

    Parameters
    ----------
    freqs_hz : (K,) ndarray
        Bin frequencies.
    amplitude : (K,) ndarray
        Amplitude spectrum |X|.
    index : int
        Bin of the peak f₀.

    Returns
    -------
    float
        ζ = (f₂ − f₁) / (2 f₀), with f₁, f₂ where |X| falls to |X(f₀)|/√2 (linear
        interpolation between bins); NaN if a side never falls that low.

    References
    ----------
    .. [1] A. K. Chopra, Dynamics of Structures, 5th ed., 2017, §3.2.6.
    """
    a0 = amplitude[index]
    level = a0 / np.sqrt(2)
    lo = index
    while lo > 0 and amplitude[lo] > level:
        lo -= 1
    hi = index
    while hi < len(amplitude) - 1 and amplitude[hi] > level:
        hi += 1
    if amplitude[lo] > level or amplitude[hi] > level:
        return float("nan")

    def cross(i: int, j: int) -> float:  # frequency between bins i, j where |X| = level
        return float(
            np.interp(
                level,
                sorted([amplitude[i], amplitude[j]]),
                [freqs_hz[i], freqs_hz[j]]
                if amplitude[i] < amplitude[j]
                else [freqs_hz[j], freqs_hz[i]],
            )
        )

    f1, f2 = cross(lo, lo + 1), cross(hi - 1, hi)
    # refine f0 by a parabola through the peak bins
    f0 = freqs_hz[index]
    if 0 < index < len(amplitude) - 1:
        y0, y1, y2 = amplitude[index - 1 : index + 2]
        den = y0 - 2 * y1 + y2
        if den < 0:
            f0 += 0.5 * (y0 - y2) / den * (freqs_hz[1] - freqs_hz[0])
    return (f2 - f1) / (2 * f0)


def pick_peaks(
    freqs_hz: np.ndarray,
    amplitude: np.ndarray,
    *,
    count: int = 5,
    min_hz: float = 0.0,
    prominence: float = 0.05,
) -> list[Peak]:
    """The highest peaks of a spectrum, each with its half-power damping.

    Parameters
    ----------
    freqs_hz, amplitude : (K,) ndarray
        Spectrum.
    count : int
        How many peaks.
    min_hz : float
        Ignore peaks below this frequency.
    prominence : float
        Least prominence relative to the spectrum's maximum.

    Returns
    -------
    list of Peak
        By descending amplitude.
    """
    amp = np.asarray(amplitude, float)
    valid = freqs_hz >= min_hz
    scale = amp[valid].max() if valid.any() else 1.0
    idx, _ = find_peaks(np.where(valid, amp, 0.0), prominence=prominence * scale)
    order = idx[np.argsort(-amp[idx])][:count]
    return [
        Peak(float(freqs_hz[i]), float(amp[i]), half_power_damping(freqs_hz, amp, i))
        for i in sorted(order)
    ]


def common_peaks(peaks_per_channel: list[list[Peak]], *, tolerance: float = 0.03) -> list[float]:
    """Frequencies that appear (within ``tolerance``, relative) in every channel (Table 2.5:
    "peaks common to all markers"); returned as the mean over channels."""
    if not peaks_per_channel:
        return []
    out = []
    for p in peaks_per_channel[0]:
        matches = []
        for chan in peaks_per_channel[1:]:
            near = [
                q.frequency_hz
                for q in chan
                if abs(q.frequency_hz - p.frequency_hz) <= tolerance * p.frequency_hz
            ]
            if not near:
                break
            matches.append(min(near, key=lambda f: abs(f - p.frequency_hz)))
        else:
            out.append(float(np.mean([p.frequency_hz, *matches])))
    return out
