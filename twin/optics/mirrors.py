"""Plane mirrors and beam splitters: reflection, unfolding and optical path length.

A camera that sees a marker through plane mirrors m₁ … m_k (in order from the camera)
sees it exactly where the *virtual marker* R₁(R₂(…R_k(p))) would be seen directly, R the
reflection in each mirror's plane. The optical path length is the straight distance from
the lens to that virtual marker. Unfolding is exact for flat mirrors; whether the ray
really meets each mirror inside its aperture is checked by :func:`trace_through`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class PlaneMirror:
    """A flat rectangular mirror (or 50/50 plate beam splitter).

    Parameters
    ----------
    name : str
        Identifier used by markers' ``view`` lists.
    center_m : (3,) array_like
        Centre of the reflecting surface in world coordinates.
    normal : (3,) array_like
        Surface normal (any length, normalised here).
    size_m : (2,) array_like
        Width and height of the rectangle; width runs along ``normal × up`` (or any
        horizontal direction if the normal is vertical), height perpendicular to it.
    reflectance : float
        Fraction of light reflected (0.5 for a 50/50 beam splitter).
    """

    name: str
    center_m: tuple[float, float, float]
    normal: tuple[float, float, float]
    size_m: tuple[float, float]
    reflectance: float = 1.0

    @property
    def unit_normal(self) -> np.ndarray:
        n = np.asarray(self.normal, dtype=float)
        return n / np.linalg.norm(n)

    @property
    def householder(self) -> np.ndarray:
        """Linear part H = I − 2nnᵀ of the reflection (det −1, H² = I)."""
        n = self.unit_normal
        return np.eye(3) - 2.0 * np.outer(n, n)

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """In-plane unit vectors along the rectangle's width and height."""
        n = self.unit_normal
        up = np.array([0.0, 1.0, 0.0])
        w = np.cross(n, up)
        if np.linalg.norm(w) < 1e-9:
            w = np.cross(n, [1.0, 0.0, 0.0])
        w /= np.linalg.norm(w)
        return w, np.cross(w, n)

    def reflect_points(self, points_m: ArrayLike) -> np.ndarray:
        """Mirror image of points in the mirror's plane: p − 2((p − c)·n)n."""
        p = np.asarray(points_m, dtype=float)
        n = self.unit_normal
        c = np.asarray(self.center_m, dtype=float)
        return p - 2.0 * ((p - c) @ n)[..., None] * n

    def reflect_vectors(self, vectors: ArrayLike) -> np.ndarray:
        """Mirror image of free vectors (displacements, directions): Hv."""
        return np.asarray(vectors, dtype=float) @ self.householder.T

    def contains(self, point_m: ArrayLike, *, margin_m: float = 1e-9) -> bool:
        """Whether an in-plane point lies inside the rectangle."""
        w, h = self.axes
        q = np.asarray(point_m, dtype=float) - np.asarray(self.center_m, dtype=float)
        return bool(
            abs(q @ w) <= self.size_m[0] / 2 + margin_m
            and abs(q @ h) <= self.size_m[1] / 2 + margin_m
        )


def unfold_points(points_m: ArrayLike, mirrors: list[PlaneMirror]) -> np.ndarray:
    """Virtual position of real points seen through ``mirrors`` (ordered from the camera).

    Parameters
    ----------
    points_m : (..., 3) array_like
        Real positions.
    mirrors : list of PlaneMirror
        The mirrors the camera sees the points through, first the one nearest the camera.

    Returns
    -------
    (..., 3) ndarray
        R₁(R₂(…R_k(p))), the point the camera sees directly along the unfolded ray.
    """
    p = np.asarray(points_m, dtype=float)
    for m in reversed(mirrors):
        p = m.reflect_points(p)
    return p


def unfold_vectors(vectors: ArrayLike, mirrors: list[PlaneMirror]) -> np.ndarray:
    """Virtual image of a real displacement vector seen through ``mirrors``."""
    v = np.asarray(vectors, dtype=float)
    for m in reversed(mirrors):
        v = m.reflect_vectors(v)
    return v


def fold_vectors(vectors: ArrayLike, mirrors: list[PlaneMirror]) -> np.ndarray:
    """The real vector whose virtual image through ``mirrors`` is ``vectors``: the inverse
    of :func:`unfold_vectors` (the reflections in the other order: two reflections are a
    rotation by twice the angle between the mirrors, and its inverse turns the other way)."""
    v = np.asarray(vectors, dtype=float)
    for m in mirrors:
        v = m.reflect_vectors(v)
    return v


def virtual_camera(camera_m: ArrayLike, mirrors: list[PlaneMirror]) -> np.ndarray:
    """Position of the camera mirrored into the marker's space: R_k(…R₁(c))."""
    c = np.asarray(camera_m, dtype=float)
    for m in mirrors:
        c = m.reflect_points(c)
    return c


@dataclass(frozen=True)
class TraceResult:
    """Where the unfolded ray from the camera to a marker meets each mirror."""

    optical_path_m: float
    hit_points_m: tuple[tuple[float, float, float], ...]
    inside_apertures: tuple[bool, ...]
    in_order: bool

    @property
    def ok(self) -> bool:
        """The ray meets every mirror inside its aperture, in the listed order."""
        return self.in_order and all(self.inside_apertures)


def trace_through(
    camera_m: ArrayLike, point_m: ArrayLike, mirrors: list[PlaneMirror]
) -> TraceResult:
    """Follow the real folded ray from the camera to a marker through ``mirrors``.

    The ray is the straight line to the virtual marker; each mirror is met where that line,
    reflected by the mirrors already passed, crosses its plane.

    Parameters
    ----------
    camera_m : (3,) array_like
        Lens centre.
    point_m : (3,) array_like
        The real marker.
    mirrors : list of PlaneMirror
        In order from the camera.

    Returns
    -------
    TraceResult
        The hit points, whether each lies inside its mirror's aperture, and the optical path.
    """
    cam = np.asarray(camera_m, dtype=float)
    target = np.asarray(point_m, dtype=float)
    virtual = unfold_points(target, mirrors)
    length = float(np.linalg.norm(virtual - cam))
    origin = cam
    direction = (virtual - cam) / length
    travelled = 0.0
    hits: list[tuple[float, float, float]] = []
    inside: list[bool] = []
    in_order = True
    for m in mirrors:
        n = m.unit_normal
        denom = direction @ n
        if abs(denom) < 1e-12:
            return TraceResult(length, tuple(hits), (*inside, False), False)
        t = ((np.asarray(m.center_m) - origin) @ n) / denom
        if t <= 0 or travelled + t > length:
            in_order = False
        hit = origin + t * direction
        hits.append(tuple(float(x) for x in hit))
        inside.append(m.contains(hit))
        travelled += t
        origin = hit
        direction = m.reflect_vectors(direction)
    return TraceResult(length, tuple(hits), tuple(inside), in_order)
