"""Check of the mirror unfolding: render a marker with the splitter and mirrors in the scene.

The fast and full paths place mirror-side markers at their exact virtual (unfolded)
positions. Here the real marker, the 50/50 plate beam splitter (a 50 % blend of a mirror
and a null BSDF) and the plate mirror are all geometry, and the camera's rays fold
through them. Mitsuba's single-precision ray offsets at a mirror ~9 m from the marker
displace rays by ~1 mm, so this check is limited to about a pixel in position — it
validates the unfolding's geometry (which markers appear, their size) and photometry.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from twin.optics.mirrors import fold_vectors, trace_through, unfold_points
from twin.optics.view import camera_model, mirror_chain
from twin.render import geometry
from twin.render.mitsuba_scene import SCENE_SCALE, CropSpec, marker_scene_dict
from twin.scene.models import Marker, Scene


def _rect_pose(mi: ModuleType, center: np.ndarray, normal: np.ndarray, size: tuple, k: float):
    m = np.eye(4)
    m[:3, :3] = geometry.orientation_to(normal) * k
    m[:3, 3] = center * k
    return mi.ScalarTransform4f(m.tolist()) @ mi.ScalarTransform4f().scale(
        [size[0] / 2, size[1] / 2, 1.0]
    )


def explicit_mirror_crop(
    mi: ModuleType, scene: Scene, marker: Marker, crop: CropSpec, *, spp: int, seed: int = 0
) -> np.ndarray:
    """Radiance image of a mirror-side ``marker`` rendered with the mirrors as geometry.

    The scene is centred on the real marker (scaled like the unfolded renders); the
    corner cube faces the plate mirror, i.e. its axis is the camera direction of its
    virtual image mapped back through the mirrors.
    """
    k = SCENE_SCALE
    real = np.asarray(marker.position_m, float)
    chain = mirror_chain(scene, marker)
    virtual = unfold_points(real, chain)
    d = marker_scene_dict(
        mi, scene, marker, virtual, crop, spp=spp, seed=seed, radiance=scene.illumination.radiance
    )
    # Camera and coaxial source: at the real camera relative to the real marker.
    shift = (virtual - real) * k
    for key in ("sensor", "coaxial_light"):
        if key not in d:  # an LED or a printed target: no coaxial source
            continue
        mat = np.array(d[key]["to_world"].matrix, dtype=float)
        mat[:3, 3] += shift
        d[key]["to_world"] = mi.ScalarTransform4f(mat.tolist())
    # The cube turned to face the mirror: its orientation mapped back through the mirrors
    # (the inverse of the unfolding; the forward map tilted it by twice the fold's 1.15°
    # rotation, 2.29°, which cost 12.5 % of its light and moved its image ~1.2 px)
    mat = np.array(d["marker"]["to_world"].matrix, dtype=float)
    mat[:3, :3] = np.column_stack([fold_vectors(mat[:3, c], chain) for c in range(3)])
    if np.linalg.det(mat[:3, :3]) < 0:  # keep a proper rotation (an even number of flips)
        mat[:3, 0] *= -1
    d["marker"]["to_world"] = mi.ScalarTransform4f(mat.tolist())
    for m in scene.mirrors:
        mirror = {"type": "conductor", "material": "none", "specular_reflectance": m.reflectance}
        if m.kind == "beam_splitter":
            bsdf = {
                "type": "blendbsdf",
                "weight": m.transmittance,
                "bsdf_0": {
                    "type": "conductor",
                    "material": "none",
                    "specular_reflectance": m.reflectance / max(1 - m.transmittance, 1e-9),
                },
                "bsdf_1": {"type": "null"},
            }
        else:
            bsdf = mirror
        d[f"mirror_{m.name}"] = {
            "type": "rectangle",
            "to_world": _rect_pose(
                mi, np.asarray(m.center_m) - real, np.asarray(m.normal), m.size_m, k
            ),
            "bsdf": bsdf,  # normals face the camera side, as the scene defines them
        }
    return np.array(mi.render(mi.load_dict(d)), dtype=np.float32)[..., 0]


#: Mitsuba's ray-spawn offset: (1 + max|p|) · 1500 · 2⁻²⁴ scene units along the normal.
RAY_EPSILON = 1500 * 2.0**-24


def predicted_offset_shift_px(scene: Scene, marker: Marker) -> np.ndarray:
    """Image shift (px) that Mitsuba's ray offsets at the mirrors cause in
    :func:`explicit_mirror_crop`: each reflection restarts the ray (1 + max|p|)·ε along the
    mirror's normal; carried into the unfolded frame, the sum of those displacements
    perpendicular to the line of sight moves the marker's image by −J·s."""
    k = SCENE_SCALE
    cam = camera_model(scene)
    chain = mirror_chain(scene, marker)
    real = np.asarray(marker.position_m, float)
    virt = unfold_points(real, chain)
    sight = virt - np.asarray(cam.position_m)
    sight /= np.linalg.norm(sight)
    hits = trace_through(cam.position_m, real, chain).hit_points_m
    direction, shift = sight.copy(), np.zeros(3)
    for i, (m, hit) in enumerate(zip(chain, hits, strict=True)):
        offset = (1 + np.abs((np.asarray(hit) - real) * k).max()) * RAY_EPSILON / k
        direction = m.reflect_vectors(direction)
        delta = np.sign(m.unit_normal @ direction) * offset * m.unit_normal
        for earlier in reversed(chain[: i + 1]):
            delta = earlier.reflect_vectors(delta)
        shift += delta - (delta @ sight) * sight
    return -(cam.jacobian(virt) @ shift)
