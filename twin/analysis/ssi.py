"""Covariance-driven stochastic subspace identification (SSI-cov) with stabilisation.

Output covariances R_i = E[y_{k+i} y_kᵀ] fill a block Toeplitz matrix whose SVD gives the
observability matrix; the state matrix A and output matrix C at each model order yield
poles (frequency, damping) and mode shapes. Stable poles — consistent across successive
orders in frequency, damping and MAC — are clustered into modes.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import scipy.linalg as sla

from twin.analysis.mac import mac
from twin.errors import TwinError


@dataclass(frozen=True)
class Pole:
    order: int
    frequency_hz: float
    damping_ratio: float
    shape: np.ndarray  # complex (channels,)
    stable: bool = False


@dataclass(frozen=True)
class Mode:
    """An identified mode: median of its stable poles."""

    frequency_hz: float
    damping_ratio: float
    shape: np.ndarray  # real, normalised to unit maximum
    poles: int  # how many stable poles support it


def block_toeplitz(y: np.ndarray, block_rows: int) -> np.ndarray:
    """The (b·l × b·l) block Toeplitz matrix of output covariances R_1 … R_{2b−1}."""
    y = np.asarray(y, float)
    y = y - y.mean(axis=0)
    n, ch = y.shape
    b = block_rows
    if n <= 2 * b:
        raise TwinError(
            f"{n} samples are too few for {b} block rows (SSI needs more than {2 * b}): "
            "a longer record or fewer --block-rows"
        )
    cov = [y[i:].T @ y[: n - i] / (n - i) for i in range(2 * b)]
    t = np.empty((b * ch, b * ch))
    for r in range(b):
        for c in range(b):
            t[r * ch : (r + 1) * ch, c * ch : (c + 1) * ch] = cov[b + r - c]
    return t


def leading_singular(
    t: np.ndarray, k: int, *, oversample: int = 20, power: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` leading left singular vectors and values of ``t`` by a randomised range
    finder with ``power`` subspace iterations (Halko, Martinsson & Tropp 2011; LU
    normalisation between iterations, QR at the end), seeded so results are
    reproducible; the exact SVD when ``t`` is small."""
    n = min(t.shape)
    if k + oversample >= n:
        u, s, _ = np.linalg.svd(t, full_matrices=False)
        return u[:, :k], s[:k]
    rng = np.random.default_rng(12345)
    q = t @ rng.standard_normal((t.shape[1], k + oversample))
    for _ in range(power):  # LU keeps the subspace well scaled at a quarter of QR's cost
        q = sla.lu(t.T @ sla.lu(q, permute_l=True)[0], permute_l=True)[0]
        q = t @ q
    q, _ = np.linalg.qr(q)
    ub, s, _ = np.linalg.svd(q.T @ t, full_matrices=False)
    return (q @ ub)[:, :k], s[:k]


