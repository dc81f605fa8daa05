"""Modes of a tidy tracks table: SSI-cov on every marker × axis channel."""

from __future__ import annotations

import csv
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from twin.analysis.channels import prepared_channels
from twin.analysis.credible import Verdict, assess_modes
from twin.analysis.harmonics import (
    channel_px_per_mm,
    mode_peak_px,
    spectral_harmonics,
    steady_sinusoid,
)
from twin.analysis.ssi import (
    MIN_CLUSTER_POLES,
    Mode,
    Pole,
    cluster_modes,
    modal_phase_collinearity,
    ssi_cov,
)
from twin.errors import TwinError
from twin.scene.models import Scene


def read_tracks(path: str | os.PathLike[str]) -> tuple[np.ndarray, list[tuple[int, str]], str]:
    """Channels (T, C) of a tracks table (CSV or Parquet): millimetres when any row has
    them, else pixels; returns the data, the (marker, axis) of each channel and the unit.

    Strict: a file that is not UTF-8 text, lacks the columns (frame, marker, axis, px or
    mm), has a short row, a frame or marker that is not a whole number, a value that is
    not a finite number, or a sample given twice is refused in one line naming the file,
    the line and the column. An empty cell (or "nan", as twin writes a lost pixel
    position) is a lost sample."""
    p = Path(path)
    if not p.is_file():
        raise TwinError(f"{p}: no such tracks file")
    rows = _rows(p)
    cols = set(rows[0]) if rows else set()
    if not rows or not {"frame", "marker", "axis"} <= cols or not cols & {"px", "mm"}:
        raise TwinError(f"{p}: not a tracks table (needs frame, marker, axis, px/mm columns)")
    unit = "mm" if "mm" in cols and any(r.get("mm") not in ("", None) for r in rows) else "px"
    parsed = [_parse_row(p, n, r, unit) for n, r in enumerate(rows, start=2)]
    frames = sorted({f for f, _, _ in parsed})
    chans = sorted({c for _, c, _ in parsed})
    fi = {f: i for i, f in enumerate(frames)}
    ci = {c: i for i, c in enumerate(chans)}
    data = np.full((len(frames), len(chans)), np.nan)
    seen = np.zeros(data.shape, bool)
    for n, (f, c, v) in enumerate(parsed, start=2):
        if seen[fi[f], ci[c]]:
            raise TwinError(f"{p}: line {n}: frame {f}, marker {c[0]} {c[1]} given twice")
        seen[fi[f], ci[c]] = True
        data[fi[f], ci[c]] = v
    return data, chans, unit


def _rows(p: Path) -> list[dict]:
    """The table's rows as dicts (Parquet or CSV), one line for an unreadable file."""
    if p.suffix.lower() == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            return pq.read_table(p).to_pylist()
        except (OSError, pa.ArrowException) as exc:
            raise TwinError(f"{p}: not a readable Parquet table ({exc})") from None
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))
    except UnicodeDecodeError as exc:
        raise TwinError(f"{p}: not a text CSV (byte {exc.start} is not UTF-8)") from None
    except csv.Error as exc:
        raise TwinError(f"{p}: not a readable CSV ({exc})") from None


def _parse_row(p: Path, line: int, r: dict, unit: str) -> tuple[int, tuple[int, str], float]:
    """(frame, (marker, axis), value) of one row, or a one-line error naming the cell."""
    if None in r or any(v is None for v in r.values()):
        raise TwinError(f"{p}: line {line}: the row has a different number of columns")

    def whole(key: str) -> int:
        v = r[key]
        try:
            value = float(v)
        except (TypeError, ValueError):
            value = float("nan")
        if isinstance(v, bool) or not np.isfinite(value) or value != int(value):
            raise TwinError(f"{p}: line {line}: {key}: {v!r} is not a whole number")
        return int(value)

    raw = r[unit]
    if raw in ("", None) or str(raw).strip().lower() == "nan":  # a lost sample
        value = float("nan")
    else:
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise TwinError(f"{p}: line {line}: {unit}: {raw!r} is not a number") from None
        if not np.isfinite(value):
            raise TwinError(f"{p}: line {line}: {unit}: {raw!r} is not a finite number")
    axis = str(r["axis"]).strip()
    if not axis:
        raise TwinError(f"{p}: line {line}: axis: empty")
    return whole("frame"), (whole("marker"), axis), value


