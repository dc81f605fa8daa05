"""Cross-sections and materials of frame members (SI units).

Section properties are about the section's centroidal axes. A member's local x axis runs
along it, local y is its "height" direction (up for a horizontal member) and local z its
"width" direction (see :func:`twin.structure.elements.member_axes`). ``iz_m4`` (about local
z) resists bending in the x–y plane — vertical bending of a horizontal member — and
``iy_m4`` bending in the x–z plane; ``j_m4`` is the St Venant torsion constant.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    """Linear elastic isotropic material."""

    name: str
    youngs_modulus_pa: float
    shear_modulus_pa: float
    density_kg_m3: float


ALUMINIUM = Material("aluminium", 69e9, 26e9, 2700.0)
STEEL = Material("steel", 205e9, 79e9, 7850.0)
CONCRETE = Material("concrete", 30e9, 12.5e9, 2400.0)
MATERIALS = {m.name: m for m in (ALUMINIUM, STEEL, CONCRETE)}


@dataclass(frozen=True)
class Section:
    """Properties of a prismatic cross-section.

    Attributes
    ----------
    area_m2 : float
        Cross-sectional area A.
    iy_m4, iz_m4 : float
        Second moments of area about local y and z.
    j_m4 : float
        Torsion constant.
    shear_area_y_m2, shear_area_z_m2 : float
        Effective shear areas for Timoshenko beams (shear along local y, z).
    """

    name: str
    area_m2: float
    iy_m4: float
    iz_m4: float
    j_m4: float
    shear_area_y_m2: float
    shear_area_z_m2: float


def rectangle(width_m: float, height_m: float, name: str = "rectangle") -> Section:
    """Solid rectangle: ``height`` along local y, ``width`` along local z.

    Torsion constant J = a b³ (1/3 − 0.21 (b/a)(1 − b⁴/(12a⁴))), a ≥ b the sides.
    """
    w, h = width_m, height_m
    a, t = max(w, h), min(w, h)
    j = a * t**3 * (1 / 3 - 0.21 * (t / a) * (1 - t**4 / (12 * a**4)))
    area = w * h
    return Section(name, area, h * w**3 / 12, w * h**3 / 12, j, 5 / 6 * area, 5 / 6 * area)


def flat_bar(width_m: float, thickness_m: float, name: str = "flat bar") -> Section:
    """Flat bar, e.g. FB 15×2 mm (thesis ch. 2.3), lying flat (thickness along local y)."""
    return rectangle(width_m, thickness_m, name)


def hollow_rectangle(
    width_m: float, height_m: float, wall_m: float, name: str = "hollow rectangle"
) -> Section:
    """Thin-walled rectangular tube; torsion by Bredt's formula."""
    w, h, t = width_m, height_m, wall_m
    wi, hi = w - 2 * t, h - 2 * t
    area = w * h - wi * hi
    iz = (w * h**3 - wi * hi**3) / 12
    iy = (h * w**3 - hi * wi**3) / 12
    wm, hm = w - t, h - t
    j = 4 * (wm * hm) ** 2 * t / (2 * (wm + hm))
    return Section(name, area, iy, iz, j, 2 * h * t, 2 * w * t)


def angle(leg_m: float, other_leg_m: float, thickness_m: float, name: str = "angle") -> Section:
    """Angle (L-section), e.g. L 25×25×1.2 mm (thesis ch. 2.3).

    ``leg_m`` runs along local y, ``other_leg_m`` along local z. Second moments are about
    centroidal axes parallel to the legs (the product of inertia is neglected, as for a
    member whose connections hold it to the leg axes).
    """
    a, b, t = leg_m, other_leg_m, thickness_m
    # Two rectangles: leg along y (a × t) and leg along z without the corner ((b − t) × t).
    parts = [  # (area, y-centroid, z-centroid, own Iz (about z), own Iy (about y))
        (a * t, a / 2, t / 2, t * a**3 / 12, a * t**3 / 12),
        ((b - t) * t, t / 2, t + (b - t) / 2, (b - t) * t**3 / 12, t * (b - t) ** 3 / 12),
    ]
    area = sum(p[0] for p in parts)
    yc = sum(p[0] * p[1] for p in parts) / area
    zc = sum(p[0] * p[2] for p in parts) / area
    iz = sum(p[3] + p[0] * (p[1] - yc) ** 2 for p in parts)
    iy = sum(p[4] + p[0] * (p[2] - zc) ** 2 for p in parts)
    j = (a + b - t) * t**3 / 3
    return Section(name, area, iy, iz, j, a * t, b * t)


