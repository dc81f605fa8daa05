"""A finite-element model of a space frame: nodes, members, masses, supports; sparse assembly."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Literal

import numpy as np
import scipy.sparse as sp

from twin.structure.elements import bar_element, frame_element
from twin.structure.sections import Material, Section

DOF_PER_NODE = 6
DOF_NAMES = ("ux", "uy", "uz", "rx", "ry", "rz")
SUPPORTS = {
    "fixed": (True,) * 6,
    "pinned": (True, True, True, False, False, False),
    "roller": (True, True, False, False, False, False),  # free to slide along the bridge axis
    "free": (False,) * 6,
}


@lru_cache(maxsize=8192)
def _element_matrices(
    kind: str, p1: tuple, p2: tuple, section: Section, material: Material, options: tuple
) -> tuple[np.ndarray, np.ndarray]:
    """One member's global stiffness and mass (read-only), remembered: a model rebuilt
    with a few parameters changed (model updating evaluates hundreds) recomputes only the
    members those parameters touch. ``options`` are the element function's keywords as
    sorted (name, value) pairs."""
    element = frame_element if kind == "frame" else bar_element
    k, m = element(np.array(p1), np.array(p2), section, material, **dict(options))
    k.flags.writeable = m.flags.writeable = False
    return k, m


@dataclass(frozen=True)
class Member:
    """A member between two nodes, with its section and material."""

    n1: int
    n2: int
    section: Section
    material: Material
    kind: Literal["frame", "bar"] = "frame"
    group: str = ""
    mass_per_m: float | None = None  # override ρA, e.g. for a composite girder with its slab
    axial_factor: float = 1.0  # EA multiplier (slip of bolted connections)
    stiffness_factor: float = 1.0  # the whole element stiffness × this (damage, updating)
    polar_inertia_per_m: float | None = None  # kg·m²/m about the axis (frames; None: ρ(Iy+Iz))


@dataclass
class FEModel:
    """Nodes (world coordinates, metres), members, point masses, supports and springs.

    Build it with :meth:`add_node`, :meth:`add_member`, …; :meth:`assemble` returns sparse
    stiffness and mass matrices over all 6·N DOFs, and :attr:`free_dofs` the DOFs left
    after supports (and any DOF nothing stiffens, e.g. rotations of bar-only nodes).
    """

    name: str = "structure"
    nodes: list[tuple[float, float, float]] = field(default_factory=list)
    node_names: dict[str, int] = field(default_factory=dict)
    members: list[Member] = field(default_factory=list)
    point_masses: list[tuple[int, float]] = field(default_factory=list)
    supports: dict[int, tuple[bool, ...]] = field(default_factory=dict)
    springs: list[tuple[int, int, float]] = field(default_factory=list)
    lumped: bool = False
    timoshenko: bool = False

    # -- building ---------------------------------------------------------------------------
    def add_node(self, xyz: tuple[float, float, float], name: str | None = None) -> int:
        self.nodes.append(tuple(float(v) for v in xyz))
        idx = len(self.nodes) - 1
        if name is not None:
            if name in self.node_names:
                raise ValueError(f"duplicate node name {name!r}")
            self.node_names[name] = idx
        return idx

    def add_member(self, n1: int, n2: int, section: Section, material: Material, **kw) -> None:
        if n1 == n2:
            raise ValueError("a member needs two different nodes")
        self.members.append(Member(n1, n2, section, material, **kw))

    def add_mass(self, node: int, mass_kg: float) -> None:
        self.point_masses.append((node, float(mass_kg)))

    def support(self, node: int, kind: str | tuple[bool, ...]) -> None:
        self.supports[node] = SUPPORTS[kind] if isinstance(kind, str) else tuple(kind)

    @property
    def groups(self) -> list[str]:
        """The member groups, in order of first appearance."""
        return list(dict.fromkeys(mb.group for mb in self.members if mb.group))

    def scale_stiffness(self, factors: dict[str, float]) -> None:
        """Multiply the stiffness of every member of each named group (a stiffness loss,
        or a model-updating parameter).

        Raises
        ------
        KeyError
            Naming a group no member belongs to.
        """
        unknown = sorted(set(factors) - set(self.groups))
        if unknown:
            raise KeyError(unknown[0])
        self.members = [
            replace(mb, stiffness_factor=mb.stiffness_factor * factors[mb.group])
            if mb.group in factors
            else mb
            for mb in self.members
        ]

    def add_spring(self, node: int, dof: int, stiffness: float) -> None:
        """A grounded spring (N/m or N·m/rad) on one DOF of a node."""
        self.springs.append((node, dof, float(stiffness)))

    # -- queries ----------------------------------------------------------------------------
    @property
    def coords(self) -> np.ndarray:
        return np.asarray(self.nodes, dtype=float)

    @property
    def n_dof(self) -> int:
        return DOF_PER_NODE * len(self.nodes)

    def node(self, name: str) -> int:
        try:
            return self.node_names[name]
        except KeyError:
            raise KeyError(f"no node named {name!r}") from None

    def nearest_node(self, xyz: np.ndarray) -> int:
        return int(np.argmin(np.linalg.norm(self.coords - np.asarray(xyz), axis=1)))

    def total_mass(self) -> float:
        """Members plus point masses, kg."""
        c = self.coords
        m = sum(
            (
                mb.mass_per_m
                if mb.mass_per_m is not None
                else mb.material.density_kg_m3 * mb.section.area_m2
            )
            * float(np.linalg.norm(c[mb.n2] - c[mb.n1]))
            for mb in self.members
        )
        return m + sum(pm for _, pm in self.point_masses)

    # -- assembly ---------------------------------------------------------------------------
    def assemble(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Global stiffness K and mass M over all DOFs (scipy CSR)."""
        c = self.coords
        rows, cols, kv, mv = [], [], [], []
        for mb in self.members:
            common = dict(
                mass_per_m=mb.mass_per_m, lumped=self.lumped, axial_factor=mb.axial_factor
            )
            if mb.kind == "frame":
                common["timoshenko"] = self.timoshenko
                common["polar_inertia_per_m"] = mb.polar_inertia_per_m
            k, m = _element_matrices(
                mb.kind, tuple(c[mb.n1].tolist()), tuple(c[mb.n2].tolist()), mb.section,
                mb.material, tuple(sorted(common.items())),
            )  # fmt: skip
            if mb.stiffness_factor != 1.0:
                k = k * mb.stiffness_factor
            idx = np.r_[6 * mb.n1 : 6 * mb.n1 + 6, 6 * mb.n2 : 6 * mb.n2 + 6]
            rows.append(np.repeat(idx, 12))
            cols.append(np.tile(idx, 12))
            kv.append(k.ravel())
            mv.append(m.ravel())
        for node, mass in self.point_masses:
            idx = np.arange(6 * node, 6 * node + 3)
            rows.append(idx)
            cols.append(idx)
            kv.append(np.zeros(3))
            mv.append(np.full(3, mass))
        for node, dof, stiff in self.springs:
            rows.append(np.array([6 * node + dof]))
            cols.append(np.array([6 * node + dof]))
            kv.append(np.array([stiff]))
            mv.append(np.zeros(1))
        n = self.n_dof
        r, cc = np.concatenate(rows), np.concatenate(cols)
        k_mat = sp.coo_matrix((np.concatenate(kv), (r, cc)), shape=(n, n)).tocsr()
        m_mat = sp.coo_matrix((np.concatenate(mv), (r, cc)), shape=(n, n)).tocsr()
        return k_mat, m_mat

    def free_dofs(self, k_mat: sp.csr_matrix | None = None) -> np.ndarray:
        """Indices of the DOFs that are neither supported nor without any stiffness."""
        fixed = np.zeros(self.n_dof, dtype=bool)
        for node, mask in self.supports.items():
            fixed[6 * node : 6 * node + 6] |= np.asarray(mask, dtype=bool)
        if k_mat is None:
            k_mat, _ = self.assemble()
        diag = np.abs(k_mat.diagonal())
        scale = diag.max() if diag.size else 1.0
        fixed |= diag <= 1e-12 * scale
        return np.flatnonzero(~fixed)
