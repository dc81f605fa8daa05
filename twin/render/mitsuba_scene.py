"""Mitsuba 3 scene of one marker seen by the scene's camera, built near the origin.

Mitsuba offsets secondary rays by ~1500·2⁻²⁴ of the coordinates' magnitude (about 0.8 mm
at 9 m; ../shared/RENDERING_NOTES.md), so each marker is rendered in its own small scene:
the marker at the origin and the camera at its relative position. Markers seen through
plane mirrors are placed at their exact virtual (unfolded) position.

Camera: ``thinlens`` with the field of view derived from the scene's image distance (f for
the pinhole scale of Eq. (2.6), v = fD/(D − f) for a Gaussian thin lens) and an aperture
chosen so that the blur circle equals Eq. (3.4) exactly: Mitsuba's blur on the film is
A·f_img·|1/d − 1/D| (A the aperture diameter), so A = (f/F)·v/f_img.
"""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import numpy as np

from twin.fileio import atomic_bytes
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
#: The backdrop sits this far behind a printed target and is this many times its size.
BACKDROP_GAP_M = 0.02
BACKDROP_SIZE = 4.0
#: Refractive index of air (dry, 15 °C, 589 nm) around the BK7 prism.
AIR_IOR = 1.000277
#: The coaxial source sits this far in front of the lens (real size), so the lens does not
#: shadow it.
COAXIAL_SETBACK_M = 1e-3
#: Path depth: a ray into a corner cube refracts in, reflects three times and refracts out
#: (5 bounces) and may do it twice through the beam splitter; Russian roulette only after
#: that.
MAX_DEPTH = 12
RR_DEPTH = 20


@dataclass(frozen=True)
class CropSpec:
    """Which part of the full sensor a render covers (pixels)."""

    u0: int
    v0: int
    width: int
    height: int


@lru_cache(maxsize=32)
def _mesh_file(kind: str, diameter_m: float) -> str:
    """A PLY of the marker's mesh in the temporary folder, named by the hash of its bytes:
    a changed geometry never reuses a stale file, and the file is renamed into place whole,
    so a Dask worker never reads a half-written one."""
    if kind == "corner_cube":
        mesh = geometry.corner_cube_solid(diameter_m)
    elif kind == "hollow_corner_cube":
        mesh = geometry.corner_cube_hollow(diameter_m)
    else:
        mesh = geometry.disk(diameter_m)
    data = mesh.export(file_type="ply")
    digest = hashlib.sha256(data).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / f"twin_{kind}_{diameter_m * 1e3:.4f}mm_{digest}.ply"
    if not path.exists():
        atomic_bytes(path, data)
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
    """Image distance f_img used for the field of view, and the Mitsuba aperture radius.

    A real lens (``lens.prescription``): its traced image scale, and its entrance pupil
    f/N as the aperture (the marker is then rendered in focus and blurred by the traced
    PSF afterwards, twin.render.appearance.render_crop)."""
    lens = scene.lens
    if lens.prescription != "ideal":
        from twin.optics.view import camera_model

        return camera_model(scene).image_distance_m, lens.focal_length_m / lens.f_number / 2
    v = float(image_distance(lens.focal_length_m, lens.focus_distance_m))
    f_img = lens.focal_length_m if lens.scale_model == "pinhole" else v
    aperture = lens.focal_length_m / lens.f_number * v / f_img
    return f_img, aperture / 2


def _sensor(
    scene: Scene,
    rel_cam: np.ndarray,
    look: np.ndarray,
    up: np.ndarray,
    crop: CropSpec,
    spp: int,
    seed: int,
    oversample: int = 1,
) -> dict:
    """The ``thinlens`` sensor at ``rel_cam`` (scaled local coordinates) over ``crop``
    (``oversample``: that many film pixels across each sensor pixel)."""
    k = SCENE_SCALE
    n = int(oversample)
    f_img, ap_r = camera_lens(scene)
    w_px, h_px = scene.sensor.resolution_px
    fov = float(np.degrees(2 * np.arctan(w_px * scene.sensor.pixel_pitch_m / (2 * f_img))))
    return {
        "type": "thinlens",
        "fov": fov,
        "fov_axis": "x",
        "aperture_radius": ap_r * k,
        # a real lens's blur is its traced PSF, applied afterwards: focus on the marker
        "focus_distance": (
            scene.lens.focus_distance_m * k
            if scene.lens.prescription == "ideal"
            else float(np.linalg.norm(rel_cam))
        ),
        "to_world": mi_transform(camera_to_world(rel_cam, look, up)),
        # Mitsuba clips beyond 10⁴ scene units by default: a marker past 100 m (× the
        # scene scale) would vanish
        "far_clip": float(max(1e4, 4 * np.linalg.norm(rel_cam))),
        "film": {
            "type": "hdrfilm",
            "width": w_px * n,
            "height": h_px * n,
            "crop_offset_x": crop.u0 * n,
            "crop_offset_y": crop.v0 * n,
            "crop_width": crop.width * n,
            "crop_height": crop.height * n,
            "rfilter": {"type": "box"},
            "pixel_format": "luminance",
        },
        "sampler": {"type": "multijitter", "sample_count": int(spp), "seed": int(seed)},
    }


def mi_transform(matrix: np.ndarray) -> object:
    """A 4×4 numpy matrix as Mitsuba's ``ScalarTransform4f`` (Mitsuba must be imported)."""
    import mitsuba as mi

    return mi.ScalarTransform4f(np.asarray(matrix).tolist())


