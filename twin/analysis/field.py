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


#: Fewest valid samples, as a fraction of an event's window, for its peak to be a number.
EVENT_COVERAGE = 0.95


@dataclass(frozen=True)
class Event:
    """A deflection event against the limit of Table 4.1; ``peak_m`` None (with the
    ``reason``) where the record is lost in more than 5 % of the event's window — the peak
    may lie in the lost samples, so the largest of the rest is not one."""

    time_s: float
    peak_m: float | None
    limit_m: float
    reason: str | None = None

    @property
    def passes(self) -> bool | None:
        """Within the limit; None without a peak."""
        return None if self.peak_m is None else abs(self.peak_m) <= self.limit_m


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
    ``min_gap_s``), each with its peak and the Table 4.1 limit, pass or fail.

    A lost sample (NaN) is never read as zero deflection: a stretch of lost samples next to
    samples over the threshold joins their event, and an event whose window (its samples
    over the threshold, widened by ``min_gap_s`` on each side) has fewer than
    :data:`EVENT_COVERAGE` valid samples has no peak (None, with how many were lost)."""
    d = np.asarray(deflection_m, float)
    lost = ~np.isfinite(d)
    with np.errstate(invalid="ignore"):
        high = np.abs(d) > threshold_m
    over = np.flatnonzero(high | _lost_beside(lost, high))
    limit = deflection_limit_m(span_m, construction, load_type)
    events: list[Event] = []
    if over.size == 0:
        return events
    gap = round(min_gap_s * fs_hz)
    groups = np.split(over, np.flatnonzero(np.diff(over) > min_gap_s * fs_hz) + 1)
    for g in groups:
        a, b = max(g[0] - gap, 0), min(g[-1] + gap + 1, len(d))
        missing = int(lost[a:b].sum())
        seen = g[~lost[g]]
        if missing > (1 - EVENT_COVERAGE) * (b - a) or not seen.size:
            k = int(g[len(g) // 2])
            why = f"the deflection is lost in {missing:,} of {b - a:,} frames around the event"
            events.append(Event(float(k / fs_hz), None, limit, why))
            continue
        k = seen[np.argmax(np.abs(d[seen]))]
        events.append(Event(float(k / fs_hz), float(d[k]), limit))
    return events


def _lost_beside(lost: np.ndarray, over: np.ndarray) -> np.ndarray:
    """The lost samples in runs whose valid neighbour on either side is over the threshold
    (a marker lost while the deflection peaks)."""
    from scipy.ndimage import find_objects, label

    runs, _ = label(lost)
    out = np.zeros(len(lost), bool)
    for sl in find_objects(runs):
        a, b = sl[0].start, sl[0].stop
        if (a > 0 and over[a - 1]) or (b < len(lost) and over[b]):
            out[a:b] = True
    return out
