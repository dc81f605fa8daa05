"""Build the finite-element model and modes of a scene's structure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.scene.modal_file import read_modal_file
from twin.scene.models import Scene, Structure
from twin.scene.structure_models import GIRDER_FLANGES_M
from twin.structure import sections as S
from twin.structure.generators import TrussOptions, plate_girder, warren_truss
from twin.structure.mechanisms import rigid_body_problem, unstiffened_mass_problem
from twin.structure.model import DOF_NAMES, SUPPORTS, FEModel
from twin.structure.modes import (
    ModalBasis,
    classify_modes,
    modal_analysis,
    rayleigh_coefficients,
    rayleigh_ratios,
)

_SHAPES = {
    "rectangle": S.rectangle,
    "flat_bar": S.flat_bar,
    "hollow_rectangle": S.hollow_rectangle,
    "angle": S.angle,
    "i_girder": S.i_girder,
}


#: What a generic section must give (its shear areas default to its area).
GENERIC_KEYS = ("area_m2", "iy_m4", "iz_m4", "j_m4")


def _materials(st: Structure) -> dict[str, S.Material]:
    """The built-in materials and the scene's own (which may shadow them)."""
    mats = dict(S.MATERIALS)
    for m in st.materials:
        mats[m.name] = S.Material(m.name, m.youngs_modulus_pa, m.shear_modulus, m.density_kg_m3)
    return mats


def _sections(st: Structure) -> dict[str, S.Section]:
    """The scene's sections; a generic one's shear areas default to its area (they only
    matter for Timoshenko beams)."""
    secs = {}
    for i, sec in enumerate(st.sections):
        try:
            if sec.shape == "generic":
                dims = dict(sec.dims_m)
                missing = [k for k in GENERIC_KEYS if k not in dims]
                if missing:
                    raise TwinError(
                        f"structure.sections[{i}].dims_m: a generic section needs "
                        f"{', '.join(GENERIC_KEYS)} (missing {', '.join(missing)})"
                    )
                for key in ("shear_area_y_m2", "shear_area_z_m2"):
                    dims.setdefault(key, dims.get("area_m2", 0.0))
                secs[sec.name] = S.Section(sec.name, **dims)
            else:
                secs[sec.name] = _SHAPES[sec.shape](**sec.dims_m, name=sec.name)
        except TypeError as exc:
            raise TwinError(f"structure.sections[{i}].dims_m: {exc}") from None
    return secs


def _custom(st: Structure) -> FEModel:
    """The user's nodes, sections, materials and members; a member of k segments gets
    inner nodes named "N1-N2/1" … "N1-N2/(k−1)"."""
    model = FEModel(name="custom", lumped=st.mass_model == "lumped")
    for n in st.nodes:
        idx = model.add_node(n.xyz_m, n.name)
        mask = np.array(SUPPORTS[n.support], bool)
        mask[[DOF_NAMES.index(d) for d in n.restrain]] = True
        if mask.any():
            model.support(idx, tuple(bool(v) for v in mask))
        for dof, stiffness in n.springs.items():
            model.add_spring(idx, DOF_NAMES.index(dof), stiffness)
        if n.mass_kg:
            model.add_mass(idx, n.mass_kg)
    secs, mats = _sections(st), _materials(st)
    for i, mb in enumerate(st.members):
        a, b = model.node(mb.n1), model.node(mb.n2)
        if a == b or np.allclose(model.coords[a], model.coords[b]):
            raise TwinError(f"structure.members[{i}]: its two nodes are at the same place")
        mat, sec = mats[mb.material], secs[mb.section]
        line, extra = None, {}
        if mb.added_mass_kg_per_m:
            line = mat.density_kg_m3 * sec.area_m2 + mb.added_mass_kg_per_m
        if mb.added_rotary_inertia_kg_m is not None:  # the section's own plus the user's
            own = mat.density_kg_m3 * (sec.iy_m4 + sec.iz_m4)
            extra["polar_inertia_per_m"] = own + mb.added_rotary_inertia_kg_m
        pa, pb = model.coords[a], model.coords[b]
        prev = a
        for k in range(1, mb.segments):
            name = f"{mb.n1}-{mb.n2}/{k}"
            if name in model.node_names:
                raise TwinError(f"structure.members[{i}]: node name {name!r} is taken")
            mid = model.add_node(tuple(pa + (pb - pa) * k / mb.segments), name)
            model.add_member(
                prev, mid, sec, mat, kind=mb.kind, mass_per_m=line, group=mb.group, **extra
            )
            prev = mid
        model.add_member(prev, b, sec, mat, kind=mb.kind, mass_per_m=line, group=mb.group, **extra)
    return model


#: The largest FE model (degrees of freedom) solved on this 2-core, 24 GiB machine; the
#: shipped scenes have 1,000–5,000.
MAX_DOFS = 300_000


