"""Mitsuba 3 scene of one marker seen by the scene's camera, built near the origin.

Mitsuba offsets secondary rays by ~1500·2⁻²⁴ of the coordinates' magnitude (about 0.8 mm
at 9 m; ../shared/RENDERING_NOTES.md), so each marker is rendered in its own small scene:
the marker at the origin and the camera at its relative position. Markers seen through
plane mirrors are placed at their exact virtual (unfolded) position.

Camera: ``thinlens`` with the field of view derived from the scene's image distance (f for
the pinhole scale of Eq. 2.6, v = fD/(D − f) for a Gaussian thin lens) and an aperture
chosen so that the blur circle equals Eq. (3.4) exactly: Mitsuba's blur on the film is
A·f_img·|1/d − 1/D| (A the aperture diameter), so A = (f/F)·v/f_img.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import numpy as np

from twin.optics.dof import image_distance
from twin.render import geometry
from twin.scene.models import Marker, Scene

#: Coaxial source radius as a multiple of (pupil radius + marker diameter): a pupil point a
#: looking through cube point q sees the source at a + 2(c − q), so this must exceed 1.
COAXIAL_MARGIN = 1.3
#: The local scene is built this many times larger than life. Mitsuba offsets each new ray
#: by at least ~1500·2⁻²⁴ ≈ 0.09 mm (whatever the coordinates), which at true size darkens
#: bands ~0.1 mm wide along an 8 mm cube's roof edges (3 % of its area, measured); scaling
#: every length (camera distance, aperture, focus distance, marker) leaves the image
#: unchanged and the offset negligible.
SCENE_SCALE = 100.0
#: Reflectance of the grey backdrop behind printed targets (set the scene's
#: ``illumination.background_radiance`` to this × the daylight radiance).
BACKDROP_REFLECTANCE = 0.2


@dataclass(frozen=True)
class CropSpec:
    """Which part of the full sensor a render covers (pixels)."""

    u0: int
    v0: int
    width: int
    height: int


@lru_cache(maxsize=32)
def _mesh_file(kind: str, diameter_m: float) -> str:
    if kind == "corner_cube":
        mesh = geometry.corner_cube_solid(diameter_m)
    elif kind == "hollow_corner_cube":
        mesh = geometry.corner_cube_hollow(diameter_m)
    else:
        mesh = geometry.disk(diameter_m)
    path = Path(tempfile.gettempdir()) / f"twin_{kind}_{diameter_m * 1e3:.4f}mm.ply"
    if not path.exists():
        mesh.export(path)
    return str(path)


def camera_to_world(origin: np.ndarray, look: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Mitsuba's look-at matrix (columns: left, up, forward, origin), built in float64.

    ``ScalarTransform4f.look_at`` forms ``target − origin`` in single precision; with the
    camera ~10³ m from the origin of the (scaled) local scene that tilts the view by
    ~0.1 px. Building the rotation in double precision avoids it.
    """
    fwd = look / np.linalg.norm(look)
    left = np.cross(up, fwd)
    left /= np.linalg.norm(left)
    new_up = np.cross(fwd, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, fwd, origin
    return m


def camera_lens(scene: Scene) -> tuple[float, float]:
    """Image distance f_img used for the field of view, and the Mitsuba aperture radius."""
    lens = scene.lens
    v = float(image_distance(lens.focal_length_m, lens.focus_distance_m))
    f_img = lens.focal_length_m if lens.scale_model == "pinhole" else v
    aperture = lens.focal_length_m / lens.f_number * v / f_img
    return f_img, aperture / 2


def marker_scene_dict(
    mi: ModuleType,
    scene: Scene,
    marker: Marker,
    virtual_position_m: np.ndarray,
    crop: CropSpec,
    *,
    spp: int,
    seed: int = 0,
    camera_position_m: np.ndarray | None = None,
    camera_rotation: np.ndarray | None = None,
    radiance: float = 1.0,
) -> dict:
    """A Mitsuba scene dict: ``marker`` at the origin, the camera at its relative position.

    Parameters
    ----------
    virtual_position_m : (3,) array
        Marker centre (front-face centre) in world coordinates, already unfolded through any
        mirrors.
    camera_position_m, camera_rotation : array, optional
        Lens centre and world→camera rotation (rows x_c, y_c, z_c; see
        :mod:`twin.optics.camera`), default the scene's camera; a swaying camera passes its
        pose here.
    radiance : float
        Radiance of the coaxial source or of an LED's face (relative units).
    """
    T = mi.ScalarTransform4f
    cam = np.asarray(scene.camera.position_m if camera_position_m is None else camera_position_m)
    if camera_rotation is None:
        look = np.asarray(scene.camera.look_at_m) - np.asarray(scene.camera.position_m)
        up = list(scene.camera.up)
    else:
        look, up = camera_rotation[2], (-camera_rotation[1]).tolist()
    k = SCENE_SCALE
    rel_cam = (cam - virtual_position_m) * k
    f_img, ap_r = camera_lens(scene)
    ap_r *= k
    w_px, h_px = scene.sensor.resolution_px
    pitch = scene.sensor.pixel_pitch_m
    fov = float(np.degrees(2 * np.arctan(w_px * pitch / (2 * f_img))))
    to_cam = rel_cam / np.linalg.norm(rel_cam)
    sensor = {
        "type": "thinlens",
        "fov": fov,
        "fov_axis": "x",
        "aperture_radius": ap_r,
        "focus_distance": scene.lens.focus_distance_m * k,
        "to_world": T(
            camera_to_world(rel_cam, np.asarray(look, float), np.asarray(up, float)).tolist()
        ),
        "film": {
            "type": "hdrfilm",
            "width": w_px,
            "height": h_px,
            "crop_offset_x": crop.u0,
            "crop_offset_y": crop.v0,
            "crop_width": crop.width,
            "crop_height": crop.height,
            "rfilter": {"type": "box"},
            "pixel_format": "luminance",
        },
        "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
    }
    rot = geometry.orientation_to(to_cam)
    m4 = np.eye(4)
    m4[:3, :3] = rot * k
    pose = T(m4.tolist())
    d: dict = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 12, "rr_depth": 20},
        "sensor": sensor,
    }
    if marker.kind in ("corner_cube", "hollow_corner_cube"):
        bsdf = (
            {"type": "dielectric", "int_ior": geometry.N_BK7, "ext_ior": 1.000277}
            if marker.kind == "corner_cube"
            else {"type": "twosided", "bsdf": {"type": "conductor", "material": "Al"}}
        )
        d["marker"] = {
            "type": "ply",
            "filename": _mesh_file(marker.kind, marker.diameter_m),
            "face_normals": True,
            "to_world": pose,
            "bsdf": bsdf,
        }
        src_r = COAXIAL_MARGIN * (ap_r + marker.diameter_m * k)
        axis = look / np.linalg.norm(look)
        src_pose = (
            T().translate((rel_cam - 1e-3 * k * axis).tolist())
            @ T(
                np.block(
                    [
                        [geometry.orientation_to(axis), np.zeros((3, 1))],
                        [np.zeros((1, 3)), np.ones((1, 1))],
                    ]
                ).tolist()
            )
            @ T().scale([src_r, src_r, 1.0])
        )
        d["coaxial_light"] = {
            "type": "disk",
            "to_world": src_pose,
            "emitter": {"type": "area", "radiance": {"type": "uniform", "value": radiance}},
        }
    elif marker.kind == "led":
        d["marker"] = {
            "type": "ply",
            "filename": _mesh_file("disk", marker.diameter_m),
            "to_world": pose,
            "bsdf": {"type": "diffuse", "reflectance": 0.0},
            "emitter": {"type": "area", "radiance": {"type": "uniform", "value": radiance}},
        }
    else:  # printed target: a square of side `diameter_m` with a speckle print, daylight
        pattern = geometry.speckle_pattern(seed=marker.id)
        half = marker.diameter_m * k / 2
        d["marker"] = {
            "type": "rectangle",
            "to_world": pose @ T().scale([half / k, half / k, 1.0]),
            "bsdf": {
                "type": "diffuse",
                "reflectance": {
                    "type": "bitmap",
                    "bitmap": mi.Bitmap(pattern[..., None]),
                    "raw": True,
                    "filter_type": "bilinear",
                },
            },
        }
        # a grey backdrop (guardrail, deck) 2 cm behind, so the crop blends into the frame's
        # background of BACKDROP_REFLECTANCE × radiance
        d["backdrop"] = {
            "type": "rectangle",
            "to_world": pose
            @ T().translate([0.0, 0.0, -0.02])
            @ T().scale([4 * half / k, 4 * half / k, 1.0]),
            "bsdf": {"type": "diffuse", "reflectance": BACKDROP_REFLECTANCE},
        }
        d["daylight"] = {"type": "constant", "radiance": {"type": "uniform", "value": radiance}}
    return d
