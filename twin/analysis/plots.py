"""Plots of an analysis: spectra with picked peaks, the stabilisation diagram, mode shapes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.analysis.identify import IdentifiedMode
from twin.analysis.spectra import amplitude_spectrum, pick_peaks
from twin.analysis.ssi import Pole
from twin.fileio import save_figure

#: Samples per spectrogram bin (§4.3.4: 128 samples, 33 ms steps at 60 fps).
SPECTROGRAM_BIN_SAMPLES = 128


def save_plots(
    out_dir: Path,
    data: np.ndarray,
    channels: list[tuple[int, str]],
    fs_hz: float,
    modes: list[IdentifiedMode],
    poles: list[list[Pole]],
    scene=None,
) -> list[Path]:
    """Write spectra.png, stabilisation.png and mode_shapes.png (the credible modes; per
    chord along the bridge when the ``scene`` is given) into ``out_dir``."""
    from matplotlib.figure import Figure

    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    fig = Figure(figsize=(9, 6))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, axis in zip(axes, ("lateral", "vertical"), strict=True):
        cols = [j for j, c in enumerate(channels) if c[1] == axis]
        if not cols:
            continue
        f, a = amplitude_spectrum(data[:, cols], fs_hz, zero_pad=2)
        mean = a.mean(axis=1) if a.ndim == 2 else a
        ax.semilogy(f, mean, lw=0.8)
        _label_peaks(ax, pick_peaks(f, mean, count=5, min_hz=0.5))
        ax.set_ylabel(f"{axis} amplitude")
    axes[-1].set_xlabel("frequency (Hz)")
    axes[0].set_title(
        "Amplitude spectrum (mean of the markers), peaks with their half-power damping"
    )
    files.append(out_dir / "spectra.png")
    save_figure(fig, files[-1])

    fig = Figure(figsize=(9, 5))

    ax = fig.subplots()
    for ps in poles:
        st = [p for p in ps if p.stable]
        un = [p for p in ps if not p.stable]
        ax.plot([p.frequency_hz for p in un], [p.order for p in un], "x", color="0.7", ms=3)
        ax.plot([p.frequency_hz for p in st], [p.order for p in st], "o", color="C0", ms=3)
    for m in modes:
        if m.credible:
            ax.axvline(m.frequency_hz, color="C3", lw=0.6)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("model order")
    ax.set_title(
        "Stabilisation diagram: SSI-cov poles by model order "
        "(dots stable, crosses not; red lines: credible modes)"
    )
    files.append(out_dir / "stabilisation.png")
    save_figure(fig, files[-1])

    fig = _mode_shape_figure([m for m in modes if m.credible], scene)
    files.append(out_dir / "mode_shapes.png")
    save_figure(fig, files[-1])
    return files


def _mode_shape_figure(modes: list[IdentifiedMode], scene):
    """One panel per mode: each chord's (side's) lateral and vertical components against
    the position along the bridge (marker ids when there is no scene)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 1.9 * max(1, len(modes))))
    axes = fig.subplots(len(modes) or 1, 1, squeeze=False, sharex=True)
    where = {m.id: (m.side, m.position_m[2]) for m in scene.markers} if scene else {}
    for ax, m in zip(axes[:, 0], modes, strict=False):
        groups: dict[str, list[str]] = {}
        for k in m.shape:
            groups.setdefault(where.get(int(k), ("all", 0.0))[0], []).append(k)
        for side, keys in sorted(groups.items()):
            keys = sorted(keys, key=lambda k: where.get(int(k), ("", int(k)))[1])
            x = [where[int(k)][1] if where else int(k) for k in keys]
            for axis, style in (("lateral", "s--"), ("vertical", "o-")):
                ax.plot(
                    x,
                    [m.shape[k].get(axis, np.nan) for k in keys],
                    style,
                    ms=3,
                    label=f"{side} chord, {axis}" if where else axis,
                )
        ax.set_ylabel(f"{m.frequency_hz:.2f} Hz", fontsize=8)
        ax.axhline(0, color="0.5", lw=0.5)
    if modes:
        axes[0, 0].legend(fontsize=6, ncol=2, loc="upper right")
        axes[0, 0].set_title(
            "Shapes of the credible modes (normalised to a largest component of 1)"
        )
    else:
        axes[0, 0].text(0.5, 0.5, "no credible mode", ha="center", transform=axes[0, 0].transAxes)
    axes[-1, 0].set_xlabel("position along the bridge z (m)" if where else "marker")
    return fig


