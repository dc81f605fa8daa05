"""Regions of interest: placed from the predicted marker images, or read from a file."""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from twin.errors import TwinError
from twin.fileio import atomic_text
from twin.optics.layout import SceneLayout, scene_layout
from twin.scene.models import Scene


@dataclass(frozen=True)
class Roi:
    """A marker's region of interest in *frame* pixels (the ROI crop of the sensor).

    ``subset_px``, ``search_px`` and ``step_px`` override the DIC options for this ROI
    alone (``step_px``: a grid of subsets that far apart instead of one at the centre);
    ``group`` names the rigid group it belongs to.
    """

    marker_id: int
    x0: int
    y0: int
    width: int
    height: int
    subset_px: int | None = None
    search_px: int | None = None
    step_px: int | None = None
    #: ROIs declared to move together (a row of targets on one girder, a floor): DIC flags
    #: a member that moves apart from its group's median (twin.tracking.facets.rigid_outliers)
    group: str | None = None

    def overlaps(self, other: Roi) -> bool:
        return not (
            self.x0 + self.width <= other.x0
            or other.x0 + other.width <= self.x0
            or self.y0 + self.height <= other.y0
            or other.y0 + other.height <= self.y0
        )


#: Room (px) around a marker's predicted image in its ROI.
ROI_MARGIN_PX = 12


