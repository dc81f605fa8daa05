"""Element matrices: 3-D frame (Euler–Bernoulli or Timoshenko) and axial bar elements.

Pure functions returning dense 12×12 matrices in *global* coordinates for the DOF order
(u_x, u_y, u_z, θ_x, θ_y, θ_z) of node 1 then node 2.
"""

from __future__ import annotations

import numpy as np

from twin.structure.sections import Material, Section


def member_axes(p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotation (rows: local x, y, z in world terms) and length of a member.

    Local x runs from node 1 to node 2; local y is the world "up" (y) direction made
    perpendicular to x, or the bridge axis (world z) for vertical members; z = x × y.
    """
    d = np.asarray(p2, float) - np.asarray(p1, float)
    length = float(np.linalg.norm(d))
    if length == 0:
        raise ValueError("member of zero length")
    ex = d / length
    ref = np.array([0.0, 1.0, 0.0])
    if abs(ex @ ref) > 0.999:
        ref = np.array([0.0, 0.0, 1.0])
    ey = ref - (ref @ ex) * ex
    ey /= np.linalg.norm(ey)
    ez = np.cross(ex, ey)
    return np.stack([ex, ey, ez]), length


def _transform(rot: np.ndarray) -> np.ndarray:
    t = np.zeros((12, 12))
    for k in range(4):
        t[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = rot
    return t


def frame_stiffness_local(
    length_m: float,
    section: Section,
    material: Material,
    *,
    timoshenko: bool = False,
    axial_factor: float = 1.0,
) -> np.ndarray:
    """Local 12×12 stiffness of a prismatic space-frame member.

    Parameters
    ----------
    length_m : float
        Member length L.
    section, material : Section, Material
        A, I_y, I_z, J and E, G.
    timoshenko : bool
        Bending terms carry the shear parameter Φ = 12EI/(κGA L²) (κA the shear area);
        otherwise Φ = 0 (Euler–Bernoulli).
    axial_factor : float
        Scales EA, e.g. for slip in bolted end connections.

    Returns
    -------
    (12, 12) ndarray
        DOF order (u, v, w, θx, θy, θz) at node 1 then node 2, local axes.

    References
    ----------
    .. [1] J. S. Przemieniecki, Theory of Matrix Structural Analysis, McGraw-Hill, 1968,
       §5.6 (the space-frame element with shear deformation).
    .. [2] W. McGuire, R. H. Gallagher and R. D. Ziemian, Matrix Structural Analysis,
       2nd ed., Wiley, 2000, ch. 4.
    """
    e, g = material.youngs_modulus_pa, material.shear_modulus_pa
    a, iy, iz, j = section.area_m2, section.iy_m4, section.iz_m4, section.j_m4
    L = length_m
    phi_y = 12 * e * iz / (g * section.shear_area_y_m2 * L**2) if timoshenko else 0.0
    phi_z = 12 * e * iy / (g * section.shear_area_z_m2 * L**2) if timoshenko else 0.0
    k = np.zeros((12, 12))
    ax = axial_factor * e * a / L
    k[np.ix_([0, 6], [0, 6])] = ax * np.array([[1, -1], [-1, 1]])
    tor = g * j / L
    k[np.ix_([3, 9], [3, 9])] = tor * np.array([[1, -1], [-1, 1]])
    # bending in the local x–y plane: (u_y1, θ_z1, u_y2, θ_z2)
    c = e * iz / ((1 + phi_y) * L**3)
    k[np.ix_([1, 5, 7, 11], [1, 5, 7, 11])] = c * np.array(
        [
            [12, 6 * L, -12, 6 * L],
            [6 * L, (4 + phi_y) * L**2, -6 * L, (2 - phi_y) * L**2],
            [-12, -6 * L, 12, -6 * L],
            [6 * L, (2 - phi_y) * L**2, -6 * L, (4 + phi_y) * L**2],
        ]
    )
    # bending in the local x–z plane: (u_z1, θ_y1, u_z2, θ_y2)
    c = e * iy / ((1 + phi_z) * L**3)
    k[np.ix_([2, 4, 8, 10], [2, 4, 8, 10])] = c * np.array(
        [
            [12, -6 * L, -12, -6 * L],
            [-6 * L, (4 + phi_z) * L**2, 6 * L, (2 - phi_z) * L**2],
            [-12, 6 * L, 12, 6 * L],
            [-6 * L, (2 - phi_z) * L**2, 6 * L, (4 + phi_z) * L**2],
        ]
    )
    return k


def frame_mass_local(
    length_m: float, mass_per_m: float, polar_inertia_per_m: float, *, lumped: bool = False
) -> np.ndarray:
    """Local 12×12 mass of a frame member: consistent (cubic shape functions) or lumped.

    Parameters
    ----------
    length_m : float
        Member length L.
    mass_per_m : float
        Mass per length m̄.
    polar_inertia_per_m : float
        ρ(I_y + I_z), the rotary inertia per length about the member axis.
    lumped : bool
        HRZ lumping: half the mass on each node's translations and mL²/78 on the bending
        rotations; otherwise the consistent matrix.

    Returns
    -------
    (12, 12) ndarray

    References
    ----------
    .. [1] J. S. Przemieniecki, Theory of Matrix Structural Analysis, 1968, §11.
    .. [2] E. Hinton, T. Rock and O. C. Zienkiewicz, "A note on mass lumping and related
       processes in the finite element method", Earthq. Eng. Struct. Dyn. 4, 245–249, 1976.
    """
    L, m = length_m, mass_per_m * length_m
    ip = polar_inertia_per_m * L
    out = np.zeros((12, 12))
    if lumped:
        diag = np.zeros(12)
        diag[[0, 1, 2, 6, 7, 8]] = m / 2
        diag[[3, 9]] = ip / 2
        diag[[4, 5, 10, 11]] = m * L**2 / 78
        return np.diag(diag)
    out[np.ix_([0, 6], [0, 6])] = m / 6 * np.array([[2, 1], [1, 2]])
    out[np.ix_([3, 9], [3, 9])] = ip / 6 * np.array([[2, 1], [1, 2]])
    bxy = (
        m
        / 420
        * np.array(
            [
                [156, 22 * L, 54, -13 * L],
                [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                [54, 13 * L, 156, -22 * L],
                [-13 * L, -3 * L**2, -22 * L, 4 * L**2],
            ]
        )
    )
    out[np.ix_([1, 5, 7, 11], [1, 5, 7, 11])] = bxy
    sign = np.array([1, -1, 1, -1])
    out[np.ix_([2, 4, 8, 10], [2, 4, 8, 10])] = bxy * np.outer(sign, sign)
    return out


def frame_element(
    p1: np.ndarray,
    p2: np.ndarray,
    section: Section,
    material: Material,
    *,
    mass_per_m: float | None = None,
    lumped: bool = False,
    timoshenko: bool = False,
    axial_factor: float = 1.0,
    polar_inertia_per_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Global stiffness and mass (12×12 each) of a space-frame member from p1 to p2.

    Parameters
    ----------
    p1, p2 : (3,) ndarray
        End nodes in world coordinates.
    section, material : Section, Material
        Cross-section and material.
    mass_per_m : float, optional
        Mass per length (default ρA).
    lumped, timoshenko : bool
        See :func:`frame_mass_local` and :func:`frame_stiffness_local`.
    axial_factor : float
        Scales EA.
    polar_inertia_per_m : float, optional
        Rotary inertia about the member axis, kg·m²/m (a section with a deck or ballast
        off its axis); default ρ(I_y + I_z) scaled by ``mass_per_m`` / ρA.

    Returns
    -------
    k, m : (12, 12) ndarray
        Tᵀ k_local T and Tᵀ m_local T with T the block rotation of :func:`member_axes`.

    References
    ----------
    .. [1] W. McGuire, R. H. Gallagher and R. D. Ziemian, Matrix Structural Analysis,
       2nd ed., 2000, §5.2 (transformation to global axes).
    """
    rot, length = member_axes(p1, p2)
    t = _transform(rot)
    k_loc = frame_stiffness_local(
        length, section, material, timoshenko=timoshenko, axial_factor=axial_factor
    )
    k = t.T @ k_loc @ t
    mpl = material.density_kg_m3 * section.area_m2 if mass_per_m is None else mass_per_m
    scale = mpl / (material.density_kg_m3 * section.area_m2) if section.area_m2 else 0.0
    ip = material.density_kg_m3 * (section.iy_m4 + section.iz_m4) * scale
    if polar_inertia_per_m is not None:
        ip = polar_inertia_per_m
    m = t.T @ frame_mass_local(length, mpl, ip, lumped=lumped) @ t
    return k, m


def bar_element(
    p1: np.ndarray,
    p2: np.ndarray,
    section: Section,
    material: Material,
    *,
    mass_per_m: float | None = None,
    lumped: bool = False,
    axial_factor: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Global stiffness and mass (12×12) of a pin-ended axial bar (translations only).

    Parameters
    ----------
    p1, p2 : (3,) ndarray
        End nodes in world coordinates.
    section, material : Section, Material
        Area and Young's modulus (and density for the mass).
    mass_per_m : float, optional
        Mass per length (default ρA).
    lumped : bool
        Half the mass on each end; otherwise the consistent bar mass.
    axial_factor : float
        Scales EA.

    Returns
    -------
    k, m : (12, 12) ndarray
        Rotational DOFs carry nothing.
    """
    rot, length = member_axes(p1, p2)
    ex = rot[0]
    ea = axial_factor * material.youngs_modulus_pa * section.area_m2
    kb = ea / length * np.outer(ex, ex)
    k = np.zeros((12, 12))
    tr = [0, 1, 2], [6, 7, 8]
    for i, a in enumerate(tr):
        for jj, b in enumerate(tr):
            k[np.ix_(a, b)] = kb if i == jj else -kb
    mpl = material.density_kg_m3 * section.area_m2 if mass_per_m is None else mass_per_m
    m_tot = mpl * length
    m = np.zeros((12, 12))
    eye = np.eye(3)
    if lumped:
        m[np.ix_(tr[0], tr[0])] = m[np.ix_(tr[1], tr[1])] = m_tot / 2 * eye
    else:
        m[np.ix_(tr[0], tr[0])] = m[np.ix_(tr[1], tr[1])] = m_tot / 3 * eye
        m[np.ix_(tr[0], tr[1])] = m[np.ix_(tr[1], tr[0])] = m_tot / 6 * eye
    return k, m