@dataclass(frozen=True)
class IdentifiedMode:
    """One mode identified from measured displacements.

    ``shape`` maps marker id (as a string) → axis → component, normalised to a largest
    magnitude of 1. ``credible`` and ``reason`` come from
    :func:`twin.analysis.credible.assess_modes`; ``frequency_std_hz`` and
    ``damping_std`` are the spread of the cluster's poles (the identification's
    uncertainty), ``mpc`` the modal phase collinearity. The ``fe_*`` fields and ``mac``
    are set by :func:`compare_with_fe`.
    """

    frequency_hz: float
    damping_ratio: float
    direction: str
    stable_poles: int
    shape: dict[str, dict[str, float]]
    credible: bool = True
    reason: str = ""
    frequency_std_hz: float | None = None
    damping_std: float | None = None
    mpc: float | None = None
    fe_frequency_hz: float | None = None
    fe_kind: str | None = None
    mac: float | None = None

    def to_dict(self) -> dict:
        """Plain mapping for JSON."""
        return asdict(self)


@dataclass(frozen=True)
class Identification:
    """What :func:`identify_modes` found: every mode (credible or not, by frequency) and
    the stabilisation diagram."""

    modes: list[IdentifiedMode]
    poles: list[list[Pole]]
    #: Each channel left out of the analysis and each gap filled, in words.
    notes: list[str] = field(default_factory=list)

    @property
    def credible(self) -> list[IdentifiedMode]:
        """The modes a user can believe (called "identified" everywhere)."""
        return [m for m in self.modes if m.credible]

    @property
    def other(self) -> list[IdentifiedMode]:
        """The rest ("other poles"), each with the reason it is not credible."""
        return [m for m in self.modes if not m.credible]

    def none_reason(self) -> str | None:
        """Why SSI-cov gave no mode at all (not even one that is not credible), from the
        stabilisation diagram; None when it gave one."""
        if self.modes:
            return None
        stable = sum(p.stable for ps in self.poles for p in ps)
        if not stable:
            return f"SSI-cov found no mode: no stable pole at any of the {len(self.poles)} orders"
        clusters = cluster_modes(self.poles, min_poles=1)
        if not clusters:  # every stable pole alone at its frequency
            return (
                f"SSI-cov found no mode: its {stable} stable poles agree at no frequency "
                f"over the {len(self.poles)} model orders — too short or too noisy a record "
                "for this analysis"
            )
        best = max(clusters, key=lambda m: m.poles)
        return (
            f"SSI-cov found no mode: no frequency holds a stable pole at {MIN_CLUSTER_POLES} "
            f"or more of the {len(self.poles)} model orders (the most: {best.poles} at "
            f"{best.frequency_hz:.3g} Hz, of {stable} stable poles in all) — too short or "
            "too noisy a record for this analysis"
        )


