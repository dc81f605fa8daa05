"""DIC on the Tacoma film's own texture moved by a known motion: the film's frame 0 rolled
±5° about the road's bottom centre and panned ±12 / ±8 px, each picture repeated five
times as the film repeats its own (:func:`twin.tracking.known_motion.roll_and_pan`:
Lanczos on a 4× grid, area-averaged, 1 DN noise) — ground truth the film lacks, on the
same points as ``experiments/tacoma_points.py`` (its textured 21 px grid points), tracked
with the defaults and each reference strategy.

Scored per strategy: the valid fraction, the points valid in ≥ 90 % of the frames (of
those whose subset stays inside the picture throughout), the valid samples off by more
than 1 px (a silent error) and the RMS error of the others.

Usage: ``python experiments/tacoma_known_motion.py [--out DIR]`` (~1 min) →
``tacoma_known_motion.csv`` (per point and strategy: valid fraction, wrong samples, RMS).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _common import console, output_dir, write_csv

from twin.tracking.borders import picture_box
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.known_motion import roll_and_pan, stays_inside, true_positions
from twin.tracking.rois import Roi
from twin.tracking.sources import iter_frames
from twin.tracking.textured import textured_points

FILM = Path(__file__).resolve().parents[1] / "tests" / "data" / "realdata" / "tacoma_bridge.mp4"
HALF, FRAMES, REPEAT = 10, 120, 5
CENTRE_PX = (167.0, 240.0)


def motion(frames: int = FRAMES) -> tuple[np.ndarray, np.ndarray]:
    """Roll (rad) and pan (px) per frame, each picture held for REPEAT frames."""
    k = np.arange(frames) // REPEAT * REPEAT
    roll = np.radians(5.0) * np.sin(2 * np.pi * k / 80.0)
    pan = np.column_stack(
        [12.0 * np.sin(2 * np.pi * k / 110.0), 8.0 * np.sin(2 * np.pi * k / 80.0 + 0.7)]
    )
    return roll, pan


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "tacoma_known_motion")
    picture = next(iter(iter_frames(FILM)))[1]
    points = np.array([(x, y) for x, y, _ in textured_points(picture, half_px=HALF)], float)
    roll, pan = motion()
    frames = roll_and_pan(picture, roll, pan, CENTRE_PX)
    truth = true_positions(points, roll, pan, CENTRE_PX)
    inside = stays_inside(truth, picture_box(picture), HALF)
    rois = [Roi(i, int(x) - HALF, int(y) - HALF, 2 * HALF + 1, 2 * HALF + 1)
            for i, (x, y) in enumerate(points)]  # fmt: skip
    rows = []
    for reference in ("first", "incremental"):
        tr = track_dic(enumerate(frames), rois, options=DicOptions(reference=reference))
        err = np.hypot(tr.x_px - truth[..., 0], tr.y_px - truth[..., 1])
        valid = np.isfinite(err)
        wrong = valid & (err > 1.0)
        right = valid & ~wrong
        per = valid.mean(axis=0)
        console.print(
            f"{reference}: {valid.mean():.1%} valid; {int((per[inside] >= 0.9).sum())} of "
            f"{int(inside.sum())} points inside the picture valid in ≥ 90 % of the {FRAMES} "
            f"frames; {int(wrong.sum())} of {int(valid.sum())} valid samples off by > 1 px "
            f"(at {int(wrong.any(axis=0).sum())} points, {int(wrong[:, inside].sum())} inside); "
            f"the others RMS {np.sqrt(np.mean(err[right] ** 2)):.3f} px"
        )
        for j, (x, y) in enumerate(points):
            e = err[:, j][right[:, j]]
            rows.append({"reference": reference, "x_px": int(x), "y_px": int(y),
                         "inside": bool(inside[j]), "valid_fraction": float(per[j]),
                         "wrong_samples": int(wrong[:, j].sum()),
                         "rms_px": float(np.sqrt(np.mean(e**2))) if len(e) else None})  # fmt: skip
    write_csv(out / "tacoma_known_motion.csv", rows)


if __name__ == "__main__":
    main()
