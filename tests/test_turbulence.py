"""Heat haze: the Kolmogorov tilt formulas against the literature, the synthesised tilt
field against them, and static markers rendered and tracked through it."""

from __future__ import annotations

import numpy as np
import pytest

from twin.optics import turbulence as T
from twin.optics.turbulence_field import TurbulenceField, cn2_at, profile_grid, slabs
from twin.scene.atmosphere_models import Atmosphere, TurbulenceLayer

D = 0.41 / 32  # the thesis lens's entrance pupil, 12.8 mm


def _profile(atm, path):
    z = profile_grid(atm, path)
    return z, cn2_at(atm, z)


def test_g_tilt_constant_is_frieds():
    """Fried's one-axis G-tilt variance 0.170 (D/r0)^(5/3) (λ/D)² with r0^(−5/3) =
    0.423 k² Cn² L is 0.170 · 0.423 · (2π)² = 2.84 Cn² L D^(−1/3) (plane wave)."""
    assert T.g_tilt_constant() == pytest.approx(0.170 * 0.423 * (2 * np.pi) ** 2, rel=0.01)


def test_spherical_wave_tilt_at_100_m_is_about_0_22_mm():
    atm = Atmosphere(cn2_m23=1e-14)
    z, c = _profile(atm, 100.0)
    var = T.tilt_variance_rad2(z, c, 100.0, D)
    assert var == pytest.approx(2.838 * 3 / 8 * 1e-14 * 100 * D ** (-1 / 3), rel=1e-3)
    assert np.sqrt(var) * 100 * 1e3 == pytest.approx(0.213, abs=0.005)  # mm at the marker
    z2, c2 = _profile(atm, 200.0)
    assert T.tilt_variance_rad2(z2, c2, 200.0, D) / var == pytest.approx(2.0, rel=1e-3)
    assert T.tilt_variance_rad2(z, c, 100.0, 2 * D) / var == pytest.approx(2 ** (-1 / 3), rel=1e-9)
    # the numerical two-marker integral agrees with itself at zero separation
    cov = T.tilt_covariance_rad2(z, c, (100.0, 100.0), 0.0, D)
    assert cov == pytest.approx(var, rel=3e-3)
    big = T.tilt_variance_rad2(z, c, 100.0, D, outer_scale_m=1e6)
    assert big == pytest.approx(var, rel=0.01)
    assert T.tilt_variance_rad2(z, c, 100.0, D, outer_scale_m=5.0) < 0.9 * var


def test_fried_parameter_and_short_exposure_blur():
    """r0 = (0.423 k² Cn² 3L/8)^(−3/5); at 100 m, 1e-14, r0 ≫ D: the blur is all tilt."""
    atm = Atmosphere(cn2_m23=1e-14)
    z, c = _profile(atm, 100.0)
    k = 2 * np.pi / 0.55e-6
    r0 = T.fried_parameter_m(z, c, 100.0, 0.55e-6)
    assert r0 == pytest.approx((0.423 * k**2 * 1e-14 * 100 * 3 / 8) ** (-3 / 5), rel=1e-3)
    assert T.short_exposure_blur_m(r0, D, 0.55e-6) == 0.0
    assert T.short_exposure_residual_rad2(r0, D) < 0.01  # Strehl > 0.99: diffraction-limited
    assert T.short_exposure_blur_m(0.01, 0.2, 0.55e-6) > 0.0  # D ≫ r0: real widening


def test_the_tilt_field_has_the_theorys_variance_and_correlation():
    atm = Atmosphere(cn2_m23=1e-14, crosswind_m_s=2.0)
    z, c = _profile(atm, 100.0)
    var = T.tilt_variance_rad2(z, c, 100.0, D)
    dirs = np.array([[0.0, 0.0], [1e-3, 0.0]])
    t = np.array(
        [TurbulenceField(atm, [100.0, 100.0], dirs, D, s).tilts_rad([0.0])[0] for s in range(800)]
    )
    assert np.mean(t[:, 0, :] ** 2) / var == pytest.approx(1.0, abs=0.1)
    theory = T.tilt_covariance_rad2(z, c, (100.0, 100.0), 1e-3, D) / var
    assert np.corrcoef(t[:, 0, 0], t[:, 1, 0])[0, 1] == pytest.approx(theory, abs=0.1)


