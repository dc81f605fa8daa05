"""DIC on the Tacoma film at every textured point of a grid, default settings with an
incremental reference: how many points stay valid in ≥ 90 % of the frames, and why the
others are flagged.

A grid point (every 10 px from row 95 down, the deck, its railings and the tower base) is
textured when its 21 px patch spreads more than 6 DN and its gradient structure tensor
(Gaussian σ = 1 px, as the DIC pre-filter) has a smaller-over-larger eigenvalue ratio of
at least 0.2 — a two-dimensional texture, not an edge or the road's brightness ramp
(:func:`twin.tracking.textured.textured_points`).
Each such point is a 21 px ROI tracked by ``track_dic`` with the defaults except
``reference="incremental"``.

Each step from a valid sample to a ``low_correlation`` one is checked independently of the
tracker: does anything within ±18 px of the last valid place in the next frame, the patch
rotated up to ±8° and scaled ±8 %, still correlate ≥ 0.8 (if not, the look changed: an
occluder, people, a see-through railing against the moving shore)?

Usage: ``python experiments/tacoma_points.py [--out DIR]`` (~40 s) → ``tacoma_points.csv``
(x, y, conditioning, valid fraction, the most frequent flag, lost steps and those with
nothing alike).
"""

from __future__ import annotations

import collections
from pathlib import Path

import cv2
import numpy as np
from _common import console, output_dir, write_csv

from twin.tracking.centroid import FLAG_NAMES, LOW_CORRELATION
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.rois import Roi
from twin.tracking.sources import iter_frames
from twin.tracking.textured import textured_points

FILM = Path(__file__).resolve().parents[1] / "tests" / "data" / "realdata" / "tacoma_bridge.mp4"
HALF = 10


def best_match(previous: np.ndarray, current: np.ndarray, x: int, y: int) -> float | None:
    """The highest ZNCC of the 21 px patch of ``previous`` at (x, y) anywhere within ±18 px
    in ``current``, rotated by −8° … 8° (2° steps) and scaled by 0.92 … 1.08: whether
    anything in the next picture still looks like it — a check independent of the
    tracker's search and IC-GN (None where the window leaves the frame)."""
    m, reach = HALF + 6, 18
    h, w = current.shape
    if (
        min(x - m, y - m, x - HALF - reach, y - HALF - reach) < 0
        or max(x + m + 1 - w, y + m + 1 - h, x + HALF + reach + 1 - w, y + HALF + reach + 1 - h) > 0
    ):
        return None
    tpl0 = previous[y - m : y + m + 1, x - m : x + m + 1].astype(np.float32)
    win = current[y - HALF - reach : y + HALF + reach + 1, x - HALF - reach : x + HALF + reach + 1]
    win = win.astype(np.float32)
    best = -1.0
    for angle in range(-8, 9, 2):
        for scale in (0.92, 0.96, 1.0, 1.04, 1.08):
            rot = cv2.getRotationMatrix2D((m, m), angle, scale)
            tpl = cv2.warpAffine(tpl0, rot, tpl0.shape[::-1], flags=cv2.INTER_CUBIC)[6:-6, 6:-6]
            best = max(best, float(cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED).max()))
    return best


def lost_unmatched(frames: list, tr, j: int, min_zncc: float) -> tuple[int, int]:
    """Of the point's steps from an accepted sample to one flagged low_correlation, how
    many had no :func:`best_match` ≥ ``min_zncc`` in the next frame (the look changed), and
    how many steps were checked."""
    ok = np.isfinite(tr.x_px[:, j]) & np.isfinite(tr.y_px[:, j])
    unmatched = checked = 0
    for k in np.flatnonzero(ok[:-1] & ~ok[1:] & (tr.flags[1:, j] & LOW_CORRELATION > 0)):
        x, y = round(float(tr.x_px[k, j])), round(float(tr.y_px[k, j]))
        best = best_match(frames[k][1], frames[k + 1][1], x, y)
        if best is not None:
            checked += 1
            unmatched += best < min_zncc
    return unmatched, checked


def names(flags: int) -> str:
    return "+".join(n for bit, n in FLAG_NAMES.items() if bit and flags & bit) or "ok"


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "tacoma_points")
    frames = list(iter_frames(FILM))
    found = textured_points(frames[0][1], half_px=HALF)
    points = [(x, y) for x, y, _ in found]
    rois = [
        Roi(i, x - HALF, y - HALF, 2 * HALF + 1, 2 * HALF + 1) for i, (x, y) in enumerate(points)
    ]
    tr = track_dic(frames, rois, options=DicOptions(reference="incremental"))
    valid = (np.isfinite(tr.x_px) & np.isfinite(tr.y_px)).mean(axis=0)
    rows, lost = [], np.zeros(2, int)
    for j, (x, y) in enumerate(points):
        common = collections.Counter(int(f) for f in tr.flags[:, j] if f).most_common(1)
        unmatched, checked = lost_unmatched(frames, tr, j, DicOptions().min_zncc)
        lost += (unmatched, checked)
        rows.append({"x_px": x, "y_px": y, "conditioning": round(found[j][2], 3),
                     "valid_fraction": float(valid[j]),
                     "most_flagged": names(common[0][0]) if common else "",
                     "lost_steps": checked, "lost_steps_nothing_alike": unmatched})  # fmt: skip
    write_csv(out / "tacoma_points.csv", rows)
    reasons = collections.Counter(r["most_flagged"] for r in rows if r["valid_fraction"] < 0.9)
    console.print(
        f"{len(points)} textured points; {int((valid >= 0.9).sum())} valid in ≥ 90 % of the "
        f"{len(frames)} frames (median {np.median(valid):.2f}); the others most often: "
        + ", ".join(f"{k} ({v})" for k, v in reasons.most_common())
        + f". Of the {lost[1]} steps from a valid sample to low_correlation, {lost[0]} had "
        "nothing within ±18 px, ±8°, ±8 % scale correlating ≥ 0.8 in the next frame."
    )


if __name__ == "__main__":
    main()
