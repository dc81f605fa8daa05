"""``twin plan --place N``: where to put N markers so that the campaign identifies the
modes it must (:mod:`twin.plan.placement`), at what each position costs optically.

Candidates are the nodes along the lines the user's own markers hang on (a chord, a
girder; both sides where the scene has the mirror optics), each a copy of the marker of
that line moved to the node with the same jig: the same kind, size, side and mirror path.
A candidate whose image leaves the sensor's ROI, whose blur passes the permissible blur,
whose image reaches into a fiducial's window, or that does not move in the modes (a
support) is not a candidate. Each measured axis (image lateral, vertical) gives a row of the K
modes' shape components (the FE model's, at the marker), divided by the planner's
expected resolution for that marker and axis (tracking noise and heat haze,
:func:`twin.plan.planner.predictions`). Effective Independence keeps N; a kept set that
the planner refuses (overlapping images or windows) loses the named marker that
contributes least, and the choice is made again without it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from twin.errors import TwinError
from twin.plan.place_bounds import ModeBounds, mode_bounds, mode_record
from twin.plan.placement import LayoutMetrics, effective_independence, metrics
from twin.plan.targets import target_modes
from twin.plan.tradeoff import TradeoffPoint, tradeoff_curve
from twin.scene.models import Marker, Scene

#: Nodes within this (m) of a marker's node in the two transverse coordinates are its line.
LINE_TOLERANCE_M = 0.01


@dataclass(frozen=True)
class Placement:
    """A chosen layout and how it compares."""

    markers: tuple[Marker, ...]  # the chosen candidates (and the scene's fiducials)
    nodes: tuple[str, ...]  # the node each chosen marker hangs on
    chosen: LayoutMetrics
    uniform: LayoutMetrics
    own: LayoutMetrics
    modes_hz: tuple[float, ...]
    problems: tuple[str, ...]  # what the planner still finds in the chosen layout
    candidates: int  # positions along the markers' lines
    usable: int  # of them in the ROI and the DoF, clear of the fiducials, moving
    bounds: dict[str, ModeBounds]  # "chosen", "uniform", "own": Cramér–Rao per mode
    tradeoff: tuple[TradeoffPoint, ...] = ()  # with tradeoff=True: the curve against N


def _candidate_nodes(model, spec: str) -> np.ndarray | None:
    """The node indices ``--candidates`` names (None for "lines": the markers' lines)."""
    if spec == "lines":
        return None
    if spec == "all":
        return np.arange(len(model.coords))
    picked: set[int] = set()
    for part in (p.strip() for p in spec.split(",")):
        names = [
            n
            for n in model.node_names
            if n == part or (part.endswith("*") and n.startswith(part[:-1]))
        ]
        if not part or not names:
            some = ", ".join(list(model.node_names)[:4])
            raise TwinError(
                f"--candidates: {part!r} names no node of the structure (lines, all, node "
                f"names or prefixes ending in *, e.g. {some})"
            )
        picked |= {model.node_names[n] for n in names}
    return np.array(sorted(picked))


def candidate_markers(scene: Scene, model, spec: str = "lines") -> tuple[list[Marker], list[str]]:
    """The candidate positions as copies of the scene's markers (new ids from 1000 on),
    and the node names: every node along the lines of the scene's markers (``lines``), or
    the nodes ``spec`` names (``all``, node names, prefixes ending in ``*``), each a copy of
    the marker whose node is nearest across the bridge (the two transverse coordinates)."""
    from twin.structure.kinematics import attachment_node

    xyz = model.coords
    names = {i: n for n, i in model.node_names.items()}
    own = [m for m in scene.markers if not m.fiducial]
    if not own:
        raise TwinError("--place: the scene has no non-fiducial marker to copy to the candidates")
    anchors = [attachment_node(model, m) for m in own]
    nodes_of = _candidate_nodes(model, spec)
    out, nodes, taken = [], [], set()
    for j, (mk, n) in enumerate(zip(own, anchors, strict=True)):
        lever = np.asarray(mk.attach_m, float) - xyz[n]
        if nodes_of is None:
            mine = np.flatnonzero(np.abs(xyz[:, :2] - xyz[n, :2]).max(axis=1) <= LINE_TOLERANCE_M)
        else:  # each named node goes to the marker nearest it across the bridge
            across = np.stack(
                [np.linalg.norm(xyz[nodes_of, :2] - xyz[a, :2], axis=1) for a in anchors]
            )
            mine = nodes_of[np.argmin(across, axis=0) == j]
        for k in mine:
            key = (int(k), mk.side)
            if key in taken:
                continue
            taken.add(key)
            attach = tuple(float(c) for c in xyz[k] + lever)
            out.append(
                mk.model_copy(update={"id": 1000 + len(out), "attach_m": attach, "node": None})
            )
            nodes.append(names.get(int(k), str(k)))
    return out, nodes


def candidate_rows(
    scene: Scene, markers: list[Marker], modes: int | dict[str, int], why: dict | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The noise-weighted rows (2 per marker: lateral, vertical), the marker each belongs
    to, each marker's optical feasibility (its image in the ROI, its blur within the
    permissible) and the ``modes`` global modes' frequencies; ``why``, when given, gets
    how many markers each reason rules out."""
    from twin.optics.layout import scene_layout
    from twin.plan.planner import predictions
    from twin.structure.build import build_model, scene_modes
    from twin.structure.kinematics import marker_shapes

    # the scene's fiducials stay where they are: their images are in the layout too
    ids = {m.id for m in markers}
    fids = [m for m in scene.markers if m.fiducial and m.id not in ids]
    sc = scene.model_copy(update={"markers": tuple(markers) + tuple(fids)})
    model = build_model(sc)
    basis = scene_modes(sc, model)
    pick = target_modes(basis.kinds, modes)
    shapes = marker_shapes(model, basis.shapes[:, pick], sc.markers)  # (M, 3, K), m
    lay = scene_layout(sc)
    pred = predictions(sc)
    u0, v0, w, h = sc.sensor.roi_box
    rows, owner, ok, outside, blurred = [], [], [], 0, 0
    for j, (m, lm, p) in enumerate(zip(markers, lay.markers, pred, strict=False)):
        half = lm.apparent_diameter_px / 2
        inside = u0 + half <= lm.u_px <= u0 + w - half and v0 + half <= lm.v_px <= v0 + h - half
        sharp = lm.blur_px <= sc.lens.permissible_blur_px
        outside += not inside
        blurred += inside and not sharp
        ok.append(bool(inside and sharp and not m.fiducial))
        haze = p.haze_mm or 0.0
        for axis, sigma in ((0, p.field_lateral_mm), (1, p.field_vertical_mm)):
            total = float(np.hypot(sigma, haze))
            weight = 1.0 / total if np.isfinite(total) and total > 0 else 0.0
            rows.append(shapes[j, axis] * 1e3 * weight)  # mm of shape per mm of noise
            owner.append(j)
    rows, owner, ok = np.array(rows), np.array(owner), np.array(ok)
    optical = ok.copy()
    ok &= ~_near_fiducial(sc, lay)[: len(markers)]
    near = int((optical & ~ok).sum())
    # a position that does not move in any of the modes (a support) measures nothing
    energy = np.bincount(owner, weights=(rows**2).sum(axis=1), minlength=len(ok))
    still = ok & ~(energy > 1e-6 * max(float(energy.max()), 1e-300))
    ok &= ~still
    if why is not None:
        why.update({"outside the ROI": outside, "beyond the permissible blur": int(blurred),
                    "in a fiducial's window": near, "not moving": int(still.sum())})  # fmt: skip
    return rows, owner, ok, basis.frequencies_hz[pick]


def _near_fiducial(scene: Scene, lay) -> np.ndarray:
    """Markers whose image, with its motion over the record, reaches into a fiducial's
    window (its image + 12 px) or a fiducial's image into theirs: the fiducials stay."""
    from twin.plan.windows import record_motion_px
    from twin.tracking.rois import ROI_MARGIN_PX

    motion = record_motion_px(scene, lay)
    fid = [j for j, m in enumerate(scene.markers) if m.fiducial]
    out = np.zeros(len(lay.markers), bool)
    for j, lm in enumerate(lay.markers):
        for f in fid:
            fl = lay.markers[f]
            half = (lm.apparent_diameter_px + fl.apparent_diameter_px) / 2
            reach = half + 2 * ROI_MARGIN_PX + motion[j] + motion[f]
            out[j] |= j != f and abs(lm.u_px - fl.u_px) < reach and abs(lm.v_px - fl.v_px) < reach
    return out


def uniform_layout(candidates: list[Marker], allowed: np.ndarray, n: int) -> list[int]:
    """N allowed candidates spread evenly: shared between the lines (a side, a chord) in
    proportion to their lengths in candidates, evenly along each line."""
    lines: dict[tuple, list[int]] = {}
    for i in np.flatnonzero(allowed):
        m = candidates[i]
        key = (m.side, round(m.attach_m[0], 2), round(m.attach_m[1], 2))
        lines.setdefault(key, []).append(int(i))
    total = sum(len(v) for v in lines.values())
    if total <= n:
        return sorted(i for v in lines.values() for i in v)
    share = {k: max(1, round(n * len(v) / total)) for k, v in lines.items()}
    while sum(share.values()) > n:
        share[max(share, key=share.get)] -= 1
    while sum(share.values()) < n:
        share[max(lines, key=lambda k: len(lines[k]) - share[k])] += 1
    out = []
    for k, idx in lines.items():
        idx = sorted(idx, key=lambda i: candidates[i].attach_m[2])
        take = min(share[k], len(idx))
        out += [idx[round(float(t))] for t in np.linspace(0, len(idx) - 1, take)] if take else []
    return sorted(out)


def _mentioned(problems: list[str]) -> set[int]:
    """Marker ids a planner problem names."""
    ids: set[int] = set()
    for p in problems:
        for m in re.finditer(r"markers? (\d+)(?: and (\d+))?", p):
            ids |= {int(g) for g in m.groups() if g}
    return ids


def place_markers(
    scene: Scene,
    n: int,
    modes: int | dict[str, int],
    *,
    max_rounds: int = 30,
    tradeoff: bool = False,
    candidates: str = "lines",
) -> Placement:
    """Choose ``n`` marker positions for the first ``modes`` global FE modes, or the
    modes named by kind (:func:`target_modes`; module description); the chosen, the
    uniform and the scene's own layout compared, each with the Cramér–Rao bounds of the
    modes for the scene's record (:mod:`twin.plan.place_bounds`); with ``tradeoff`` the
    identifiable modes for every N (:mod:`twin.plan.tradeoff`); ``candidates`` as for
    :func:`candidate_markers`."""
    from twin.plan.checks import measurability_problems
    from twin.structure.build import build_model

    if n < 1 or (isinstance(modes, int) and modes < 1):
        raise TwinError(f"--place / --modes: must be >= 1 (got {n}, {modes})")
    candidates, nodes = candidate_markers(scene, build_model(scene), candidates)
    fiducials = [m for m in scene.markers if m.fiducial]
    why: dict[str, int] = {}
    rows, owner, allowed, freqs = candidate_rows(scene, candidates, modes, why)
    if allowed.sum() < n:
        ruled = "; ".join(f"{k}: {v}" for k, v in why.items() if v)
        raise TwinError(
            f"--place: only {int(allowed.sum())} of {len(candidates)} candidate positions "
            f"are usable, fewer than {n} ({ruled}): --candidates all, another camera "
            "position or focal length (twin plan --camera-m/--focal-lengths-m)"
        )
    usable = int(allowed.sum())
    allowed = allowed.copy()
    problems: list[str] = []
    for _ in range(max_rounds):
        chosen = effective_independence(rows, owner, n, allowed=allowed)
        trial = scene.model_copy(
            update={"markers": tuple(fiducials + [candidates[i] for i in chosen])}
        )
        problems = measurability_problems(trial)
        named = _mentioned(problems) & {candidates[i].id for i in chosen}
        if not problems or not named or allowed.sum() <= n:
            break
        weakest = _weakest([i for i in chosen if candidates[i].id in named], rows, owner, chosen)
        allowed[weakest] = False
    own_rows, _, _, _ = candidate_rows(scene, list(scene.markers), modes)
    layouts = {
        "chosen": rows[np.isin(owner, chosen)],
        "uniform": rows[np.isin(owner, uniform_layout(candidates, allowed, n))],
        "own": own_rows,
    }
    rec = mode_record(scene, modes)
    return Placement(
        markers=tuple(fiducials + [candidates[i] for i in chosen]),
        nodes=tuple(nodes[i] for i in chosen),
        chosen=metrics(layouts["chosen"]),
        uniform=metrics(layouts["uniform"]),
        own=metrics(own_rows),
        bounds={name: mode_bounds(r, rec) for name, r in layouts.items()},
        tradeoff=tuple(
            tradeoff_curve(
                rows, owner, allowed, rec, lambda k: uniform_layout(candidates, allowed, k)
            )
        )
        if tradeoff
        else (),
        modes_hz=tuple(float(f) for f in freqs),
        problems=tuple(problems),
        candidates=len(candidates),
        usable=usable,
    )


def _weakest(named: list[int], rows: np.ndarray, owner: np.ndarray, chosen: list[int]) -> int:
    """Of the named chosen candidates, the one whose rows carry least of the layout's
    information (its Effective Independence share)."""
    sel = np.isin(owner, chosen)
    q = np.linalg.pinv(rows[sel].T @ rows[sel])
    share = {
        i: float(np.einsum("ij,jk,ik->", rows[owner == i], q, rows[owner == i])) for i in named
    }
    return min(share, key=share.get)
