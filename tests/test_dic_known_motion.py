"""DIC on the Tacoma film's own texture moved by a known roll and pan (ground truth the
film lacks, :mod:`twin.tracking.known_motion`; Lanczos on a 4× grid and area-averaged,
not the tracker's B-spline): the 83 textured grid points of ``experiments/
tacoma_points.py``, the film's five-frame repeats, an incremental reference (issue 29)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from twin.errors import TwinError
from twin.tracking.borders import picture_box
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.known_motion import roll_and_pan, stays_inside, true_positions
from twin.tracking.rois import Roi
from twin.tracking.sources import iter_frames
from twin.tracking.textured import textured_points

FILM = Path(__file__).resolve().parent / "data" / "realdata" / "tacoma_bridge.mp4"
HALF, CENTRE = 10, (167.0, 240.0)


def test_the_film_rolled_and_panned_is_tracked_without_a_silent_error():
    """60 frames (12 pictures) of ±5° roll and ±12 / ±8 px pan. Measured: 75 of the 79 points keep
    their subset inside the picture (inside the film's black borders, as the tracker measures:
    rows 15–234); of those, 73 are valid in ≥ 90 % of the frames and no valid sample is off by
    more than 1 px, at any point (the others RMS 0.040 px; before the borders were found, 79 of
    83 points in the frame, 73 valid, RMS 0.043 px). Before the look-alike test looked at the
    jump's direction, the search's rival peak was registered too and the first reference was
    taken back where it matches (issue 29): 66 of them, and 35 of their samples off by up to 25
    px; before a look-alike outside the picture made a match after a ``search_edge`` loss
    ambiguous, the point leaving the picture at the left was matched 8.9 px off in 5 frames."""
    picture = next(iter(iter_frames(FILM)))[1]
    points = np.array([(x, y) for x, y, _ in textured_points(picture, half_px=HALF)], float)
    assert len(points) == 79  # every subset, with the 2 px its gradient needs, in rows 15–234
    k = np.arange(60) // 5 * 5
    roll = np.radians(5.0) * np.sin(2 * np.pi * k / 80.0)
    pan = np.column_stack([12 * np.sin(2 * np.pi * k / 110), 8 * np.sin(2 * np.pi * k / 80 + 0.7)])
    truth = true_positions(points, roll, pan, CENTRE)
    box = picture_box(picture)
    assert box == (15, 235, 0, picture.shape[1])
    inside = stays_inside(truth, box, HALF)
    rois = [Roi(i, int(x) - HALF, int(y) - HALF, 21, 21) for i, (x, y) in enumerate(points)]
    frames = enumerate(roll_and_pan(picture, roll, pan, CENTRE))
    tr = track_dic(frames, rois, options=DicOptions(reference="incremental"))
    err = np.hypot(tr.x_px - truth[..., 0], tr.y_px - truth[..., 1])
    valid = np.isfinite(err)
    assert inside.sum() == 75
    assert not (valid & (err > 1.0)).any()
    assert (valid.mean(axis=0)[inside] >= 0.9).sum() >= 72
    assert np.sqrt(np.mean(err[valid & (err <= 1.0)] ** 2)) < 0.06


def test_the_known_motion_is_checked():
    """The truth of a pure shift and of a rotation about the centre, and a bad input."""
    p = np.array([[167.0, 240.0], [267.0, 240.0]])
    pos = true_positions(p, np.array([0.0, np.pi / 2]), np.array([[0, 0], [2.0, -1.0]]), CENTRE)
    assert np.allclose(pos[1], [[169.0, 239.0], [169.0, 339.0]])
    with pytest.raises(TwinError, match="3 rolls but 2 shifts"):
        roll_and_pan(np.zeros((40, 40), np.uint8), np.zeros(3), np.zeros((2, 2)), CENTRE)
    with pytest.raises(TwinError, match=r"grey \(H, W\) picture"):
        roll_and_pan(np.zeros((40, 40, 3), np.uint8), np.zeros(1), np.zeros((1, 2)), CENTRE)
    with pytest.raises(TwinError, match=r"grey \(H, W\) picture"):
        textured_points(np.zeros((40, 40, 3)))
    assert textured_points(np.full((40, 40), 7.0)) == []  # a blank picture has no texture


def test_a_textured_occluder_does_not_carry_the_point_away():
    """A 40 px patch of another speckle slides across a speckle subset at 3 px a frame
    (the background itself moving by ±1.5 / ±1 px, exact Fourier shifts, 1 DN noise). An
    incremental reference renewed while the occluder covers the subset follows it; before
    the first reference was also looked for where it last confirmed the track, 26 of the
    60 samples were accepted up to 64 px from the truth. Now the first reference, found
    there again at ZNCC ≥ 0.95 once the occluder has passed, withdraws what the current
    reference answered since it last agreed: measured 40 valid, all within 0.12 px, the
    20 frames in between ``inconsistent``, and the point followed again after."""
    from scipy import ndimage

    from twin.render.frames import fourier_shift
    from twin.tracking.centroid import INCONSISTENT

    def speckle(seed: int, n: int) -> np.ndarray:
        b = ndimage.gaussian_filter(np.random.default_rng(seed).standard_normal((n, n)), 2.0)
        return (b - b.min()) / (b.max() - b.min())

    background, occluder = speckle(1, 160), speckle(2, 40)
    rng = np.random.default_rng(4)
    frames, truth = [], []
    for k in range(60):
        truth.append((1.5 * np.sin(k / 6), np.cos(k / 8) - 1.0))
        img = fourier_shift(background, *truth[-1])
        ox, oy = -40 + 3.0 * k, 62 + 0.3 * k  # the occluder's top-left corner
        x0, y0 = int(np.floor(ox)), int(np.floor(oy))
        patch = fourier_shift(np.pad(occluder, 2, mode="edge"), ox - x0, oy - y0)[2:-2, 2:-2]
        xa, xb = max(x0, 0), min(x0 + 40, 160)
        if xb > xa:
            img[y0 : y0 + 40, xa:xb] = patch[:, xa - x0 : xb - x0]
        noisy = np.rint(20 + 200 * img + rng.standard_normal(img.shape))
        frames.append((k, np.clip(noisy, 0, 255).astype(np.uint8)))
    tr = track_dic(frames, [Roi(1, 70, 70, 21, 21)], options=DicOptions(reference="incremental"))
    truth = np.array(truth)
    err = np.hypot(tr.x_px[:, 0] - 80 - truth[:, 0], tr.y_px[:, 0] - 80 - truth[:, 1])
    valid = np.isfinite(err)
    assert valid.sum() >= 36 and err[valid].max() < 0.5
    assert valid[-15:].all()  # followed again once the occluder has gone
    assert (tr.flags[~valid, 0] & INCONSISTENT).all()