def single_threaded_blas():
    """Context manager limiting BLAS/LAPACK to one thread. SSI's matrices are small
    (720 × 80 products, 80-column QR): on this 2-core machine OpenBLAS's threads cost
    more than they give — ssi_cov takes 37 ms single-threaded against 89 ms with 2
    threads (benchmarks/bench_ssi.py)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1, user_api="blas")


def ssi_poles(
    y: np.ndarray, fs_hz: float, *, block_rows: int = 40, max_order: int = 60, order_step: int = 2
) -> list[list[Pole]]:
    """Poles at every model order 2, 4, … ``max_order`` (BLAS on one thread).

    One (randomised) SVD serves all orders, and so does one QR of the shifted
    observability matrix: with U_up = QR, the first n columns of O_up = U_up S^½ are
    Q_n R_n S_n^½, so A_n = S_n^-½ R_n⁻¹ (QᵀO_down)_{n×n} costs one n×n triangular solve.
    """
    with single_threaded_blas():
        return _ssi_poles(y, fs_hz, block_rows, max_order, order_step)


def _ssi_poles(
    y: np.ndarray, fs_hz: float, block_rows: int, max_order: int, order_step: int
) -> list[list[Pole]]:
    y = np.asarray(y, float)
    ch = y.shape[1]
    t = block_toeplitz(y, block_rows)
    u, s = leading_singular(t, max_order)
    root = np.sqrt(s)
    q, r = np.linalg.qr(u[:-ch])
    # R is upper triangular, so the leading n×n block of R⁻¹ is (R_n)⁻¹
    r_inv = sla.solve_triangular(r, np.eye(r.shape[0]))
    m = q.T @ (u[ch:] * root)  # Qᵀ O_down; its leading n×n block is Q_nᵀ O_down,n
    out = []
    for order in range(order_step, max_order + 1, order_step):
        c = u[:ch, :order] * root[:order]
        a = (r_inv[:order, :order] @ m[:order, :order]) / root[:order, None]
        lam, vec = np.linalg.eig(a)
        sc = np.log(lam.astype(complex)) * fs_hz
        freq = np.abs(sc) / (2 * np.pi)
        zeta = -sc.real / np.abs(sc)
        shapes = c @ vec
        poles = [
            Pole(order, float(f), float(z), shapes[:, k])
            for k, (f, z) in enumerate(zip(freq, zeta, strict=True))
            if lam[k].imag > 0 and 0 < z < 0.5 and 0 < f < fs_hz / 2
        ]
        out.append(sorted(poles, key=lambda p: p.frequency_hz))
    return out


def stabilise(
    poles_by_order: list[list[Pole]], *, df: float = 0.01, dz: float = 0.05, dmac: float = 0.02
) -> list[list[Pole]]:
    """Mark poles stable when the previous order has a pole close in frequency, damping and
    shape.

    Parameters
    ----------
    poles_by_order : list of list of Pole
        Poles at increasing model orders.
    df, dz : float
        Largest relative change of frequency and of damping ratio.
    dmac : float
        Largest 1 − MAC between the two poles' shapes.

    Returns
    -------
    list of list of Pole
        The same poles, ``stable`` set.

    References
    ----------
    .. [1] B. Peeters and G. De Roeck, Mech. Syst. Signal Process. 13(6), 855–878, 1999
       (the stabilisation diagram, §4).
    """
    out = [poles_by_order[0]]
    for prev, cur in pairwise(poles_by_order):
        marked = []
        for p in cur:
            ok = any(
                abs(p.frequency_hz - q.frequency_hz) <= df * p.frequency_hz
                and abs(p.damping_ratio - q.damping_ratio) <= dz * p.damping_ratio
                and mac(p.shape, q.shape) >= 1 - dmac
                for q in prev
            )
            marked.append(Pole(p.order, p.frequency_hz, p.damping_ratio, p.shape, ok))
        out.append(marked)
    return out


def cluster_modes(
    poles_by_order: list[list[Pole]], *, tolerance: float = 0.01, min_poles: int = 5
) -> list[Mode]:
    """Group stable poles whose frequencies lie within ``tolerance`` of each other.

    Parameters
    ----------
    poles_by_order : list of list of Pole
        The stabilisation diagram.
    tolerance : float
        Relative frequency gap that starts a new cluster.
    min_poles : int
        Fewest stable poles a cluster needs.

    Returns
    -------
    list of Mode
        Median frequency, damping and shape of each cluster, by frequency.
    """
    stable = sorted(
        (p for ps in poles_by_order for p in ps if p.stable), key=lambda p: p.frequency_hz
    )
    groups: list[list[Pole]] = []
    for p in stable:
        if groups and p.frequency_hz - groups[-1][-1].frequency_hz <= tolerance * p.frequency_hz:
            groups[-1].append(p)
        else:
            groups.append([p])
    modes = []
    for g in groups:
        if len(g) < min_poles:
            continue
        ref = g[len(g) // 2].shape
        shapes = []
        for p in g:  # align phases before averaging
            ph = np.vdot(ref, p.shape)
            shapes.append(p.shape * np.conj(ph) / abs(ph) if ph != 0 else p.shape)
        shape = np.mean(shapes, axis=0)
        real = np.real(shape * np.exp(-1j * np.angle(shape[np.argmax(np.abs(shape))])))
        real = real / np.abs(real).max()
        modes.append(
            Mode(
                float(np.median([p.frequency_hz for p in g])),
                float(np.median([p.damping_ratio for p in g])),
                real,
                len(g),
            )
        )
    return modes


def ssi_cov(
    y: np.ndarray, fs_hz: float, *, block_rows: int = 40, max_order: int = 60, min_poles: int = 5
) -> tuple[list[Mode], list[list[Pole]]]:
    """Covariance-driven stochastic subspace identification with stabilisation.

    Parameters
    ----------
    y : (N, l) ndarray
        Output records, one column per channel (each scaled to unit spread is best).
    fs_hz : float
        Sample rate.
    block_rows : int
        Block rows b of the Toeplitz matrix (lags 1 … 2b − 1).
    max_order : int
        Largest model order; poles are computed at every even order up to it.
    min_poles : int
        Fewest stable poles a cluster needs to count as a mode.

    Returns
    -------
    modes : list of Mode
        Clusters of stable poles (median frequency and damping).
    poles : list of list of Pole
        The stabilisation diagram, one list per order.

    References
    ----------
    .. [1] B. Peeters and G. De Roeck, "Reference-based stochastic subspace identification
       for output-only modal analysis", Mech. Syst. Signal Process. 13(6), 855–878, 1999.
    .. [2] E. Reynders, "System identification methods for (operational) modal analysis:
       review and comparison", Arch. Comput. Methods Eng. 19, 51–124, 2012.
    """
    poles = stabilise(ssi_poles(y, fs_hz, block_rows=block_rows, max_order=max_order))
    return cluster_modes(poles, min_poles=min_poles), poles


def ssi_tracking(
    y: np.ndarray,
    fs_hz: float,
    *,
    window: int = 480,
    step: int = 90,
    block_rows: int = 20,
    max_order: int = 30,
    min_poles: int = 3,
) -> list[tuple[float, list[Mode]]]:
    """Frequencies followed through a record: SSI-cov on sliding windows of ``window``
    samples advanced by ``step`` (§3.4.2 used 90-sample bins in SSI-CPAST). Returns
    (window centre time, modes) per window."""
    y = np.asarray(y, float)
    out = []
    for start in range(0, len(y) - window + 1, step):
        modes, _ = ssi_cov(
            y[start : start + window],
            fs_hz,
            block_rows=block_rows,
            max_order=max_order,
            min_poles=min_poles,
        )
        out.append(((start + window / 2) / fs_hz, modes))
    return out
