"""The ``[structure]`` section of a scene: a thesis generator or the user's own nodes,
sections, materials and members."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from twin.errors import TwinError
from twin.scene.base import PositiveFloat, Vec3, _Model
from twin.scene.modal_file import read_modal_file

#: A node's degrees of freedom: translations along world x (lateral), y (vertical),
#: z (bridge axis), rotations about them.
DOF = Literal["ux", "uy", "uz", "rx", "ry", "rz"]


#: Materials a member may name without defining them (twin.structure.sections.MATERIALS).
BUILT_IN_MATERIALS = ("aluminium", "steel", "concrete")


class StructureNode(_Model):
    """A node of a user-described structure."""

    name: str = Field(description="Node name (markers and loads refer to it).")
    xyz_m: Vec3 = Field(description="Position (world).")
    support: Literal["free", "pinned", "roller", "fixed"] = Field(
        default="free", description="Support condition (roller: free along the bridge axis)."
    )
    restrain: tuple[DOF, ...] = Field(
        default=(),
        description="Further DOFs held (e.g. ['rz'] restrains torsion about the bridge axis).",
    )
    springs: dict[DOF, Annotated[float, Field(gt=0.0)]] = Field(
        default_factory=dict,
        description="Grounded springs per DOF: N/m for ux, uy, uz; N·m/rad for rx, ry, rz.",
    )
    mass_kg: Annotated[float, Field(ge=0.0)] = Field(default=0.0, description="Point mass.")


class StructureMaterial(_Model):
    """A user material (isotropic, linear elastic)."""

    name: str = Field(description="Name members refer to (may shadow a built-in one).")
    youngs_modulus_pa: Annotated[float, Field(ge=1e3, le=1e13)] = Field(
        description="Young's modulus E (1 kPa … 10 TPa: from soft elastomers to diamond)."
    )
    shear_modulus_pa: Annotated[float, Field(ge=1e3, le=1e13)] | None = Field(
        default=None, description="Shear modulus G (or give poissons_ratio; 1 kPa … 10 TPa)."
    )
    poissons_ratio: Annotated[float, Field(gt=-1.0, lt=0.5)] | None = Field(
        default=None, description="ν, giving G = E / (2 (1 + ν))."
    )
    density_kg_m3: Annotated[float, Field(gt=0.0, le=1e5)] = Field(
        description="Density ρ (> 0: a massless member leaves DOFs without mass; ≤ 1e5)."
    )

    @model_validator(mode="after")
    def _one_shear(self) -> StructureMaterial:
        if (self.shear_modulus_pa is None) == (self.poissons_ratio is None):
            raise ValueError(
                f"materials[{self.name!r}]: give exactly one of shear_modulus_pa, poissons_ratio"
            )
        return self

    @property
    def shear_modulus(self) -> float:
        """G, Pa."""
        if self.shear_modulus_pa is not None:
            return self.shear_modulus_pa
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poissons_ratio))


class StructureSection(_Model):
    """A cross-section of a user-described structure."""

    name: str = Field(description="Section name members refer to.")
    shape: Literal["rectangle", "flat_bar", "hollow_rectangle", "angle", "i_girder", "generic"] = (
        Field(description="Shape; dimensions go in `dims_m`, or properties for 'generic'.")
    )
    dims_m: dict[str, Annotated[float, Field(gt=0.0, le=1e4)]] = Field(
        default_factory=dict,
        description="Arguments of the shape's constructor in twin.structure.sections, e.g. "
        "{width_m, height_m}; for 'generic': area_m2, iy_m4, iz_m4, j_m4, shear areas "
        "(every one > 0).",
    )


class StructureMember(_Model):
    """A member of a user-described structure."""

    n1: str = Field(description="First node name.")
    n2: str = Field(description="Second node name.")
    section: str = Field(description="Section name.")
    material: str = Field(
        description="aluminium, steel, concrete, or a name in structure.materials."
    )
    kind: Literal["frame", "bar"] = Field(default="frame", description="Frame or axial bar.")
    group: str = Field(
        default="", description="Member group (structure.stiffness_factors, twin calibrate)."
    )
    segments: Annotated[int, Field(ge=1)] = Field(
        default=1,
        description="Elements per member; the inner nodes are named 'N1-N2/k' (k = 1 …).",
    )
    added_mass_kg_per_m: Annotated[float, Field(ge=0.0)] = Field(
        default=0.0,
        description="Line mass on the member beyond ρA (deck, ballast); its rotary inertia "
        "taken in proportion to the section's unless added_rotary_inertia_kg_m is given.",
    )
    added_rotary_inertia_kg_m: Annotated[float, Field(ge=0.0)] | None = Field(
        default=None,
        description="Rotary inertia about the member axis beyond the section's own ρ(Iy+Iz), "
        "kg·m²/m (e.g. a deck of mass μ and width b: μ b²/12).",
    )


def _unique(items, field: str, what: str) -> None:
    """A ValueError naming the first repeated name of a table (nodes, sections, materials:
    two with one name would leave which one a member means to the order of the file)."""
    seen: set[str] = set()
    for i, item in enumerate(items):
        if item.name in seen:
            raise ValueError(f"{field}[{i}].name: duplicate {what} name {item.name!r}")
        seen.add(item.name)


#: The thesis bridge's steel I (§4.3.2): top flange 400 × 25, bottom flange 500 × 32 mm.
GIRDER_FLANGES_M = (0.40, 0.025, 0.50, 0.032)


class Structure(_Model):
    """The structure the markers sit on: a thesis generator or a user table."""

    kind: Literal["warren_truss", "plate_girder", "custom", "modal"] = Field(
        description="Generator used for the structural model (modal: another FE tool's "
        "modes, read from `modal_file`)."
    )
    modal_file: str | None = Field(
        default=None,
        description="modal: the modes file (UFF nodes 2411/15 + modes 55, or JSON; "
        "twin.scene.modal_file), relative to the scene file.",
    )
    length_m: PositiveFloat | None = Field(
        default=None, description="Span length (custom: default the nodes' extent along z)."
    )
    width_m: PositiveFloat | None = Field(
        default=None,
        description="Distance between the two chords / deck width (custom: extent along x).",
    )
    height_m: PositiveFloat | None = Field(
        default=None, description="Truss or girder depth (custom: extent along y)."
    )
    origin_m: Vec3 | None = Field(
        default=None,
        description="Front end of the lower chords / deck, centre of the width (world; "
        "default 0, 0, 0; custom: the front end of the nodes' box).",
    )
    panels: Annotated[int, Field(gt=0)] | None = Field(
        default=None, description="Number of truss panels (trusses only)."
    )
    deck_plates: Annotated[int, Field(ge=0)] = Field(
        default=0, description="Steel deck plates on the truss (ch. 3: 0, 2, 4, 6 or 8)."
    )
    material: Literal["aluminium", "steel", "concrete", "composite"] = Field(
        default="aluminium", description="Main material."
    )
    supports: Literal["pinned", "fixed"] = Field(
        default="pinned", description="Truss end supports."
    )
    web_members: Literal["frame", "bar"] = Field(
        default="frame", description="Truss web as rigid-jointed frame or pin-jointed bars."
    )
    added_mass_kg: Annotated[float, Field(ge=0.0)] = Field(
        default=0.0, description="Calibrated non-structural mass spread on the lower chords."
    )
    joint_axial_factor: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        default=1.0, description="Calibrated EA factor of truss members (joint slip)."
    )
    lateral_bracing_area_m2: Annotated[float, Field(ge=0.0)] = Field(
        default=0.0, description="Calibrated area of equivalent lower-plane X-bracing."
    )
    plate_bracing: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        default=0.0, description="Deck plates as shear panels: 0 mass only … 1 fully fixed."
    )
    segments: Annotated[int, Field(ge=1)] = Field(
        default=2, description="Elements per truss chord member / girder segments ÷ 10."
    )
    girders: Annotated[int, Field(ge=2)] = Field(default=4, description="Girder lines.")
    girder_spacing_m: PositiveFloat = Field(default=3.0, description="Girder spacing.")
    girder_flanges_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat, PositiveFloat] | None = (
        Field(
            default=None,
            description="plate_girder: the steel I's top flange width and thickness, bottom "
            "flange width and thickness (default the thesis bridge's 0.40, 0.025, 0.50, "
            "0.032); its web fills height_m (the steel depth) between them.",
        )
    )
    girder_web_thickness_m: PositiveFloat | None = Field(
        default=None, description="plate_girder: web thickness (default 0.012)."
    )
    slab_thickness_m: PositiveFloat | None = Field(
        default=None,
        description="plate_girder: concrete deck slab acting with the girders (default 0.22).",
    )
    modes: Annotated[int, Field(ge=1)] = Field(default=30, description="Modes kept.")
    damping_ratio: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(
        default=0.02, description="Modal damping ratio (every mode, or at the Rayleigh points)."
    )
    rayleigh_hz: tuple[PositiveFloat, PositiveFloat] | None = Field(
        default=None, description="Rayleigh damping through these two frequencies instead."
    )
    nodes: tuple[StructureNode, ...] = Field(default=(), description="Custom: nodes.")
    sections: tuple[StructureSection, ...] = Field(default=(), description="Custom: sections.")
    members: tuple[StructureMember, ...] = Field(default=(), description="Custom: members.")
    materials: tuple[StructureMaterial, ...] = Field(
        default=(), description="Custom: user materials members may name."
    )
    mass_model: Literal["consistent", "lumped"] = Field(
        default="consistent", description="Element mass matrices: consistent or lumped."
    )
    stiffness_factors: dict[str, Annotated[float, Field(gt=0.0)]] = Field(
        default_factory=dict,
        description="Stiffness multiplier per member group (e.g. {'lower chord' = 0.9}: a "
        "10 % loss); `twin structure nodes` and `twin modes` name the groups.",
    )

    @model_validator(mode="after")
    def _extent(self) -> Structure:
        """Generators need length, width and height; a custom structure's default to its
        nodes' extent along z, x and y (at least 1 mm) and its origin to the front end
        of that box. (Set after validation: the model is frozen.)"""
        given = {k: getattr(self, k) for k in ("length_m", "width_m", "height_m")}
        if (self.kind == "modal") != (self.modal_file is not None):
            raise ValueError("modal_file: given exactly when kind = 'modal'")
        if self.kind not in ("custom", "modal"):
            for key, value in given.items():
                if value is None:
                    raise ValueError(f"{key}: required for a {self.kind} structure")
        if self.kind == "plate_girder":
            _, top, _, bottom = self.girder_flanges_m or GIRDER_FLANGES_M
            if self.height_m <= top + bottom:
                raise ValueError(
                    f"height_m: the steel depth {self.height_m:g} m leaves no web between "
                    f"flanges {top:g} m and {bottom:g} m thick"
                )
        if self.kind not in ("custom", "modal"):
            if self.origin_m is None:
                object.__setattr__(self, "origin_m", (0.0, 0.0, 0.0))
            return self
        if None not in (*given.values(), self.origin_m):
            return self  # all given: a modal file is read when the model is built
        xyz = self._node_coordinates()
        lo, hi = (xyz.min(axis=0), xyz.max(axis=0)) if len(xyz) else (np.zeros(3),) * 2
        for key, axis in (("length_m", 2), ("width_m", 0), ("height_m", 1)):
            if given[key] is None:
                object.__setattr__(self, key, max(float(hi[axis] - lo[axis]), 1e-3))
        if self.origin_m is None:
            origin = (float((lo[0] + hi[0]) / 2), float(lo[1]), float(lo[2]))
            object.__setattr__(self, "origin_m", origin)
        return self

    def _node_coordinates(self) -> np.ndarray:
        """(N, 3) the nodes of a custom structure, or of a modal one's file."""
        if self.kind == "modal":
            try:
                return read_modal_file(self.modal_file).xyz_m
            except TwinError as exc:
                raise ValueError(f"modal_file: {exc}") from None
        return np.array([n.xyz_m for n in self.nodes], float).reshape(-1, 3)

    @model_validator(mode="after")
    def _custom_complete(self) -> Structure:
        if self.kind == "warren_truss" and self.deck_plates:
            if self.deck_plates not in (2, 4, 6, 8):
                raise ValueError(f"deck_plates: {self.deck_plates} is not 0, 2, 4, 6 or 8")
            if (self.panels or 8) != 8:
                raise ValueError(
                    f"deck_plates: the plates fit the 8-panel truss only (panels = {self.panels})"
                )
        if self.kind == "custom":
            if not self.nodes or not self.members:
                raise ValueError("members: a custom structure needs nodes and members")
            for table, label in ((self.nodes, "node"), (self.sections, "section")):
                _unique(table, f"{label}s", label)
            _unique(self.materials, "materials", "material")
            names = {n.name for n in self.nodes}
            secs = {s.name for s in self.sections}
            mats = {m.name for m in self.materials} | set(BUILT_IN_MATERIALS)
            for i, m in enumerate(self.members):
                for end in ("n1", "n2"):
                    if getattr(m, end) not in names:
                        raise ValueError(f"members[{i}].{end}: no node named {getattr(m, end)!r}")
                if m.section not in secs:
                    raise ValueError(f"members[{i}].section: no section named {m.section!r}")
                if m.material not in mats:
                    raise ValueError(
                        f"members[{i}].material: {m.material!r} is neither built in "
                        f"({', '.join(BUILT_IN_MATERIALS)}) nor in structure.materials"
                    )
        return self
