"""The second-order (quadratic) subset shape function against deformation known exactly.

The speckle is an analytic band-limited field (a sum of random plane waves) evaluated at
the reference point every image point came from — the deformed frame is the field
composed with the exact inverse of the displacement map (Newton), integrated over each
pixel (4 × 4 sub-samples): nothing of the tracker's B-spline or shape function is in the
drawing. A sine displacement of 60 px wavelength read by 31 px subsets: the affine
subset reads the subset's mean of the sine, 2/π of it (the issue's pyvale comparison:
twin 0.620, pyvale's quadratic subset 0.973).
"""

from __future__ import annotations

import numpy as np
import pytest

from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.icgn_quadratic import warp_matrix, warp_params, warp_points
from twin.tracking.rois import Roi

H, W = 72, 300
WAVELENGTH_PX, AMPLITUDE_PX = 60.0, 1.5


def _field(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The speckle: 160 plane waves, periods 4–12 px, random directions and phases."""
    rng = np.random.default_rng(11)
    k = rng.uniform(2 * np.pi / 12, 2 * np.pi / 4, 160)
    a = rng.uniform(0, 2 * np.pi, 160)
    phase = rng.uniform(0, 2 * np.pi, 160)
    out = np.zeros_like(x)
    for kk, aa, ph in zip(k, a, phase, strict=True):
        out += np.cos(kk * (np.cos(aa) * x + np.sin(aa) * y) + ph)
    return out / np.sqrt(80.0)


def _frame(amplitude_px: float, shift_px: float = 0.0, *, ss: int = 4) -> np.ndarray:
    """The speckle moved by u(X) = shift + amplitude · sin(2πX/λ) (v = 0), 8-bit."""
    yy, xx = np.mgrid[0 : H * ss, 0 : W * ss] / ss + 1 / (2 * ss) - 0.5
    k = 2 * np.pi / WAVELENGTH_PX
    big_x = xx - shift_px
    for _ in range(40):  # x = X + shift + A sin(kX): Newton for X
        big_x -= (big_x + shift_px + amplitude_px * np.sin(k * big_x) - xx) / (
            1 + amplitude_px * k * np.cos(k * big_x)
        )
    img = _field(big_x, yy).reshape(H, ss, W, ss).mean(axis=(1, 3))
    noise = np.random.default_rng(int(1000 * amplitude_px + 10 * shift_px)).normal(0, 1, img.shape)
    return np.clip(np.rint(128 + 40 * img + noise), 0, 255).astype(np.uint8)


def _rois() -> list[Roi]:
    return [Roi(i, x - 15, H // 2 - 15, 31, 31) for i, x in enumerate(range(40, W - 40, 6))]


@pytest.fixture(scope="module")
def sine_frames():
    return [(0, _frame(0.0)), (1, _frame(AMPLITUDE_PX))]


def _gain(tracks) -> tuple[float, float]:
    xs = tracks.x_px[0]
    truth = AMPLITUDE_PX * np.sin(2 * np.pi * xs / WAVELENGTH_PX)
    got = tracks.x_px[1] - tracks.x_px[0]
    return float(got @ truth / (truth @ truth)), float(np.sqrt(np.mean((got - truth) ** 2)))


def test_quadratic_subsets_follow_a_displacement_that_curves_within_them(sine_frames):
    """31 px subsets, 60 px wavelength: the affine subset reads gain 0.63 (2/π = 0.637,
    the subset's mean of the sine; the issue measured 0.620), the quadratic one ≥ 0.97
    (measured 0.634 and 0.977; pyvale 0.973), every sample valid."""
    affine = track_dic(sine_frames, _rois(), options=DicOptions())
    quadratic = track_dic(sine_frames, _rois(), options=DicOptions(shape="quadratic"))
    assert (affine.flags == 0).all() and (quadratic.flags == 0).all()
    g_affine, _ = _gain(affine)
    g_quad, rms_quad = _gain(quadratic)
    assert abs(g_affine - 2 / np.pi) < 0.03, g_affine
    assert g_quad >= 0.97 and rms_quad < 0.05, (g_quad, rms_quad)


def test_quadratic_subsets_keep_the_subpixel_accuracy_of_a_translation():
    """A uniform sub-pixel shift (0.1 … 1.9 px): the quadratic subset's gain 1 ± 0.5 %
    and RMS ≤ 0.02 px, as the affine one's (measured 0.9990, 0.0037 px; affine 0.9995,
    0.0018 px)."""
    shifts = np.linspace(0.1, 1.9, 7)
    frames = [(0, _frame(0.0))] + [(k + 1, _frame(0.0, s)) for k, s in enumerate(shifts)]
    rois = _rois()[::8]
    tr = track_dic(frames, rois, options=DicOptions(shape="quadratic"))
    assert (tr.flags == 0).all()
    got = tr.x_px[1:] - tr.x_px[0]
    truth = np.repeat(shifts[:, None], len(rois), axis=1)
    gain = float((got * truth).sum() / (truth * truth).sum())
    assert abs(gain - 1) <= 0.005 and np.sqrt(np.mean((got - truth) ** 2)) <= 0.02
    assert np.abs(tr.y_px[1:] - tr.y_px[0]).max() < 0.05


def test_the_warp_matrix_composes_affine_warps_exactly_and_inverts():
    """For affine warps the 6 × 6 matrix's product is the exact composition (the
    truncation drops nothing); a quadratic warp composed with its matrix inverse is the
    identity; the matrix moves points as the warp does."""
    rng = np.random.default_rng(5)
    p, q = np.zeros(12), np.zeros(12)
    p[[0, 1, 2, 6, 7, 8]] = rng.normal(0, [2, 0.05, 0.05, 2, 0.05, 0.05])
    q[[0, 1, 2, 6, 7, 8]] = rng.normal(0, [2, 0.05, 0.05, 2, 0.05, 0.05])
    dx, dy = rng.uniform(-15, 15, (2, 50))
    qx, qy = warp_points(q, dx, dy)
    px, py = warp_points(p, qx, qy)  # p after q
    cx, cy = warp_points(warp_params(warp_matrix(p) @ warp_matrix(q)), dx, dy)
    np.testing.assert_allclose(cx, px, atol=1e-9)
    np.testing.assert_allclose(cy, py, atol=1e-9)
    p[[3, 4, 5, 9, 10, 11]] = rng.normal(0, 0.005, 6)
    ident = warp_params(warp_matrix(p) @ np.linalg.inv(warp_matrix(p)))
    np.testing.assert_allclose(ident, 0.0, atol=1e-12)
    xi = np.stack([dx * dx, dx * dy, dy * dy, dx, dy, np.ones_like(dx)])
    mx, my = (warp_matrix(p) @ xi)[3:5]
    wx, wy = warp_points(p, dx, dy)
    np.testing.assert_allclose(mx, wx, atol=1e-12)
    np.testing.assert_allclose(my, wy, atol=1e-12)


def test_the_shape_option_is_checked(cli, tmp_path):
    """--shape takes affine or quadratic; anything else is one line naming it."""
    from twin.errors import TwinError

    with pytest.raises(TwinError, match="--shape: 'cubic'"):
        DicOptions(shape="cubic").check()
    (tmp_path / "f").mkdir()
    import cv2

    for k in range(2):
        cv2.imwrite(str(tmp_path / "f" / f"{k}.png"), _frame(0.0, 0.5 * k))
    (tmp_path / "rois.json").write_text(
        '[{"marker_id": 1, "x0": 100, "y0": 20, "width": 31, "height": 31}]'
    )
    args = ["track", str(tmp_path / "f"), "--rois", str(tmp_path / "rois.json"), "--method"]
    bad = cli(*args, "dic", "--shape", "cubic", "--out", str(tmp_path / "x.csv"))
    assert bad.code == 2 and "--shape: 'cubic' is not 'affine' or 'quadratic'" in bad.err
    assert not (tmp_path / "x.csv").exists()
    good = cli(*args, "dic", "--shape", "quadratic", "--out", str(tmp_path / "q.csv"))
    assert good.code == 0, good.err
    rows = [r.split(",") for r in (tmp_path / "q.csv").read_text().splitlines()[1:]]
    lateral = [float(r[4]) for r in rows if r[3] == "lateral"]
    assert abs(lateral[1] - lateral[0] - 0.5) < 0.03