def test_eq_4_1_removes_a_layer_at_the_lens_not_one_at_the_markers():
    dirs = np.array([[0.0, 0.0], [0.01, 0.0]])  # 10 mrad apart, both at 10 m
    left = {}
    for name, (a, b) in {"lens": (0.0, 0.25), "markers": (9.0, 10.0)}.items():
        atm = Atmosphere(layers=(TurbulenceLayer(from_m=a, to_m=b, cn2_m23=1e-11),))
        t = np.array(
            [TurbulenceField(atm, [10.0, 10.0], dirs, D, s).tilts_rad([0.0])[0] for s in range(600)]
        )
        left[name] = np.mean((t[:, 1] - t[:, 0]) ** 2) / np.mean(t[:, 1] ** 2)
    assert left["lens"] < 0.1
    assert left["markers"] > 1.0


def test_frozen_flow_half_the_wind_is_the_same_screen_twice_as_slow():
    fast = TurbulenceField(Atmosphere(cn2_m23=1e-14, crosswind_m_s=4.0), [50.0], [[0, 0]], D, 3)
    slow = TurbulenceField(Atmosphere(cn2_m23=1e-14, crosswind_m_s=2.0), [50.0], [[0, 0]], D, 3)
    t = np.linspace(0, 0.5, 50)
    np.testing.assert_allclose(slow.tilts_rad(2 * t), fast.tilts_rad(t), rtol=1e-9, atol=1e-15)


def test_slabs_keep_the_path_integral_and_the_layers():
    atm = Atmosphere(cn2_m23=1e-15, layers=(TurbulenceLayer(from_m=0.0, to_m=0.3, cn2_m23=1e-12),))
    z, w = slabs(atm, 50.0, 16)
    assert w.sum() == pytest.approx(1e-15 * 50 + 1e-12 * 0.3, rel=1e-9)
    assert z.min() < 0.3  # the lamp's layer is a slab of its own


def test_static_marker_rendered_and_tracked_moves_as_the_theory_says():
    """100 m, Cn² 1e-14: 150 atmospheres × 3 frames through the fast path and the sensor,
    weighted centroids, the calm frames subtracted: within 20 % (450 samples: ±7 %, 1σ)."""
    from twin.backend import load_mitsuba
    from twin.scene import load_scene
    from twin.validate.haze import haze_check
    from twin.validate.virtual import single_marker_scene

    base = load_scene("cc_truss")
    mk = base.markers[1].model_copy(update={"diameter_m": 0.008 * 100 / 9.3, "kind": "led"})
    sc = single_marker_scene(base, mk, 100.0, focus_distance_m=100.0)
    roi = sc.sensor.roi.model_copy(update={"offset_px": (944, 944), "size_px": (160, 160)})
    sc = sc.model_copy(
        update={
            "sensor": sc.sensor.model_copy(update={"roi": roi}),
            "atmosphere": Atmosphere(cn2_m23=1e-14, crosswind_m_s=0.3),
        }
    )
    hc = haze_check(load_mitsuba("llvm_ad_mono"), sc, realisations=150, frames=3, method="weighted")
    # the prediction is the closed-form spherical-wave G-tilt variance (Fried's
    # 0.170 · 0.423 · (2π)² · 3/8 · Cn² L D^(−1/3), D = f/N) through the scene's pinhole
    # scale f / pitch, not a number copied from the code's output
    lens = sc.lens
    closed = (
        0.170 * 0.423 * (2 * np.pi) ** 2 * 3 / 8 * 1e-14 * 100.0
        * (lens.focal_length_m / lens.f_number) ** (-1 / 3)
        * (lens.focal_length_m / sc.sensor.pixel_pitch_m) ** 2
    )  # fmt: skip
    assert hc.predicted_px2[0] == pytest.approx(closed, rel=2e-3)
    np.testing.assert_allclose(hc.measured_px2[0] / hc.predicted_px2[0], 1.0, atol=0.2)