def _retroreflector(
    marker: Marker,
    pose: object,
    rel_cam: np.ndarray,
    look: np.ndarray,
    ap_r: float,
    radiance: float,
) -> dict:
    """A corner cube (BK7 prism or hollow aluminium) and the coaxial source: a disk just in
    front of the lens, facing along the view axis (the beam splitter's image of the lamp)."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    k = SCENE_SCALE
    bsdf = (
        {"type": "dielectric", "int_ior": geometry.N_BK7, "ext_ior": AIR_IOR}
        if marker.kind == "corner_cube"
        else {"type": "twosided", "bsdf": {"type": "conductor", "material": "Al"}}
    )
    src_r = COAXIAL_MARGIN * (ap_r + marker.diameter_m * k)
    axis = look / np.linalg.norm(look)
    rot = np.eye(4)
    rot[:3, :3] = geometry.orientation_to(axis)
    src_pose = (
        T().translate((rel_cam - COAXIAL_SETBACK_M * k * axis).tolist())
        @ mi_transform(rot)
        @ T().scale([src_r, src_r, 1.0])
    )
    return {
        "marker": {
            "type": "ply",
            "filename": _mesh_file(marker.kind, marker.diameter_m),
            "face_normals": True,
            "to_world": pose,
            "bsdf": bsdf,
        },
        "coaxial_light": {
            "type": "disk",
            "to_world": src_pose,
            "emitter": {"type": "area", "radiance": {"type": "uniform", "value": radiance}},
        },
    }


def _led(marker: Marker, pose: object, radiance: float) -> dict:
    """An LED: a black emitting disk of the marker's diameter."""
    return {
        "marker": {
            "type": "ply",
            "filename": _mesh_file("disk", marker.diameter_m),
            "to_world": pose,
            "bsdf": {"type": "diffuse", "reflectance": 0.0},
            "emitter": {"type": "area", "radiance": {"type": "uniform", "value": radiance}},
        }
    }


def _printed(mi: ModuleType, marker: Marker, pose: object, radiance: float) -> dict:
    """A printed target: a square of side ``diameter_m`` with a speckle print, a grey
    backdrop behind it (so the crop blends into the frame's background of
    ``BACKDROP_REFLECTANCE`` × radiance) and uniform daylight."""
    T = mi.ScalarTransform4f
    pattern = geometry.speckle_pattern(seed=marker.id)
    half = marker.diameter_m / 2
    return {
        "marker": {
            "type": "rectangle",
            "to_world": pose @ T().scale([half, half, 1.0]),
            "bsdf": {
                "type": "diffuse",
                "reflectance": {
                    "type": "bitmap",
                    "bitmap": mi.Bitmap(pattern[..., None]),
                    "raw": True,
                    "filter_type": "bilinear",
                },
            },
        },
        "backdrop": {
            "type": "rectangle",
            "to_world": pose
            @ T().translate([0.0, 0.0, -BACKDROP_GAP_M])
            @ T().scale([BACKDROP_SIZE * half, BACKDROP_SIZE * half, 1.0]),
            "bsdf": {"type": "diffuse", "reflectance": BACKDROP_REFLECTANCE},
        },
        "daylight": {"type": "constant", "radiance": {"type": "uniform", "value": radiance}},
    }


def _facing(rel_cam: np.ndarray, up: np.ndarray, tilt_deg: float) -> np.ndarray:
    """The marker's face normal: towards the camera, turned ``tilt_deg`` about the vertical
    (the camera's up projected off the line of sight)."""
    u = rel_cam / np.linalg.norm(rel_cam)
    if tilt_deg == 0:
        return u
    side = np.cross(up, u)
    side /= np.linalg.norm(side)
    a = np.radians(tilt_deg)
    return np.cos(a) * u + np.sin(a) * side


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
    oversample: int = 1,
) -> dict:
    """A Mitsuba scene dict: ``marker`` at the origin, the camera at its relative position.

    Parameters
    ----------
    mi : module
        Mitsuba with its variant set.
    scene : Scene
        Camera, lens and sensor.
    marker : Marker
        The marker rendered (corner cube, hollow cube, LED or printed target).
    virtual_position_m : (3,) array
        Marker centre (front-face centre) in world coordinates, already unfolded through any
        mirrors.
    crop : CropSpec
        The part of the sensor rendered.
    spp, seed : int
        Samples per pixel and sampler seed.
    camera_position_m, camera_rotation : array, optional
        Lens centre and world→camera rotation (rows x_c, y_c, z_c; see
        :mod:`twin.optics.camera`), default the scene's camera; a swaying camera passes its
        pose here.
    radiance : float
        Radiance of the coaxial source or of an LED's face (relative units).
    oversample : int
        Film pixels across each sensor pixel (the crop rendered that much finer).

    Returns
    -------
    dict
        For ``mi.load_dict``.
    """
    cam = np.asarray(scene.camera.position_m if camera_position_m is None else camera_position_m)
    if camera_rotation is None:
        look = np.asarray(scene.camera.look_at_m, float) - np.asarray(scene.camera.position_m)
        up = np.asarray(scene.camera.up, float)
    else:
        look, up = np.asarray(camera_rotation[2], float), -np.asarray(camera_rotation[1], float)
    k = SCENE_SCALE
    rel_cam = (cam - virtual_position_m) * k
    m4 = np.eye(4)
    m4[:3, :3] = geometry.orientation_to(_facing(rel_cam, up, marker.mount_tilt_deg)) * k
    pose = mi_transform(m4)
    d: dict = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": MAX_DEPTH, "rr_depth": RR_DEPTH},
        "sensor": _sensor(scene, rel_cam, look, up, crop, spp, seed, oversample),
    }
    if marker.kind in ("corner_cube", "hollow_corner_cube"):
        d |= _retroreflector(marker, pose, rel_cam, look, camera_lens(scene)[1] * k, radiance)
    elif marker.kind == "led":
        d |= _led(marker, pose, radiance)
    else:
        d |= _printed(mi, marker, pose, radiance)
    return d
