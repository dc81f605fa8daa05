"""Counted vehicles joined to the displacement record by timestamp (§4.4.3, Table 4.3).

Both cameras share one clock. A vehicle's effect is read in a window around the moment it
crosses the second detection line (the lines lie over the span): the largest downward
displacement of any marker and the largest differential displacement [Eq. (4.2)] between the
mid-span marker and the marker nearest a support.
"""

from __future__ import annotations

import numpy as np

from twin.fileio import save_figure
from twin.traffic.counting import CountedVehicle

#: Vehicles at least this long are "large" (§4.4.2: AASHTO 3.66 m + 4.27 m ≈ 7.9 m, 26 ft).
LARGE_VEHICLE_M = 7.9


#: Fewest valid samples, as a fraction of a vehicle's window, that a marker needs for the
#: window's peak to be a number: a marker lost for longer may have peaked unseen.
MIN_COVERAGE = 0.95
#: Why a layout has no differential displacement [Eq. (4.2)].
NO_PAIR = (
    "no differential [Eq. (4.2)]: it needs two moving markers, one near mid-span and one "
    "near a support"
)


def vehicle_effects(
    vehicles: list[CountedVehicle],
    times_s: np.ndarray,
    displacement_mm: np.ndarray,
    marker_ids: list[int],
    differential_mm: np.ndarray | None,
    *,
    before_s: float = 2.0,
    after_s: float = 3.0,
) -> list[dict]:
    """Per counted vehicle: peak displacement (mm, the marker) and peak differential
    displacement (mm) in ``[t − before_s, t + after_s]`` around its line crossing.

    No number from partial data: where a marker (or either marker of the differential)
    has fewer valid samples in the window than :data:`MIN_COVERAGE`, the figure is None
    and ``peak_reason`` / ``differential_reason`` says which marker was lost in how many of
    the window's frames (the lost samples may hold the peak, so the largest of the rest is
    not reported as one). ``coverage`` is the smallest fraction of valid samples of any
    marker in the window.

    Parameters
    ----------
    displacement_mm : (T, M) ndarray
        Vertical displacement of each (non-fiducial) marker, downward negative (NaN where
        the tracker flagged the sample).
    differential_mm : (T,) ndarray or None
        Eq. (4.2) differential displacement; None where the layout has no mid-span and
        support marker pair (every ``differential_mm`` is then None, with the reason).
    """
    rows = []
    for v in sorted(vehicles, key=lambda v: v.time_s):
        sel = (times_s >= v.time_s - before_s) & (times_s <= v.time_s + after_s)
        if not sel.any():
            continue
        d = displacement_mm[sel]
        dd = np.full(len(d), np.nan) if differential_mm is None else differential_mm[sel]
        valid = np.isfinite(d).sum(axis=0)
        peak, marker, why = _peak(d, valid, marker_ids)
        diff_ok = np.isfinite(dd).mean() >= MIN_COVERAGE
        diff_why = (
            NO_PAIR
            if differential_mm is None
            else f"differential lost in {int((~np.isfinite(dd)).sum())} of {len(dd)} "
            "frames of the passage"
        )
        rows.append(
            {
                "time_s": round(v.time_s, 3),
                "id": v.id,
                "direction": v.direction,
                "length_m": round(v.length_m, 2),
                "speed_km_h": round(v.speed_m_s * 3.6, 2),
                "large": bool(v.length_m >= LARGE_VEHICLE_M),
                "peak_mm": peak,
                "peak_marker": marker,
                "differential_mm": round(float(dd[np.nanargmax(np.abs(dd))]), 4)
                if diff_ok
                else None,
                "coverage": round(float(valid.min() / len(d)), 4) if d.size else None,
                "peak_reason": why,
                "differential_reason": None if diff_ok else diff_why,
            }
        )
    return rows


def _peak(d: np.ndarray, valid: np.ndarray, marker_ids: list[int]):
    """The window's largest |displacement| and its marker, or (None, None, why) where a
    marker's coverage is below :data:`MIN_COVERAGE`."""
    n = len(d)
    short = [j for j in range(d.shape[1]) if valid[j] < MIN_COVERAGE * n]
    if short:
        j = min(short, key=lambda j: valid[j])
        return (
            None,
            None,
            (f"marker {marker_ids[j]} lost in {n - int(valid[j])} of {n} frames of the passage"),
        )
    k, m = np.unravel_index(int(np.nanargmax(np.abs(d))), d.shape)
    return round(float(d[k, m]), 4), int(marker_ids[m]), None


def clock(t_s: float) -> str:
    """``m:ss`` of a record time (Table 4.3 gives wall-clock times)."""
    m, s = divmod(round(t_s), 60)
    return f"{m}:{s:02d}"


def plot_traffic(out_dir, effects: list[dict], span_m: float) -> list:
    """Fig. 4.12 (length and speed histograms) and Fig. 4.13 (displacement against length
    and speed) as ``traffic_histograms.png`` and ``traffic_displacement.png``."""
    from matplotlib.figure import Figure

    files = []
    length = np.array([e["length_m"] for e in effects])
    speed = np.array([e["speed_km_h"] for e in effects])
    peak = np.array([np.nan if e["peak_mm"] is None else abs(e["peak_mm"]) for e in effects])
    fig = Figure(figsize=(10, 3.6))
    axes = fig.subplots(1, 2)
    axes[0].hist(length, bins=np.arange(0, max(length.max(initial=0), 16) + 1, 1.0))
    axes[0].axvline(LARGE_VEHICLE_M, color="C3", ls="--", label="7.9 m (large vehicles)")
    axes[0].set_xlabel("vehicle length (m)")
    axes[0].set_ylabel("vehicles")
    axes[0].legend(fontsize=8)
    axes[1].hist(speed, bins=np.arange(20, 72, 2.5))
    axes[1].axvline(50, color="C3", ls="--", label="50 km/h limit")
    axes[1].set_xlabel("speed (km/h)")
    axes[1].legend(fontsize=8)
    fig.suptitle(f"{len(effects)} counted vehicles (cf. thesis Fig. 4.12)", fontsize=10)
    files.append(out_dir / "traffic_histograms.png")
    save_figure(fig, files[-1])
    fig = Figure(figsize=(10, 3.6))
    axes = fig.subplots(1, 2, sharey=True)
    big = length >= LARGE_VEHICLE_M
    for ax, x, lab in ((axes[0], length, "vehicle length (m)"), (axes[1], speed, "speed (km/h)")):
        ax.scatter(x[~big], peak[~big], s=10, label="< 7.9 m")
        ax.scatter(x[big], peak[big], s=18, color="C3", label="≥ 7.9 m")
        ax.set_xlabel(lab)
    axes[0].set_ylabel("peak displacement (mm)")
    axes[0].axhline(span_m / 1000 * 1e3, color="k", ls=":", label="span/1000")
    axes[0].legend(fontsize=8)
    fig.suptitle("displacement against length and speed (cf. thesis Fig. 4.13)", fontsize=10)
    files.append(out_dir / "traffic_displacement.png")
    save_figure(fig, files[-1])
    return files