def identify_modes(
    data: np.ndarray,
    channels: list[tuple[int, str]],
    fs_hz: float,
    *,
    start_s: float = 0.0,
    block_rows: int = 40,
    max_order: int = 60,
    px_per_unit: np.ndarray | None = None,
) -> Identification:
    """SSI-cov modes of the channels (NaN gaps filled by interpolation).

    Parameters
    ----------
    data : (samples, channels) ndarray
        Displacements, one column per (marker, axis) channel.
    channels : list of (int, str)
        Marker id and axis (``"lateral"``/``"vertical"``) of each column.
    fs_hz : float
        Sample rate.
    start_s : float
        Seconds skipped at the start (e.g. the tap itself).
    block_rows, max_order : int
        SSI-cov block rows and largest model order (:func:`twin.analysis.ssi.ssi_cov`).
    px_per_unit : (channels,) ndarray, optional
        Pixels per unit of each channel (NaN: unknown): a mode at a multiple of a stronger
        one that moves the image more than a tracking harmonic can is kept
        (:mod:`twin.analysis.harmonics`).

    Returns
    -------
    Identification
        Each mode with its direction (the axis carrying most of the shape's energy) and
        its shape per marker; the stabilisation diagram's poles.
    """
    y, keep, notes = prepared_channels(np.asarray(data, float)[round(start_s * fs_hz) :], channels)
    scale = y.std(axis=0)
    modes, poles = ssi_cov(y / scale, fs_hz, block_rows=block_rows, max_order=max_order)
    # phase collinearity of the shape in the channels' own units: scaled to unit spread, a
    # channel of pure noise (the lateral axis of a vertical mode) would weigh as much as
    # the moving ones
    modes = [_physical_mpc(m, scale) for m in modes]
    peaks = None
    if px_per_unit is not None:
        freqs = [m.frequency_hz for m in modes]
        peaks = mode_peak_px(y, fs_hz, freqs, np.asarray(px_per_unit, float)[keep])
    verdicts = assess_modes(modes, fs_hz, _strength(y / scale, fs_hz, modes), amplitude_px=peaks)
    verdicts = [_forced(v, m, y / scale, fs_hz) for v, m in zip(verdicts, modes, strict=True)]
    chans = [channels[j] for j in keep]
    _add_spectral_harmonics(modes, verdicts, y / scale, fs_hz)
    out = [_identified(m, v, chans, scale) for m, v in zip(modes, verdicts, strict=True)]
    return Identification(sorted(out, key=lambda m: m.frequency_hz), poles, notes)


def _add_spectral_harmonics(
    modes: list[Mode], verdicts: list[Verdict], y: np.ndarray, fs_hz: float
) -> None:
    """Append the steady sinusoids SSI gave no stable pole
    (:func:`twin.analysis.harmonics.spectral_harmonics`) as harmonic excitations; peaks
    beside a credible mode or a labelled artefact are judged there already."""
    known = [
        m.frequency_hz for m, v in zip(modes, verdicts, strict=True) if v.credible or v.artefact
    ]
    for f, kurt, v in spectral_harmonics(y, fs_hz, known):
        reason = (
            f"harmonic excitation: a spectral peak whose coordinate is a steady sinusoid "
            f"(kurtosis {kurt:.2f}; a random response gives 3), no stable SSI pole"
        )
        modes.append(Mode(f, 0.0, v, 0))
        verdicts.append(Verdict(False, reason, artefact=True))


def _identified(
    m: Mode, verdict: Verdict, chans: list[tuple[int, str]], scale: np.ndarray
) -> IdentifiedMode:
    """One SSI mode as reported: its shape in the channels' own units per marker and
    axis (largest 1), its direction (the axis with most of the shape's energy)."""
    shape = m.shape * scale
    energy = {
        axis: float(sum(shape[i] ** 2 for i, c in enumerate(chans) if c[1] == axis))
        for axis in ("lateral", "vertical")
    }
    per_marker: dict[str, dict[str, float]] = {}
    for (marker, axis), v in zip(chans, shape / np.abs(shape).max(), strict=True):
        per_marker.setdefault(str(marker), {})[axis] = float(v)
    return IdentifiedMode(
        frequency_hz=m.frequency_hz,
        damping_ratio=m.damping_ratio,
        direction=max(energy, key=energy.get),
        stable_poles=m.poles,
        shape=per_marker,
        credible=verdict.credible,
        reason=verdict.reason,
        frequency_std_hz=m.frequency_std_hz,
        damping_std=m.damping_std,
        mpc=m.mpc,
    )


