"""Modal assurance criterion."""

from __future__ import annotations

import numpy as np


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """Modal assurance criterion of two (possibly complex) shape vectors.

    Parameters
    ----------
    a, b : (n,) array_like
        Mode shapes at the same DOFs.

    Returns
    -------
    float
        |aᴴb|² / ((aᴴa)(bᴴb)), in [0, 1]; 1 for collinear shapes.

    References
    ----------
    .. [1] R. J. Allemang and D. L. Brown, "A correlation coefficient for modal vector
       analysis", Proc. 1st IMAC, 110–116, 1982.
    """
    a = np.asarray(a).ravel()
    b = np.asarray(b).ravel()
    den = np.vdot(a, a).real * np.vdot(b, b).real
    return float(abs(np.vdot(a, b)) ** 2 / den) if den > 0 else 0.0


def mac_matrix(shapes_a: np.ndarray, shapes_b: np.ndarray) -> np.ndarray:
    """MAC between every column of ``shapes_a`` and of ``shapes_b``.

    Parameters
    ----------
    shapes_a : (n, p) ndarray
    shapes_b : (n, q) ndarray
        Mode shapes as columns, at the same n DOFs.

    Returns
    -------
    (p, q) ndarray
    """
    return np.array(
        [
            [mac(shapes_a[:, i], shapes_b[:, j]) for j in range(shapes_b.shape[1])]
            for i in range(shapes_a.shape[1])
        ]
    )


def pairing_score(mac_value: float, f_hz: float, f_ref_hz: float) -> float:
    """How well a mode at ``f_hz`` with shape agreement ``mac_value`` pairs with one at
    ``f_ref_hz``: MAC − |f / f_ref − 1| (the one rule FE comparison, model updating and
    the damage check pair modes by)."""
    return mac_value - abs(f_hz / f_ref_hz - 1)
