"""Natural frequencies, mass-normalised mode shapes, mode kinds and modal damping."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from twin.structure.model import FEModel

KINDS = (
    "vertical",
    "lateral",
    "torsional",
    "axial",
    "local",
    "bending about x",
    "bending about z",
)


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
        "vertical", "lateral", "torsional", "axial" or "local" (member modes); a vertical
        structure (a tower) bends "bending about x" / "bending about z" instead of
        vertical / lateral (:func:`structure_axes`).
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


def structure_axes(coords: np.ndarray) -> tuple[int, dict[int, str]]:
    """The structure's own long axis (the world axis of its largest extent) and the name of
    bending that translates along each of the two others.

    A horizontal structure (a deck along z, or along x) bends "vertical" (along world y)
    and "lateral" (the other horizontal axis); a vertical one (a tower, a pylon) bends
    "bending about x" (translating along z) and "bending about z" (along x).

    Parameters
    ----------
    coords : (N, 3) ndarray
        Node positions (world).

    Returns
    -------
    axis : int
        0, 1 or 2 (x, y, z).
    bending : dict
        Transverse world axis → kind name.
    """
    axis = int(np.argmax(np.ptp(coords, axis=0))) if len(coords) else 2
    if axis == 1:
        return axis, {0: "bending about z", 2: "bending about x"}
    return axis, {1: "vertical", 2 - axis: "lateral"}


def classify_modes(model: FEModel, shapes: np.ndarray, m_diag: np.ndarray) -> tuple[str, ...]:
    """Kind of each mode from how its cross-sections move, in the structure's own axes.

    Nodes are grouped into stations along the structure's long axis (same coordinate
    within 1 mm; :func:`structure_axes`). Each station's motion is split into a mean
    translation along each transverse axis (bending: "vertical"/"lateral" for a deck,
    "bending about x/z" for a tower), along the long axis ("axial") and a rigid twist
    about its centroid ("torsional"); what is left is member-local motion. The rotary
    inertia of the nodes counts too: rotation about a transverse axis is bending along
    the other one, about the long axis twist — so a coarse mesh whose bending mode lives in
    the end rotations (a one-element span: no node translates) is not called "axial" from
    a trace of sliding. The kind is the part with the most kinetic energy (mass-weighted
    squares).
    """
    xyz = model.coords
    axis, bending = structure_axes(xyz)
    t1, t2 = sorted(bending)
    m6 = m_diag.reshape(-1, 6)
    mass = m6[:, :3].mean(axis=1)
    stations = np.round(xyz[:, axis], 3)
    groups = [np.flatnonzero(stations == s) for s in np.unique(stations)]
    n_modes = shapes.shape[1]
    modes = shapes.reshape(-1, 6, n_modes)  # every mode at once: (node, DOF, mode)
    u, rot = modes[:, :3, :], modes[:, 3:, :]
    energy = {k: np.zeros(n_modes) for k in KINDS}
    energy["torsional"] = m6[:, 3 + axis] @ rot[:, axis] ** 2
    energy[bending[t2]] += m6[:, 3 + t1] @ rot[:, t1] ** 2
    energy[bending[t1]] += m6[:, 3 + t2] @ rot[:, t2] ** 2
    for idx in groups:
        m = mass[idx]
        total = m.sum()
        if total <= 0:
            continue
        mean = np.einsum("i,ijk->jk", m / total, u[idx])  # (axis, mode)
        d = xyz[idx] - (m / total) @ xyz[idx]
        r2 = d[:, t1] ** 2 + d[:, t2] ** 2
        rel = u[idx] - mean[None]
        twist = m @ (d[:, t1, None] * rel[:, t2] - d[:, t2, None] * rel[:, t1])
        inertia = m @ r2
        theta = twist / inertia if inertia > 0 else np.zeros(n_modes)
        rigid = np.zeros_like(rel)
        rigid[:, t1], rigid[:, t2] = -theta * d[:, t2, None], theta * d[:, t1, None]
        for t in (t1, t2):
            energy[bending[t]] += total * mean[t] ** 2
        energy["axial"] += total * mean[axis] ** 2
        energy["torsional"] += theta**2 * inertia
        energy["local"] += m @ np.sum((rel - rigid) ** 2, axis=1)
    # the part with the most energy, the first of KINDS on a tie (as max() over the dict)
    table = np.stack([energy[k] for k in KINDS])
    return tuple(KINDS[i] for i in np.argmax(table, axis=0))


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
    if not len(free):
        raise ValueError("the model has no free degrees of freedom")
    n = min(n_modes, len(free))  # a dense solve gives all of them; ARPACK fewer than n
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
