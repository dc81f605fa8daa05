"""Can a scene be measured? The checks ``twin run`` makes before rendering anything."""

from __future__ import annotations

import numpy as np

from twin.errors import TwinError
from twin.optics.dof import blur_diameter
from twin.optics.layout import SceneLayout, scene_layout
from twin.plan.brightness import F_NUMBERS, marker_brightness, saturation_problem
from twin.plan.windows import record_motion_px, window_findings
from twin.scene.models import Scene

#: The kinds of :func:`measurability_findings`, as ``twin run``'s refusal names them.
KINDS = (
    "outside the ROI",
    "blur",
    "overlapping images",
    "tracking windows",
    "mirror missed",
    "saturation",
)


def measurability_problems(
    scene: Scene,
    *,
    skip: tuple[str, ...] = (),
    layout: SceneLayout | None = None,
    motion_px: np.ndarray | None = None,
) -> list[str]:
    """One sentence per problem, each naming the marker(s) and a fix: outside the ROI,
    outside the depth of field, overlapping images [Eq. (3.6)], tracking windows another
    image reaches into or the sensor cuts (sized for the record's motion:
    :mod:`twin.plan.windows`), missed mirrors, saturated images
    (:mod:`twin.plan.brightness`); problems of the ``skip`` kinds left out. ``layout``:
    the scene's optical layout, ``motion_px`` each marker's largest image motion, where
    the caller has them (else computed here: the load simulated once)."""
    found = measurability_findings(scene, layout=layout, motion_px=motion_px)
    return [text for kind, text in found if kind not in skip]


def measurability_findings(
    scene: Scene, *, layout: SceneLayout | None = None, motion_px: np.ndarray | None = None
) -> list[tuple[str, str]]:
    """:func:`measurability_problems` with the kind of each (one of :data:`KINDS`)."""
    lay = layout or scene_layout(scene)
    lens, pitch = scene.lens, scene.sensor.pixel_pitch_m
    problems = _Findings()
    out = [m.id for m in lay.markers if not m.in_roi]
    if out:
        problems.append(
            "outside the ROI",
            f"markers {out} are outside the region of interest: aim the camera "
            "(camera.look_at_m) at them or enlarge sensor.roi",
        )
    for m in lay.markers:
        if not m.in_depth_of_field:
            need = (
                float(
                    blur_diameter(
                        m.optical_path_m, lens.focal_length_m, lens.f_number, lens.focus_distance_m
                    )
                )
                / pitch
            )
            problems.append(
                "blur",
                f"marker {m.id} at {m.optical_path_m:.2f} m is blurred by {need:.1f} px, beyond "
                f"the permissible {lens.permissible_blur_px:g} px: raise lens.permissible_blur_px "
                f"to {np.ceil(need):.0f}, stop down (lens.f_number) or refocus",
            )
    seen = set()
    for m in lay.markers:
        for other in m.overlaps:
            pair = tuple(sorted((m.id, other)))
            if pair in seen:
                continue
            seen.add(pair)
            o = next(x for x in lay.markers if x.id == other)
            gap = (m.apparent_diameter_px + o.apparent_diameter_px) / 2 - np.hypot(
                m.u_px - o.u_px, m.v_px - o.v_px
            )
            sf = min(m.sf_lateral_mm_per_px, o.sf_lateral_mm_per_px)
            problems.append(
                "overlapping images",
                f"the images of markers {pair[0]} and {pair[1]} overlap by {gap:.0f} px "
                "[Eq. (3.6)]: "
                f"offset one of them laterally by at least {gap * sf:.0f} mm",
            )
    motion = record_motion_px(scene, lay) if motion_px is None else motion_px
    for kind, text in window_findings(scene, lay, motion):
        problems.append(kind, text)
    if not all(m.mirrors_hit for m in lay.markers):
        missed = [m.id for m in lay.markers if not m.mirrors_hit]
        problems.append(
            "mirror missed",
            f"markers {missed} are not seen through their mirrors: the rays miss "
            "a mirror's aperture; move or enlarge the mirror",
        )
    hot = saturation_problem(scene, marker_brightness(scene, layout=lay), F_NUMBERS)
    if hot:
        problems.append("saturation", hot)
    return problems.found


class _Findings:
    """(kind, sentence) pairs as the checks find them."""

    def __init__(self) -> None:
        self.found: list[tuple[str, str]] = []

    def append(self, kind: str, text: str) -> None:
        self.found.append((kind, text))


def require_measurable(
    scene: Scene, *, layout: SceneLayout | None = None, motion_px: np.ndarray | None = None
) -> None:
    """Raise a one-line TwinError listing what prevents the measurement."""
    refuse_findings(measurability_findings(scene, layout=layout, motion_px=motion_px))


def refuse_findings(problems: list[tuple[str, str]]) -> None:
    """Raise the one-line TwinError of :func:`require_measurable` for findings already made
    (:func:`measurability_findings`); nothing when there are none."""
    if problems:
        rest = [kind for kind, _ in problems[1:]]
        kinds = ", ".join(
            f"{k} ×{rest.count(k)}" if rest.count(k) > 1 else k for k in dict.fromkeys(rest)
        )
        more = f" (+{len(rest)} more: {kinds})" if rest else ""
        raise TwinError(f"cannot be measured: {problems[0][1]}{more}")
