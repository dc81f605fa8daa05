"""Field analysis of ch. 4: spectrogram, band-pass filter, differential displacement,
deflection limits per event."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt, spectrogram

from twin.structure.deflection import deflection_limit_m


def displacement_spectrogram(
    x: np.ndarray, fs_hz: float, *, bin_samples: int = 128, step_s: float = 0.033
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spectrogram of a displacement record: ``bin_samples``-sample Hann bins every
    ``step_s`` (§4.3.4: 128 samples, 33 ms at 60 fps); lower half of the frequencies.

    Returns frequencies (Hz), bin centre times (s) and amplitude (same unit as ``x``)."""
    x = np.asarray(x, float)
    if len(x) < bin_samples:
        raise ValueError(f"{len(x)} samples are fewer than one {bin_samples}-sample bin")
    x = np.where(np.isfinite(x), x, np.nanmean(x) if np.isfinite(x).any() else 0.0)
    step = min(bin_samples, max(1, round(step_s * fs_hz)))
    f, t, sxx = spectrogram(
        x - x.mean(),
        fs=fs_hz,
        window="hann",
        nperseg=bin_samples,
        noverlap=bin_samples - step,
        mode="magnitude",
        scaling="spectrum",
    )
    half = len(f) // 2 + 1
    return f[:half], t, sxx[:half]


def bandpass(
    x: np.ndarray, fs_hz: float, low_hz: float, high_hz: float, *, order: int = 10
) -> np.ndarray:
    """Zero-phase Butterworth band-pass in second-order sections (§4.3.2: 10th order,
    1–1.2 Hz). ``order`` is the band-pass order (scipy's N = order / 2)."""
    if not 0 < low_hz < high_hz < fs_hz / 2:
        raise ValueError(f"band {low_hz}–{high_hz} Hz must lie inside (0, {fs_hz / 2}) Hz")
    sos = butter(max(1, order // 2), [low_hz, high_hz], btype="bandpass", fs=fs_hz, output="sos")
    return sosfiltfilt(sos, np.asarray(x, float))


def differential_displacement(mid: np.ndarray, support: np.ndarray) -> np.ndarray:
    """D_t = S_mid,t − S_support,t, Eq. (4.2) (the thesis used markers 4 and 7)."""
    return np.asarray(mid, float) - np.asarray(support, float)


def span_markers(scene, ids) -> tuple[int, int] | None:
    """Ids of the marker nearest mid-span and of the marker nearest a support, among the
    non-fiducial markers in ``ids`` (the thesis's M4 and M7); None with fewer than two."""
    st = scene.structure
    z0, z1 = st.origin_m[2], st.origin_m[2] + st.length_m
    marks = [m for m in scene.markers if m.id in set(ids) and not m.fiducial]
    if len(marks) < 2:
        return None
    mid = min(marks, key=lambda m: abs(m.position_m[2] - (z0 + z1) / 2))
    sup = min(marks, key=lambda m: min(abs(m.position_m[2] - z0), abs(m.position_m[2] - z1)))
    return mid.id, sup.id


@dataclass(frozen=True)
class Event:
    """A deflection event against the limit of Table 4.1."""

    time_s: float
    peak_m: float
    limit_m: float

    @property
    def passes(self) -> bool:
        return abs(self.peak_m) <= self.limit_m


def deflection_events(
    deflection_m: np.ndarray,
    fs_hz: float,
    span_m: float,
    *,
    threshold_m: float,
    construction: str = "steel, aluminium or concrete",
    load_type: str = "vehicular",
    min_gap_s: float = 2.0,
) -> list[Event]:
    """Events where |deflection| exceeds ``threshold_m`` (merged when closer than
    ``min_gap_s``), each with its peak and the Table 4.1 limit, pass or fail."""
    d = np.asarray(deflection_m, float)
    over = np.flatnonzero(np.abs(np.nan_to_num(d)) > threshold_m)
    limit = deflection_limit_m(span_m, construction, load_type)
    events: list[Event] = []
    if over.size == 0:
        return events
    groups = np.split(over, np.flatnonzero(np.diff(over) > min_gap_s * fs_hz) + 1)
    for g in groups:
        k = g[np.argmax(np.abs(d[g]))]
        events.append(Event(k / fs_hz, float(d[k]), limit))
    return events