def estimated_dofs(st: Structure) -> int:
    """Degrees of freedom the generator (or the user's tables) will produce, before
    anything is built: six per node."""
    if st.kind == "warren_truss":
        panels = st.panels or 8
        nodes = 4 * panels + 2 * (4 * panels) * max(1, st.segments - 1)
    elif st.kind == "plate_girder":
        nodes = st.girders * (10 * st.segments + 1) * 2
    elif st.kind == "modal":
        nodes = len(_modal_model(st).node_names)
    else:
        nodes = len(st.nodes) + sum(m.segments - 1 for m in st.members)
    return 6 * nodes


#: How far (m) a marker's attachment point may lie beyond the structure's ends, or farther
#: from the node it names than from the nearest node, and how far across the structure
#: from its node. The jig and the cross-section carry the marker as a rigid lever
#: (``twin.structure.kinematics``): true across a deck (a spine model's node carries its
#: edges), and along it only to the nearest node — a point off the structure or a node
#: farther than another is a mistyped point or node.
MAX_NODE_SLACK_M = 1.0
MAX_ACROSS_NODE_M = 20.0


def _node_problem(model: FEModel, attach: np.ndarray, n: int, axis: int) -> str | None:
    """Why a marker at ``attach`` cannot hang on node ``n``, or None."""
    xyz = model.coords
    offset = attach - xyz[n]
    near = model.nearest_node(attach)
    d, d_near = float(np.linalg.norm(offset)), float(np.linalg.norm(attach - xyz[near]))
    lo, hi = xyz[:, axis].min(), xyz[:, axis].max()
    names = {v: k for k, v in model.node_names.items()}
    if d > d_near + MAX_NODE_SLACK_M:
        return f"{d:.2f} m from its node {names[n]!r}, {d_near:.2f} m from node {names[near]!r}"
    if not lo - MAX_NODE_SLACK_M <= attach[axis] <= hi + MAX_NODE_SLACK_M:
        return f"{d:.2f} m from its node {names[n]!r}, beyond the structure's end"
    across = float(np.hypot(*np.delete(offset, axis)))
    if across > MAX_ACROSS_NODE_M:
        return f"{across:.2f} m across the structure from its node {names[n]!r}"
    return None


def _far_from_node(scene: Scene, model: FEModel) -> list[str]:
    from twin.structure.kinematics import attachment_node
    from twin.structure.modes import structure_axes

    axis, _ = structure_axes(model.coords)
    out = []
    for i, m in enumerate(scene.markers):
        if m.fiducial or (m.node is not None and m.node not in model.node_names):
            continue
        attach = np.asarray(m.attach_m, float)
        problem = _node_problem(model, attach, attachment_node(model, m), axis)
        if problem:
            out.append(
                f"markers[{i}].attach_m: {problem} (the jig is a rigid lever) — check the "
                "point or name the node it hangs on"
            )
    return out


def reference_problems(scene: Scene, model: FEModel) -> list[str]:
    """Every node name the scene refers to that the structural model lacks, and every
    marker that cannot hang on its node (:data:`MAX_NODE_SLACK_M`,
    :data:`MAX_ACROSS_NODE_M`)."""
    names = model.node_names
    out = [
        f"markers[{i}].node: the structure has no node {m.node!r}"
        for i, m in enumerate(scene.markers)
        if m.node is not None and not m.fiducial and m.node not in names
    ]
    out += _far_from_node(scene, model)
    out += [
        f"contact_sensors[{i}].node: the structure has no node {c.node!r}"
        for i, c in enumerate(scene.contact_sensors)
        if c.node not in names
    ]
    if scene.load is not None:
        out += [
            f"load.tap_nodes[{j}]: the structure has no node {n!r}"
            for j, n in enumerate(scene.load.tap_nodes)
            if n not in names
        ]
    return out


def build_model(scene: Scene) -> FEModel:
    """The FE model of ``scene.structure`` (a thesis generator or the user's tables).

    Raises
    ------
    TwinError
        Without a structure, when the model would be too large for this machine (before
        it is built), or naming every node reference the model lacks.
    """
    st = scene.structure
    if st is None:
        raise TwinError("structure: the scene has no [structure] section")
    dofs = estimated_dofs(st)
    if dofs > MAX_DOFS:
        raise TwinError(
            f"structure.segments: the FE model would have about {dofs:,} degrees of freedom "
            f"(this machine solves up to {MAX_DOFS:,}): use fewer segments"
        )
    model = _build(st)
    if st.stiffness_factors:
        try:
            model.scale_stiffness(dict(st.stiffness_factors))
        except KeyError as exc:
            raise TwinError(
                f"structure.stiffness_factors: no member group {exc.args[0]!r} "
                f"(the groups: {', '.join(model.groups) or 'none'})"
            ) from None
    problems = reference_problems(scene, model)
    if problems:
        raise TwinError("; ".join(problems))
    return model


