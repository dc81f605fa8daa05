"""Structures of the thesis: the 4 m Warren truss model (chs. 2–3) and the 25 m girder (ch. 4).

World axes as everywhere in twin: x lateral (+x = left seen from the camera), y up, z
along the bridge. ``origin_m`` is the front end of the lower chords (truss) or of the
deck (girder), at the centre of the width.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Annotated, Literal

import numpy as np
from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass as pydantic_dataclass

from twin.structure.model import FEModel
from twin.structure.sections import (
    ALUMINIUM,
    CONCRETE,
    STEEL,
    Section,
    angle,
    composite_girder,
    flat_bar,
    i_girder,
    rectangle,
)

#: Thesis ch. 3: a steel deck plate of 2945 g, 310 × 400 mm, on each of the 8 panels.
DECK_PLATE_KG = 2.945
#: Thickness of the deck plates (ch. 2.4: 2.5 mm steel).
DECK_PLATE_THICKNESS_M = 0.0025
#: Panels (1-based, front to back) that carry plates for each plate count (Fig. 3.7 is not
#: available: the plates are assumed to be removed from the ends inwards, symmetrically).
PLATE_PANELS = {0: (), 2: (4, 5), 4: (3, 4, 5, 6), 6: (2, 3, 4, 5, 6, 7), 8: tuple(range(1, 9))}


#: Checked like a scene: unknown fields, wrong types and out-of-range values are refused.
_STRICT = ConfigDict(extra="forbid", strict=True)


@pydantic_dataclass(frozen=True, config=_STRICT)
class TrussOptions:
    """Calibration choices of the truss model (see docs/structure.md)."""

    supports: Literal["pinned", "fixed", "roller", "free"] = "pinned"
    #: "frame" (rigid joints) or "bar" (pin-jointed web)
    web_members: Literal["frame", "bar"] = "frame"
    #: non-structural mass (joints, bolts, jigs), spread on the lower nodes
    added_mass_kg: Annotated[float, Field(ge=0)] = 0.0
    #: EA of every member × this (slip of bolted joints)
    joint_axial_factor: Annotated[float, Field(gt=0, le=1)] = 1.0
    #: 0: plates are mass only; 1: full steel shear panels
    plate_bracing: Annotated[float, Field(ge=0, le=1)] = 0.0
    #: X-bracing bars in the lower plane, every panel
    lateral_bracing_area_m2: Annotated[float, Field(ge=0)] = 0.0
    #: elements per chord member
    segments: Annotated[int, Field(ge=1)] = 2


class _TrussBuilder:
    """Builds the Warren truss node by node and member by member (state: the model)."""

    def __init__(
        self,
        length_m: float,
        height_m: float,
        width_m: float,
        panels: int,
        origin_m: tuple[float, float, float],
        options: TrussOptions,
    ) -> None:
        self.model = FEModel(name="Warren truss")
        self.height_m, self.width_m, self.panels, self.options = height_m, width_m, panels, options
        self.origin_m = origin_m
        self.step = length_m / panels
        self.sides = {"right": origin_m[0] - width_m / 2, "left": origin_m[0] + width_m / 2}
        self.chord = angle(0.025, 0.025, 0.0012, "L 25x25x1.2")
        self.web = flat_bar(0.015, 0.002, "FB 15x2")
        self.web_kind = "bar" if options.web_members == "bar" else "frame"

    def node(self, side: str, level: str, k: int) -> int:
        name = f"{level}_{side}_{k}"
        if name not in self.model.node_names:
            y = self.origin_m[1] + (self.height_m if level == "upper" else 0.0)
            self.model.add_node((self.sides[side], y, self.origin_m[2] + k * self.step), name)
        return self.model.node(name)

    def member(
        self, a: int, b: int, section: Section, kind: str, group: str, segments: int = 1
    ) -> None:
        """A member from node a to b, split into ``segments`` elements; the inner nodes
        are named "A-B/k" after the end nodes (as a custom structure's are)."""
        pa, pb = np.asarray(self.model.nodes[a]), np.asarray(self.model.nodes[b])
        names = {i: n for n, i in self.model.node_names.items() if i in (a, b)}
        stem = f"{names[a]}-{names[b]}" if a in names and b in names else None
        ends = [a]
        ends += [
            self.model.add_node(
                tuple(pa + (pb - pa) * s / segments), f"{stem}/{s}" if stem else None
            )
            for s in range(1, segments)
        ]
        ends.append(b)
        for n1, n2 in pairwise(ends):
            self.model.add_member(
                n1,
                n2,
                section,
                ALUMINIUM,
                kind=kind,
                group=group,
                axial_factor=self.options.joint_axial_factor,
            )

    def side_frames(self) -> None:
        """Chords and end posts (split into segments), verticals and Warren diagonals."""
        n, node, panels = self.member, self.node, self.panels
        seg = max(1, self.options.segments)
        for side in self.sides:
            for level, first, last in (("lower", 0, panels), ("upper", 1, panels - 1)):
                for k in range(first, last):
                    n(
                        node(side, level, k),
                        node(side, level, k + 1),
                        self.chord,
                        "frame",
                        f"{level} chord",
                        seg,
                    )
            for lo, up in ((0, 1), (panels, panels - 1)):
                n(
                    node(side, "lower", lo),
                    node(side, "upper", up),
                    self.chord,
                    "frame",
                    "end post",
                    seg,
                )
            for k in range(1, panels):
                n(
                    node(side, "lower", k),
                    node(side, "upper", k),
                    self.web,
                    self.web_kind,
                    "vertical",
                )
            for k in range(1, panels - 1):  # Warren zig-zag between the end posts
                lo, up = (k + 1, k) if k % 2 else (k, k + 1)
                n(
                    node(side, "upper", up),
                    node(side, "lower", lo),
                    self.web,
                    self.web_kind,
                    "diagonal",
                )

    def struts(self) -> None:
        """Transverse struts at every lower and upper panel point."""
        for level, ks in (("lower", range(self.panels + 1)), ("upper", range(1, self.panels))):
            for k in ks:
                a, b = self.node("right", level, k), self.node("left", level, k)
                self.member(a, b, self.web, "frame", f"{level} strut")

    def cross_bars(
        self, p: int, section: Section, material: object, group: str, **kw: float
    ) -> None:
        """Two crossed bars over lower panel ``p`` (between panel points p − 1 and p)."""
        for s1, s2 in (("right", "left"), ("left", "right")):
            self.model.add_member(
                self.node(s1, "lower", p - 1),
                self.node(s2, "lower", p),
                section,
                material,
                kind="bar",
                group=group,
                **kw,
            )

    def plates(self, deck_plates: int) -> None:
        """Deck plates as lumped masses and, with ``plate_bracing``, as shear panels."""
        for p in PLATE_PANELS[deck_plates]:
            for side in self.sides:
                for k in (p - 1, p):
                    self.model.add_mass(self.node(side, "lower", k), DECK_PLATE_KG / 4)
            if self.options.plate_bracing > 0:
                # The plate as a shear panel: two crossed steel bars with the same in-plane
                # shear stiffness G t b / a, scaled by how well the plate is fixed.
                a, b = self.step, self.width_m
                d = float(np.hypot(a, b))
                area = (
                    STEEL.shear_modulus_pa
                    * DECK_PLATE_THICKNESS_M
                    * d**3
                    / (2 * STEEL.youngs_modulus_pa * a * b)
                )
                brace = Section(
                    "plate shear panel", self.options.plate_bracing * area, 0, 0, 0, 0, 0
                )
                self.cross_bars(p, brace, STEEL, "deck plate", mass_per_m=0.0)


def warren_truss(
    *,
    length_m: float = 4.0,
    height_m: float = 0.18,
    width_m: float = 0.3,
    panels: int = 8,
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    deck_plates: int = 0,
    options: TrussOptions | None = None,
) -> FEModel:
    """The aluminium Warren truss bridge model of thesis chs. 2–3.

    Chords and end posts are L 25×25×1.2 mm angles, verticals, diagonals and transverse
    struts FB 15×2 mm flat bars. Lower-chord panel points are named
    ``lower_{right|left}_{k}`` (k = 0 … panels), upper ones ``upper_{side}_{k}``
    (k = 1 … panels − 1); every chord member is split into ``options.segments`` elements.
    The four lower end nodes carry the supports (``options.supports``).
    """
    if deck_plates not in PLATE_PANELS or (panels != 8 and deck_plates):
        raise ValueError(f"deck plates must be one of {sorted(PLATE_PANELS)} on the 8-panel truss")
    options = options or TrussOptions()
    t = _TrussBuilder(length_m, height_m, width_m, panels, origin_m, options)
    t.side_frames()
    t.struts()
    if options.lateral_bracing_area_m2 > 0:
        brace = Section("lateral bracing", options.lateral_bracing_area_m2, 0, 0, 0, 0, 0)
        for k in range(1, panels + 1):
            t.cross_bars(k, brace, ALUMINIUM, "lateral bracing")
    for side in t.sides:
        for k in (0, panels):
            t.model.support(t.node(side, "lower", k), options.supports)
    t.plates(deck_plates)
    if options.added_mass_kg > 0:
        lower = [
            i for n, i in t.model.node_names.items() if n.startswith("lower_") and "/" not in n
        ]
        for i in lower:
            t.model.add_mass(i, options.added_mass_kg / len(lower))
    return t.model


def plate_girder(
    *,
    length_m: float = 25.0,
    width_m: float = 12.4,
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    girders: int = 4,
    girder_spacing_m: float = 3.0,
    segments: int = 20,
    slab_thickness_m: float = 0.22,
    surfacing_kg_m2: float = 180.0,
    guardrail_kg_m: float = 60.0,
    height_m: float = 0.032 + 1.30 + 0.025,
    flanges_m: tuple[float, float, float, float] = (0.40, 0.025, 0.50, 0.032),
    web_thickness_m: float = 0.012,
) -> FEModel:
    """A simply supported steel plate-girder span with a concrete deck (thesis ch. 4).

    A grillage: ``girders`` composite girder lines plus the two deck-edge lines, joined by
    slab strips at every station. Nodes ``girder_{g}_{k}`` and ``edge_{right|left}_{k}``
    (k = 0 … segments) lie at deck level. Girders are pinned at the front end and on
    rollers at the back. Each girder is a welded I (web 1300×12, top flange 400×25, bottom
    flange 500×32 mm) acting compositely with its share of the slab; the slab, surfacing
    and guardrail masses ride on the girder and edge lines. ``height_m`` is the steel
    depth (the web fills it between the flanges), ``flanges_m`` the top flange's width and
    thickness and the bottom flange's, ``web_thickness_m`` the web's: a user's girder.
    """
    ox, oy, oz = origin_m
    model = FEModel(name="plate girder")
    share = width_m / girders
    top_w, top_t, bottom_w, bottom_t = flanges_m
    girder, girder_mass = composite_girder(
        i_girder(
            top_w,
            top_t,
            height_m - top_t - bottom_t,
            web_thickness_m,
            bottom_flange_width_m=bottom_w,
            bottom_flange_thickness_m=bottom_t,
            name="steel I",
        ),
        steel_depth_m=height_m,
        slab_width_m=share,
        slab_thickness_m=slab_thickness_m,
    )
    girder_mass += share * surfacing_kg_m2
    xs = [ox + (g - (girders - 1) / 2) * girder_spacing_m for g in range(girders)]
    lines = [("edge_right", ox - width_m / 2)]
    lines += [(f"girder_{g}", x) for g, x in enumerate(xs)]
    lines += [("edge_left", ox + width_m / 2)]
    step = length_m / segments
    rail = rectangle(1.0, slab_thickness_m, "deck edge")
    for name, x in lines:
        prev = None
        for k in range(segments + 1):
            cur = model.add_node((x, oy, oz + k * step), f"{name}_{k}")
            if prev is not None:
                if name.startswith("girder"):
                    model.add_member(
                        prev, cur, girder, STEEL, group="girder", mass_per_m=girder_mass
                    )
                else:
                    model.add_member(
                        prev, cur, rail, STEEL, group="guardrail", mass_per_m=guardrail_kg_m
                    )
            prev = cur
    for k in range(segments + 1):
        strip = rectangle(step if 0 < k < segments else step / 2, slab_thickness_m, "slab")
        for (na, _), (nb, _) in pairwise(lines):
            model.add_member(
                model.node(f"{na}_{k}"),
                model.node(f"{nb}_{k}"),
                strip,
                CONCRETE,
                group="slab",
                mass_per_m=0.0,
            )
    for g in range(girders):
        model.support(model.node(f"girder_{g}_0"), "pinned")
        model.support(model.node(f"girder_{g}_{segments}"), "roller")
    return model
