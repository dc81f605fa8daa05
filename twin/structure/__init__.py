"""Structural model: FE modes and dynamic response that drive the markers.

Pure element/section/response functions (``sections``, ``elements``, ``response``,
``loads``, ``vehicles``) sit apart from the stateful :class:`~twin.structure.model.FEModel`
and the scene-aware drivers (``build``, ``simulate``).
"""

from twin.structure.build import build_model, scene_modes
from twin.structure.model import FEModel
from twin.structure.modes import ModalBasis, modal_analysis
from twin.structure.simulate import simulate
from twin.structure.truth import GroundTruth, save_ground_truth

__all__ = [
    "FEModel",
    "GroundTruth",
    "ModalBasis",
    "build_model",
    "modal_analysis",
    "save_ground_truth",
    "scene_modes",
    "simulate",
]
