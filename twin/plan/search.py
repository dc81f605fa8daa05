"""Layout search: the focal length and camera position that measure best, and the jig
offsets that keep marker images apart [Eq. (3.6)].

For every candidate (focal length × camera position) the planner of
:mod:`twin.plan.planner` sets the focus and F-number; a candidate that fails on framing
(markers or their tracking windows off the sensor's ROI) is re-aimed at the markers
(:func:`reaimed`) and planned again; a candidate whose only problem is overlapping images
gets jig offsets proposed by :func:`propose_offsets`. Among the
candidates with no problem left, the one with the finest mean displacement resolution
wins (a longer lens or a closer camera, as long as every marker stays in the ROI and in
the depth of field); when none is free of problems, the one with the fewest is shown with
its problems.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from twin.optics.layout import scene_layout
from twin.plan.brightness import MIN_PEAK_DN
from twin.plan.planner import F_NUMBERS, Plan, plan
from twin.plan.windows import record_motion_px, window_intrusions
from twin.scene.models import Scene


def with_plan(scene: Scene, p: Plan) -> Scene:
    """``scene`` with the plan's focus, F-number and focal length."""
    lens = scene.lens.model_copy(
        update={
            "focus_distance_m": p.focus_distance_m,
            "f_number": p.f_number,
            "focal_length_m": p.focal_length_m,
        }
    )
    return scene.model_copy(update={"lens": lens})


def _framing(problem: str) -> bool:
    """Whether a plan's problem is one of framing (markers or their windows off the ROI)."""
    return "outside the region of interest" in problem or "sensor ROI's edge" in problem


def reaimed(scene: Scene, *, iterations: int = 3) -> Scene:
    """``scene`` with the camera turned (position and up kept) so that the markers' images —
    their bounding box, each image's full diameter — sit in the middle of the sensor's ROI:
    a candidate lens that frames the layout differently is aimed at it rather than failing
    on framing with the user's aim point."""
    sc = scene
    u0, v0, w, h = scene.sensor.roi_box
    goal = np.array([u0 + (w - 1) / 2, v0 + (h - 1) / 2])
    for _ in range(iterations):
        lay = scene_layout(sc)
        r = np.array([m.apparent_diameter_px / 2 for m in lay.markers])
        uv = np.array([[m.u_px, m.v_px] for m in lay.markers])
        centre = ((uv - r[:, None]).min(axis=0) + (uv + r[:, None]).max(axis=0)) / 2
        cam = lay.camera
        ray = np.array(
            [(centre[0] - goal[0]) / cam.focal_px, (centre[1] - goal[1]) / cam.focal_px, 1.0]
        )
        direction = cam.rotation.T @ (ray / np.linalg.norm(ray))
        pos = np.asarray(sc.camera.position_m, float)
        reach = float(np.linalg.norm(np.asarray(sc.camera.look_at_m, float) - pos))
        aim = tuple(float(v) for v in pos + direction * reach)
        sc = sc.model_copy(update={"camera": sc.camera.model_copy(update={"look_at_m": aim})})
    return sc


def _overlap_pairs(scene: Scene) -> list[tuple[int, int, float]]:
    lay = scene_layout(scene)
    by = {m.id: m for m in lay.markers}
    out, seen = [], set()
    for m in lay.markers:
        for o in m.overlaps:
            pair = tuple(sorted((m.id, o)))
            if pair not in seen:
                seen.add(pair)
                a, b = by[pair[0]], by[pair[1]]
                gap = (a.apparent_diameter_px + b.apparent_diameter_px) / 2 - np.hypot(
                    a.u_px - b.u_px, a.v_px - b.v_px
                )
                out.append((pair[0], pair[1], float(gap)))
    return out


def _window_deficits(scene: Scene) -> list[tuple[int, int, float]]:
    """(id, id, px) for every pair of markers one of whose images reaches into the other's
    tracking window (:func:`twin.plan.windows.window_intrusions`), by how far."""
    lay = scene_layout(scene)
    ids = [m.id for m in lay.markers]
    worst: dict[tuple[int, int], float] = {}
    for i, j, depth in window_intrusions(scene, lay, record_motion_px(scene, lay)):
        key = (min(ids[i], ids[j]), max(ids[i], ids[j]))
        worst[key] = max(worst.get(key, 0.0), depth)
    return [(a, b, d) for (a, b), d in worst.items()]