def _forced(verdict: Verdict, mode: Mode, y: np.ndarray, fs_hz: float) -> Verdict:
    """A credible mode whose coordinate is a steady sinusoid is a harmonic excitation
    (:func:`twin.analysis.harmonics.steady_sinusoid`), not a mode of the structure."""
    if not verdict.credible:
        return verdict
    kurt = steady_sinusoid(y, fs_hz, mode.frequency_hz, mode.damping_ratio, mode.shape)
    if kurt is None:
        return verdict
    return Verdict(
        False,
        f"harmonic excitation: its coordinate is a steady sinusoid (kurtosis {kurt:.2f}; a "
        "random response gives 3) — a machine or a periodic force, or a mode too lightly "
        "damped to decay within the record",
        artefact=True,
    )


def _physical_mpc(mode: Mode, scale: np.ndarray) -> Mode:
    if mode.complex_shape is None:
        return mode
    mpc, mpd = modal_phase_collinearity(mode.complex_shape * scale)
    return replace(mode, mpc=mpc, mpd_deg=mpd)


def _strength(y: np.ndarray, fs_hz: float, modes: list) -> list[float]:
    """Mean amplitude spectrum of the (scaled) channels at each mode's frequency."""
    from twin.analysis.spectra import amplitude_spectrum

    f, a = amplitude_spectrum(y, fs_hz)
    mean = a.mean(axis=1) if a.ndim == 2 else a
    df = f[1] - f[0]
    return [
        float(mean[np.abs(f - m.frequency_hz) <= max(0.01 * m.frequency_hz, df)].max())
        for m in modes
    ]


__all__ = ["Identification", "IdentifiedMode", "identify_modes", "read_tracks"]


def torsion_channels(
    data: np.ndarray, channels: list[tuple[int, str]], scene: Scene
) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """Twist channels of a dual-side layout: (y_left − y_right) / lateral distance for
    every pair of a right and a left marker at the same station along the bridge (within
    0.1 m), in the tracks' unit per metre; named (right marker id, "torsion")."""
    pos = {m.id: np.asarray(m.position_m) for m in scene.markers}
    side = {m.id: m.side for m in scene.markers if not m.fiducial}
    vert = {c[0]: j for j, c in enumerate(channels) if c[1] == "vertical"}
    cols, names = [], []
    for r in [i for i, s in side.items() if s == "right" and i in vert]:
        lefts = [
            i
            for i, s in side.items()
            if s == "left" and i in vert and abs(pos[i][2] - pos[r][2]) < 0.1
        ]
        if lefts:
            lft = lefts[0]
            width = abs(pos[lft][0] - pos[r][0])
            cols.append((data[:, vert[lft]] - data[:, vert[r]]) / width)
            names.append((r, "torsion"))
    return (np.stack(cols, axis=1) if cols else np.empty((len(data), 0))), names


@dataclass(frozen=True)
class FEReference:
    """The scene's FE modes at its markers, computed once per analysis."""

    frequencies_hz: np.ndarray
    kinds: list[str]
    marker_shapes: np.ndarray  # (markers, 3, modes)

    @classmethod
    def of(cls, scene: Scene) -> FEReference:
        from twin.structure.build import build_model, scene_modes
        from twin.structure.kinematics import marker_shapes

        model = build_model(scene)
        basis = scene_modes(scene, model)
        shapes = marker_shapes(model, basis.shapes, scene.markers)
        return cls(basis.frequencies_hz, list(basis.kinds), shapes)


#: The largest relative frequency difference at which an identified mode is paired with
#: an FE mode (the FE model's own error is a few per cent; 25 % is no longer "the same").
FE_MATCH_TOLERANCE = 0.25


def _matched(
    entry: IdentifiedMode, fe: FEReference, measured: np.ndarray, vectors: np.ndarray
) -> IdentifiedMode:
    """``entry`` with the FE mode maximising MAC − |f_FE / f − 1| between ``measured`` and
    ``vectors`` (the FE shapes at the same channels, one column per FE mode), and that MAC;
    unmatched (FE fields None) when that mode lies more than :data:`FE_MATCH_TOLERANCE`
    away in frequency — on few, collinear channels MAC alone cannot tell modes apart
    (the field girder's seven guardrail targets "matched" 10.40 Hz to FE 4.05 Hz, MAC
    0.88)."""
    from twin.analysis.mac import mac, pairing_score

    macs = [mac(measured, vectors[:, k]) for k in range(len(fe.kinds))]
    best = max(
        range(len(fe.kinds)),
        key=lambda k: pairing_score(macs[k], fe.frequencies_hz[k], entry.frequency_hz),
    )
    if abs(fe.frequencies_hz[best] / entry.frequency_hz - 1) > FE_MATCH_TOLERANCE:
        return replace(entry, fe_frequency_hz=None, fe_kind=None, mac=None)
    return replace(
        entry,
        fe_frequency_hz=float(fe.frequencies_hz[best]),
        fe_kind=fe.kinds[best],
        mac=float(macs[best]),
    )


