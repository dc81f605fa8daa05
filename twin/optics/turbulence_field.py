"""Turbulence tilts drawn in time for many markers at once (the fast path's heat haze).

The path is cut into slabs; each slab is a frozen Kolmogorov phase screen carried by the
crosswind, represented by random Fourier modes (the randomisation method: wave vectors
drawn with a density matched to the tilt integrand, amplitudes from the phase spectrum
2π k² 0.033 Cn² Δz κ^(−11/3) divided by that density). Every marker sees the same modes
of a slab where its line of sight crosses it, through its own footprint D (1 − z/L) and
weight (1 − z/L): the variances, cross-correlations and frozen-flow spectra of
:mod:`twin.optics.turbulence` hold in expectation, at every scale (no screen edge, no
missing low frequencies), and the tilt is a smooth function of time that can be
evaluated at any sub-exposure instant. Deterministic for a seed.
"""

from __future__ import annotations

import numpy as np

from twin.optics.atmosphere_path import cn2_at, profile_grid, slabs
from twin.optics.turbulence import KOLMOGOROV, _disc, spectrum
from twin.scene.atmosphere_models import Atmosphere
from twin.scene.models import Scene

__all__ = ["TurbulenceField", "cn2_at", "profile_grid", "scene_field", "slabs"]

#: Share of the mode draws below the footprint scale (κR < 1), from the tilt integrand
#: κ^(1/3) below and κ^(−8/3) above it: 3 / (3 + 3/8).
_BELOW = 3 / (3 + 3 / 8)


class TurbulenceField:
    """Per-marker tilts (rad, camera x and y) of one realisation of the atmosphere.

    Parameters
    ----------
    atm : Atmosphere
        The scene's ``[atmosphere]``.
    paths_m : (M,) array
        Optical path of each marker (through its mirrors).
    directions : (M, 2) array
        Each line of sight's angles from the optical axis (camera x/z, y/z).
    aperture_m : float
        Entrance-pupil diameter f/N.
    seed : int
        Seed of the modes.
    """

    def __init__(self, atm: Atmosphere, paths_m, directions, aperture_m: float, seed: int):
        paths = np.asarray(paths_m, float)
        dirs = np.asarray(directions, float)
        rng = np.random.default_rng(seed)
        z, w = slabs(atm, float(paths.max()), atm.slabs)
        n = atm.modes
        wind = np.array([atm.crosswind_m_s, atm.vertical_wind_m_s])
        self._kvec, self._coef, self._offset, self._rate = [], [], [], []
        for zk, wk in zip(z, w, strict=True):
            weight = np.clip(1 - zk / paths, 0.0, None)  # (M,)
            if not weight.any():
                continue
            radius = aperture_m / 2 * weight
            ref = float(radius[weight > 0].mean())
            below = rng.random(n) < _BELOW
            e = rng.exponential(1.0, n)
            u = np.where(below, -3.0 * e, 3.0 / 8.0 * e)  # ln(κ R_ref)
            q = np.exp(np.where(below, u / 3, -8 * u / 3)) / (3 + 3 / 8)
            kappa = np.exp(u) / ref
            theta = rng.uniform(0, 2 * np.pi, n)
            kv = np.stack([np.cos(theta), np.sin(theta)], 1) * kappa[:, None]  # (N, 2)
            # tilt amplitude per mode: b² = 2 Φ_φ(κ) 2π κ² / (N q) / k²
            b = np.sqrt(
                2
                * 2
                * np.pi
                * KOLMOGOROV
                * wk
                * spectrum(kappa, atm.outer_scale)
                * 2
                * np.pi
                * kappa**2
                / (n * q)
            )
            filt = _disc(kappa[None, :] * radius[:, None])  # (M, N)
            # d/dρ cos(κ·ρ + ψ) = −κ sin(…): the tilt's two components per mode
            self._coef.append(-(weight[:, None] * filt * b)[:, :, None] * kv[None, :, :])
            psi = rng.uniform(0, 2 * np.pi, n)
            self._offset.append((zk * dirs) @ kv.T + psi)  # (M, N)
            self._rate.append(kv @ wind)  # (N,): frozen flow φ(ρ − v t)
            self._kvec.append(kv)

    def tilts_rad(self, times_s) -> np.ndarray:
        """Tilts at ``times_s``: (len(times), M, 2) radians.

        sin(φ_mn − ω_n t) = sin φ_mn cos ω_n t − cos φ_mn sin ω_n t: the markers' phases
        are folded into the coefficients once, so each instant costs two sines per mode
        and two small matrix products, not a sine per marker and mode."""
        t = np.atleast_1d(np.asarray(times_s, float))
        if not self._coef:
            return np.zeros((len(t), 0, 2))
        if not hasattr(self, "_fold"):
            coef = np.concatenate(self._coef, axis=1)  # (M, N, 2)
            off = np.concatenate(self._offset, axis=1)  # (M, N)
            self._fold = (
                coef * np.sin(off)[:, :, None],
                coef * np.cos(off)[:, :, None],
                np.concatenate(self._rate),
            )
        a, b, rate = self._fold
        wt = rate[None, :] * t[:, None]  # (T, N)
        return np.einsum("tn,mnc->tmc", np.cos(wt), a) - np.einsum("tn,mnc->tmc", np.sin(wt), b)