def rois_from_scene(
    scene: Scene,
    *,
    size_px: int | None = None,
    margin_px: int = ROI_MARGIN_PX,
    layout: SceneLayout | None = None,
    motion_px=None,
) -> list[Roi]:
    """One square ROI per marker around its predicted image.

    Parameters
    ----------
    scene : Scene
        The layout (``twin.optics`` predicts each image).
    size_px : int, optional
        Side of every ROI (default: the apparent diameter [Eq. (3.5)] + 2·margin).
    margin_px : int
        Room around the image.
    layout : SceneLayout, optional
        The scene's optical layout where the caller has it.
    motion_px : sequence of float, optional
        Each marker's largest image motion over the record (px): its window grows by it
        on every side, so the marker never leaves it (:mod:`twin.plan.windows`).

    Returns
    -------
    list of Roi
        In frame coordinates (the sensor's ROI crop), scene marker order.
    """
    u0, v0, w, h = scene.sensor.roi_box
    out = []
    lay = layout or scene_layout(scene)
    moves = [0.0] * len(lay.markers) if motion_px is None else list(motion_px)
    for m, move in zip(lay.markers, moves, strict=True):
        room = margin_px + math.ceil(move)
        s = size_px or 2 * math.ceil((m.apparent_diameter_px + 2 * room) / 2)
        x = min(max(round(m.u_px - u0) - s // 2, 0), w - s)
        y = min(max(round(m.v_px - v0) - s // 2, 0), h - s)
        out.append(Roi(m.id, int(x), int(y), s, s))
    return out


def overlapping(rois: list[Roi]) -> list[tuple[int, int]]:
    """Pairs of marker ids whose ROIs overlap (their tracking may merge the markers)."""
    return [
        (a.marker_id, b.marker_id)
        for i, a in enumerate(rois)
        for b in rois[i + 1 :]
        if a.overlaps(b)
    ]


def save_rois(rois: list[Roi], path: str | os.PathLike[str]) -> None:
    """Write ROIs as the JSON list ``twin track --rois`` reads (atomically)."""
    atomic_text(path, json.dumps([asdict(r) for r in rois], indent=2))


#: Most ROIs a file may hold, and the largest coordinate or size (px) an ROI may give.
MAX_ROIS = 10_000
MAX_ROI_PX = 1 << 20

#: The keys an ROI file's entries may hold.
ROI_KEYS = ("marker_id", "x0", "y0", "width", "height", "subset_px", "search_px", "step_px")


def _optional_int(r: dict, key: str) -> int | None:
    return r.get(key)


def load_rois(
    path: str | os.PathLike[str], frame_shape: tuple[int, int] | None = None
) -> list[Roi]:
    """Read ROIs from JSON: a list of {marker_id, x0, y0, width, height} with, optionally,
    ``subset_px`` (odd), ``search_px`` and ``step_px`` for DIC and ``group`` (a name:
    ROIs declared to move together); unknown keys are refused."""
    p = Path(path)
    try:
        rows = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise TwinError(f"{p}: cannot read ROIs ({exc})") from None
    if not isinstance(rows, list) or not rows:
        raise TwinError(f"{p}: expected a non-empty JSON list of ROIs")
    if len(rows) > MAX_ROIS:
        raise TwinError(f"{p}: {len(rows):,} ROIs (at most {MAX_ROIS:,})")
    out, ids = [], set()
    for i, r in enumerate(rows):
        unknown = sorted(set(r) - {*ROI_KEYS, "group"}) if isinstance(r, dict) else []
        if unknown:
            raise TwinError(
                f"{p}: [{i}].{unknown[0]}: unknown key (an ROI has {', '.join(ROI_KEYS)}, group)"
            )
        group = r.get("group") if isinstance(r, dict) else None
        if group is not None and not (isinstance(group, str) and 0 < len(group) <= 100):
            raise TwinError(f"{p}: [{i}].group: {group!r} is not a name (1–100 characters)")
        if not isinstance(r, dict):
            raise TwinError(f"{p}: [{i}]: an ROI is an object {{marker_id, x0, y0, width, height}}")
        missing = [k for k in ROI_KEYS[:5] if k not in r]
        if missing:
            raise TwinError(
                f"{p}: [{i}].{missing[0]}: missing (an ROI needs {', '.join(ROI_KEYS[:5])})"
            )
        for key in ROI_KEYS:
            v = r.get(key)
            if key in r and (v is not None or key in ROI_KEYS[:5]) and not _json_int(v):
                raise TwinError(f"{p}: [{i}].{key}: {v!r} is not a whole number (JSON integer)")
            if isinstance(v, int) and abs(v) > MAX_ROI_PX:
                raise TwinError(f"{p}: [{i}].{key}: {v} is beyond {MAX_ROI_PX:,} px")
        if r["marker_id"] < 0:
            raise TwinError(f"{p}: [{i}].marker_id: must be >= 0 (got {r['marker_id']})")
        roi = Roi(
            r["marker_id"],
            r["x0"],
            r["y0"],
            r["width"],
            r["height"],
            _optional_int(r, "subset_px"),
            _optional_int(r, "search_px"),
            _optional_int(r, "step_px"),
            group,
        )
        if roi.subset_px is not None and (roi.subset_px < 5 or roi.subset_px % 2 == 0):
            raise TwinError(f"{p}: [{i}].subset_px: must be odd and >= 5 (got {roi.subset_px})")
        for key in ("search_px", "step_px"):
            if getattr(roi, key) is not None and getattr(roi, key) < 1:
                raise TwinError(f"{p}: [{i}].{key}: must be >= 1 (got {getattr(roi, key)})")
        if roi.width <= 0 or roi.height <= 0 or roi.x0 < 0 or roi.y0 < 0:
            raise TwinError(f"{p}: [{i}]: ROI must have x0, y0 >= 0 and a positive size")
        if frame_shape and (
            roi.x0 + roi.width > frame_shape[1] or roi.y0 + roi.height > frame_shape[0]
        ):
            raise TwinError(
                f"{p}: [{i}]: ROI extends outside the {frame_shape[1]}×{frame_shape[0]} frame"
            )
        if roi.marker_id in ids:
            raise TwinError(f"{p}: [{i}].marker_id: duplicate marker id {roi.marker_id}")
        ids.add(roi.marker_id)
        out.append(roi)
    return out


def _json_int(v: object) -> bool:
    """Whether ``v`` is a JSON integer (not a boolean, a float such as 1e400 or
    Infinity, or a string)."""
    return isinstance(v, int) and not isinstance(v, bool)
