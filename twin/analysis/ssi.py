"""Covariance-driven stochastic subspace identification (SSI-cov) with stabilisation.

Output covariances R_i = E[y_{k+i} y_kᵀ] fill a block Toeplitz matrix whose SVD gives the
observability matrix; the state matrix A and output matrix C at each model order yield
poles (frequency, damping) and mode shapes. Stable poles — consistent across successive
orders in frequency, damping and MAC — are clustered into modes.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from statistics import median
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from twin.analysis.mac import mac
from twin.errors import TwinError

#: Fewest stable poles (of different model orders) that make a cluster a mode.
MIN_CLUSTER_POLES = 5


class Pole(NamedTuple):
    """One pole of the order-``order`` model (a tuple: thousands are made per record)."""

    order: int
    frequency_hz: float
    damping_ratio: float
    shape: np.ndarray  # complex (channels,)
    stable: bool = False


@dataclass(frozen=True)
class Mode:
    """An identified mode: the median of a cluster of stable poles, with its spread.

    ``mpc`` is the modal phase collinearity of the complex shape (1 for a real, normal
    mode; Pappa, Elliott & Schenk 1993), ``mpd_deg`` its mean phase deviation from the
    best straight line through the complex components. ``orders`` is how many model
    orders were tried, so ``poles / orders`` is the fraction of them that found it.
    """

    frequency_hz: float
    damping_ratio: float
    shape: np.ndarray  # real, normalised to unit maximum
    poles: int  # how many stable poles support it
    frequency_std_hz: float = float("nan")
    damping_std: float = float("nan")
    mpc: float = float("nan")
    mpd_deg: float = float("nan")
    orders: int = 0
    complex_shape: np.ndarray | None = None  # the phase-aligned mean, before taking Re


def modal_phase_collinearity(shape: np.ndarray) -> tuple[float, float]:
    """MPC and mean phase deviation (degrees) of a complex mode shape.

    Parameters
    ----------
    shape : (n,) complex ndarray
        Mode shape.

    Returns
    -------
    mpc : float
        ((λ₁ − λ₂)/(λ₁ + λ₂))², λ the eigenvalues of the 2 × 2 covariance of the real and
        imaginary parts: 1 when every component has the same phase (mod 180°).
    mpd_deg : float
        Magnitude-weighted mean angle between each component and the principal direction.

    References
    ----------
    .. [1] R. S. Pappa, K. B. Elliott and A. Schenk, "Consistent-mode indicator for the
       eigensystem realization algorithm", J. Guid. Control Dyn. 16(5), 852–858, 1993.
    .. [2] E. Reynders, J. Houbrechts and G. De Roeck, "Fully automated (operational)
       modal analysis", Mech. Syst. Signal Process. 29, 228–250, 2012 (MPD, §3).
    """
    z = np.asarray(shape, complex).ravel()
    xy = np.stack([z.real, z.imag])
    cov = xy @ xy.T
    lam, vec = np.linalg.eigh(cov)
    total = lam.sum()
    if total <= 0:
        return 0.0, 90.0
    mpc = float(((lam[1] - lam[0]) / total) ** 2)
    direction = vec[:, 1]
    mag = np.abs(z)
    cosang = np.abs(direction @ xy) / np.where(mag > 0, mag, 1.0)
    mpd = float(np.degrees(np.sum(mag * np.arccos(np.clip(cosang, 0.0, 1.0))) / mag.sum()))
    return mpc, mpd


def output_covariances(y: np.ndarray, lags: int) -> np.ndarray:
    """Unbiased output covariances R_i = Σ_k y_{k+i} y_kᵀ / (N − i), i = 0 … lags − 1, as a
    (lags, l, l) array."""
    y = np.asarray(y, float)
    n = y.shape[0]
    return np.stack([y[i:].T @ y[: n - i] / (n - i) for i in range(lags)])


def block_toeplitz(y: np.ndarray, block_rows: int) -> np.ndarray:
    """The (b·l × b·l) block Toeplitz matrix of output covariances R_1 … R_{2b−1}:
    block (r, c) is R_{b + r − c}."""
    y = np.asarray(y, float)
    y = y - y.mean(axis=0)
    n, ch = y.shape
    b = block_rows
    if n <= 2 * b:
        raise TwinError(
            f"{n} samples are too few for {b} block rows (SSI needs more than {2 * b}): "
            "a longer record or fewer --block-rows"
        )
    cov = output_covariances(y, 2 * b)
    lag = b + np.arange(b)[:, None] - np.arange(b)[None, :]
    return cov[lag].transpose(0, 2, 1, 3).reshape(b * ch, b * ch)


def leading_singular(t: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` leading left singular vectors and values of ``t``, to working accuracy.

    The top ``k`` eigenvectors of the Gram matrix t·tᵀ in single precision (LAPACK
    ``syevr`` on that subset only: a third of a full SVD's time), then one Rayleigh–Ritz
    step in double precision on t itself (an SVD of Qᵀt for Q the orthonormalised
    eigenvectors), which gives the singular values and vectors in double precision. On an
    18-channel record whose noise is 3× its signal the vectors agree with a full SVD to
    under 0.01° of principal angle at every order up to 60 (tests/test_credible.py),
    where a randomised range finder with two power iterations drifted by 88° at order 40.

    Parameters
    ----------
    t : (m, n) ndarray
        The block Toeplitz matrix.
    k : int
        How many singular triplets.

    Returns
    -------
    u : (m, k) ndarray
        Left singular vectors, by decreasing singular value.
    s : (k,) ndarray
        Singular values.
    """
    m = t.shape[0]
    k = min(k, m, t.shape[1])
    t32 = t.astype(np.float32)
    _, v = sla.eigh(
        t32 @ t32.T,
        subset_by_index=[m - k, m - 1],
        driver="evr",
        overwrite_a=True,
        check_finite=False,
    )
    q, _ = np.linalg.qr(t @ (t.T @ v.astype(float)))
    # SVD of the k × n matrix qᵀt through its QR: qᵀt = Rᵀ Q₂ᵀ, so its left singular
    # vectors are those of the small k × k Rᵀ
    _, r = np.linalg.qr((q.T @ t).T)
    ub, s, _ = np.linalg.svd(r.T)
    return q @ ub, s


