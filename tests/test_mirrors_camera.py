"""Mirror unfolding, the dual-side geometry, and the projection conventions."""

from __future__ import annotations

import numpy as np
import pytest

from twin.optics import (
    CameraModel,
    PlaneMirror,
    ScaleLookup,
    look_at_rotation,
    perpendicular_scaling_factor,
    slant_scaling_factors,
    trace_through,
    unfold_points,
)
from twin.optics.layout import scene_layout
from twin.optics.view import camera_model
from twin.scene import load_scene

S2 = 1 / np.sqrt(2)


def test_periscope_unfolding_adds_the_mirror_separation():
    """A 45° splitter and a 45° plate mirror 0.5 m apart: the path grows by 0.5 m and the
    virtual camera sits 0.5 m to the side and 0.5 m back."""
    split = PlaneMirror("s", (0, 0, 0.1), (S2, 0, -S2), (0.3, 0.3))
    plate = PlaneMirror("p", (0.5, 0, 0.1), (-S2, 0, S2), (0.3, 0.3))
    marker = np.array([0.5, 0.0, 9.0])
    virtual = unfold_points(marker, [split, plate])
    np.testing.assert_allclose(virtual, [0.0, 0.0, 9.5], atol=1e-12)
    tr = trace_through([0, 0, 0], marker, [split, plate])
    assert tr.ok
    np.testing.assert_allclose(tr.optical_path_m, 9.5)
    np.testing.assert_allclose(tr.hit_points_m, [(0, 0, 0.1), (0.5, 0, 0.1)], atol=1e-12)
    # A marker whose ray misses the small plate mirror is reported.
    small = PlaneMirror("p", (0.5, 0, 0.1), (-S2, 0, S2), (0.1, 0.1))
    assert trace_through([0, 0, 0], [0.5, 0.0, 9.0], [split, small]).ok
    miss = trace_through([0, 0, 0], [1.5, 0.0, 9.0], [split, small])
    assert miss.inside_apertures == (True, False) and not miss.ok


def test_folding_a_vector_back_is_the_inverse_of_unfolding_it():
    """Two mirrors 0.57° from parallel (the dual-side periscope) are a rotation by 1.15°:
    the real direction of a virtual one turns the other way, so taking the forward map for
    the inverse misses by 2.29° — the error the explicit-mirror check had (its cube was
    tilted by 2.29°, losing 12.5 % of its light and moving its image by ~1.2 px)."""
    from twin.optics.mirrors import fold_vectors, unfold_vectors
    from twin.optics.view import mirror_chain

    sc = load_scene("dual_side_truss")
    chain = mirror_chain(sc, sc.markers[9])  # the half mirror, then the plate mirror
    v = np.array([0.05, -0.05, -1.0]) / np.linalg.norm([0.05, -0.05, -1.0])
    real = fold_vectors(v, chain)
    np.testing.assert_allclose(unfold_vectors(real, chain), v, atol=1e-12)
    np.testing.assert_allclose(fold_vectors(unfold_vectors(v, chain), chain), v, atol=1e-12)
    n1, n2 = (m.unit_normal for m in chain)
    turn_deg = 2 * np.degrees(np.arccos(min(abs(n1 @ n2), 1.0)))  # twice the planes' angle
    wrong = unfold_vectors(v, chain)  # the forward map used as if it were the inverse
    miss = np.degrees(np.arccos(wrong @ real))
    assert turn_deg == pytest.approx(1.146, abs=0.001)
    assert miss == pytest.approx(2 * turn_deg, rel=3e-3)  # v is 3° off the rotation's plane
    one = [chain[0]]  # a single reflection is its own inverse
    np.testing.assert_allclose(fold_vectors(v, one), unfold_vectors(v, one), atol=1e-15)


