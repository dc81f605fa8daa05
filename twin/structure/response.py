"""Dynamic response: modal superposition (exact discrete time) and Newmark integration.

Each mode obeys q̈ + 2ζω q̇ + ω² q = p(t) with p = Φᵀ F the modal force. With p linear
between samples (first-order hold) the state update over a step h is exact:
x_{k+1} = A x_k + B₀ p_k + B₁ p_{k+1}, x = (q, q̇), A = e^{Fh}. Written as a second-order
recursive filter it runs in compiled code (``scipy.signal.lfilter``) with no drift however
long the record.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.signal import lfilter, lfiltic

from twin.structure.model import FEModel


@dataclass(frozen=True)
class ExactStep:
    """Per-mode exact step matrices: A (n, 2, 2), B₀ and B₁ (n, 2)."""

    a: np.ndarray
    b0: np.ndarray
    b1: np.ndarray


def exact_step(omega: np.ndarray, zeta: np.ndarray, dt_s: float) -> ExactStep:
    """Exact first-order-hold discretisation of each modal oscillator.

    The augmented matrix exponential of (q, q̇, p, ṗ) over one step gives A = e^{Fh} and the
    input matrices of a force that ramps linearly between samples [1]_ (Van Loan's method).

    Parameters
    ----------
    omega : (n,) array_like
        Circular natural frequencies (rad/s).
    zeta : (n,) array_like or float
        Damping ratios.
    dt_s : float
        Step h.

    Returns
    -------
    ExactStep
        A (n, 2, 2), B₀ and B₁ (n, 2) with x_{k+1} = A x_k + B₀ p_k + B₁ p_{k+1}.

    References
    ----------
    .. [1] C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE
       Trans. Autom. Control 23(3), 395–404, 1978.
    .. [2] G. F. Franklin, J. D. Powell and M. L. Workman, Digital Control of Dynamic
       Systems, 3rd ed., Addison-Wesley, 1998, §6.3.2 (triangle-hold equivalent).
    """
    omega = np.atleast_1d(np.asarray(omega, float))
    zeta = np.broadcast_to(np.asarray(zeta, float), omega.shape)
    n = omega.size
    a = np.empty((n, 2, 2))
    b0 = np.empty((n, 2))
    b1 = np.empty((n, 2))
    for i in range(n):
        aug = np.zeros((4, 4))
        aug[0, 1] = 1.0
        aug[1, 0] = -(omega[i] ** 2)
        aug[1, 1] = -2 * zeta[i] * omega[i]
        aug[1, 2] = 1.0  # force enters the acceleration
        aug[2, 3] = 1.0  # the force ramps at a constant slope over the step
        e = sla.expm(aug * dt_s)
        a[i] = e[:2, :2]
        b1[i] = e[:2, 3] / dt_s
        b0[i] = e[:2, 2] - b1[i]
    return ExactStep(a, b0, b1)


def _filters(step: ExactStep, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """lfilter coefficients from p to q and to q̇ for mode i."""
    a, b0, b1 = step.a[i], step.b0[i], step.b1[i]
    den = np.array([1.0, -(a[0, 0] + a[1, 1]), a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]])
    num_q = np.array(
        [b1[0], b0[0] - a[1, 1] * b1[0] + a[0, 1] * b1[1], -a[1, 1] * b0[0] + a[0, 1] * b0[1]]
    )
    num_v = np.array(
        [b1[1], a[1, 0] * b1[0] + b0[1] - a[0, 0] * b1[1], a[1, 0] * b0[0] - a[0, 0] * b0[1]]
    )
    return num_q, num_v, den


def modal_response(
    omega: np.ndarray,
    zeta: np.ndarray,
    modal_force: np.ndarray,
    dt_s: float,
    *,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Modal coordinates and velocities for sampled modal forces (the exact scheme of
    :func:`exact_step`, run as a second-order recursive filter).

    Parameters
    ----------
    omega, zeta : (n,) array_like
        Circular natural frequencies (rad/s) and damping ratios.
    modal_force : (T, n) ndarray
        p_k = Φᵀ F(t_k) at t_k = k·dt (N per unit modal mass).
    dt_s : float
        Sample step.
    q0, v0 : (n,) array_like, optional
        Initial modal displacement and velocity (default at rest).

    Returns
    -------
    q, qdot : (T, n) ndarray
        Exact for a force linear between samples; no drift however long the record.

    References
    ----------
    .. [1] C. F. Van Loan, IEEE Trans. Autom. Control 23(3), 395–404, 1978.
    """
    p = np.asarray(modal_force, float)
    steps, n = p.shape
    step = exact_step(omega, zeta, dt_s)
    q = np.zeros((steps, n))
    v = np.zeros((steps, n))
    x0 = np.zeros((n, 2))
    if q0 is not None:
        x0[:, 0] = q0
    if v0 is not None:
        x0[:, 1] = v0
    q[0], v[0] = x0[:, 0], x0[:, 1]
    if steps == 1:
        return q, v
    x1 = np.einsum("nij,nj->ni", step.a, x0) + step.b0 * p[0][:, None] + step.b1 * p[1][:, None]
    q[1], v[1] = x1[:, 0], x1[:, 1]
    if steps == 2:
        return q, v
    for i in range(n):
        num_q, num_v, den = _filters(step, i)
        zq = lfiltic(num_q, den, [q[1, i], q[0, i]], [p[1, i], p[0, i]])
        zv = lfiltic(num_v, den, [v[1, i], v[0, i]], [p[1, i], p[0, i]])
        q[2:, i] = lfilter(num_q, den, p[2:, i], zi=zq)[0]
        v[2:, i] = lfilter(num_v, den, p[2:, i], zi=zv)[0]
    return q, v


def modal_response_loop(
    omega: np.ndarray, zeta: np.ndarray, modal_force: np.ndarray, dt_s: float
) -> np.ndarray:
    """The same exact scheme as a plain per-step Python loop (the benchmark's baseline)."""
    p = np.asarray(modal_force, float)
    step = exact_step(omega, zeta, dt_s)
    x = np.zeros((p.shape[1], 2))
    q = np.zeros_like(p)
    for k in range(1, p.shape[0]):
        x = (
            np.einsum("nij,nj->ni", step.a, x)
            + step.b0 * p[k - 1][:, None]
            + step.b1 * p[k][:, None]
        )
        q[k] = x[:, 0]
    return q


def newmark(
    k_mat: sp.spmatrix,
    m_mat: sp.spmatrix,
    c_mat: sp.spmatrix,
    force: np.ndarray,
    dt_s: float,
    *,
    beta: float = 0.25,
    gamma: float = 0.5,
) -> np.ndarray:
    """Direct Newmark-β integration of M ü + C u̇ + K u = F(t), starting at rest.

    Parameters
    ----------
    k_mat, m_mat, c_mat : sparse matrix
        Stiffness, mass and damping over the free DOFs.
    force : (T, n) ndarray
        Nodal forces at each step.
    dt_s : float
        Step.
    beta, gamma : float
        Newmark parameters; the default β = 1/4, γ = 1/2 (average acceleration) is
        unconditionally stable and second-order accurate.

    Returns
    -------
    (T, n) ndarray
        Displacements.

    References
    ----------
    .. [1] N. M. Newmark, "A method of computation for structural dynamics", J. Eng. Mech.
       Div. ASCE 85(EM3), 67–94, 1959.
    .. [2] A. K. Chopra, Dynamics of Structures, 5th ed., Pearson, 2017, §5.4.
    """
    f = np.asarray(force, float)
    steps, n = f.shape
    k_eff = (k_mat + gamma / (beta * dt_s) * c_mat + 1 / (beta * dt_s**2) * m_mat).tocsc()
    solve = spla.factorized(k_eff)
    u = np.zeros((steps, n))
    vel = np.zeros(n)
    acc = spla.spsolve(m_mat.tocsc(), f[0] - k_mat @ u[0] - c_mat @ vel)
    a1 = 1 / (beta * dt_s**2)
    a2 = 1 / (beta * dt_s)
    a3 = 1 / (2 * beta) - 1
    for k in range(1, steps):
        rhs = (
            f[k]
            + m_mat @ (a1 * u[k - 1] + a2 * vel + a3 * acc)
            + c_mat
            @ (
                gamma / (beta * dt_s) * u[k - 1]
                + (gamma / beta - 1) * vel
                + dt_s * (gamma / (2 * beta) - 1) * acc
            )
        )
        u[k] = solve(rhs)
        acc_new = a1 * (u[k] - u[k - 1]) - a2 * vel - a3 * acc
        vel = vel + dt_s * ((1 - gamma) * acc + gamma * acc_new)
        acc = acc_new
    return u


def static_displacement(model: FEModel, force: np.ndarray) -> np.ndarray:
    """Static displacements K u = F over all DOFs (zero at supports), F of length 6·N."""
    k_mat, _ = model.assemble()
    free = model.free_dofs(k_mat)
    u = np.zeros(model.n_dof)
    u[free] = spla.spsolve(k_mat[free][:, free].tocsc(), np.asarray(force, float)[free])
    return u