#: Threads for the per-order eigenproblems.
EIG_THREADS = 2


def single_threaded_blas():
    """Context manager limiting BLAS/LAPACK to one thread. SSI's matrices are small
    (720 × 720 Gram, 60 × 60 eigenproblems): on this 2-core machine OpenBLAS's threads
    cost more than they give (benchmarks/bench_ssi.py)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1, user_api="blas")


def ssi_poles(
    y: np.ndarray, fs_hz: float, *, block_rows: int = 40, max_order: int = 60, order_step: int = 2
) -> list[list[Pole]]:
    """Poles at every model order 2, 4, … ``max_order`` (BLAS on one thread).

    One SVD serves all orders, and so does one QR of the shifted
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
    # orders beyond the numerical rank of the covariances (channels that repeat each
    # other, a record of fewer modes than states) carry no information
    max_order = min(max_order, int((s > s[0] * 1e-12).sum()) if s[0] > 0 else 0)
    if max_order < order_step:
        raise TwinError("the record carries no signal to identify (its covariances vanish)")
    # the shifted observability matrix has (block_rows − 1)·channels rows: no model order
    # beyond that can be solved for (one channel, 40 block rows: order ≤ 39)
    max_order = min(max_order, (block_rows - 1) * ch)
    if max_order < order_step:
        raise TwinError(
            f"{ch} channel(s) and {block_rows} block rows allow no model order ≥ {order_step}: "
            "more block rows or more channels"
        )
    u, s = u[:, :max_order], s[:max_order]
    root = np.sqrt(s)
    q, r = np.linalg.qr(u[:-ch])
    # R is upper triangular, so the leading n×n block of R⁻¹ is (R_n)⁻¹
    r_inv = sla.solve_triangular(r, np.eye(r.shape[0]))
    m = q.T @ (u[ch:] * root)  # Qᵀ O_down; its leading n×n block is Q_nᵀ O_down,n
    orders = list(range(order_step, max_order + 1, order_step))

    def physical_poles(order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frequencies, damping ratios and shapes of the order's physical poles (one of
        each conjugate pair, 0 < ζ < 0.5, below Nyquist), by frequency."""
        a = (r_inv[:order, :order] @ m[:order, :order]) / root[:order, None]
        lam, vec = np.linalg.eig(a)
        sc = np.log(lam.astype(complex)) * fs_hz
        freq = np.abs(sc) / (2 * np.pi)
        zeta = -sc.real / np.abs(sc)
        keep = np.flatnonzero(
            (lam.imag > 0) & (zeta > 0) & (zeta < 0.5) & (freq > 0) & (freq < fs_hz / 2)
        )
        keep = keep[np.argsort(freq[keep], kind="stable")]
        shapes = (u[:ch, :order] * root[:order]) @ vec[:, keep]
        return freq[keep], zeta[keep], shapes

    # LAPACK releases the GIL: two threads share the 30 small eigenproblems (BLAS itself
    # stays on one thread), 14 → 9 ms here
    with ThreadPoolExecutor(EIG_THREADS) as pool:
        found = list(pool.map(physical_poles, orders))
    out = []
    for order, (freq, zeta, shapes) in zip(orders, found, strict=True):
        out.append(
            [
                Pole(order, f, z, shapes[:, k])
                for k, (f, z) in enumerate(zip(freq.tolist(), zeta.tolist(), strict=True))
            ]
        )
    return out


def _pole_arrays(poles: list[Pole]) -> tuple[np.ndarray, ...]:
    """Frequencies, damping ratios, shapes and squared shape norms of one order's poles."""
    if not poles:
        e = np.empty(0)
        return e, e, np.empty((0, 0), complex), e
    f = np.array([p.frequency_hz for p in poles])
    z = np.array([p.damping_ratio for p in poles])
    sh = np.stack([p.shape for p in poles])
    return f, z, sh, np.einsum("ij,ij->i", sh.conj(), sh).real