def propose_offsets(
    scene: Scene, *, margin_px: float = 4.0, max_steps: int = 60
) -> tuple[Scene, list[dict]]:
    """Lateral jig offsets that keep every marker's image out of the others' tracking
    windows (so its images do not overlap either, Eq. (3.6)).

    Greedy: for each pair too close the further marker is moved sideways (world x,
    alternating sides along the line) by the shortfall plus ``margin_px``, converted with
    its lateral scaling factor; repeated until no image reaches into another's window
    (:func:`_window_deficits`, the windows of :mod:`twin.plan.windows`). Returns the scene with the
    offsets and one row per moved marker (``id``, ``jig_offset_m``, ``moved_mm``).
    """
    markers = {m.id: m for m in scene.markers}
    moved: dict[int, float] = {}
    sc = scene
    for _ in range(max_steps):
        pairs = _window_deficits(sc)
        if not pairs:
            break
        lay = {m.id: m for m in scene_layout(sc).markers}
        a, b, gap = max(pairs, key=lambda p: p[2])
        far = max((a, b), key=lambda i: lay[i].optical_path_m)
        order = sorted(markers, key=lambda i: lay[i].optical_path_m)
        side = 1.0 if order.index(far) % 2 else -1.0
        step_m = (gap + margin_px) * lay[far].sf_lateral_mm_per_px * 1e-3
        mk = markers[far]
        off = np.asarray(mk.jig_offset_m, float) + np.array([side * step_m, 0.0, 0.0])
        markers[far] = mk.model_copy(update={"jig_offset_m": tuple(float(v) for v in off)})
        moved[far] = moved.get(far, 0.0) + side * step_m
        sc = sc.model_copy(update={"markers": tuple(markers[m.id] for m in scene.markers)})
    rows = [
        {
            "id": i,
            "jig_offset_m": list(markers[i].jig_offset_m),
            "moved_mm": round(d * 1e3, 1),
        }
        for i, d in sorted(moved.items())
    ]
    return sc, rows


@dataclass(frozen=True)
class Candidate:
    """One evaluated set-up."""

    focal_length_m: float
    camera_m: tuple[float, float, float]
    plan: Plan
    offsets: list[dict]
    problems: list[str]
    mean_resolution_mm: float | None
    look_at_m: tuple[float, float, float] | None = None  # where it aims (re-aimed or kept)


@dataclass(frozen=True)
class Search:
    """The chosen set-up and every candidate tried."""

    best: Candidate
    scene: Scene  # the chosen set-up as a scene (lens, camera, offsets)
    candidates: list[Candidate] = field(default_factory=list)


def search_layout(
    scene: Scene,
    *,
    focal_lengths_m: tuple[float, ...] | None = None,
    cameras_m: tuple[tuple[float, float, float], ...] | None = None,
    offsets: bool = True,
    f_numbers: tuple[float, ...] = F_NUMBERS,
    progress: Callable[[int, int], None] | None = None,
) -> Search:
    """Try every focal length × camera position; return the best measurable set-up.

    Parameters
    ----------
    scene : Scene
        The layout (look-at kept for every camera position).
    focal_lengths_m : tuple of float, optional
        Candidate focal lengths (default the scene's).
    cameras_m : tuple of (x, y, z), optional
        Candidate camera positions (default the scene's).
    offsets : bool
        Propose lateral jig offsets where images overlap [Eq. (3.6)].
    f_numbers : tuple of float
        The lens's stops.
    progress : callable, optional
        ``progress(done, total)`` after each candidate.

    Returns
    -------
    Search
        The candidate with the finest mean resolution among those without problems (else
        the one with fewest), its scene, and every candidate tried.
    """
    fls = focal_lengths_m or (scene.lens.focal_length_m,)
    cams = cameras_m or (tuple(scene.camera.position_m),)
    tried = []
    for cam in cams:
        for f in fls:
            sc = scene.model_copy(
                update={
                    "lens": scene.lens.model_copy(update={"focal_length_m": f}),
                    "camera": scene.camera.model_copy(update={"position_m": tuple(cam)}),
                }
            )
            p = plan(sc, f_numbers=f_numbers)
            if any(_framing(q) for q in p.problems):  # re-aimed at the markers' images
                sc = reaimed(sc)
                p = plan(sc, f_numbers=f_numbers)
            planned = with_plan(sc, p)
            rows: list[dict] = []
            problems = list(p.problems)
            if offsets and any("overlap" in q or "tracking window" in q for q in problems):
                planned, rows = propose_offsets(planned)
                p = plan(planned, f_numbers=f_numbers)
                planned = with_plan(planned, p)
                problems = list(p.problems)
            dark = [m.id for m in p.markers if m.peak_dn < MIN_PEAK_DN]
            if dark:
                problems.append(
                    f"markers {dark} would read below {MIN_PEAK_DN:g} DN at F/{p.f_number:g}: "
                    "more light (illumination), a longer exposure or a shorter lens"
                )
            # no mean where a marker has no figure (its image leaves its window: lost)
            res = float(np.mean([m.field_resolution_mm for m in p.markers]))
            res = res if np.isfinite(res) else None
            aim = tuple(float(v) for v in planned.camera.look_at_m)
            tried.append((Candidate(f, tuple(cam), p, rows, problems, res, aim), planned))
            if progress:
                progress(len(tried), len(cams) * len(fls))
    ok = [t for t in tried if not t[0].problems]
    pool = ok or sorted(tried, key=lambda t: len(t[0].problems))[:1]
    best, best_scene = min(pool, key=lambda t: t[0].mean_resolution_mm or np.inf)
    return Search(best, best_scene, [t[0] for t in tried])
