"""Optimal sensor placement: which candidate positions identify a set of modes best.

Pure functions on a candidate's *rows* — its mode-shape components in the directions the
camera measures (image lateral and vertical), each divided by that axis's expected noise
(the planner's resolution, :mod:`twin.plan.accuracy`), so a far, blurred or hazy
candidate weighs less:

- the **Fisher information** of the modal coordinates, Q = Σ ψᵢ ψᵢᵀ over the chosen rows
  ψ (K modes) — its determinant measures how well the layout separates the K modal
  coordinates, its condition how evenly;
- **Effective Independence** (Kammer 1991): from every candidate, repeatedly drop the one
  whose rows contribute least to det Q (the diagonal of the projector A Q⁻¹ Aᵀ summed over
  its rows) until N remain;
- the **AutoMAC** of the K mode shapes over the chosen rows: a layout whose shape vectors
  are nearly parallel (off-diagonal near 1) cannot tell those modes apart.

References
----------
.. [1] D. C. Kammer, "Sensor placement for on-orbit modal identification and correlation
   of large space structures", J. Guid. Control Dyn. 14(2), 251–259, 1991.
.. [2] D. C. Kammer, "Effect of model error on sensor placement for on-orbit modal
   identification of large space structures", J. Guid. Control Dyn. 15(2), 334–341, 1992.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LayoutMetrics:
    """How well one layout identifies the K modes."""

    log10_det_fisher: float  # log10 det Q (−inf where singular)
    condition: float  # of Q (inf where singular)
    max_off_automac: float  # largest off-diagonal AutoMAC
    worst_pair: tuple[int, int] = (0, 0)  # the two modes (indices) it is between
    #: every pair of modes (indices) that look alike at the layout: AutoMAC above
    #: :data:`ALIKE_AUTOMAC`, with its value
    alike: tuple[tuple[int, int, float], ...] = ()


#: Two modes whose shapes at a layout correlate above this (AutoMAC) look alike there: an
#: identification cannot be sure which one it found.
ALIKE_AUTOMAC = 0.9


def fisher(rows: np.ndarray) -> np.ndarray:
    """Q = AᵀA of noise-weighted rows A ((R, K): R measured axes, K modes)."""
    a = np.asarray(rows, float)
    return a.T @ a


def auto_mac(rows: np.ndarray) -> np.ndarray:
    """(K, K) MAC between the K mode-shape columns of ``rows``."""
    a = np.asarray(rows, float)
    g = a.T @ a
    d = np.sqrt(np.clip(np.diag(g), 1e-300, None))
    return (g / np.outer(d, d)) ** 2


def metrics(rows: np.ndarray) -> LayoutMetrics:
    """Fisher determinant and condition and the AutoMAC's largest off-diagonal."""
    q = fisher(rows)
    sign, logdet = np.linalg.slogdet(q)
    vals = np.linalg.eigvalsh(q)
    cond = float(vals[-1] / vals[0]) if vals[0] > 0 else float("inf")
    mac = auto_mac(rows) - np.eye(q.shape[0]) * 2  # the diagonal out of the search
    i, j = np.unravel_index(int(np.argmax(mac)), mac.shape)
    upper = zip(*np.triu_indices(q.shape[0], 1), strict=True)
    alike = tuple((int(a), int(b), float(mac[a, b])) for a, b in upper if mac[a, b] > ALIKE_AUTOMAC)
    return LayoutMetrics(
        float(logdet / np.log(10)) if sign > 0 else float("-inf"),
        cond,
        float(max(mac[i, j], 0.0)) if q.shape[0] > 1 else 0.0,
        (int(min(i, j)), int(max(i, j))),
        alike,
    )


def effective_independence(
    rows: np.ndarray, owner: np.ndarray, n: int, *, allowed: np.ndarray | None = None
) -> list[int]:
    """The ``n`` candidates Effective Independence keeps.

    Parameters
    ----------
    rows : (R, K) ndarray
        Noise-weighted mode-shape rows of every candidate's measured axes.
    owner : (R,) ndarray of int
        The candidate each row belongs to.
    n : int
        Candidates to keep (at least one; fewer candidates than that: all of them).
    allowed : (C,) ndarray of bool, optional
        Candidates that may be kept (the rest are dropped first).

    Returns
    -------
    list of int
        The kept candidates, ascending.
    """
    a = np.asarray(rows, float)
    own = np.asarray(owner, int)
    ids = np.unique(own)
    keep = set(ids.tolist() if allowed is None else ids[np.asarray(allowed)[ids]].tolist())
    while len(keep) > max(n, 1):
        sel = np.isin(own, sorted(keep))
        q = a[sel].T @ a[sel]
        # E_i = diag(A Q⁺ Aᵀ): each row's share of the information (pinv: a set that
        # cannot see every mode yet keeps the rows that see most)
        e = np.einsum("ij,jk,ik->i", a[sel], np.linalg.pinv(q), a[sel])
        per = {c: float(e[own[sel] == c].sum()) for c in sorted(keep)}
        keep.discard(min(per, key=per.get))
    return sorted(keep)