def haze_simulated(scene: Scene) -> bool:
    """Whether the scene has an active ``[atmosphere]`` (heat haze is simulated)."""
    return scene.atmosphere is not None and scene.atmosphere.active


def scene_field(scene: Scene, seed: int):
    """The turbulence of a scene's ``[atmosphere]`` for its markers (None without one):
    lines of sight to each marker's virtual (mirror-unfolded) rest position, so the two
    sides' paths share their first metres as the folded ones do. A
    :class:`TurbulenceField`, or with ``method = "phase_screens"`` a
    :class:`twin.optics.phase_screens.PhaseScreenField`."""
    if not haze_simulated(scene):
        return None
    atm = scene.atmosphere
    from twin.optics.mirrors import unfold_points
    from twin.optics.view import camera_model, mirror_chain

    cam = camera_model(scene)
    pc = np.array(
        [cam.to_camera(unfold_points(m.position_m, mirror_chain(scene, m))) for m in scene.markers]
    )
    paths = np.linalg.norm(pc, axis=1)
    dirs = pc[:, :2] / pc[:, 2:3]
    aperture = scene.lens.focal_length_m / scene.lens.f_number
    if atm.method == "phase_screens":
        from twin.optics.phase_screens import PhaseScreenField

        return PhaseScreenField(atm, paths, dirs, aperture, seed)
    return TurbulenceField(atm, paths, dirs, aperture, seed)


def scene_tilt_std_rad(scene: Scene, paths_m: np.ndarray) -> np.ndarray:
    """Per-axis 1σ image-motion angle (rad) of markers at ``paths_m`` from the scene's
    ``[atmosphere]`` (zeros without one): the G-tilt of :mod:`twin.optics.turbulence`."""
    from twin.optics.turbulence import tilt_variance_rad2

    atm = scene.atmosphere
    paths = np.asarray(paths_m, float)
    if not haze_simulated(scene):
        return np.zeros_like(paths)
    aperture = scene.lens.focal_length_m / scene.lens.f_number
    out = []
    for d in paths:
        # the closed form (infinite outer scale) integrates a smooth weight on the fine grid;
        # von Kármán's numerical κ integral needs far fewer path samples (layer edges kept)
        z = profile_grid(atm, float(d), n=2001 if not np.isfinite(atm.outer_scale) else 201)
        out.append(tilt_variance_rad2(z, cn2_at(atm, z), float(d), aperture, atm.outer_scale))
    return np.sqrt(np.array(out))


def scene_haze_error_rad(scene: Scene, *, fiducial: bool = True) -> np.ndarray:
    """Per-axis 1σ of the haze's error in each marker's measured displacement (rad of
    image angle; × distance = metres at the marker), as the twin measures displacement:
    from a rest frame (the haze then and now: × √2 for a record longer than the tilt's
    correlation time, L₀/v) and less the Eq. (4.1) fiducial's image motion where the scene
    has one — √(2 (σ_m² + σ_f² − 2 c_mf)), c_mf the two lines of sight's tilt covariance
    (the mean of the along- and across-separation axes); ``fiducial=False``: as if no
    fiducial were subtracted. Zeros without an atmosphere."""
    from twin.optics.turbulence import tilt_covariance_rad2

    atm = scene.atmosphere
    n = len(scene.markers)
    if not haze_simulated(scene):
        return np.zeros(n)
    from twin.optics.mirrors import unfold_points
    from twin.optics.view import camera_model, mirror_chain

    cam = camera_model(scene)
    pc = np.array(
        [cam.to_camera(unfold_points(m.position_m, mirror_chain(scene, m))) for m in scene.markers]
    )
    paths = np.linalg.norm(pc, axis=1)
    dirs = pc[:, :2] / pc[:, 2:3]
    sigma2 = scene_tilt_std_rad(scene, paths) ** 2
    fid = next((j for j, m in enumerate(scene.markers) if m.fiducial), None) if fiducial else None
    aperture = scene.lens.focal_length_m / scene.lens.f_number
    out = np.empty(n)
    for j in range(n):
        if fid is None:
            var = sigma2[j]
        elif j == fid:
            var = 0.0
        else:
            z = np.linspace(0.0, float(min(paths[j], paths[fid])), 200)
            sep = float(np.linalg.norm(dirs[j] - dirs[fid]))
            cov = np.mean(
                [
                    tilt_covariance_rad2(
                        z,
                        cn2_at(atm, z),
                        (float(paths[j]), float(paths[fid])),
                        sep,
                        aperture,
                        longitudinal=lon,
                        outer_scale_m=atm.outer_scale,
                    )
                    for lon in (True, False)
                ]
            )
            var = sigma2[j] + sigma2[fid] - 2 * cov
        out[j] = np.sqrt(2 * max(var, 0.0))
    return out
