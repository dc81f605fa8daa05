"""What makes a structural model unsolvable, in the user's words: mass on a degree of
freedom that nothing stiffens, a rigid-body motion the supports allow, or a mechanism
inside the structure — each named with its node, its DOF and the fix that fits it."""

from __future__ import annotations

import numpy as np

from twin.structure.model import DOF_NAMES, FEModel
from twin.structure.modes import ModalBasis

#: A mode whose ω² is below this fraction of the stiffest DOF's k/m is a rigid-body motion
#: or a mechanism (the eigensolver's round-off, not a frequency).
RIGID_BODY_FRACTION = 1e-9
#: A zero-frequency mode whose motion a rigid-body motion explains to within this fraction
#: of its kinetic energy is the whole structure moving (the supports miss a DOF), else the
#: members deform without strain (a mechanism: an unbraced panel, a hinge chain).
RIGID_RESIDUAL = 0.01


def _node_name(model: FEModel, node: int) -> str:
    names = {i: n for n, i in model.node_names.items()}
    return names.get(node, f"#{node}")


def unstiffened_mass_problem(model: FEModel, k_mat, m_mat) -> str | None:
    """One line when a DOF that is not supported carries mass but no stiffness (it would
    fall, or swing, freely: a mechanism the eigensolver would silently drop), else None.

    Parameters
    ----------
    model : FEModel
        The model (for its supports and node names).
    k_mat, m_mat : sparse matrices
        Its assembled stiffness and mass.

    Returns
    -------
    str or None
    """
    fixed = np.zeros(model.n_dof, bool)
    for node, mask in model.supports.items():
        fixed[6 * node : 6 * node + 6] |= np.asarray(mask, bool)
    kd, md = np.abs(k_mat.diagonal()), m_mat.diagonal()
    scale = kd.max() if kd.size else 1.0
    loose = np.flatnonzero(~fixed & (kd <= 1e-12 * scale) & (md > 0))
    if not len(loose):
        return None
    node, dof = divmod(int(loose[0]), 6)
    name = DOF_NAMES[dof]
    translation = dof < 3
    why = (
        "bars carry load only along their axes, so nodes joined by bars alone have no "
        f"stiffness along {name} across them (a planar bar truss: none out of its plane)"
        if translation
        else "no member resists that rotation (bars have no bending stiffness)"
    )
    return (
        f"structure: {len(loose)} DOF(s) carry mass but nothing stiffens them, first node "
        f"{_node_name(model, node)!r} {name} — {why}: restrain {name} at each such node "
        f"(restrain = ['{name}']), brace the node with a member that resists {name}, or add "
        f"a spring (springs = {{{name} = …}})"
    )


def _rigid_residual(coords: np.ndarray, phi: np.ndarray, m6: np.ndarray) -> float:
    """Fraction of a mode's kinetic energy that no rigid-body motion of the whole model
    explains (node translations u = t + θ × (x − c) and rotations ψ = θ; weighted by the
    nodal masses and rotary inertias; least squares)."""
    c = np.average(coords, axis=0, weights=m6[:, :3].sum(axis=1) + 1e-300)
    blocks = []
    for r in coords - c:
        x, y, z = r
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        blocks.append(np.block([[np.eye(3), -skew], [np.zeros((3, 3)), np.eye(3)]]))
    w = np.sqrt(np.clip(m6.ravel(), 0.0, None))
    a = np.vstack(blocks) * w[:, None]
    b = phi * w
    total = float(b @ b)
    if total <= 0:
        return 1.0
    q, *_ = np.linalg.lstsq(a, b, rcond=None)
    res = b - a @ q
    return float(res @ res) / total


def rigid_body_problem(model: FEModel, basis: ModalBasis, k_mat, m_mat) -> str | None:
    """One line when the lowest mode of ``basis`` has ω² ≈ 0, else None: a rigid-body
    motion (the supports leave a DOF free: restrain it) or a mechanism inside the
    structure (members that move without straining: brace it).

    Parameters
    ----------
    model : FEModel
        The model.
    basis : ModalBasis
        Its lowest modes.
    k_mat, m_mat : sparse matrices
        Its assembled stiffness and mass.

    Returns
    -------
    str or None
    """
    kd, md = k_mat.diagonal(), m_mat.diagonal()
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = float(np.nanmax(np.where(md > 0, kd / md, np.nan)))
    zero = np.flatnonzero(basis.omega**2 < RIGID_BODY_FRACTION * scale)
    if not len(zero):
        return None
    phi = basis.shapes[:, zero[0]]
    energy = md.reshape(-1, 6) * phi.reshape(-1, 6) ** 2
    dof = DOF_NAMES[int(np.argmax(energy.sum(axis=0)))]
    count = f"{len(zero)} zero-frequency mode(s), the lowest mostly {dof}"
    if _rigid_residual(model.coords, phi, md.reshape(-1, 6)) < RIGID_RESIDUAL:
        return (
            f"structure: {count}, the whole structure moving: the supports leave it free "
            f"to move along {dof} — restrain {dof} at a support (node restrain = "
            f"['{dof}']) or add a spring"
        )
    node = _node_name(model, int(np.argmax(energy.sum(axis=1))))
    return (
        f"structure: {count}, a mechanism — the members let node {node!r} move without "
        "straining them (an unbraced panel or a chain of hinges): add a brace (a diagonal "
        "member) across it, make its joints rigid (kind = 'frame'), or add a spring"
    )
