"""Marker geometry as triangle meshes (trimesh), in a local frame.

Local frame of every marker: the centre of its front (aperture) face at the origin, its
optical axis along +z (towards the camera), so the renderer can orient it with one
rotation. Lengths in metres.
"""

from __future__ import annotations

import numpy as np
import trimesh

#: Refractive index of N-BK7 at 587.6 nm (Schott catalogue), the Thorlabs PS974M-B glass.
N_BK7 = 1.5168


def _axis_frame() -> np.ndarray:
    """Rotation taking the cube's body diagonal (1,1,1)/√3 to +z."""
    d = np.ones(3) / np.sqrt(3)
    x = np.cross([0.0, 1.0, 0.0], d)
    x /= np.linalg.norm(x)
    y = np.cross(d, x)
    return np.stack([x, y, d])  # rows: new axes


#: A cube's height along its body diagonal over its aperture radius: √6·1.02 lets the
#: circular front face fit inside the front triangle (:func:`corner_cube_solid`).
CUBE_HEIGHT_PER_RADIUS = np.sqrt(6) * 1.02


def cube_apex_depth_m(aperture_m: float) -> float:
    """Depth of a corner cube's apex behind its front face (the cubes rendered here):
    h/√3 with h = √6·1.02·R, i.e. √2·1.02·R for the aperture radius R."""
    return float(CUBE_HEIGHT_PER_RADIUS * aperture_m / 2 / np.sqrt(3))


def corner_cube_solid(aperture_m: float, *, segments: int = 96) -> trimesh.Trimesh:
    """A solid corner-cube prism with a circular front face (e.g. Ø 8 mm N-BK7).

    The solid is {x, y, z ≥ 0, x + y + z ≤ h} ∩ {distance to the body diagonal ≤ R} in the
    cube's own axes, a convex set, built as the convex hull of its boundary curves: the
    front rim, the rim's intersections with the three mirror planes, the apex and points
    on the three roof edges. h = √6·R·1.02 lets the Ø 2R circle fit inside the front
    triangle. Faces carry face normals (flat facets), as Mitsuba needs for specular faces.
    """
    r = aperture_m / 2
    h = CUBE_HEIGHT_PER_RADIUS * r
    d = np.ones(3) / np.sqrt(3)
    rot = _axis_frame()
    ex, ey = rot[0], rot[1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    front_c = d * h / np.sqrt(3)
    rim = front_c + r * (np.cos(phi)[:, None] * ex + np.sin(phi)[:, None] * ey)
    pts = [rim, np.zeros((1, 3))]
    # Walk each rim point back along −d until it meets a coordinate plane.
    t = np.min(rim / d[0], axis=1)
    pts.append(rim - t[:, None] * d)
    for k in range(3):  # roof edges along the axes, up to the cylinder
        e = np.eye(3)[k]
        s_max = r / np.sqrt(1 - (e @ d) ** 2)
        pts.append(np.linspace(0, s_max, 24)[:, None] * e)
    hull = trimesh.convex.convex_hull(np.vstack(pts))
    hull.apply_translation(-front_c)
    hull.vertices = hull.vertices @ rot.T
    return hull


def corner_cube_hollow(aperture_m: float, *, segments: int = 96) -> trimesh.Trimesh:
    """Three mutually perpendicular mirror faces (a hollow corner cube), open towards +z.

    The faces are the parts of the solid prism's boundary that lie on its three mirror
    planes, so the clear aperture and depth equal :func:`corner_cube_solid`'s.
    """
    solid = corner_cube_solid(aperture_m, segments=segments)
    rot = _axis_frame()
    normals = solid.face_normals
    keep = np.zeros(len(normals), dtype=bool)
    for k in range(3):
        outward = -(rot @ np.eye(3)[k])  # the mirror planes' outward normals
        keep |= normals @ outward > 1 - 1e-6
    faces = solid.faces[keep]
    mesh = trimesh.Trimesh(solid.vertices, faces[:, ::-1], process=True)  # normals inward
    return mesh


def disk(diameter_m: float, *, segments: int = 96) -> trimesh.Trimesh:
    """A flat disk in the local x–y plane facing +z (LED emitting face, printed target)."""
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    rim = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)]) * diameter_m / 2
    verts = np.vstack([[0.0, 0.0, 0.0], rim])
    faces = np.column_stack(
        [np.zeros(segments, int), 1 + np.arange(segments), 1 + (np.arange(segments) + 1) % segments]
    )
    return trimesh.Trimesh(verts, faces, process=False)


def orientation_to(direction: np.ndarray) -> np.ndarray:
    """Rotation (3×3) taking local +z to ``direction`` (local y kept as close to world up)."""
    z = np.asarray(direction, float)
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 1.0, 0.0])
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def speckle_pattern(
    size_px: int = 256, *, speckle_fraction: float = 0.5, seed: int = 0
) -> np.ndarray:
    """A printed DIC speckle pattern: black/white, isotropic speckles ~size/10 across.

    Seeded white noise, smoothed by a Gaussian and thresholded at the quantile that gives
    ``speckle_fraction`` black; float32 reflectance in [0.05, 0.9] (toner on paper).
    """
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    field = gaussian_filter(rng.standard_normal((size_px, size_px)), size_px / 40, mode="wrap")
    black = field < np.quantile(field, speckle_fraction)
    return np.where(black, 0.05, 0.9).astype(np.float32)