def test_dual_side_scene_reproduces_thesis_paths():
    """§3.3.2: paths 7.095–11.229 m (right) and 7.594–11.729 m (left)."""
    layout = scene_layout(load_scene("dual_side_truss"))
    right = [m.optical_path_m for m in layout.markers if m.side == "right"]
    left = [m.optical_path_m for m in layout.markers if m.side == "left"]
    assert len(right) == len(left) == 9
    np.testing.assert_allclose([min(right), max(right)], [7.095, 11.229], atol=2e-3)
    np.testing.assert_allclose([min(left), max(left)], [7.594, 11.729], atol=3e-3)
    assert all(m.mirrors_hit and m.in_roi and m.in_depth_of_field for m in layout.markers)
    assert not any(m.overlaps for m in layout.markers)
    # Markers 4 and 12 are the best-focused ones on each side (§3.3.3).
    best = {
        s: min((m.blur_px, m.id) for m in layout.markers if m.side == s)[1]
        for s in ("right", "left")
    }
    assert best == {"right": 4, "left": 12}
    # Fig. 3.13(b): the scaling factor runs 0.095 → 0.157 mm/px over the paths.
    sf = [m.sf_vertical_mm_per_px for m in layout.markers]
    assert round(min(sf), 3) == 0.095 and round(max(sf), 3) == 0.157


def test_projection_conventions():
    rot = look_at_rotation([0, 0, 0], [0, 0, 10], [0, 1, 0])
    cam = CameraModel((0, 0, 0), rot, 0.4, 5e-6, (2048, 1024))
    np.testing.assert_allclose(cam.project([0, 0, 10]), [1023.5, 511.5])
    u_left, v_left = cam.project([0.01, 0, 10])  # +x is to the viewer's left
    u_up, v_up = cam.project([0, 0.01, 10])
    assert u_left == pytest.approx(1023.5 - 80) and v_left == pytest.approx(511.5)
    assert v_up == pytest.approx(511.5 - 80) and u_up == pytest.approx(1023.5)
    assert np.all(np.isnan(cam.project([0, 0, -1])))
    assert np.isclose(np.linalg.det(rot), 1.0)


def test_jacobian_matches_finite_differences():
    rot = look_at_rotation([0.1, 0.7, 0], [0.0, 0.3, 9.0], [0, 1, 0])
    cam = CameraModel((0.1, 0.7, 0), rot, 0.41, 5.5e-6, (2048, 2048))
    p = np.array([-0.02, 0.3, 8.3])
    jac = cam.jacobian(p)
    h = 1e-6
    num = np.stack(
        [(cam.project(p + h * e) - cam.project(p - h * e)) / (2 * h) for e in np.eye(3)], axis=-1
    )
    np.testing.assert_allclose(jac, num, rtol=1e-6)


def test_thesis_scaling_factor_is_exact_for_a_camera_aimed_at_the_marker():
    """Eq. (2.7) equals the inverse projection Jacobian when the marker is on the axis."""
    pos, marker = np.array([0.0, 0.6, 0.0]), np.array([0.0, 0.0, 7.1])
    cam = CameraModel(
        tuple(pos), look_at_rotation(pos, marker, [0, 1, 0]), 0.41, 5.5e-6, (2048, 2048)
    )
    exact = cam.scaling_factor(marker, [0, 1, 0])
    _, sf_v = slant_scaling_factors(7.1, 0.0, -0.6, 0.41, 5.5e-6)
    np.testing.assert_allclose(exact, sf_v, rtol=1e-12)


def test_scene_scaling_factors_close_to_exact_projection():
    layout = scene_layout(load_scene("dual_side_truss"))
    for m in layout.markers:
        assert m.sf_vertical_mm_per_px == pytest.approx(
            m.sf_vertical_projection_mm_per_px, rel=2e-3
        )


def test_thin_lens_camera_scale():
    sc = load_scene("dual_side_truss")
    pin, thin = camera_model(sc), camera_model(sc, scale_model="thin_lens")
    assert thin.image_distance_m / pin.image_distance_m == pytest.approx(9.3 / (9.3 - 0.41))


def test_lookup_from_calibration_converts_pixels():
    d = np.array([7.095, 8.0, 9.3, 10.5, 11.729])
    s = perpendicular_scaling_factor(d, 0.41, 5.5e-6)
    lut = ScaleLookup.from_points(d, s)
    a, b = lut.coefficients
    assert a == pytest.approx(0.0, abs=1e-12) and b == pytest.approx(5.5e-6 / 0.41)
    # Eq. (3.12): (X, Y) = s(D)·(x, y).
    np.testing.assert_allclose(lut.to_physical(9.3, [[10.0, -4.0]]), [[10 * s[2], -4 * s[2]]])
    with pytest.raises(ValueError, match="at least two"):
        ScaleLookup.from_points([9.0], [1e-4])
