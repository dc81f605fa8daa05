"""Build the optics objects (camera model, mirror chains) from a validated scene."""

from __future__ import annotations

from typing import TYPE_CHECKING

from twin.optics.camera import CameraModel, look_at_rotation
from twin.optics.distortion import BrownConrady
from twin.optics.dof import image_distance
from twin.optics.mirrors import PlaneMirror

if TYPE_CHECKING:
    from twin.scene.models import Marker, Mirror, Scene


def plane_mirror(m: Mirror) -> PlaneMirror:
    """The optics object for a scene mirror."""
    return PlaneMirror(m.name, m.center_m, m.normal, m.size_m, m.reflectance)


def mirror_chain(scene: Scene, marker: Marker) -> list[PlaneMirror]:
    """Mirrors the camera sees ``marker`` through, in order from the camera."""
    return [plane_mirror(scene.mirror(name)) for name in marker.view]


def camera_model(
    scene: Scene, *, scale_model: str | None = None, calculated: bool = False
) -> CameraModel:
    """Pinhole model of the scene's camera: how it images (default), or, with
    ``calculated``, how its user calculates scaling factors.

    Parameters
    ----------
    scale_model : {"pinhole", "thin_lens"}, optional
        Image distance f or v = fD/(D − f); default: the scene's ``lens.scale_model``.
    calculated : bool
        The scale the user's formula assumes (``scale_model``) even where the scene's
        ``lens.prescription`` is a real lens, whose traced image scale the images have
        (twin.optics.real_lens) — the conversion of tracked pixels to millimetres.
    """
    model = scale_model or scene.lens.scale_model
    lens = scene.lens
    if lens.prescription != "ideal" and not calculated and scale_model is None:
        from twin.optics.real_lens import real_lens

        dist = real_lens(
            lens.focal_length_m, lens.f_number, lens.focus_distance_m
        ).image_distance_m()
    elif model == "pinhole":
        dist = lens.focal_length_m
    elif model == "thin_lens":
        dist = float(image_distance(lens.focal_length_m, lens.focus_distance_m))
    else:
        raise ValueError(f"unknown scale model {model!r}")
    cam = scene.camera
    d = lens.distortion
    return CameraModel(
        position_m=cam.position_m,
        rotation=look_at_rotation(cam.position_m, cam.look_at_m, cam.up),
        image_distance_m=dist,
        pixel_pitch_m=scene.sensor.pixel_pitch_m,
        resolution_px=scene.sensor.resolution_px,
        distortion=None if d is None else BrownConrady(d.k1, d.k2, d.p1, d.p2, d.k3),
    )
