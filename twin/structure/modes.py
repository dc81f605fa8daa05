"""Natural frequencies, mass-normalised mode shapes, mode kinds and modal damping."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from twin.structure.model import FEModel

KINDS = ("vertical", "lateral", "torsional", "axial", "local")


@dataclass(frozen=True)
class ModalBasis:
    """Modes of a model.

    Attributes
    ----------
    frequencies_hz : (n,) ndarray
        Natural frequencies, ascending.
    shapes : (n_dof, n) ndarray
        Mass-normalised mode shapes over all 6·N DOFs (Φᵀ M Φ = I; zero at supports).
    kinds : tuple of str
        "vertical", "lateral", "torsional", "axial" or "local" (member modes).
    damping_ratios : (n,) ndarray
        Modal damping ratio ζ of each mode.
    """

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    kinds: tuple[str, ...]
    damping_ratios: np.ndarray

    @property
    def omega(self) -> np.ndarray:
        return 2 * np.pi * self.frequencies_hz

    def first(self, kind: str) -> int:
        """Index of the lowest mode of ``kind``."""
        for i, k in enumerate(self.kinds):
            if k == kind:
                return i
        raise LookupError(f"no {kind} mode among the {len(self.kinds)} computed")

    def with_damping(self, ratios: np.ndarray) -> ModalBasis:
        return ModalBasis(self.frequencies_hz, self.shapes, self.kinds, np.asarray(ratios, float))


def fix_signs(vecs: np.ndarray) -> np.ndarray:
    """Mode shapes (columns) with a sign convention: the first component whose magnitude
    is within 1e-6 of the largest is positive. An eigensolver's signs are arbitrary and
    change between LAPACK builds; with this, the modal coordinates of a record are the
    same wherever it is simulated."""
    mag = np.abs(vecs)
    first = np.argmax(mag >= (1 - 1e-6) * mag.max(axis=0), axis=0)
    signs = np.sign(vecs[first, np.arange(vecs.shape[1])])
    return vecs * np.where(signs == 0, 1.0, signs)


def rayleigh_coefficients(f1_hz: float, zeta1: float, f2_hz: float, zeta2: float):
    """α, β of C = αM + βK giving ζ₁ at f₁ and ζ₂ at f₂ (ζ = α/(2ω) + βω/2)."""
    w1, w2 = 2 * np.pi * f1_hz, 2 * np.pi * f2_hz
    a = np.array([[1 / (2 * w1), w1 / 2], [1 / (2 * w2), w2 / 2]])
    alpha, beta = np.linalg.solve(a, [zeta1, zeta2])
    return float(alpha), float(beta)


def rayleigh_ratios(frequencies_hz: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """Modal damping ratios of Rayleigh damping."""
    w = 2 * np.pi * np.asarray(frequencies_hz, float)
    return alpha / (2 * w) + beta * w / 2


def classify_modes(model: FEModel, shapes: np.ndarray, m_diag: np.ndarray) -> tuple[str, ...]:
    """Kind of each mode from how its cross-sections move.

    Nodes are grouped into stations along the bridge axis (same z within 1 mm). Each
    station's motion is split into a mean lateral, vertical and axial translation and a
    rigid twist about its centroid; what is left is member-local motion. The rotary
    inertia of the nodes counts too: rotation about the lateral axis (rx) is vertical
    bending, about the vertical axis (ry) lateral bending, about the bridge axis (rz)
    twist — so a coarse mesh whose bending mode lives in the end rotations (a one-element
    span: no node translates) is not called "axial" from a trace of sliding. The kind is
    the part with the most kinetic energy (mass-weighted squares).
    """
    xyz = model.coords
    mass = m_diag.reshape(-1, 6)[:, :3].mean(axis=1)
    inertia = m_diag.reshape(-1, 6)[:, 3:5]  # rotary inertia about x and y
    spin = m_diag.reshape(-1, 6)[:, 5]  # rotary inertia about the bridge axis
    stations = np.round(xyz[:, 2], 3)
    kinds = []
    for phi in shapes.T:
        u = phi.reshape(-1, 6)[:, :3]
        energy = dict.fromkeys(KINDS, 0.0)
        rot = phi.reshape(-1, 6)[:, 3:]
        energy["torsional"] = float(spin @ rot[:, 2] ** 2)
        energy["vertical"] = float(inertia[:, 0] @ rot[:, 0] ** 2)
        energy["lateral"] = float(inertia[:, 1] @ rot[:, 1] ** 2)
        for s in np.unique(stations):
            idx = np.flatnonzero(stations == s)
            m = mass[idx]
            if m.sum() <= 0:
                continue
            w = m / m.sum()
            mean = w @ u[idx]
            cx, cy = w @ xyz[idx, 0], w @ xyz[idx, 1]
            dx, dy = xyz[idx, 0] - cx, xyz[idx, 1] - cy
            r2 = dx**2 + dy**2
            rel = u[idx] - mean
            theta = (m @ (dx * rel[:, 1] - dy * rel[:, 0]) / (m @ r2)) if m @ r2 > 0 else 0.0
            rigid = np.stack([-theta * dy, theta * dx], axis=1)
            energy["lateral"] += m.sum() * mean[0] ** 2
            energy["vertical"] += m.sum() * mean[1] ** 2
            energy["axial"] += m.sum() * mean[2] ** 2
            energy["torsional"] += theta**2 * (m @ r2)
            energy["local"] += m @ np.sum((rel[:, :2] - rigid) ** 2, axis=1) + m @ rel[:, 2] ** 2
        kinds.append(max(energy, key=energy.get))
    return tuple(kinds)


def modal_analysis(
    model: FEModel, n_modes: int = 20, damping_ratio: float = 0.02, *, matrices=None
) -> ModalBasis:
    """Lowest modes of a model: the generalised eigenproblem K φ = ω² M φ.

    Parameters
    ----------
    model : FEModel
        Nodes, members, masses, supports, springs.
    n_modes : int
        How many modes.
    damping_ratio : float
        Modal damping assigned to every mode.
    matrices : (K, M), optional
        ``model.assemble()``'s result, when the caller already has it.

    Returns
    -------
    ModalBasis
        Frequencies, mass-normalised shapes over the free DOFs and their kinds. Small
        models are solved densely (LAPACK); larger ones with the sparse shift-invert Lanczos
        solver (ARPACK, σ = 0).

    References
    ----------
    .. [1] R. B. Lehoucq, D. C. Sorensen and C. Yang, ARPACK Users' Guide, SIAM, 1998.
    """
    k_mat, m_mat = matrices if matrices is not None else model.assemble()
    free = model.free_dofs(k_mat)
    kf = k_mat[free][:, free]
    mf = m_mat[free][:, free]
    n = min(n_modes, len(free) - 1)
    if n < 1:
        raise ValueError("the model has no free degrees of freedom")
    if len(free) <= 3000:
        vals, vecs = sla.eigh(kf.toarray(), mf.toarray(), subset_by_index=[0, n - 1])
    else:
        vals, vecs = spla.eigsh(kf.tocsc(), k=n, M=mf.tocsc(), sigma=0.0, which="LM")
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
    vals = np.clip(vals, 0.0, None)
    norm = np.sqrt(np.einsum("ij,ij->j", vecs, mf @ vecs))
    vecs = fix_signs(vecs / norm)
    shapes = np.zeros((model.n_dof, n))
    shapes[free] = vecs
    freqs = np.sqrt(vals) / (2 * np.pi)
    kinds = classify_modes(model, shapes, m_mat.diagonal())
    return ModalBasis(freqs, shapes, kinds, np.full(n, float(damping_ratio)))