def _build(st: Structure) -> FEModel:
    if st.kind == "warren_truss":
        return warren_truss(
            length_m=st.length_m,
            height_m=st.height_m,
            width_m=st.width_m,
            panels=st.panels or 8,
            origin_m=st.origin_m,
            deck_plates=st.deck_plates,
            options=TrussOptions(
                supports=st.supports,
                web_members=st.web_members,
                added_mass_kg=st.added_mass_kg,
                joint_axial_factor=st.joint_axial_factor,
                plate_bracing=st.plate_bracing,
                lateral_bracing_area_m2=st.lateral_bracing_area_m2,
                segments=st.segments,
            ),
        )
    if st.kind == "plate_girder":
        return plate_girder(
            length_m=st.length_m,
            width_m=st.width_m,
            origin_m=st.origin_m,
            girders=st.girders,
            girder_spacing_m=st.girder_spacing_m,
            segments=10 * st.segments,
            height_m=st.height_m,
            flanges_m=st.girder_flanges_m or GIRDER_FLANGES_M,
            web_thickness_m=st.girder_web_thickness_m or 0.012,
            slab_thickness_m=st.slab_thickness_m or 0.22,
        )
    if st.kind == "modal":
        return _modal_nodes(st)
    return _custom(st)


def _modal_model(st: Structure):
    """The modal structure's file read, a problem with it named as the scene's field."""
    try:
        return read_modal_file(st.modal_file)
    except TwinError as exc:
        raise TwinError(f"structure.modal_file: {exc}") from None


def _modal_nodes(st: Structure) -> FEModel:
    """The nodes of a modal structure's file (no members: its stiffness and mass are in
    the modes)."""
    mm = _modal_model(st)
    model = FEModel(name=Path(st.modal_file).stem)
    for name, xyz in zip(mm.node_names, mm.xyz_m, strict=True):
        model.add_node(tuple(xyz), name)
    return model


def modal_file_basis(st: Structure, model: FEModel, n_modes: int | None = None) -> ModalBasis:
    """A modal structure's modes (:mod:`twin.scene.modal_file`): the file's mass-normalised
    translations at every node (rotations zero: a jig's lever arm turns with nothing),
    the first ``n_modes`` (default ``st.modes``) of them, kinds from the shapes (the nodes
    taken as equal masses), damping ratios the file's where it gives them, else the
    scene's (or its Rayleigh damping)."""
    mm = _modal_model(st)
    n = min(n_modes or st.modes, len(mm.frequencies_hz))
    shapes = np.zeros((6 * len(mm.node_names), n))
    for i in range(len(mm.node_names)):
        shapes[6 * i : 6 * i + 3] = mm.shapes[i, :, :n]
    f = mm.frequencies_hz[:n]
    zeta = np.full(n, st.damping_ratio)
    if st.rayleigh_hz is not None:
        alpha, beta = rayleigh_coefficients(
            st.rayleigh_hz[0], st.damping_ratio, st.rayleigh_hz[1], st.damping_ratio
        )
        zeta = rayleigh_ratios(f, alpha, beta)
    given = np.isfinite(mm.damping_ratios[:n])
    zeta[given] = mm.damping_ratios[:n][given]
    m_diag = np.tile([1.0, 1.0, 1.0, 0.0, 0.0, 0.0], len(mm.node_names))
    return ModalBasis(f, shapes, classify_modes(model, shapes, m_diag), zeta)


def scene_modes(
    scene: Scene, model: FEModel | None = None, n_modes: int | None = None
) -> ModalBasis:
    """Modes of the scene's structure with the scene's damping.

    Raises
    ------
    TwinError
        When a DOF carries mass but no stiffness, or the structure has a rigid-body or
        mechanism mode (``twin.structure.mechanisms``).
    """
    st = scene.structure
    model = model or build_model(scene)
    if st.kind == "modal":
        return modal_file_basis(st, model, n_modes)
    k_mat, m_mat = model.assemble()
    problem = unstiffened_mass_problem(model, k_mat, m_mat)
    if problem:
        raise TwinError(problem)
    basis = modal_analysis(
        model, n_modes or st.modes, damping_ratio=st.damping_ratio, matrices=(k_mat, m_mat)
    )
    problem = rigid_body_problem(model, basis, k_mat, m_mat)
    if problem:
        raise TwinError(problem)
    if st.rayleigh_hz is not None:
        alpha, beta = rayleigh_coefficients(
            st.rayleigh_hz[0], st.damping_ratio, st.rayleigh_hz[1], st.damping_ratio
        )
        basis = basis.with_damping(rayleigh_ratios(basis.frequencies_hz, alpha, beta))
    return basis
