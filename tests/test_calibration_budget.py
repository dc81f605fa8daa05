"""The calibration error budget (Table 2.4) and the real lens: each source against its
closed form, the traced telephoto against paraxial theory."""

from __future__ import annotations

import numpy as np
import pytest

from twin.optics.calibration_budget import JigSetup, calibration_budget
from twin.scene.calibration_models import CalibrationBudget

PITCH = 11.27e-3 / 2048
SETUP = JigSetup(np.array([7.1, 9.1, 11.6]), np.array([0.6, 0.55, 0.6]), 0.41, PITCH)
OFF = {
    "jig_tilt_deg": 0.0,
    "laser_linearity_fs": 0.0,
    "laser_repeatability_m": 0.0,
    "jig_rotation_rad": 0.0,
    "sensor_roll_deg": 0.0,
    "distance_std_m": 0.0,
    "vertical_distance_std_m": 0.0,
    "focal_length_std": 0.0,
}


def test_each_random_source_has_its_closed_form_size():
    res = calibration_budget(SETUP, CalibrationBudget(), draws=8000, seed=1)
    # laser: a one-period bow sloped over 10 mm, rms 2πL/√2, and √2 repeatability
    laser = np.hypot(2 * np.pi * 5e-4 / np.sqrt(2), np.sqrt(2) * 2e-6 / 0.01)
    np.testing.assert_allclose(res.rms("laser"), laser, rtol=0.03)
    # distance: SF_v = p r² / (f d_f), so d ln SF / d d_f = (d_f² − d_v²) / (r² d_f)
    df, dv = SETUP.frontal_m, SETUP.vertical_m
    slope = (df**2 - dv**2) / ((df**2 + dv**2) * df)
    np.testing.assert_allclose(res.rms("distance"), 0.01 * slope, rtol=0.03)
    # tilt: 1/cos α − 1 ≈ α²/2, rms √3 σ²/2 — negligible at the protractor's 0.1°
    sigma = np.radians(0.1)
    np.testing.assert_allclose(res.rms("jig_tilt"), np.sqrt(3) / 2 * sigma**2, rtol=0.05)
    # focal length: one draw per set-up, E|e| ≈ σ √(2/π)
    assert res.mean_abs("focal_length") == pytest.approx(0.012 * np.sqrt(2 / np.pi), rel=0.03)
    assert np.ptp(res.draws["focal_length"], axis=1).max() == 0.0  # the same at every marker


def test_all_is_the_product_of_the_sources_and_a_lone_source_is_itself():
    budget = CalibrationBudget(**{**OFF, "focal_length_std": 0.02})
    res = calibration_budget(SETUP, budget, draws=500, seed=3)
    np.testing.assert_allclose(res.draws["all"], res.draws["focal_length"], atol=1e-15)
    lock = np.array([0.001, -0.002, 0.0])
    res = calibration_budget(SETUP, budget, measured={"pixel_locking": lock}, draws=500)
    expect = (1 + res.draws["focal_length"]) * (1 + lock) - 1
    np.testing.assert_allclose(res.draws["all"], expect, atol=1e-15)
    with pytest.raises(ValueError, match=r"\(2,\) values for 3 markers"):
        calibration_budget(SETUP, budget, measured={"lens": np.zeros(2)})
    with pytest.raises(ValueError, match="not one of"):
        calibration_budget(SETUP, budget, measured={"heat": np.zeros(3)})


def test_a_distance_reference_offset_gives_the_one_over_distance_error():
    budget = CalibrationBudget(**{**OFF, "distance_reference_m": 0.3})
    res = calibration_budget(SETUP, budget, draws=2)
    df, dv = SETUP.frontal_m, SETUP.vertical_m
    r2 = lambda f: f**2 + dv**2  # noqa: E731
    expect = (r2(df) / df) / (r2(df + 0.3) / (df + 0.3)) - 1
    np.testing.assert_allclose(res.draws["distance_reference"][0], expect, rtol=1e-12)
    assert (np.diff(np.abs(expect)) < 0).all()  # biggest at the nearest marker


def test_the_scene_section_is_checked():
    from twin.errors import TwinError
    from twin.scene import load_scene
    from twin.scene.io import scene_from_dict

    doc = load_scene("cc_truss").model_dump(mode="json")
    doc["calibration"] = {"laser_linearity_fs": -1.0}
    with pytest.raises((TwinError, ValueError), match=r"calibration\.laser_linearity_fs"):
        scene_from_dict(doc)
    doc["calibration"] = {}
    doc["lens"]["prescription"] = "zoom"
    with pytest.raises((TwinError, ValueError), match=r"lens\.prescription"):
        scene_from_dict(doc)


