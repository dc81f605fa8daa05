"""Marker motion from the structure's motion: rigid jigs on nodes (small rotations)."""

from __future__ import annotations

import numpy as np

from twin.scene.models import Marker
from twin.structure.model import FEModel


def skew(r: np.ndarray) -> np.ndarray:
    """Cross-product matrix [r]× with [r]× v = r × v."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def attachment_node(model: FEModel, marker: Marker) -> int:
    """The node a marker hangs on: its ``node`` name, else the node nearest ``attach_m``."""
    if marker.node is not None and marker.node in model.node_names:
        return model.node(marker.node)
    return model.nearest_node(np.asarray(marker.attach_m))


def marker_shapes(model: FEModel, shapes: np.ndarray, markers: tuple[Marker, ...]) -> np.ndarray:
    """Mode shapes of the marker centres.

    A marker at offset r from its node moves by u + θ × r = u − [r]× θ, u and θ the node's
    translation and rotation. Fiducial markers (on abutments/pedestals) do not move.

    Parameters
    ----------
    model : FEModel
        The structure.
    shapes : (n_dof, modes) ndarray
        Mode shapes over all DOFs.
    markers : tuple of Marker
        The scene's markers (node, attachment point).

    Returns
    -------
    (markers, 3, modes) ndarray
    """
    out = np.zeros((len(markers), 3, shapes.shape[1]))
    xyz = model.coords
    for i, mk in enumerate(markers):
        if mk.fiducial:
            continue
        n = attachment_node(model, mk)
        r = mk.position_m - xyz[n]
        u = shapes[6 * n : 6 * n + 3]
        theta = shapes[6 * n + 3 : 6 * n + 6]
        out[i] = u - skew(r) @ theta
    return out
