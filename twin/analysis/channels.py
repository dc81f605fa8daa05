"""Which channels of a record the modal analysis uses, and what it does to them — each
dropped channel and each filled gap named, never silent."""

from __future__ import annotations

import numpy as np

from twin.errors import TwinError

#: A channel is analysed when more than this fraction of its samples is valid.
MIN_VALID_FRACTION = 0.9


def valid_channels(data: np.ndarray) -> list[int]:
    """Indices of the columns with more than ``MIN_VALID_FRACTION`` valid samples."""
    y = np.asarray(data, float)
    return [j for j in range(y.shape[1]) if np.isfinite(y[:, j]).mean() > MIN_VALID_FRACTION]


def filled_linearly(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A channel with its lost (non-finite) samples filled linearly between the valid
    ones (the ends held), and the mask of those lost; the channel itself where none is
    lost, or all are."""
    y = np.asarray(y, float)
    lost = ~np.isfinite(y)
    if not lost.any() or lost.all():
        return y, lost
    t = np.arange(len(y))
    out = y.copy()
    out[lost] = np.interp(t[lost], t[~lost], y[~lost])
    return out, lost


def _gaps(bad: np.ndarray) -> int:
    """Runs of consecutive lost samples."""
    return int(np.count_nonzero(np.diff(np.concatenate([[0], bad.astype(int)])) == 1))


def prepared_channels(
    data: np.ndarray, channels: list[tuple[int, str]]
) -> tuple[np.ndarray, list[int], list[str]]:
    """The channels with enough valid samples (:func:`valid_channels`) and some motion,
    their few gaps (lost markers) filled linearly; the filled array, the kept channel
    indices and a note per channel left out or filled ("marker 3 lateral: 31 % of its
    samples lost: not analysed", "marker 1 vertical: 12 lost samples in 2 gaps filled
    linearly")."""
    y = np.asarray(data, float)
    good = set(valid_channels(y))
    notes, keep = [], []
    for j, (marker, axis) in enumerate(channels):
        lost = float(np.mean(~np.isfinite(y[:, j]))) if len(y) else 1.0
        if j not in good:
            notes.append(f"marker {marker} {axis}: {lost:.0%} of its samples lost: not analysed")
        elif not np.nanstd(y[:, j]) > 0:
            notes.append(f"marker {marker} {axis}: no motion at all: not analysed")
        else:
            keep.append(j)
    if not keep:
        raise TwinError("no channel has enough valid samples to analyse")
    y = y[:, keep].copy()
    for i, j in enumerate(keep):
        y[:, i], bad = filled_linearly(y[:, i])
        if bad.any():
            marker, axis = channels[j]
            notes.append(
                f"marker {marker} {axis}: {bad.sum()} lost samples in {_gaps(bad)} gaps "
                "filled linearly"
            )
    return y, keep, notes
