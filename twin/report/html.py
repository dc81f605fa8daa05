"""A self-contained HTML report of a run (images embedded, opens offline)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import cv2

from twin.analysis.identify import IdentifiedMode
from twin.fileio import atomic_text
from twin.report.summary import RunSummary
from twin.tracking.rois import Roi

#: Headings of the report's plots, in words (else the file's stem).
TITLES = {
    "setup_3d": "3-D view: structure, markers (red right, blue left), camera rays, mirrors",
    "modes_3d": "FE mode shapes (3-D, first global modes)",
    "score": "Tracked against true displacement: the most moving marker",
    "score_worst": "Tracked against true displacement: the worst-scored marker",
    "error_vs_distance": "Tracking error against distance and blur",
    "spectra": "Amplitude spectra with half-power damping",
    "stabilisation": "Stabilisation diagram of the SSI-cov identification",
    "mode_shapes": "Shapes of the credible modes, per chord",
    "spectrogram": "Spectrogram of the most moving marker",
    "deflection": "Differential deflection against the span/800 limit (Eq. 4.2, Table 4.1)",
    "traffic_histograms": "Counted vehicles: length and speed (cf. Fig. 4.12)",
    "traffic_displacement": "Peak displacement against length and speed (cf. Fig. 4.13)",
}

#: Why Eq. (3.5)'s diameter and the binarised one differ (shown under the optics table).
DIAMETER_NOTE = (
    "Eq. (3.5)'s diameter is the full support of the blurred disk: its geometric image plus "
    "the blur circle. The binarisation at θ sees the blurred disk's profile cut at θ / peak "
    "(the disk convolved with the blur-circle pillbox), which lies inside that support by "
    "up to the width of the blur circle: 'φ at θ' is that cut, the diameter the tracker "
    "should measure. What remains between it and the measured diameter is the rendering's "
    "departure from an ideal pillbox (the corner cube's aperture, vignetting) and noise."
)


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" style="max-width:100%">'


def _frame_with_rois(path: Path, rois: list[Roi]) -> bytes:
    frame = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    rgb = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    for r in rois:
        cv2.rectangle(
            rgb, (r.x0, r.y0), (r.x0 + r.width - 1, r.y0 + r.height - 1), (0, 200, 255), 2
        )
        cv2.putText(
            rgb,
            str(r.marker_id),
            (r.x0 + 3, r.y0 + 18),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6,
            (0, 200, 255),
            1,
        )
    if rgb.shape[0] > rgb.shape[1]:
        rgb = cv2.rotate(rgb, cv2.ROTATE_90_CLOCKWISE)  # like Fig. 2.13
    ok, buf = cv2.imencode(".png", rgb)
    return buf.tobytes() if ok else b""


def _fmt(v: object, places: int | None = None) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v != v:
            return "–"
        return f"{v:.{places}f}" if places is not None else f"{v:.4g}"
    return str(v)


def _table(rows: list[dict], places: dict[str, int] | None = None) -> str:
    """An HTML table; ``places`` gives the decimals of chosen columns."""
    if not rows:
        return "<p>(none)</p>"
    places = places or {}
    head = "".join(f"<th>{html.escape(str(k))}</th>" for k in rows[0])
    body = "".join(
        "<tr>"
        + "".join(f"<td>{html.escape(_fmt(v, places.get(k)))}</td>" for k, v in r.items())
        + "</tr>"
        for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _um(mm: float | None) -> float | None:
    return None if mm is None else mm * 1e3


def _score_rows(summary: RunSummary) -> list[dict]:
    return [
        {
            "marker": m.marker,
            "axis": m.axis,
            "RMSE µm": _um(m.rmse_mm),
            "max µm": _um(m.max_error_mm),
            "bias µm": _um(m.bias_mm),
            "noise µm": _um(m.noise_mm),
            "RMSE px": m.rmse_px,
            "valid frames": m.frames if m.role == "measured" else None,
            "flagged": m.flagged,
            "note": m.reason or "",
        }
        for m in summary.markers
    ]


def _optics_rows(summary: RunSummary) -> list[dict]:
    return [
        {
            "marker": m.id,
            "path m": m.optical_path_m,
            "blur px": m.blur_px,
            "in DoF": m.in_depth_of_field,
            "φ Eq. 3.5 px": m.predicted_diameter_px,
            "φ at θ px": m.binarised_diameter_px,
            "φ measured px": m.measured_diameter_px,
            "peak DN": m.peak_dn,
            "SF vert mm/px": m.sf_vertical_mm_per_px,
        }
        for m in summary.optics.markers
    ]


def _mode_rows(modes: list[IdentifiedMode]) -> list[dict]:
    return [
        {
            "f Hz": m.frequency_hz,
            "± Hz": m.frequency_std_hz,
            "ζ": m.damping_ratio,
            "MPC": m.mpc,
            "direction": m.direction,
            "FE Hz": m.fe_frequency_hz,
            "FE kind": m.fe_kind or "",
            "Δf %": (m.frequency_hz / m.fe_frequency_hz - 1) * 100 if m.fe_frequency_hz else None,
            "MAC": m.mac,
        }
        for m in modes
    ]


def _verdict(summary: RunSummary) -> str:
    """The box at the top: what the layout measures and what to look at."""
    items = [("Verdict", summary.verdict(), not summary.problems)]
    opt = summary.optics
    out = [m.id for m in opt.markers if not m.in_depth_of_field]
    near, far = opt.depth_of_field_m
    items.append(
        (
            "Depth of field",
            f"{near:.2f}–{far:.2f} m: "
            + (f"markers {out} outside" if out else f"all {len(opt.markers)} markers inside"),
            not out,
        )
    )
    pairs = opt.overlapping_rois
    images = opt.overlapping_images
    text = ", ".join(f"{a} and {b}" for a, b in pairs) if pairs else "none"
    windows = opt.window_problems
    if windows:  # the plan's window check (twin.plan.windows): the same verdict as twin plan
        text += "; " + "; ".join(windows)
    elif pairs and not images:
        text += (
            ": the tracking windows share pixels, but no marker's image (moved by its "
            "largest motion in the record) reaches into another's window [Eq. (3.6)] — "
            "each is tracked apart"
        )
    if images:
        text += "; images overlapping: " + ", ".join(f"{a} and {b}" for a, b in images)
    items.append(("Overlapping ROIs", text, not images and not windows))
    hot = [m.id for m in opt.markers if m.saturated]
    peak = max((m.peak_dn or 0.0 for m in opt.markers), default=0.0)
    text = f"markers {hot} saturate (see the problems)" if hot else "no marker saturates"
    items.append(("Saturation", f"{text}; expected peak {peak:.0f} DN", not hot))
    modes = ", ".join(
        f"{m.frequency_hz:.2f} Hz"
        + (f" (FE {m.fe_frequency_hz:.2f} Hz {m.fe_kind}, MAC {m.mac:.2f})" if m.mac else "")
        for m in summary.modes
    )
    items.append(
        (
            "Credible modes",
            (modes or "none") + f"; {len(summary.other_poles)} other poles listed apart",
            bool(summary.modes),
        )
    )
    rows = "".join(
        f"<tr class='{'ok' if ok else 'bad'}'><th>{html.escape(k)}</th>"
        f"<td>{html.escape(v)}</td></tr>"
        for k, v, ok in items
    )
    problems = "".join(f"<li>{html.escape(p)}</li>" for p in summary.problems)
    more = f"<p><b>Problems</b></p><ul>{problems}</ul>" if problems else ""
    return f"<div class='verdict'><table>{rows}</table>{more}</div>"


def _sections(summary: RunSummary, sample_frame: Path, rois: list[Roi]) -> list[str]:
    """The report's sections before the plots, the verdict first."""
    parts = [
        f"<h1>{html.escape(summary.scene)}</h1>",
        _verdict(summary),
        f"<p>{summary.frames} frames at {summary.frame_rate_hz:g} fps.</p>",
    ]
    if sample_frame.exists():
        data = base64.b64encode(_frame_with_rois(sample_frame, rois)).decode("ascii")
        parts.append(
            "<h2>Camera view (frame 0, ROIs)</h2>"
            f'<img src="data:image/png;base64,{data}" style="max-width:100%">'
        )
    parts.append("<h2>Tracked against true displacement, per marker axis</h2>")
    parts.append(
        _table(
            _score_rows(summary),
            {"RMSE µm": 2, "max µm": 2, "bias µm": 2, "noise µm": 2, "RMSE px": 4},
        )
    )
    parts.append("<h2>Credible modes against the FE model</h2>")
    parts.append(
        _table(
            _mode_rows(summary.modes),
            {"f Hz": 3, "± Hz": 3, "ζ": 4, "MPC": 2, "FE Hz": 3, "Δf %": 2, "MAC": 3},
        )
    )
    others = [
        {
            "f Hz": m.frequency_hz,
            "ζ": m.damping_ratio,
            "direction": m.direction,
            "why not credible": m.reason,
        }
        for m in summary.other_poles
    ]
    parts.append("<h3>Other poles (not credible)</h3>" + _table(others, {"f Hz": 3, "ζ": 4}))
    parts.append(
        "<h2>Optics: predicted against measured</h2>"
        + _table(
            _optics_rows(summary),
            {
                "path m": 3,
                "blur px": 1,
                "φ Eq. 3.5 px": 1,
                "φ at θ px": 1,
                "φ measured px": 1,
                "peak DN": 0,
                "SF vert mm/px": 4,
            },
        )
        + f"<p class='note'>{html.escape(DIAMETER_NOTE)}</p>"
    )
    if summary.deflection_events:
        parts.append("<h2>Deflection events (Table 4.1)</h2>" + _table(summary.deflection_events))
    traffic = summary.traffic
    if traffic:
        score = [{"direction": d, **v} for d, v in traffic["score"].items()]
        parts.append(
            "<h2>Traffic (side-view counting camera) against the truth</h2>"
            + _table(score)
            + "<h3>Large vehicles (≥ 7.9 m, cf. Table 4.3)</h3>"
            + _table(traffic["large_vehicles"])
        )
    return parts