def stabilise(
    poles_by_order: list[list[Pole]],
    *,
    df: float = 0.01,
    dz: float = 0.05,
    dmac: float = 0.02,
    duration_s: float | None = None,
) -> list[list[Pole]]:
    """Mark poles stable when the previous order has a pole close in frequency, damping and
    shape.

    Parameters
    ----------
    poles_by_order : list of list of Pole
        Poles at increasing model orders.
    df, dz : float
        Largest relative change of frequency and of damping ratio (where ``duration_s``
        is not given).
    dmac : float
        Largest 1 − MAC between the two poles' shapes.
    duration_s : float, optional
        The record's length: the changes allowed are then each pole's own
        (:func:`au_tolerances`, from its frequency and damping).

    Returns
    -------
    list of list of Pole
        The same poles, ``stable`` set.

    References
    ----------
    .. [1] B. Peeters and G. De Roeck, Mech. Syst. Signal Process. 13(6), 855–878, 1999
       (the stabilisation diagram, §4).
    """
    arrays = [_pole_arrays(ps) for ps in poles_by_order]
    out = [poles_by_order[0]]
    for (f0, z0, b, nb), (f1, z1, a, na), cur in zip(
        arrays[:-1], arrays[1:], poles_by_order[1:], strict=True
    ):
        if not len(f0) or not len(f1):
            out.append(list(cur))
            continue
        macs = np.abs(a.conj() @ b.T) ** 2 / np.maximum(np.outer(na, nb), 1e-300)
        if duration_s is None:
            tol_f, tol_z = np.full(len(f1), df), np.full(len(f1), dz)
        else:
            tol_f, tol_z = au_tolerances(f1, z1, duration_s)
        close = (np.abs(f1[:, None] - f0) <= tol_f[:, None] * f1[:, None]) & (
            np.abs(z1[:, None] - z0) <= tol_z[:, None] * z1[:, None]
        )
        ok = (close & (macs >= 1 - dmac)).any(axis=1)
        out.append([Pole(p[0], p[1], p[2], p[3], k) for p, k in zip(cur, ok.tolist(), strict=True)])
    return out


#: Consecutive orders' poles of one mode may differ by this many standard deviations of
#: the record's own uncertainty (Au's uncertainty law, :func:`au_tolerances`) ... (1, 1.25,
#: 1.5 and 2 were tried on experiments/oma_hard_cases.py's seeds 0–9: 1 lost a 4 %-damped
#: mode of a 10 s record, 2 let a forced record's noise stabilise — 7 spurious modes in
#: 10 runs against 2; seeds 10–29 then checked the choice, docs/analysis.md)
STABILITY_SIGMAS = 1.5
#: ... within these bounds on the relative change of frequency and of damping ratio (the
#: upper frequency bound and the lower damping bound are the fixed criteria of old).
FREQUENCY_TOLERANCE = (0.002, 0.01)
DAMPING_TOLERANCE = (0.05, 0.2)