def _label_peaks(ax, peaks: list) -> None:
    """Number the peaks on the curve and list them in a box: labels never overlap,
    however close two peaks lie."""
    if not peaks:
        return
    lines = []
    for n, p in enumerate(sorted(peaks, key=lambda p: p.frequency_hz), 1):
        ax.annotate(
            str(n),
            (p.frequency_hz, p.amplitude),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            fontsize=7,
            color="C3",
        )
        lines.append(f"{n}: {p.frequency_hz:.2f} Hz, ζ = {p.damping_ratio:.3f}")
    ax.text(
        0.99,
        0.95,
        "\n".join(lines),
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=7,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"},
    )


def save_field_plots(
    out_dir: Path,
    data: np.ndarray,
    channels: list[tuple[int, str]],
    fs_hz: float,
    scene,
) -> tuple[list[Path], list[dict]]:
    """spectrogram.png of the most moving vertical channel and, with a scene, the
    differential displacement [Eq. (4.2)] between the markers nearest mid-span and a
    support against the Table 4.1 limits (deflection.png). Returns files and events."""
    from matplotlib.figure import Figure

    from twin.analysis.field import (
        deflection_events,
        differential_displacement,
        displacement_spectrogram,
        span_markers,
    )

    files, events = [], []
    vert = [j for j, c in enumerate(channels) if c[1] == "vertical"]
    if not vert:
        return files, events
    j = max(vert, key=lambda k: np.nanstd(data[:, k]))
    if len(data) < SPECTROGRAM_BIN_SAMPLES:  # shorter than one bin: no spectrogram
        return files, events
    f, t, s = displacement_spectrogram(data[:, j], fs_hz, bin_samples=SPECTROGRAM_BIN_SAMPLES)
    fig = Figure(figsize=(9, 3.5))
    ax = fig.subplots()
    ax.pcolormesh(t, f, s, shading="auto")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"spectrogram of marker {channels[j][0]} (vertical; 128-sample bins, 33 ms step)")
    files.append(out_dir / "spectrogram.png")
    save_figure(fig, files[-1])
    if scene is None or scene.structure is None:
        return files, events
    st = scene.structure
    ids = {channels[k][0]: k for k in vert}
    pair = span_markers(scene, ids)
    if pair is None:
        return files, events
    mid_id, sup_id = pair
    unit = 1e-3  # tracks are in mm
    d = differential_displacement(data[:, ids[mid_id]], data[:, ids[sup_id]]) * unit
    for e in deflection_events(d, fs_hz, st.length_m, threshold_m=0.25 * np.nanmax(np.abs(d))):
        events.append(
            {
                "time_s": e.time_s,
                "peak_mm": None if e.peak_m is None else e.peak_m * 1e3,
                "limit_mm": e.limit_m * 1e3,
                "passes": e.passes,
                "reason": e.reason,
            }
        )
    fig = Figure(figsize=(9, 3.5))
    ax = fig.subplots()
    tt = np.arange(len(d)) / fs_hz
    ax.plot(tt, d * 1e3, lw=0.8, label=f"D = S{mid_id} − S{sup_id} [Eq. (4.2)]")
    for n, style in ((800, "--"), (1000, ":")):
        ax.axhline(-st.length_m / n * 1e3, color="C3", ls=style, label=f"−span/{n}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("differential displacement (mm)")
    ax.legend(fontsize=7)
    files.append(out_dir / "deflection.png")
    save_figure(fig, files[-1])
    return files, events
