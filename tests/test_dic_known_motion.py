"""DIC on the Tacoma film's own texture moved by a known roll and pan (ground truth the
film lacks, :mod:`twin.tracking.known_motion`; Lanczos on a 4× grid and area-averaged,
not the tracker's B-spline): the 83 textured grid points of ``experiments/
tacoma_points.py``, the film's five-frame repeats, an incremental reference (issue 29)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from twin.errors import TwinError
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.known_motion import roll_and_pan, true_positions
from twin.tracking.rois import Roi
from twin.tracking.sources import iter_frames
from twin.tracking.textured import textured_points

FILM = Path(__file__).resolve().parent / "data" / "realdata" / "tacoma_bridge.mp4"
HALF, CENTRE = 10, (167.0, 240.0)


def test_the_film_rolled_and_panned_is_tracked_without_a_silent_error():
    """60 frames (12 pictures) of ±5° roll and ±12 / ±8 px pan. Measured: 79 of the 83
    points keep their subset inside the picture; of those, 73 are valid in ≥ 90 % of the
    frames and no valid sample is off by more than 1 px (the others RMS 0.043 px; the
    points that leave the picture can still be matched 9 px off as they go). Before the
    look-alike test looked at the jump's direction, the search's rival peak was registered
    too and the first reference was taken back where it matches (issue 29): 66 of them,
    and 35 of their samples off by up to 25 px."""
    picture = next(iter(iter_frames(FILM)))[1]
    points = np.array([(x, y) for x, y, _ in textured_points(picture, half_px=HALF)], float)
    assert len(points) == 83
    k = np.arange(60) // 5 * 5
    roll = np.radians(5.0) * np.sin(2 * np.pi * k / 80.0)
    pan = np.column_stack([12 * np.sin(2 * np.pi * k / 110), 8 * np.sin(2 * np.pi * k / 80 + 0.7)])
    truth = true_positions(points, roll, pan, CENTRE)
    h, w = picture.shape
    inside = (truth.min(axis=0) > HALF).all(axis=1) & (truth[..., 0].max(axis=0) < w - HALF - 1)
    inside &= truth[..., 1].max(axis=0) < h - HALF - 1
    rois = [Roi(i, int(x) - HALF, int(y) - HALF, 21, 21) for i, (x, y) in enumerate(points)]
    frames = enumerate(roll_and_pan(picture, roll, pan, CENTRE))
    tr = track_dic(frames, rois, options=DicOptions(reference="incremental"))
    err = np.hypot(tr.x_px - truth[..., 0], tr.y_px - truth[..., 1])
    valid = np.isfinite(err)
    assert inside.sum() == 79
    assert not (valid & (err > 1.0))[:, inside].any()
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