def au_tolerances(
    frequency_hz: np.ndarray, damping: np.ndarray, duration_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Relative changes of frequency and damping that consecutive model orders' poles of
    one mode may show: :data:`STABILITY_SIGMAS` × the coefficients of variation that Au's
    uncertainty law gives an ambient record of ``duration_s`` (high signal-to-noise,
    well-separated modes): σ_f/f = (ζ / (2π f T))^½ and σ_ζ/ζ = (1 / (2π ζ f T))^½,
    bounded by :data:`FREQUENCY_TOLERANCE` and :data:`DAMPING_TOLERANCE`.

    A short record's poles wander with its own uncertainty (10 s of a 2 %-damped 9.8 Hz
    mode: σ_ζ/ζ ≈ 0.9, where a fixed 5 % left it stable at 7 of 30 orders); a long
    record's spurious poles wander more than its real modes may (60 s: σ_f/f ≈ 0.1 % at
    46 Hz, where spurious clusters spread 0.4–0.8 %).

    References
    ----------
    .. [1] S.-K. Au, "Uncertainty law in ambient modal identification — Part I: Theory",
       Mech. Syst. Signal Process. 48, 15–33, 2014.
    """
    f = np.maximum(np.asarray(frequency_hz, float), 1e-9)
    z = np.clip(np.asarray(damping, float), 1e-4, 0.5)
    cycles = 2 * np.pi * f * duration_s
    tol_f = np.clip(STABILITY_SIGMAS * np.sqrt(z / cycles), *FREQUENCY_TOLERANCE)
    tol_z = np.clip(STABILITY_SIGMAS * np.sqrt(1 / (z * cycles)), *DAMPING_TOLERANCE)
    return tol_f, tol_z


def cluster_modes(
    poles_by_order: list[list[Pole]],
    *,
    tolerance: float = 0.01,
    min_mac: float = 0.8,
    min_poles: int = MIN_CLUSTER_POLES,
) -> list[Mode]:
    """Group stable poles that agree in frequency *and* shape into modes.

    Poles are taken by frequency; each joins the cluster whose median frequency lies
    within ``tolerance`` and whose reference shape has the highest MAC (at least
    ``min_mac``) with it, else starts a cluster of its own. Two modes close in frequency
    but different in shape (a vertical and a lateral bending mode) stay apart.

    Parameters
    ----------
    poles_by_order : list of list of Pole
        The stabilisation diagram.
    tolerance : float
        Largest relative frequency difference to a cluster's median.
    min_mac : float
        Smallest MAC between a pole and the cluster's first pole.
    min_poles : int
        Fewest stable poles a cluster needs.

    Returns
    -------
    list of Mode
        Median frequency and damping, spread, mean phase-aligned shape, MPC and MPD of
        each cluster, by frequency.
    """
    stable = sorted(
        (p for ps in poles_by_order for p in ps if p.stable), key=lambda p: p.frequency_hz
    )
    groups: list[list[Pole]] = []
    centres: list[float] = []  # running mean frequency of each group
    for p in stable:
        best, best_mac = None, min_mac
        for g in range(max(len(groups) - 8, 0), len(groups)):
            if abs(p.frequency_hz / centres[g] - 1) <= tolerance:
                m = mac(p.shape, groups[g][0].shape)
                if m >= best_mac:
                    best, best_mac = g, m
        if best is None:
            groups.append([p])
            centres.append(p.frequency_hz)
        else:
            groups[best].append(p)
            centres[best] += (p.frequency_hz - centres[best]) / len(groups[best])
    groups = _merge_split(groups, 2 * tolerance, 0.9)
    orders = len(poles_by_order)
    return sorted(
        (_summarise(g, orders) for g in groups if len(g) >= min_poles),
        key=lambda m: m.frequency_hz,
    )


def _merge_split(groups: list[list[Pole]], tolerance: float, min_mac: float) -> list[list[Pole]]:
    """Join clusters of one mode that the order-by-order scatter split in two: medians
    within ``tolerance`` and shapes with MAC ≥ ``min_mac``."""
    out: list[tuple[float, list[Pole]]] = []
    keyed = sorted(
        ((median(p.frequency_hz for p in g), g) for g in groups if len(g) > 1), key=lambda t: t[0]
    )
    for f, g in keyed:
        for fh, h in out[-3:]:
            if (
                abs(f / fh - 1) <= tolerance
                and mac(g[len(g) // 2].shape, h[len(h) // 2].shape) >= min_mac
            ):
                h.extend(g)
                break
        else:
            out.append((f, list(g)))
    return [g for _, g in out]


def _summarise(group: list[Pole], orders: int) -> Mode:
    """Median, spread and phase-aligned mean shape of one cluster of poles."""
    ref = group[len(group) // 2].shape
    shapes = []
    for p in group:  # align phases before averaging
        ph = np.vdot(ref, p.shape)
        shapes.append(p.shape * np.conj(ph) / abs(ph) if ph != 0 else p.shape)
    shape = np.mean(shapes, axis=0)
    mpc, mpd = modal_phase_collinearity(shape)
    real = np.real(shape * np.exp(-1j * np.angle(shape[np.argmax(np.abs(shape))])))
    real = real / np.abs(real).max()
    freqs = np.array([p.frequency_hz for p in group])
    zetas = np.array([p.damping_ratio for p in group])
    return Mode(
        frequency_hz=float(np.median(freqs)),
        damping_ratio=float(np.median(zetas)),
        shape=real,
        poles=len(group),
        frequency_std_hz=float(freqs.std(ddof=1)) if len(group) > 1 else 0.0,
        damping_std=float(zetas.std(ddof=1)) if len(group) > 1 else 0.0,
        mpc=mpc,
        mpd_deg=mpd,
        orders=orders,
        complex_shape=shape,
    )


def ssi_cov(
    y: np.ndarray,
    fs_hz: float,
    *,
    block_rows: int = 40,
    max_order: int = 60,
    min_poles: int = MIN_CLUSTER_POLES,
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
    poles = stabilise(
        ssi_poles(y, fs_hz, block_rows=block_rows, max_order=max_order),
        duration_s=len(y) / fs_hz,
    )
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