def compare_with_fe(
    modes: list[IdentifiedMode], scene: Scene, fe: FEReference | None = None
) -> list[IdentifiedMode]:
    """Each identified mode with the nearest FE mode's frequency and kind and the MAC of
    the marker shapes (the FE mode maximising MAC − |f_FE / f − 1|)."""
    fe = fe or FEReference.of(scene)
    index = {m.id: i for i, m in enumerate(scene.markers)}
    out = []
    for entry in modes:
        rows = [
            (index[int(mid)], a, comps[axis])
            for mid, comps in entry.shape.items()
            for a, axis in enumerate(("lateral", "vertical"))
            if axis in comps
        ]
        measured = np.array([v for _, _, v in rows])
        vectors = np.array([fe.marker_shapes[i, a] for i, a, _ in rows])
        out.append(_matched(entry, fe, measured, vectors))
    return out


def compare_torsion_with_fe(
    modes: list[IdentifiedMode], scene: Scene, fe: FEReference | None = None
) -> list[IdentifiedMode]:
    """Torsion-channel modes with the FE mode whose twist at the same marker pairs
    (:func:`torsion_channels` of the FE marker shapes) matches best, and that MAC."""
    if not modes:
        return modes
    fe = fe or FEReference.of(scene)
    chans = [(m.id, "vertical") for m in scene.markers]
    twist, names = torsion_channels(fe.marker_shapes[:, 1, :].T, chans, scene)  # (modes, pairs)
    col = {str(r): j for j, (r, _) in enumerate(names)}
    return [
        _matched(
            e,
            fe,
            np.array([e.shape[k]["torsion"] for k in e.shape]),
            twist[:, [col[k] for k in e.shape]].T,
        )
        for e in modes
    ]


#: A twist below this fraction of the vertical motion's spread is measurement noise (a
#: symmetric tap excites no torsion): no torsion channels are analysed then.
TWIST_NOISE_FRACTION = 0.05
#: Half the deck width (m) assumed for the twist's size when the scene has no structure.
DEFAULT_HALF_WIDTH_M = 0.15


def significant_torsion(
    data: np.ndarray, channels: list[tuple[int, str]], scene: Scene
) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """:func:`torsion_channels`, or none when the twist (times half the deck width) is
    below ``TWIST_NOISE_FRACTION`` of the vertical motion's spread."""
    twist, names = torsion_channels(data, channels, scene)
    vert = [j for j, c in enumerate(channels) if c[1] == "vertical"]
    if not names or not vert:
        return twist, names
    half = 0.5 * scene.structure.width_m if scene.structure else DEFAULT_HALF_WIDTH_M
    if np.nanstd(twist * half) < TWIST_NOISE_FRACTION * np.nanstd(data[:, vert]):
        return twist[:, :0], []
    return twist, names


#: Seconds after the tap before the free decay is analysed (the forced part is left out).
TAP_SETTLE_S = 0.05


def analysis_start_s(scene: Scene | None) -> float:
    """Where the analysed record starts: just after the tap of a tap test, else 0."""
    load = scene.load if scene is not None else None
    return (load.tap_time_s + TAP_SETTLE_S) if load and load.kind == "tap" else 0.0


