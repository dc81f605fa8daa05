"""How much of the light a solid corner-cube prism sends back, against its tilt.

A cube facing the light returns three paths: the retroreflection through the front face
(T² of its Fresnel transmission), the front face's own reflection (R) and the light the
exit face reflects back inside, which the cube returns once more (T·R·T) — together
0.998 for uncoated N-BK7. The last two come back to a source of finite size only while
the face is normal to the line of sight within about the source's angular radius (~0.07°
for the twin's coaxial source at 7 m); tilted further, the retroreflection alone remains,
on the part of the aperture whose reflections close: Eckhardt's effective area of a
circular cube corner.

References
----------
H. D. Eckhardt, "Simple model of corner reflector phenomena", Applied Optics 10(7),
1559–1566 (1971).
"""

from __future__ import annotations

import math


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


def cube_corner_return(tilt_rad: float, n_glass: float, n_air: float = 1.0) -> float:
    """Light a solid cube returns to a coaxial source, relative to a perfect retroreflector
    of its aperture: T² + R + T·R·T facing the source exactly (``tilt_rad`` 0), else
    T²·η(tilt) (:func:`cube_corner_effective_area`). Tilts below ~1 mrad lie between the
    two (how much of R and T·R·T still comes back depends on the source's size)."""
    r = fresnel_normal(n_glass, n_air)
    t = 1 - r
    if tilt_rad == 0:
        return t * t + r + t * r * t
    return t * t * cube_corner_effective_area(tilt_rad, n_glass)