def i_girder(
    flange_width_m: float,
    flange_thickness_m: float,
    web_height_m: float,
    web_thickness_m: float,
    *,
    bottom_flange_width_m: float | None = None,
    bottom_flange_thickness_m: float | None = None,
    name: str = "I-girder",
) -> Section:
    """Welded I-girder, possibly with unequal flanges; the web runs along local y, so
    ``iz_m4`` is the strong axis (vertical bending of a horizontal girder)."""
    bt, tt = flange_width_m, flange_thickness_m
    bb = bottom_flange_width_m if bottom_flange_width_m is not None else bt
    tb = bottom_flange_thickness_m if bottom_flange_thickness_m is not None else tt
    hw, tw = web_height_m, web_thickness_m
    parts = [  # (area, centroid height from the bottom, own I about z, own I about y)
        (bb * tb, tb / 2, bb * tb**3 / 12, tb * bb**3 / 12),
        (hw * tw, tb + hw / 2, tw * hw**3 / 12, hw * tw**3 / 12),
        (bt * tt, tb + hw + tt / 2, bt * tt**3 / 12, tt * bt**3 / 12),
    ]
    area = sum(p[0] for p in parts)
    yc = sum(p[0] * p[1] for p in parts) / area
    iz = sum(p[2] + p[0] * (p[1] - yc) ** 2 for p in parts)
    iy = sum(p[3] for p in parts)
    j = (bt * tt**3 + bb * tb**3 + hw * tw**3) / 3
    return Section(name, area, iy, iz, j, hw * tw, 5 / 6 * (bt * tt + bb * tb))


def composite_girder(
    steel: Section,
    *,
    steel_depth_m: float,
    slab_width_m: float,
    slab_thickness_m: float,
    steel_centroid_m: float | None = None,
    steel_material: Material = STEEL,
    slab_material: Material = CONCRETE,
) -> tuple[Section, float]:
    """A steel girder acting compositely with a concrete slab on its top flange.

    The slab is transformed to steel with n = E_s/E_c (full shear connection); the
    section is expressed in the steel's modulus. ``steel_centroid_m`` is the steel
    centroid's height above its bottom (default: mid-depth).

    Returns
    -------
    section : Section
        Transformed section (use with the steel material).
    mass_per_m : float
        Steel plus slab mass per length, kg/m.
    """
    n = steel_material.youngs_modulus_pa / slab_material.youngs_modulus_pa
    slab = rectangle(slab_width_m / n, slab_thickness_m, "slab (transformed)")
    y_s = steel_depth_m / 2 if steel_centroid_m is None else steel_centroid_m
    y_c = steel_depth_m + slab_thickness_m / 2
    area = steel.area_m2 + slab.area_m2
    y = (steel.area_m2 * y_s + slab.area_m2 * y_c) / area
    iz = steel.iz_m4 + steel.area_m2 * (y - y_s) ** 2 + slab.iz_m4 + slab.area_m2 * (y_c - y) ** 2
    section = Section(
        "composite girder",
        area,
        steel.iy_m4 + slab.iy_m4,
        iz,
        steel.j_m4 + slab.j_m4,
        steel.shear_area_y_m2,
        area,
    )
    mass = steel.area_m2 * steel_material.density_kg_m3 + (
        slab_width_m * slab_thickness_m * slab_material.density_kg_m3
    )
    return section, mass