def moving_channels(
    data: np.ndarray, channels: list[tuple[int, str]], scene: Scene
) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """The channels of the scene's moving markers (fiducials, fixed by definition, out)."""
    fixed = {m.id for m in scene.markers if m.fiducial}
    keep = [j for j, c in enumerate(channels) if c[0] not in fixed]
    return np.asarray(data)[:, keep], [channels[j] for j in keep]


#: A mode seen only in the twist channels (a linear combination of the marker channels,
#: so a weaker view of the same motion) needs this fraction of the model orders.
TWIST_ORDER_FRACTION = 0.5


def _twist_support(mode: IdentifiedMode, orders: int) -> IdentifiedMode:
    """Not credible when a twist-channel mode is stable at too few orders."""
    if mode.credible and mode.stable_poles < TWIST_ORDER_FRACTION * orders:
        return replace(
            mode,
            credible=False,
            reason=f"seen only in the twist channels, at {mode.stable_poles} of {orders} "
            f"orders (below {TWIST_ORDER_FRACTION:.0%})",
        )
    return mode


def _new_modes(
    extra: list[IdentifiedMode], modes: list[IdentifiedMode], tolerance: float = 0.02
) -> list[IdentifiedMode]:
    """The modes of ``extra`` (the twist channels') that none of ``modes`` (the marker
    channels') already holds: the same physical mode seen in both keeps one entry."""
    return [
        e
        for e in extra
        if not any(
            abs(e.frequency_hz / m.frequency_hz - 1) <= tolerance and m.credible >= e.credible
            for m in modes
        )
    ]


def analyse_tracks(
    data: np.ndarray,
    channels: list[tuple[int, str]],
    fs_hz: float,
    *,
    scene: Scene | None = None,
    start_s: float | None = None,
    block_rows: int = 40,
    max_order: int = 60,
    unit: str | None = "mm",
    layout=None,
) -> tuple[Identification, int]:
    """Modes of a tracks table; with its scene, from the moving markers only (fiducials
    out), compared with the FE model and joined by the torsion modes of a dual-side
    layout's twist channels. The one analysis ``twin run`` and ``twin analyze`` share.

    Parameters
    ----------
    data : (samples, channels) ndarray
        Displacements.
    channels : list of (int, str)
        Marker id and axis of each column.
    fs_hz : float
        Frame rate.
    scene : Scene, optional
        The scene of the tracks.
    start_s : float, optional
        Seconds skipped; default just after the scene's tap (:func:`analysis_start_s`).
    block_rows, max_order : int
        SSI-cov settings.
    unit : {"mm", "px"} or None
        The data's unit: with the scene, each channel's pixel scale tells a mode at a
        multiple of a stronger one from a harmonic of the tracking (None: not used).
    layout : SceneLayout, optional
        The scene's optical layout, where the caller has it (its scaling factors).

    Returns
    -------
    Identification, int
        Every mode (sorted by frequency, each ``credible`` or not) with the stabilisation
        diagram of the marker channels, and the number of torsion channels analysed.
    """
    if start_s is None:
        start_s = analysis_start_s(scene)
    if scene is not None:
        data, channels = moving_channels(data, channels, scene)
    opts = {"start_s": start_s, "block_rows": block_rows, "max_order": max_order}
    scale = None  # pixels per unit: known for px, and for mm through the scene's optics
    if unit == "px":
        scale = np.ones(len(channels))
    elif scene is not None and unit == "mm":
        scale = channel_px_per_mm(scene, channels, layout)
    found = identify_modes(data, channels, fs_hz, px_per_unit=scale, **opts)
    if scene is None:
        return found, 0
    fe = FEReference.of(scene)
    modes = compare_with_fe(found.modes, scene, fe)
    twist, names = significant_torsion(data, channels, scene)
    if names:
        tor = identify_modes(twist, names, fs_hz, **opts)
        orders = len(tor.poles)
        new = [
            _twist_support(replace(m, direction="torsion"), orders)
            for m in _new_modes(tor.modes, modes)
        ]
        modes += compare_torsion_with_fe(new, scene, fe)
    ordered = sorted(modes, key=lambda m: m.frequency_hz)
    return Identification(ordered, found.poles, found.notes), len(names)
