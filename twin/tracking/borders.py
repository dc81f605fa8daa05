"""The black borders a scanned film or a letterboxed video puts around its picture.

Such a border is part of the frame, not of the scene: it stays where it is while the
picture moves inside it, so a DIC subset that holds the border's edge and the picture
follows neither. On the Tacoma film (rows 0–12 and 237–249 black) the four grid points
whose 21 px subsets reached row 235 read a vertical motion of a median 0.2–0.5 px (90th
percentile 1.6–1.9 px) in the 149 frames where the road 30 px above them moved 4.0–9.8 px:
the static edge held the affine warp. The DIC tracker
(:func:`twin.tracking.dic.track_dic`) measures inside :func:`picture_box` only.
"""

from __future__ import annotations

import numpy as np

#: A border row or column is nowhere brighter than this fraction of the frame's 99.5th
#: percentile (the Tacoma film's black rows peak at 1–16 DN, its picture at ~245 DN).
BLACK_FRACTION = 0.1
#: A border is at least this many rows or columns thick (a dark first row is not one).
MIN_BORDER_PX = 3
#: Borders come in pairs of about the same thickness (a letterbox's top and bottom, a
#: pillarbox's left and right: 13 and 13 rows on the Tacoma film); a dark run on one
#: side only, or two of different thickness, is the scene's own dark part.
PAIR_TOLERANCE_PX = 2
#: The picture's edge beside a border is blurred over this many pixels (on the Tacoma
#: film two to three rows lie between the black and the picture's own level); they are
#: left out with the border.
EDGE_BLUR_PX = 2


def _dark_run(peaks: np.ndarray, black: float) -> int:
    """How many of ``peaks`` (each row's or column's brightest pixel, from the frame's
    edge inwards) are black before the first that is not."""
    bright = np.flatnonzero(peaks > black)
    return int(bright[0]) if len(bright) else len(peaks)


def picture_box(frame: np.ndarray) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1): the part of a grey ``frame`` inside its black borders —
    runs of at least :data:`MIN_BORDER_PX` rows (columns) at the frame's edge that are
    nowhere brighter than :data:`BLACK_FRACTION` of the frame's 99.5th percentile, at the
    top and the bottom (left and right) alike within :data:`PAIR_TOLERANCE_PX` — less
    :data:`EDGE_BLUR_PX` beside each border. The whole frame where it has no border (or
    is black throughout)."""
    img = np.asarray(frame)
    h, w = img.shape[:2]
    black = BLACK_FRACTION * float(np.percentile(img, 99.5))
    rows, cols = img.max(axis=1), img.max(axis=0)
    sides = [
        _dark_run(rows, black),
        _dark_run(rows[::-1], black),
        _dark_run(cols, black),
        _dark_run(cols[::-1], black),
    ]
    paired = [
        min(a, b) >= MIN_BORDER_PX and abs(a - b) <= PAIR_TOLERANCE_PX
        for a, b in (sides[:2], sides[2:])
    ]
    cut = [n + EDGE_BLUR_PX if paired[i // 2] else 0 for i, n in enumerate(sides)]
    box = (cut[0], h - cut[1], cut[2], w - cut[3])
    if black <= 0 or box[1] - box[0] < h // 4 or box[3] - box[2] < w // 4:
        return 0, h, 0, w  # black throughout, or no picture left: no border found
    return box


def describe_borders(box: tuple[int, int, int, int], shape: tuple[int, int]) -> str:
    """'rows 0–14 and 235–249 …' — the frame's parts outside ``box``, as a sentence
    part; '' where the box is the whole frame."""
    h, w = shape
    parts = []
    for lo, hi, size, name in ((box[0], box[1], h, "rows"), (box[2], box[3], w, "columns")):
        spans = [f"{a}–{b - 1}" for a, b in ((0, lo), (hi, size)) if b > a]
        if spans:
            parts.append(f"{name} {' and '.join(spans)}")
    return "; ".join(parts)
