"""Scene files: validated pydantic models loaded from TOML (see ``scenes/``)."""

from twin.scene.io import load_scene, save_scene, scene_from_dict, scene_to_toml
from twin.scene.models import (
    Camera,
    Illumination,
    Lens,
    Marker,
    Mirror,
    Roi,
    Scene,
    Sensor,
    Structure,
)

__all__ = [
    "Camera",
    "Illumination",
    "Lens",
    "Marker",
    "Mirror",
    "Roi",
    "Scene",
    "Sensor",
    "Structure",
    "load_scene",
    "save_scene",
    "scene_from_dict",
    "scene_to_toml",
]
