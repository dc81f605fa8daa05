"""How much of the light a corner cube sends back, against its tilt.

A cube facing the light returns three paths: the retroreflection through the front face
(T² of its Fresnel transmission), the front face's own reflection (R) and the light the
exit face reflects back inside, which the cube returns once more (T·R·T) — together
0.998 for uncoated N-BK7. The last two come back to a source of finite size only while
the face is normal to the line of sight within about the source's angular radius (~0.07°
for the twin's coaxial source at 7 m); tilted further, the retroreflection alone remains,
on the part of the aperture whose reflections close: Eckhardt's effective area of a
circular cube corner. A hollow cube (three aluminium mirrors) has no front face: it
returns R_Al³ — each face meets an axial ray at 54.74° — on the same effective area with no
refraction.

References
----------
H. D. Eckhardt, "Simple model of corner reflector phenomena", Applied Optics 10(7),
1559–1566 (1971).
A. D. Rakić, "Algorithm for the determination of intrinsic optical constants of metal
films: application to aluminum", Applied Optics 34(22), 4755–4767 (1995).
"""

from __future__ import annotations

import cmath
import math

#: Complex refractive index of aluminium at 550 nm (Rakić 1995).
AL_IOR_550NM = complex(0.958, 6.69)
#: Angle between a cube corner's axis and each face's normal, arccos(1/√3).
CUBE_FACE_INCIDENCE_RAD = math.acos(1 / math.sqrt(3))


def fresnel_normal(n_in: float, n_out: float = 1.0) -> float:
    """Reflectance of an uncoated interface at normal incidence, ((n − n')/(n + n'))²."""
    return ((n_in - n_out) / (n_in + n_out)) ** 2


def cube_corner_effective_area(incidence_rad: float, n_glass: float) -> float:
    """Fraction of a circular cube corner's aperture that retroreflects at ``incidence_rad``
    (Eckhardt 1971): η = (2/π)(arcsin μ − √2 tan i′) cos i, μ = √(1 − 2 tan² i′), i′ the
    refracted angle (sin i = n sin i′); 0 past the angle where it closes."""
    i = abs(incidence_rad)
    refracted = math.asin(min(math.sin(i) / n_glass, 1.0))
    t = math.tan(refracted)
    if 2 * t * t >= 1:
        return 0.0
    mu = math.sqrt(1 - 2 * t * t)
    eta = (2 / math.pi) * (math.asin(mu) - math.sqrt(2) * t) * math.cos(i)
    return max(eta, 0.0)


def retro_rim_scale(apex_depth_m: float, distance_m: float, n_inside: float = 1.0) -> float:
    """Radius of the part of a cube corner's circular aperture that returns a camera's
    light, over the aperture's: 1 / (1 + 2a / (n·Z)).

    A cube corner sends a ray back along the point reflection of its line through the
    apex (a solid cube inside the glass, at 1/n of the angle). The camera's ray to the front
    face at radius ρ diverges from the axis by ρ/Z, so it leaves the front face at
    ρ(1 + 2a/(nZ)), a the apex's depth behind the face, and is stopped by the rim beyond
    ρ = R/(1 + 2a/(nZ)): the image's edge is the rim seen 2a/n further away (72 mm for a
    50 mm hollow cube). A disk fitted to the rendered images of 20 cubes 9–42 m away
    (solid and hollow, 11–32 px in radius) has this radius within 0.006 px for 18 of them
    and within 0.025 and 0.044 px for the other two, where the bare aperture is 0.03–0.14 px
    too large (tests/test_render.py).

    Parameters
    ----------
    apex_depth_m : float
        The apex's depth behind the front face (:func:`twin.render.geometry.cube_apex_depth_m`).
    distance_m : float
        The camera's lens to the cube's front face (along the unfolded optical path).
    n_inside : float
        Refractive index inside the cube relative to the air (1 for a hollow cube).
    """
    return 1.0 / (1.0 + 2.0 * apex_depth_m / (n_inside * distance_m))


def cube_corner_plateau(tilt_rad: float, n_glass: float, n_air: float = 1.0) -> float:
    """Radiance of a solid cube's image where it retroreflects, relative to the source:
    T² + R + T·R·T facing the source exactly (``tilt_rad`` 0), else T². Tilts below ~1 mrad
    lie between the two (how much of R and T·R·T still comes back depends on the source's
    size)."""
    r = fresnel_normal(n_glass, n_air)
    t = 1 - r
    return t * t + r + t * r * t if tilt_rad == 0 else t * t


def cube_corner_return(tilt_rad: float, n_glass: float, n_air: float = 1.0) -> float:
    """Light (flux) a solid cube returns to a coaxial source, relative to a perfect
    retroreflector of its aperture: :func:`cube_corner_plateau` on the effective area
    (:func:`cube_corner_effective_area`; 1 facing)."""
    plateau = cube_corner_plateau(tilt_rad, n_glass, n_air)
    return plateau * cube_corner_effective_area(tilt_rad, n_glass)


def conductor_reflectance(ior: complex, incidence_rad: float) -> float:
    """Unpolarised Fresnel reflectance of a metal of complex index ``ior`` in air."""
    c, s = math.cos(incidence_rad), math.sin(incidence_rad)
    ct = cmath.sqrt(1 - (s / ior) ** 2)
    rs = (c - ior * ct) / (c + ior * ct)
    rp = (ior * c - ct) / (ior * c + ct)
    return (abs(rs) ** 2 + abs(rp) ** 2) / 2


def hollow_cube_plateau(ior: complex = AL_IOR_550NM) -> float:
    """Radiance of a hollow (mirror) cube corner's image where it retroreflects: three
    reflections at the faces' 54.74° (the small change of those angles with tilt
    neglected)."""
    return conductor_reflectance(ior, CUBE_FACE_INCIDENCE_RAD) ** 3


def hollow_cube_return(tilt_rad: float, ior: complex = AL_IOR_550NM) -> float:
    """Light (flux) a hollow cube returns: :func:`hollow_cube_plateau` on Eckhardt's
    effective area without refraction."""
    return hollow_cube_plateau(ior) * cube_corner_effective_area(tilt_rad, 1.0)
