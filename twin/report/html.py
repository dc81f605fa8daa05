"""A self-contained HTML report of a run (images embedded, opens offline)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import cv2
import numpy as np

from twin.fileio import atomic_text
from twin.tracking.rois import Roi

#: Headings of the report's plots (else the file's stem).
TITLES = {
    "setup_3d": "3-D view: structure, markers (red right, blue left), camera rays, mirrors",
    "modes_3d": "FE mode shapes (3-D, first global modes)",
    "traffic_histograms": "Counted vehicles: length and speed (cf. Fig. 4.12)",
    "traffic_displacement": "Peak displacement against length and speed (cf. Fig. 4.13)",
}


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


def _table(rows: list[dict]) -> str:
    if not rows:
        return "<p>(none)</p>"
    head = "".join(f"<th>{html.escape(str(k))}</th>" for k in rows[0])
    body = ""
    for r in rows:
        cells = "".join(
            f"<td>{v:.5g}</td>" if isinstance(v, float) else f"<td>{html.escape(str(v))}</td>"
            for v in r.values()
        )
        body += f"<tr>{cells}</tr>"
    return f"<table><tr>{head}</tr>{body}</table>"


def write_report(
    out_dir: Path, summary: dict, images: list[Path], *, sample_frame: Path, rois: list[Roi]
) -> Path:
    """Write a self-contained ``report.html`` (images inlined) for a run.

    Parameters
    ----------
    out_dir : Path
        The run folder.
    summary : dict
        ``summary.json``'s content (:meth:`twin.report.summary.RunSummary.to_dict`).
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
    parts = [
        f"<h1>{html.escape(summary['scene'])}</h1>",
        f"<p>{summary['frames']} frames at {summary['frame_rate_hz']:g} fps.</p>",
    ]
    if sample_frame.exists():
        data = base64.b64encode(_frame_with_rois(sample_frame, rois)).decode("ascii")
        parts.append(
            "<h2>Camera view (frame 0, ROIs)</h2>"
            f'<img src="data:image/png;base64,{data}" style="max-width:100%">'
        )
    rms = [m["rmse_mm"] for m in summary["markers"] if m["rmse_mm"] is not None]
    parts.append("<h2>Tracked against true displacement</h2>")
    if rms:
        parts.append(
            f"<p>RMSE {np.min(rms):.4f}–{np.max(rms):.4f} mm over "
            f"{len(summary['markers'])} marker axes.</p>"
        )
    parts.append(_table(summary["markers"]))
    parts.append("<h2>Identified modes against the FE model</h2>" + _table(summary["modes"]))
    parts.append("<h2>Optics checks</h2>" + _table(summary["optics"]["markers"]))
    if summary.get("deflection_events"):
        parts.append(
            "<h2>Deflection events (Table 4.1)</h2>" + _table(summary["deflection_events"])
        )
    traffic = summary.get("traffic")
    if traffic:
        score = [{"direction": d, **v} for d, v in traffic["score"].items()]
        parts.append(
            "<h2>Traffic (side-view counting camera) against the truth</h2>"
            + _table(score)
            + "<h3>Large vehicles (≥ 7.9 m, cf. Table 4.3)</h3>"
            + _table(traffic["large_vehicles"])
        )
    parts.append(
        "<h2>Plots</h2>"
        + "".join(f"<h3>{TITLES.get(p.stem, p.stem)}</h3>{_img(p)}" for p in images if p.exists())
    )
    style = (
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;"
        "padding:2px 6px;text-align:right}</style>"
    )
    head = f"<head><meta charset='utf-8'><title>twin report</title>{style}</head>"
    page = f"<!doctype html><html>{head}<body>{''.join(parts)}</body></html>"
    path = out_dir / "report.html"
    atomic_text(path, page)
    return path
