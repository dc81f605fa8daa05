"""Optics core: depth of field, blur, apparent size, scaling factors, mirrors, projection.

Pure numerical functions (``dof``, ``scaling``, ``mirrors``, ``camera``) are kept apart
from the scene-aware helpers (``view``, ``layout``). Equation numbers refer to the thesis.
"""

from twin.optics.camera import CameraModel, look_at_rotation
from twin.optics.dof import (
    apparent_diameter,
    blur_diameter,
    depth_of_field,
    depth_of_field_exact,
    image_distance,
    image_scale,
    images_overlap,
)
from twin.optics.mirrors import (
    PlaneMirror,
    trace_through,
    unfold_points,
    unfold_vectors,
    virtual_camera,
)
from twin.optics.scaling import (
    ScaleLookup,
    perpendicular_scaling_factor,
    slant_cosine,
    slant_scaling_factors,
)

__all__ = [
    "CameraModel",
    "PlaneMirror",
    "ScaleLookup",
    "apparent_diameter",
    "blur_diameter",
    "depth_of_field",
    "depth_of_field_exact",
    "image_distance",
    "image_scale",
    "images_overlap",
    "look_at_rotation",
    "perpendicular_scaling_factor",
    "slant_cosine",
    "slant_scaling_factors",
    "trace_through",
    "unfold_points",
    "unfold_vectors",
    "virtual_camera",
]
