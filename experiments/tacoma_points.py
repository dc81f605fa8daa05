"""DIC on the Tacoma film at every textured point of a grid, default settings with an
incremental reference: how many points stay valid in ≥ 90 % of the frames, and why the
others are flagged.

A grid point (every 10 px from row 95 down, the deck, its railings and the tower base) is
textured when its 21 px patch spreads more than 6 DN and its gradient structure tensor
(Gaussian σ = 1 px, as the DIC pre-filter) has a smaller-over-larger eigenvalue ratio of
at least 0.2 — a two-dimensional texture, not an edge or the road's brightness ramp.
Each such point is a 21 px ROI tracked by ``track_dic`` with the defaults except
``reference="incremental"``.

Usage: ``python experiments/tacoma_points.py [--out DIR]`` (~30 s) → ``tacoma_points.csv``
(x, y, conditioning, valid fraction, the most frequent flag).
"""

from __future__ import annotations

import collections
from pathlib import Path

import numpy as np
from _common import console, output_dir, write_csv
from scipy.ndimage import gaussian_filter

from twin.tracking.centroid import FLAG_NAMES
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.rois import Roi
from twin.tracking.sources import iter_frames

FILM = Path(__file__).resolve().parents[1] / "tests" / "data" / "realdata" / "tacoma_bridge.mp4"
HALF = 10


def conditioning(grad_x: np.ndarray, grad_y: np.ndarray, x: int, y: int) -> float:
    """Smaller over larger eigenvalue of the patch's gradient structure tensor."""
    a = grad_x[y - HALF : y + HALF + 1, x - HALF : x + HALF + 1]
    b = grad_y[y - HALF : y + HALF + 1, x - HALF : x + HALF + 1]
    m = np.array([[(a * a).sum(), (a * b).sum()], [(a * b).sum(), (b * b).sum()]])
    w = np.linalg.eigvalsh(m)
    return float(w[0] / w[1]) if w[1] > 0 else 0.0


def names(flags: int) -> str:
    return "+".join(n for bit, n in FLAG_NAMES.items() if bit and flags & bit) or "ok"


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "tacoma_points")
    frames = list(iter_frames(FILM))
    first = frames[0][1].astype(float)
    gy, gx = np.gradient(gaussian_filter(first, 1.0))
    points = []
    for y in range(95, first.shape[0] - HALF - 4, 10):
        for x in range(15, first.shape[1] - HALF, 10):
            patch = first[y - HALF : y + HALF + 1, x - HALF : x + HALF + 1]
            if patch.std() > 6 and conditioning(gx, gy, x, y) >= 0.2:
                points.append((x, y))
    rois = [
        Roi(i, x - HALF, y - HALF, 2 * HALF + 1, 2 * HALF + 1) for i, (x, y) in enumerate(points)
    ]
    tr = track_dic(frames, rois, options=DicOptions(reference="incremental"))
    valid = (np.isfinite(tr.x_px) & np.isfinite(tr.y_px)).mean(axis=0)
    rows = []
    for j, (x, y) in enumerate(points):
        common = collections.Counter(int(f) for f in tr.flags[:, j] if f).most_common(1)
        rows.append({"x_px": x, "y_px": y, "conditioning": round(conditioning(gx, gy, x, y), 3),
                     "valid_fraction": float(valid[j]),
                     "most_flagged": names(common[0][0]) if common else ""})  # fmt: skip
    write_csv(out / "tacoma_points.csv", rows)
    reasons = collections.Counter(r["most_flagged"] for r in rows if r["valid_fraction"] < 0.9)
    console.print(
        f"{len(points)} textured points; {int((valid >= 0.9).sum())} valid in ≥ 90 % of the "
        f"{len(frames)} frames (median {np.median(valid):.2f}); the others most often: "
        + ", ".join(f"{k} ({v})" for k, v in reasons.most_common())
    )


if __name__ == "__main__":
    main()