@pytest.fixture(scope="module")
def lens():
    from twin.optics.real_lens import RealLens

    return RealLens(0.41, 32.0, 9.3)


def test_the_traced_telephoto_has_the_asked_focal_length_and_stop(lens):
    assert lens.data.focal_length_m == pytest.approx(0.41, rel=1e-9)
    assert lens.data.entrance_pupil_diameter_m == pytest.approx(0.41 / 32, rel=1e-9)
    assert lens.data.total_track_m < 0.41  # a telephoto: shorter than its focal length
    assert lens.blur_diameter_m(9.3) < 2 * 5.5e-6  # the focus distance is imaged sharp


def test_focusing_the_real_lens_shrinks_the_scaling_factor_as_paraxial_theory_says(lens):
    """Newton: focused on an object x_f in front of the front focal point, the sensor sits
    f²/x_f behind the rear one, and a chief ray's height there is θ (s / m_p), s the exit
    pupil–sensor distance, m_p the pupil magnification: the image scale grows from f to
    f + f²/(m_p x_f), the same at every distance from the entrance pupil (which lies
    f/m_p behind the front focal point, so x_f = D_f − f/m_p). Eq. (2.7) with the engraved
    f overestimates SF by that much."""
    p = lens._lens.paraxial
    m_p = float(p.XPD()) / float(p.EPD())
    expect = 1 / (1 + 0.41 / (m_p * (9.3 - 0.41 / m_p))) - 1
    errors = [
        lens.scaling_factor_mm_per_px(d, 0.0, PITCH) / (PITCH * d / 0.41 * 1e3) - 1
        for d in (7.1, 9.3, 11.6)
    ]
    np.testing.assert_allclose(errors, expect, rtol=0.002)
    assert np.ptp(errors) < 1e-4  # no trend with distance when measured from the pupil
    assert -0.07 < errors[0] < -0.05  # beyond the thin lens's f/D_f = 4.4 %


def test_the_planner_reports_each_markers_gain_uncertainty():
    """The defended budget is dominated by the zoom's focal length (1.2 %) beside the
    laser's 0.22 %; the real lens adds its −6.0 % bias (an uncorrected Eq. 2.7)."""
    from twin.plan.planner import predictions
    from twin.scene import load_scene

    sc = load_scene("cc_truss")
    gain = [r.gain_uncertainty_percent for r in predictions(sc)]
    expect = 100 * np.hypot(0.012, np.hypot(2 * np.pi * 5e-4 / np.sqrt(2), 2.83e-4))
    np.testing.assert_allclose(gain, expect, rtol=0.04)
    real = sc.model_copy(
        update={"lens": sc.lens.model_copy(update={"prescription": "laikin_telephoto"})}
    )
    gain_real = [r.gain_uncertainty_percent for r in predictions(real)]
    np.testing.assert_allclose(gain_real, np.hypot(6.0, expect), rtol=0.04)


def test_the_renderer_images_through_the_real_lens(lens):
    """With ``prescription = "laikin_telephoto"`` a 10 mm jig move images larger by the
    lens's traced scale (the Eq. 2.7 factor 6.0 % too big), the tracked shift follows the
    true one, and the blur is the traced PSF's."""
    from twin.backend import load_mitsuba
    from twin.scene import load_scene
    from twin.validate.virtual import measure_positions, single_marker_scene

    mi = load_mitsuba("llvm_ad_mono")
    base = load_scene("cc_truss")
    shifts = {}
    for presc in ("ideal", "laikin_telephoto"):
        lens_s = base.lens.model_copy(update={"prescription": presc})
        sc = single_marker_scene(base.model_copy(update={"lens": lens_s}), base.markers[1], 7.1)
        vt = measure_positions(mi, sc, sc.markers[0], np.array([[0, 0, 0], [0, 0.01, 0]]), seed=2)
        shifts[presc] = np.linalg.norm(vt.tracked_px[1] - vt.tracked_px[0])
        true = np.linalg.norm(vt.true_px[1] - vt.true_px[0])
        assert shifts[presc] == pytest.approx(true, rel=2e-3)
    scale = 0.41 / lens.image_distance_m()
    assert shifts["ideal"] / shifts["laikin_telephoto"] == pytest.approx(scale, rel=2e-3)
    assert scale == pytest.approx(0.9400, abs=5e-4)
    kernel = lens.psf_kernel(7.1, 5.5e-6)
    assert kernel.sum() == pytest.approx(1.0)
    support = (kernel.max(axis=0) > 0.5 * kernel.max()).sum()  # the disc's width, px
    assert support == pytest.approx(lens.blur_diameter_m(7.1) / 5.5e-6, abs=1.0)
