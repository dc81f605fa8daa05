"""A scene's frame renderer, set up in stages: Mitsuba, then every marker rendered once."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

from twin.backend import choose_variant, load_mitsuba, require_memory
from twin.optics.layout import SceneLayout, scene_layout
from twin.render.appearance import motion_margin_px, render_appearances
from twin.render.frames import FrameRenderer
from twin.scene.models import Scene
from twin.structure.truth import GroundTruth


def frame_renderer(
    mi: ModuleType,
    scene: Scene,
    gt: GroundTruth,
    *,
    spp: int,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    layout: SceneLayout | None = None,
) -> FrameRenderer:
    """Render every marker once (crops sized to the record's motion) and return the fast
    path's frame renderer for a record.

    Parameters
    ----------
    mi : module
        Mitsuba with its variant set.
    scene : Scene
        The set-up.
    gt : GroundTruth
        The record whose motion sizes the crops.
    spp, seed : int
        Samples per pixel and seed.
    progress : callable, optional
        ``progress(done, total)`` per marker.
    layout : SceneLayout, optional
        The scene's optical layout where the caller has it.

    Returns
    -------
    FrameRenderer
    """
    lay = layout or scene_layout(scene)
    apps = render_appearances(
        mi,
        scene,
        spp=spp,
        seed=seed,
        margin_px=motion_margin_px(scene, gt.marker_displacement_m, layout=lay),
        progress=progress,
        layout=lay,
    )
    return FrameRenderer(scene, apps, seed=seed, layout=lay)


def staged_renderer(
    scene: Scene,
    gt: GroundTruth,
    *,
    spp: int,
    seed: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    variant: str = "llvm",
    layout: SceneLayout | None = None,
) -> tuple[ModuleType, FrameRenderer]:
    """Mitsuba (``llvm_ad_mono``, or what ``variant`` picks:
    :func:`twin.backend.choose_variant`) and the frame renderer of a record.

    Parameters
    ----------
    scene : Scene
        The set-up.
    gt : GroundTruth
        The record.
    spp, seed : int
        Samples per pixel and seed.
    progress : callable, optional
        ``progress(stage, done, total)``; the renders are its ``"appearances"`` stage.

    Returns
    -------
    mi : module
        Mitsuba, variant set.
    renderer : FrameRenderer
    """
    _, _, w, h = scene.sensor.roi_box
    # a float32 radiance frame, its exposure buffers and the integer read-out, twice over
    # (the writer holds the previous frame while the next one is made)
    require_memory(
        2 * w * h * (4 * 3 + 2), "sensor.roi", f"one {w} × {h} px frame", "read out a smaller ROI"
    )
    mi = load_mitsuba(choose_variant(variant))
    renderer = frame_renderer(
        mi,
        scene,
        gt,
        spp=spp,
        seed=seed,
        progress=(lambda d, t: progress("appearances", d, t)) if progress else None,
        layout=layout,
    )
    return mi, renderer
