"""The result of tracking: centroids per frame and marker, with reason flags."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The two image axes every table of tracks is given in.
AXES = ("lateral", "vertical")


@dataclass(frozen=True)
class Tracks:
    """Centroids in frame pixels per frame and marker, with reason flags."""

    frame_index: np.ndarray  # (T,)
    marker_ids: np.ndarray  # (M,)
    x_px: np.ndarray  # (T, M), NaN where flagged
    y_px: np.ndarray
    diameter_px: np.ndarray  # Eq. (3.8)
    flags: np.ndarray  # (T, M) bit mask, see twin.tracking.centroid
