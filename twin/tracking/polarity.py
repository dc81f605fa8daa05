"""Bright and dark targets: which way a target differs from its surround, and a threshold
from the target and its surround when θ is not given.

Corner cubes and LEDs are bright on a dark background; printed dots are dark on white. The
binarised-moment tracker measures pixels above θ, so a dark target is measured on the
inverted frame (full scale − I). The polarity of an ROI is read from the first frame: its
central box (the middle half of each side) against the ROI's border ring. With no θ given,
Otsu's threshold — the level that best separates the ROIs' pixels into two classes (least
within-class variance; N. Otsu, IEEE Trans. SMC 9, 62–66, 1979) — is taken over the ROIs
of the first (inverted) frame.
"""

from __future__ import annotations

import numpy as np

from twin.errors import TwinError
from twin.tracking.rois import Roi


def roi_polarity(frame: np.ndarray, roi: Roi) -> str:
    """ "bright" where the ROI's centre is brighter than its border ring, else "dark"."""
    win = np.asarray(frame[roi.y0 : roi.y0 + roi.height, roi.x0 : roi.x0 + roi.width], float)
    h, w = win.shape
    centre = win[h // 4 : h - h // 4, w // 4 : w - w // 4]
    ring = np.concatenate([win[0], win[-1], win[1:-1, 0], win[1:-1, -1]])
    return "bright" if centre.mean() > ring.mean() else "dark"


def frames_polarity(frame: np.ndarray, rois: list[Roi], asked: str) -> str:
    """The polarity to track ``rois`` with: ``asked`` ("bright" or "dark"), or with "auto"
    the one every ROI of ``frame`` shows (mixed ROIs: a one-line error asking for it)."""
    if asked in ("bright", "dark"):
        return asked
    if asked != "auto":
        raise TwinError(f"--polarity: {asked!r} is not auto, bright or dark")
    seen = {r.marker_id: roi_polarity(frame, r) for r in rois}
    kinds = set(seen.values())
    if len(kinds) > 1:
        dark = [i for i, k in seen.items() if k == "dark"]
        bright = [i for i, k in seen.items() if k == "bright"]
        raise TwinError(
            f"--polarity: ROIs {dark} look dark and {bright} bright: give --polarity "
            "bright or dark (or track them in two calls)"
        )
    return kinds.pop()


def invert(frame: np.ndarray, full_scale: int) -> np.ndarray:
    """``full_scale − frame`` in the frame's own integer type (a dark target made bright)."""
    return (full_scale - np.asarray(frame)).astype(frame.dtype)


def otsu_threshold(values: np.ndarray, full_scale: int) -> float:
    """Otsu's threshold (DN) of integer pixel values 0 … ``full_scale``: the level t that
    maximises the between-class variance of {v ≤ t} and {v > t}."""
    v = np.asarray(values).ravel().astype(np.int64)
    hist = np.bincount(np.clip(v, 0, full_scale), minlength=full_scale + 1).astype(float)
    levels = np.arange(full_scale + 1, dtype=float)
    w0 = np.cumsum(hist)
    w1 = w0[-1] - w0
    m0 = np.cumsum(hist * levels)
    mean0 = np.divide(m0, w0, out=np.zeros_like(m0), where=w0 > 0)
    mean1 = np.divide(m0[-1] - m0, w1, out=np.zeros_like(m0), where=w1 > 0)
    between = w0 * w1 * (mean0 - mean1) ** 2
    if not np.any(between > 0):
        raise TwinError(
            "the ROIs of the first frame are uniform: no threshold separates a target "
            "(give --threshold)"
        )
    return float(np.argmax(between))


def rois_pixels(frame: np.ndarray, rois: list[Roi]) -> np.ndarray:
    """Every pixel of ``rois`` in ``frame``, as one flat array."""
    return np.concatenate(
        [np.asarray(frame[r.y0 : r.y0 + r.height, r.x0 : r.x0 + r.width]).ravel() for r in rois]
    )