def write_report(
    out_dir: Path,
    summary: RunSummary,
    images: list[Path],
    *,
    sample_frame: Path,
    rois: list[Roi],
) -> Path:
    """Write a self-contained ``report.html`` (images inlined) for a run.

    Parameters
    ----------
    out_dir : Path
        The run folder.
    summary : RunSummary
        What the run measured (``summary.json`` is its :meth:`~RunSummary.to_dict`).
    images : list of Path
        Plots to include (missing ones are skipped).
    sample_frame : Path
        A frame to show with the ROIs drawn.
    rois : list of Roi
        The tracking ROIs.

    Returns
    -------
    Path
        The report, written atomically.
    """
    parts = _sections(summary, sample_frame, rois)
    parts.append(
        "<h2>Plots</h2>"
        + "".join(f"<h3>{TITLES.get(p.stem, p.stem)}</h3>{_img(p)}" for p in images if p.exists())
    )
    style = (
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;"
        "padding:2px 6px;text-align:right}"
        ".verdict{border:2px solid #444;padding:6px 10px;margin:8px 0;background:#fafafa}"
        ".verdict table{font-size:14px}.verdict th{text-align:left;width:150px}"
        ".verdict td{text-align:left}.ok th{color:#1a7f37}.bad th{color:#c62828}"
        ".note{font-size:12px;color:#444}</style>"
    )
    head = f"<head><meta charset='utf-8'><title>twin report</title>{style}</head>"
    page = f"<!doctype html><html>{head}<body>{''.join(parts)}</body></html>"
    path = out_dir / "report.html"
    atomic_text(path, page)
    return path
